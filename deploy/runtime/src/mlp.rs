//! The actor network in plain Rust: optional observation normaliser, then dense layers with an
//! activation between them (none after the last), in f32 with f32 accumulation.
//!
//! Weights keep PyTorch's `[out, in]` row-major layout, so each output is one contiguous dot
//! product; [`dot`] keeps 16 independent partial sums so the compiler vectorises it without
//! `-ffast-math`-style reassociation.
use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::error::LoadError;

/// Hidden-layer nonlinearity (`learner::config::Activation`, same serde names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    Elu,
    Selu,
    Relu,
    /// Negative slope 0.01 (PyTorch's default).
    LeakyRelu,
    Tanh,
    Sigmoid,
}

const SELU_ALPHA: f32 = 1.673_263_2;
const SELU_SCALE: f32 = 1.050_701;

impl Activation {
    pub fn from_name(name: &str) -> Option<Activation> {
        Some(match name {
            "elu" => Activation::Elu,
            "selu" => Activation::Selu,
            "relu" => Activation::Relu,
            "leaky_relu" | "lrelu" => Activation::LeakyRelu,
            "tanh" => Activation::Tanh,
            "sigmoid" => Activation::Sigmoid,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Activation::Elu => "elu",
            Activation::Selu => "selu",
            Activation::Relu => "relu",
            Activation::LeakyRelu => "leaky_relu",
            Activation::Tanh => "tanh",
            Activation::Sigmoid => "sigmoid",
        }
    }

    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Elu => {
                if x > 0.0 {
                    x
                } else {
                    x.exp_m1()
                }
            }
            Activation::Selu => {
                if x > 0.0 {
                    SELU_SCALE * x
                } else {
                    SELU_SCALE * SELU_ALPHA * x.exp_m1()
                }
            }
            Activation::Relu => x.max(0.0),
            Activation::LeakyRelu => {
                if x > 0.0 {
                    x
                } else {
                    0.01 * x
                }
            }
            Activation::Tanh => x.tanh(),
            Activation::Sigmoid => 1.0 / (1.0 + (-x).exp()),
        }
    }

    fn apply_slice(self, v: &mut [f32]) {
        match self {
            // The branch-free ones in their own loops so they vectorise.
            Activation::Relu => v.iter_mut().for_each(|x| *x = x.max(0.0)),
            Activation::LeakyRelu => v
                .iter_mut()
                .for_each(|x| *x = if *x > 0.0 { *x } else { 0.01 * *x }),
            a => v.iter_mut().for_each(|x| *x = a.apply(*x)),
        }
    }
}

/// `y = W x + b` with `W` row-major `[out, in]` (PyTorch `nn.Linear`).
#[derive(Clone, Debug)]
pub struct Dense {
    pub in_dim: usize,
    pub out_dim: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

impl Dense {
    #[inline]
    pub fn forward(&self, x: &[f32], y: &mut [f32]) {
        debug_assert_eq!(x.len(), self.in_dim);
        debug_assert_eq!(y.len(), self.out_dim);
        for ((yo, row), b) in y
            .iter_mut()
            .zip(self.weight.chunks_exact(self.in_dim))
            .zip(&self.bias)
        {
            *yo = b + dot(row, x);
        }
    }
}

/// Dot product with 16 partial sums (vectorises on any SIMD width up to 512 bits).
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    const L: usize = 16;
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let split = n / L * L;
    let mut acc = [0f32; L];
    for (ca, cb) in a[..split].chunks_exact(L).zip(b[..split].chunks_exact(L)) {
        for k in 0..L {
            acc[k] += ca[k] * cb[k];
        }
    }
    // Pairwise reduction of the lanes, then the tail.
    let mut w = L;
    while w > 1 {
        w /= 2;
        for k in 0..w {
            acc[k] += acc[k + w];
        }
    }
    let mut s = acc[0];
    for (x, y) in a[split..].iter().zip(&b[split..]) {
        s += x * y;
    }
    s
}

/// Empirical observation normaliser baked into the bundle: `(x − mean) / (std + eps)`.
#[derive(Clone, Debug)]
pub struct Normalizer {
    pub mean: Vec<f32>,
    /// `std + eps`, added in f32 as torch does.
    pub denom: Vec<f32>,
    pub eps: f64,
}

/// Preallocated intermediate buffers for [`Network::forward_with`].
#[derive(Clone, Debug)]
pub struct Scratch {
    input: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
}

/// Normaliser + MLP.
#[derive(Clone, Debug)]
pub struct Network {
    pub normalizer: Option<Normalizer>,
    pub layers: Vec<Dense>,
    pub activation: Activation,
}

impl Network {
    pub fn obs_dim(&self) -> usize {
        self.layers[0].in_dim
    }

    pub fn action_dim(&self) -> usize {
        self.layers.last().unwrap().out_dim
    }

    /// `[obs_dim, hidden..., action_dim]`.
    pub fn dims(&self) -> Vec<usize> {
        let mut d = vec![self.obs_dim()];
        d.extend(self.layers.iter().map(|l| l.out_dim));
        d
    }

    /// Buffers sized for this network (the only allocation inference needs).
    pub fn scratch(&self) -> Scratch {
        let widest = self.layers.iter().map(|l| l.out_dim).max().unwrap_or(0);
        Scratch {
            input: vec![0.0; self.obs_dim()],
            a: vec![0.0; widest],
            b: vec![0.0; widest],
        }
    }

    /// Gaussian mean for one observation; allocates nothing.
    ///
    /// # Panics
    /// If `obs` or `out` have the wrong length, or `scratch` is from another network.
    pub fn forward_with(&self, obs: &[f32], out: &mut [f32], scratch: &mut Scratch) {
        assert_eq!(obs.len(), self.obs_dim(), "observation length");
        assert_eq!(out.len(), self.action_dim(), "output length");
        let input: &[f32] = match &self.normalizer {
            Some(n) => {
                for (((d, &x), &m), &s) in
                    scratch.input.iter_mut().zip(obs).zip(&n.mean).zip(&n.denom)
                {
                    *d = (x - m) / s;
                }
                &scratch.input
            }
            None => obs,
        };
        let last = self.layers.len() - 1;
        // Ping-pong between the two hidden buffers: layer i writes `a` when i is even.
        let (a, b) = (&mut scratch.a, &mut scratch.b);
        for (i, layer) in self.layers.iter().enumerate() {
            let n = layer.out_dim;
            let (src, dst): (&[f32], &mut [f32]) = match (i == 0, i % 2 == 0) {
                (true, _) => (input, if i == last { &mut *out } else { &mut a[..n] }),
                (false, true) => (
                    &b[..layer.in_dim],
                    if i == last { &mut *out } else { &mut a[..n] },
                ),
                (false, false) => (
                    &a[..layer.in_dim],
                    if i == last { &mut *out } else { &mut b[..n] },
                ),
            };
            layer.forward(src, dst);
            if i < last {
                self.activation.apply_slice(dst);
            }
        }
    }

    /// Reads the tensors `actor.{2i}.weight|bias` (and `obs_norm.mean|std` when `norm_eps` is
    /// set) from safetensors bytes, checking names, shapes, dtypes and finiteness against `dims`
    /// (`[obs_dim, hidden..., action_dim]`).
    pub fn from_safetensors(
        bytes: &[u8],
        path: &Path,
        dims: &[usize],
        activation: Activation,
        norm_eps: Option<f64>,
    ) -> Result<Network, LoadError> {
        let st = SafeTensors::deserialize(bytes).map_err(|source| LoadError::Safetensors {
            path: path.to_path_buf(),
            source,
        })?;
        let n_layers = dims.len() - 1;
        let mut layers = Vec::with_capacity(n_layers);
        for (i, w) in dims.windows(2).enumerate() {
            let (fan_in, fan_out) = (w[0], w[1]);
            layers.push(Dense {
                in_dim: fan_in,
                out_dim: fan_out,
                weight: read_tensor(&st, &format!("actor.{}.weight", 2 * i), &[fan_out, fan_in])?,
                bias: read_tensor(&st, &format!("actor.{}.bias", 2 * i), &[fan_out])?,
            });
        }
        // Layers the manifest does not mention mean the manifest and weights disagree.
        for name in st.names() {
            if let Some(rest) = name.strip_prefix("actor.") {
                let idx = rest.split('.').next().and_then(|s| s.parse::<usize>().ok());
                let known = matches!(idx, Some(k) if k % 2 == 0 && k / 2 < n_layers);
                if !known {
                    return Err(LoadError::UnexpectedTensor {
                        name: name.to_string(),
                        layers: n_layers,
                    });
                }
            }
        }
        let has_norm = st.names().iter().any(|n| n.starts_with("obs_norm."));
        let normalizer = match norm_eps {
            Some(eps) => {
                let mean = read_tensor(&st, "obs_norm.mean", &[dims[0]])?;
                let std = read_tensor(&st, "obs_norm.std", &[dims[0]])?;
                let eps32 = eps as f32;
                let denom: Vec<f32> = std.iter().map(|&s| s + eps32).collect();
                if let Some(i) = denom.iter().position(|&d| d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)) {
                    return Err(LoadError::NormalizerMismatch(format!(
                        "obs_norm.std[{i}] + eps = {} is not positive",
                        denom[i]
                    )));
                }
                Some(Normalizer { mean, denom, eps })
            }
            None if has_norm => {
                return Err(LoadError::NormalizerMismatch(
                    "the weights contain obs_norm.* but the manifest's network.obs_normalization_eps is null; the statistics would be ignored".into(),
                ))
            }
            None => None,
        };
        Ok(Network {
            normalizer,
            layers,
            activation,
        })
    }
}

fn read_tensor(st: &SafeTensors, name: &str, shape: &[usize]) -> Result<Vec<f32>, LoadError> {
    let t = st.tensor(name).map_err(|_| LoadError::MissingTensor {
        name: name.to_string(),
    })?;
    if t.shape() != shape {
        return Err(LoadError::TensorShape {
            name: name.to_string(),
            expected: shape.to_vec(),
            found: t.shape().to_vec(),
        });
    }
    let data = t.data();
    let v: Vec<f32> = match t.dtype() {
        Dtype::F32 => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        Dtype::F64 => data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()) as f32)
            .collect(),
        other => {
            return Err(LoadError::TensorDtype {
                name: name.to_string(),
                found: format!("{other:?}"),
            })
        }
    };
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(LoadError::NonFiniteTensor {
            name: name.to_string(),
            index,
        });
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_matches_f64_reference_for_every_tail_length() {
        for n in 0..70 {
            let a: Vec<f32> = (0..n).map(|i| ((i * 7 % 11) as f32 - 5.0) * 0.1).collect();
            let b: Vec<f32> = (0..n).map(|i| ((i * 3 % 13) as f32 - 6.0) * 0.2).collect();
            let r: f64 = a.iter().zip(&b).map(|(x, y)| *x as f64 * *y as f64).sum();
            assert!((dot(&a, &b) as f64 - r).abs() < 1e-5, "n = {n}");
        }
    }

    #[test]
    fn activations_match_their_definitions() {
        let xs = [-3.0f32, -0.5, -1e-3, 0.0, 1e-3, 0.7, 4.0];
        for &x in &xs {
            let xd = x as f64;
            let elu = if xd > 0.0 { xd } else { xd.exp() - 1.0 };
            let selu = 1.050_700_987_355_480_5
                * if xd > 0.0 {
                    xd
                } else {
                    1.673_263_242_354_377_3 * (xd.exp() - 1.0)
                };
            let cases = [
                (Activation::Elu, elu),
                (Activation::Selu, selu),
                (Activation::Relu, xd.max(0.0)),
                (Activation::LeakyRelu, if xd > 0.0 { xd } else { 0.01 * xd }),
                (Activation::Tanh, xd.tanh()),
                (Activation::Sigmoid, 1.0 / (1.0 + (-xd).exp())),
            ];
            for (a, want) in cases {
                assert!(
                    (a.apply(x) as f64 - want).abs() < 1e-6,
                    "{} at {x}",
                    a.name()
                );
                let mut v = [x; 3];
                a.apply_slice(&mut v);
                assert_eq!(v[2], a.apply(x));
                assert_eq!(Activation::from_name(a.name()), Some(a));
            }
        }
        assert_eq!(Activation::from_name("lrelu"), Some(Activation::LeakyRelu));
        assert_eq!(Activation::from_name("gelu"), None);
    }

    #[test]
    fn forward_matches_a_naive_mlp_for_1_to_4_layers() {
        for hidden in [vec![], vec![5], vec![7, 3], vec![9, 4, 6]] {
            let mut dims = vec![4];
            dims.extend(&hidden);
            dims.push(2);
            let mut k = 0u32;
            let mut next = || {
                k = k.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                ((k >> 8) % 1000) as f32 / 500.0 - 1.0
            };
            let layers: Vec<Dense> = dims
                .windows(2)
                .map(|w| Dense {
                    in_dim: w[0],
                    out_dim: w[1],
                    weight: (0..w[0] * w[1]).map(|_| next()).collect(),
                    bias: (0..w[1]).map(|_| next()).collect(),
                })
                .collect();
            let net = Network {
                normalizer: Some(Normalizer {
                    mean: vec![0.1, -0.2, 0.3, 0.0],
                    denom: vec![1.5, 0.5, 2.0, 1.0],
                    eps: 0.0,
                }),
                layers,
                activation: Activation::Tanh,
            };
            let obs = [0.3f32, -1.2, 0.8, 2.0];
            let mut h: Vec<f64> = obs
                .iter()
                .zip([0.1, -0.2, 0.3, 0.0])
                .zip([1.5, 0.5, 2.0, 1.0])
                .map(|((&x, m), s)| ((x as f64) - m) / s)
                .collect();
            for (i, l) in net.layers.iter().enumerate() {
                let mut y: Vec<f64> = (0..l.out_dim)
                    .map(|o| {
                        l.bias[o] as f64
                            + (0..l.in_dim)
                                .map(|j| l.weight[o * l.in_dim + j] as f64 * h[j])
                                .sum::<f64>()
                    })
                    .collect();
                if i + 1 < net.layers.len() {
                    y.iter_mut().for_each(|v| *v = v.tanh());
                }
                h = y;
            }
            let mut out = [0f32; 2];
            let mut s = net.scratch();
            net.forward_with(&obs, &mut out, &mut s);
            for (a, b) in out.iter().zip(&h) {
                assert!((*a as f64 - b).abs() < 1e-5, "{hidden:?}: {out:?} vs {h:?}");
            }
        }
    }
}
