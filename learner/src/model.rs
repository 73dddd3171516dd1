//! The actor-critic: two separate MLPs (no shared trunk, as in rsl_rl), a Gaussian policy with a
//! learnable state-independent log standard deviation, and optional empirical observation
//! normalisers whose statistics live in the same `VarStore` (so they are checkpointed and
//! exported with the weights).
//!
//! Parameter names follow PyTorch's `nn.Sequential` numbering so the exported safetensors read
//! like an rsl_rl state dict: `actor.0.weight`, `actor.0.bias`, `actor.2.weight`, ... (the odd
//! indices are the activations), `log_std`, `actor_obs_norm.{mean,var,std,count}`,
//! `critic.0.weight`, ..., `critic_obs_norm.*`.
use std::collections::HashMap;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{nn, Device, Kind, Tensor};

use crate::config::{Activation, ModelConfig};
use crate::error::{Error, Result};
use crate::rng;
use crate::tensor_io;

/// ln(2π)/2, the constant of the Gaussian log-density.
const HALF_LOG_2PI: f64 = 0.918_938_533_204_672_8;
/// rsl_rl clamps the std to [1e-6, 1e6]; we clamp the log-std to the same range.
const LOG_STD_MIN: f64 = -13.815_510_557_964_274; // ln(1e-6)
const LOG_STD_MAX: f64 = 13.815_510_557_964_274;
/// rsl_rl's `EmpiricalNormalization` epsilon: y = (x - mean) / (std + eps).
pub const OBS_NORM_EPS: f64 = 1e-2;

/// A dense layer `y = x Wᵀ + b` with PyTorch's weight layout `[out, in]`.
#[derive(Debug)]
pub struct Linear {
    pub weight: Tensor,
    pub bias: Tensor,
}

/// Linear layers with an activation between them (none after the last).
#[derive(Debug)]
pub struct Mlp {
    pub layers: Vec<Linear>,
    pub activation: Activation,
}

impl Mlp {
    /// Creates the layers under `path` with PyTorch's default `nn.Linear` initialisation
    /// (weights and biases ~ U(-1/√fan_in, 1/√fan_in), i.e. kaiming_uniform with a = √5), which
    /// is what rsl_rl's Gaussian MLP uses. Values come from our own RNG (see [`crate::rng`]).
    fn new(
        path: &nn::Path,
        input: usize,
        hidden: &[usize],
        output: usize,
        activation: Activation,
        rng: &mut ChaCha8Rng,
    ) -> Mlp {
        let mut dims = vec![input];
        dims.extend_from_slice(hidden);
        dims.push(output);
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let (fan_in, fan_out) = (w[0], w[1]);
                let bound = 1.0 / (fan_in as f64).sqrt();
                let mut uniform = |n: usize| -> Vec<f32> {
                    (0..n)
                        .map(|_| rng.random_range(-bound..bound) as f32)
                        .collect()
                };
                let w = Tensor::from_slice(&uniform(fan_out * fan_in))
                    .view([fan_out as i64, fan_in as i64]);
                let b = Tensor::from_slice(&uniform(fan_out));
                // Sequential index 2i: the activations occupy the odd indices.
                let p = path / (2 * i).to_string();
                Linear {
                    weight: p.var_copy("weight", &w),
                    bias: p.var_copy("bias", &b),
                }
            })
            .collect();
        Mlp { layers, activation }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        let last = self.layers.len() - 1;
        let mut h = x.shallow_clone();
        for (i, l) in self.layers.iter().enumerate() {
            h = h.linear(&l.weight, Some(&l.bias));
            if i < last {
                h = self.activation.apply(&h);
            }
        }
        h
    }

    /// `[input, hidden..., output]`.
    pub fn dims(&self) -> Vec<usize> {
        let mut d = vec![self.layers[0].weight.size()[1] as usize];
        d.extend(self.layers.iter().map(|l| l.weight.size()[0] as usize));
        d
    }

    /// `(name, tensor)` pairs with Sequential numbering under `prefix`.
    pub(crate) fn named(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut v = Vec::new();
        for (i, l) in self.layers.iter().enumerate() {
            v.push((
                format!("{prefix}.{}.weight", 2 * i),
                l.weight.shallow_clone(),
            ));
            v.push((format!("{prefix}.{}.bias", 2 * i), l.bias.shallow_clone()));
        }
        v
    }

    fn detached_copy(&self) -> Mlp {
        Mlp {
            layers: self
                .layers
                .iter()
                .map(|l| Linear {
                    weight: l.weight.detach().copy(),
                    bias: l.bias.detach().copy(),
                })
                .collect(),
            activation: self.activation,
        }
    }
}

/// Running mean/variance of observations (rsl_rl `EmpiricalNormalization`, batch-merge form).
/// The statistics are non-trainable tensors in the model's `VarStore`.
#[derive(Debug)]
pub struct ObsNormalizer {
    pub mean: Tensor,
    pub var: Tensor,
    pub std: Tensor,
    /// Number of samples merged so far (int64 scalar).
    pub count: Tensor,
}

impl ObsNormalizer {
    fn new(path: &nn::Path, dim: usize) -> Self {
        let d = [dim as i64];
        ObsNormalizer {
            mean: path.zeros_no_train("mean", &d),
            var: path.ones_no_train("var", &d),
            std: path.ones_no_train("std", &d),
            count: path.add(
                "count",
                Tensor::zeros([], (Kind::Int64, path.device())),
                false,
            ),
        }
    }

    /// `(x - mean) / (std + eps)`.
    pub fn normalize(&self, x: &Tensor) -> Tensor {
        (x - &self.mean) / (&self.std + OBS_NORM_EPS)
    }

    /// Merges the batch statistics of `x` `[B, dim]` into the running estimate (Chan et al.):
    /// with rate = B / (count + B), mean += rate·δ and var += rate·(var_x − var + δ·(mean_x − mean')).
    pub fn update(&mut self, x: &Tensor) {
        tch::no_grad(|| {
            let n = x.size()[0];
            if n == 0 {
                return;
            }
            let total = self.count.int64_value(&[]) + n;
            let rate = n as f64 / total as f64;
            let mean_x = x.mean_dim(0, false, Kind::Float);
            let var_x = x.var_correction(0, 0, false);
            let delta = &mean_x - &self.mean;
            let new_mean = &self.mean + &delta * rate;
            let new_var = &self.var + (&var_x - &self.var + &delta * (&mean_x - &new_mean)) * rate;
            self.mean.copy_(&new_mean);
            self.var.copy_(&new_var);
            self.std.copy_(&new_var.sqrt());
            let _ = self.count.fill_(total);
        })
    }

    fn detached_copy(&self) -> ObsNormalizer {
        ObsNormalizer {
            mean: self.mean.detach().copy(),
            var: self.var.detach().copy(),
            std: self.std.detach().copy(),
            count: self.count.detach().copy(),
        }
    }
}

/// What an actor outputs for a batch: sampled actions and the behaviour distribution, which
/// the rollout must carry so the learner can form importance ratios and the KL for data from
/// older policy versions.
#[derive(Debug)]
pub struct PolicyOutput {
    /// `[B, A]` sampled actions `mean + std · noise`.
    pub actions: Tensor,
    /// `[B]` log π_behaviour(actions | obs).
    pub log_prob: Tensor,
    /// `[B, A]` behaviour mean.
    pub mean: Tensor,
    /// `[B, A]` behaviour std (state-independent, broadcast to the batch).
    pub std: Tensor,
}

/// Shape and kind of a policy, enough to rebuild it from its tensors.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PolicySpec {
    pub obs_dim: usize,
    pub action_dim: usize,
    pub hidden_dims: Vec<usize>,
    pub activation: Activation,
    /// `Some(eps)` when an observation normaliser is part of the policy.
    pub obs_norm_eps: Option<f64>,
}

/// The Gaussian actor: what the learner trains, what actors run, and what gets exported.
///
/// Inside an [`ActorCritic`] its tensors are shallow clones of the `VarStore` variables, so the
/// optimizer's in-place updates are visible here. [`Policy::detached_copy`] and
/// [`Policy::from_safetensors_bytes`] make stand-alone copies (e.g. a policy snapshot on an actor).
#[derive(Debug)]
pub struct Policy {
    pub mlp: Mlp,
    /// `[A]` learnable log standard deviation.
    pub log_std: Tensor,
    pub obs_norm: Option<ObsNormalizer>,
}

impl Policy {
    pub fn obs_dim(&self) -> usize {
        self.mlp.dims()[0]
    }

    pub fn action_dim(&self) -> usize {
        *self.mlp.dims().last().unwrap()
    }

    pub fn device(&self) -> Device {
        self.log_std.device()
    }

    pub fn spec(&self) -> PolicySpec {
        let dims = self.mlp.dims();
        PolicySpec {
            obs_dim: dims[0],
            action_dim: *dims.last().unwrap(),
            hidden_dims: dims[1..dims.len() - 1].to_vec(),
            activation: self.mlp.activation,
            obs_norm_eps: self.obs_norm.as_ref().map(|_| OBS_NORM_EPS),
        }
    }

    /// Mean action `[B, A]` for observations `[B, obs_dim]` (normaliser applied). Tracks
    /// gradients when the parameters do; use [`Policy::act_inference`] for inference.
    pub fn action_mean(&self, obs: &Tensor) -> Tensor {
        match &self.obs_norm {
            Some(n) => self.mlp.forward(&n.normalize(obs)),
            None => self.mlp.forward(obs),
        }
    }

    /// `[A]` log-std, clamped to ln [1e-6, 1e6].
    pub fn log_std(&self) -> Tensor {
        self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
    }

    pub fn std(&self) -> Tensor {
        self.log_std().exp()
    }

    /// Deterministic (mean) actions for a batch, without autograd. This is what a robot runs.
    pub fn act_inference(&self, obs: &Tensor) -> Tensor {
        tch::no_grad(|| self.action_mean(obs))
    }

    /// Samples `mean + std · noise` for a batch, given standard-normal `noise` `[B, A]` (the
    /// caller owns the RNG so sampling is reproducible), and returns the behaviour distribution
    /// and log-probabilities to store with the transition.
    pub fn act(&self, obs: &Tensor, noise: &Tensor) -> PolicyOutput {
        tch::no_grad(|| {
            let mean = self.action_mean(obs);
            let log_std = self.log_std();
            let std = log_std.exp().expand_as(&mean).contiguous();
            let actions = &mean + &std * noise;
            let log_prob = gaussian_log_prob(&actions, &mean, &log_std);
            PolicyOutput {
                actions,
                log_prob,
                mean,
                std,
            }
        })
    }

    /// Like [`Policy::act`], drawing the noise from `rng`.
    pub fn act_with_rng(&self, obs: &Tensor, rng: &mut ChaCha8Rng) -> PolicyOutput {
        let b = obs.size()[0] as usize;
        let a = self.action_dim();
        let mut noise = vec![0f32; b * a];
        rng::fill_standard_normal(rng, &mut noise);
        let noise = Tensor::from_slice(&noise)
            .view([b as i64, a as i64])
            .to_device(self.device());
        self.act(obs, &noise)
    }

    /// Deployment tensor names: `actor.{2i}.weight|bias`, `log_std`, `obs_norm.mean`, `obs_norm.std`.
    pub fn named_tensors(&self) -> Vec<(String, Tensor)> {
        let mut v = self.mlp.named("actor");
        v.push(("log_std".into(), self.log_std.shallow_clone()));
        if let Some(n) = &self.obs_norm {
            v.push(("obs_norm.mean".into(), n.mean.shallow_clone()));
            v.push(("obs_norm.std".into(), n.std.shallow_clone()));
        }
        v
    }

    /// A copy that shares nothing with the training `VarStore` and tracks no gradients.
    pub fn detached_copy(&self) -> Policy {
        Policy {
            mlp: self.mlp.detached_copy(),
            log_std: self.log_std.detach().copy(),
            obs_norm: self.obs_norm.as_ref().map(|n| n.detached_copy()),
        }
    }

    /// Serialises the policy as safetensors bytes (the [`Policy::named_tensors`] names; the
    /// [`PolicySpec`] as JSON under metadata key `policy_spec`). This is the weight snapshot the
    /// distributed layer sends to actors, and `policy.safetensors` in an export bundle.
    pub fn to_safetensors_bytes(&self, extra_metadata: &[(&str, String)]) -> Result<Vec<u8>> {
        let mut meta = HashMap::new();
        meta.insert(
            "policy_spec".to_string(),
            serde_json::to_string(&self.spec())?,
        );
        for (k, v) in extra_metadata {
            meta.insert(k.to_string(), v.clone());
        }
        tensor_io::to_safetensors(&self.named_tensors(), Some(meta))
    }

    /// Rebuilds a stand-alone policy from [`Policy::to_safetensors_bytes`] output.
    pub fn from_safetensors_bytes(bytes: &[u8], device: Device) -> Result<Policy> {
        let (tensors, meta) = tensor_io::from_safetensors(bytes, device)?;
        let spec_json = meta.get("policy_spec").ok_or_else(|| {
            Error::Data("policy safetensors lacks the `policy_spec` metadata".into())
        })?;
        let spec: PolicySpec = serde_json::from_str(spec_json)?;
        let take = |name: &str| -> Result<Tensor> {
            tensors
                .get(name)
                .map(|t| t.shallow_clone())
                .ok_or_else(|| Error::Data(format!("policy safetensors lacks tensor {name:?}")))
        };
        let n_layers = spec.hidden_dims.len() + 1;
        let mut layers = Vec::with_capacity(n_layers);
        for i in 0..n_layers {
            layers.push(Linear {
                weight: take(&format!("actor.{}.weight", 2 * i))?,
                bias: take(&format!("actor.{}.bias", 2 * i))?,
            });
        }
        let obs_norm = match spec.obs_norm_eps {
            Some(_) => {
                let std = take("obs_norm.std")?;
                Some(ObsNormalizer {
                    mean: take("obs_norm.mean")?,
                    var: std.square(),
                    std,
                    count: Tensor::zeros([], (Kind::Int64, device)),
                })
            }
            None => None,
        };
        let policy = Policy {
            mlp: Mlp {
                layers,
                activation: spec.activation,
            },
            log_std: take("log_std")?,
            obs_norm,
        };
        if policy.spec() != spec {
            return Err(Error::Data(format!(
                "policy tensors do not match their spec: spec {:?}, tensors {:?}",
                spec,
                policy.spec()
            )));
        }
        Ok(policy)
    }
}

/// Sizes of the spaces the model connects.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModelDims {
    pub obs_dim: usize,
    pub critic_obs_dim: usize,
    pub action_dim: usize,
}

/// Actor and critic in one `VarStore` (one optimizer, one checkpoint).
#[derive(Debug)]
pub struct ActorCritic {
    pub vs: nn::VarStore,
    pub policy: Policy,
    pub critic: Mlp,
    pub critic_obs_norm: Option<ObsNormalizer>,
    pub dims: ModelDims,
    pub config: ModelConfig,
}

impl ActorCritic {
    /// Builds and initialises the networks; `seed` drives the initialisation stream.
    pub fn new(config: &ModelConfig, dims: ModelDims, device: Device, seed: u64) -> Result<Self> {
        config.validate()?;
        if dims.obs_dim == 0 || dims.critic_obs_dim == 0 || dims.action_dim == 0 {
            return Err(Error::Config(format!(
                "model dimensions must be positive, got {dims:?}"
            )));
        }
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let mut init = rng::stream(seed, rng::Stream::Init);
        let mlp = Mlp::new(
            &(&root / "actor"),
            dims.obs_dim,
            &config.actor_hidden_dims,
            dims.action_dim,
            config.activation,
            &mut init,
        );
        let critic = Mlp::new(
            &(&root / "critic"),
            dims.critic_obs_dim,
            &config.critic_hidden_dims,
            1,
            config.activation,
            &mut init,
        );
        let log_std = root.var_copy(
            "log_std",
            &Tensor::full(
                [dims.action_dim as i64],
                config.init_noise_std.ln(),
                (Kind::Float, Device::Cpu),
            ),
        );
        let obs_norm = config
            .actor_obs_normalization
            .then(|| ObsNormalizer::new(&(&root / "actor_obs_norm"), dims.obs_dim));
        let critic_obs_norm = config
            .critic_obs_normalization
            .then(|| ObsNormalizer::new(&(&root / "critic_obs_norm"), dims.critic_obs_dim));
        Ok(ActorCritic {
            policy: Policy {
                mlp,
                log_std,
                obs_norm,
            },
            critic,
            critic_obs_norm,
            dims,
            config: config.clone(),
            vs,
        })
    }

    pub fn device(&self) -> Device {
        self.vs.device()
    }

    /// Rebuilds the model stored in a checkpoint (e.g. to export or evaluate it).
    pub fn from_checkpoint(ckpt: &crate::checkpoint::Checkpoint, device: Device) -> Result<Self> {
        let meta = &ckpt.meta;
        let mut ac = ActorCritic::new(
            &meta.config.model,
            meta.model_dims,
            device,
            meta.config.seed,
        )?;
        ac.load_named_state(&ckpt.model_map())?;
        Ok(ac)
    }

    /// State values `[B]` for critic observations `[B, critic_obs_dim]`.
    pub fn value(&self, critic_obs: &Tensor) -> Tensor {
        let x = match &self.critic_obs_norm {
            Some(n) => n.normalize(critic_obs),
            None => critic_obs.shallow_clone(),
        };
        self.critic.forward(&x).squeeze_dim(-1)
    }

    /// Values without autograd, in chunks so a full rollout does not hold every activation at once.
    pub fn value_inference(&self, critic_obs: &Tensor) -> Tensor {
        const CHUNK: i64 = 32_768;
        tch::no_grad(|| {
            let n = critic_obs.size()[0];
            if n <= CHUNK {
                return self.value(critic_obs);
            }
            let parts: Vec<Tensor> = (0..n)
                .step_by(CHUNK as usize)
                .map(|s| self.value(&critic_obs.narrow(0, s, CHUNK.min(n - s))))
                .collect();
            Tensor::cat(&parts, 0)
        })
    }

    /// Updates the observation normalisers (if enabled) with a batch; called by the learner
    /// after each update, as rsl_rl does.
    pub fn update_normalizers(&mut self, obs: &Tensor, critic_obs: &Tensor) {
        if let Some(n) = &mut self.policy.obs_norm {
            n.update(obs);
        }
        if let Some(n) = &mut self.critic_obs_norm {
            n.update(critic_obs);
        }
    }

    /// Trainable actor parameters (MLP + log-std), sorted by name.
    pub fn actor_parameters(&self) -> Vec<(String, Tensor)> {
        let mut v = self.policy.mlp.named("actor");
        v.push(("log_std".into(), self.policy.log_std.shallow_clone()));
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// Trainable critic parameters, sorted by name.
    pub fn critic_parameters(&self) -> Vec<(String, Tensor)> {
        let mut v = self.critic.named("critic");
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// Every variable (parameters and normaliser buffers), sorted by name: the model part of a
    /// checkpoint.
    pub fn named_state(&self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> = self.vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// Copies saved values into the variables; every variable must be present with its shape.
    pub fn load_named_state(&mut self, state: &HashMap<String, Tensor>) -> Result<()> {
        let vars = self.vs.variables();
        for (name, var) in &vars {
            let src = state
                .get(name)
                .ok_or_else(|| Error::Data(format!("saved model state lacks variable {name:?}")))?;
            if src.size() != var.size() || src.kind() != var.kind() {
                return Err(Error::Data(format!(
                    "saved variable {name:?} is {:?} {:?}, the model has {:?} {:?}",
                    src.kind(),
                    src.size(),
                    var.kind(),
                    var.size()
                )));
            }
        }
        if let Some(extra) = state.keys().find(|k| !vars.contains_key(*k)) {
            return Err(Error::Data(format!(
                "saved model state has unknown variable {extra:?}"
            )));
        }
        tch::no_grad(|| {
            for (name, var) in &vars {
                let mut var = var.shallow_clone();
                var.copy_(&state[name]);
            }
        });
        Ok(())
    }
}

/// Σ_j log N(a_j; μ_j, σ_j) over the last dimension. `log_std` broadcasts (`[A]` or `[B, A]`).
pub fn gaussian_log_prob(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    sum_actions(gaussian_log_prob_dims(actions, mean, log_std))
}

/// [`gaussian_log_prob`] before the sum: log N(a_j; μ_j, σ_j) for each action dimension.
pub fn gaussian_log_prob_dims(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    let z = (actions - mean) * (-log_std).exp();
    z.square() * -0.5 - log_std - HALF_LOG_2PI
}

/// Entropy of a diagonal Gaussian, Σ_j (½ + ½ ln 2π + ln σ_j), for a `[A]` log-std.
pub fn gaussian_entropy(log_std: &Tensor) -> Tensor {
    sum_actions(gaussian_entropy_dims(log_std))
}

/// [`gaussian_entropy`] before the sum.
pub fn gaussian_entropy_dims(log_std: &Tensor) -> Tensor {
    log_std + (0.5 + HALF_LOG_2PI)
}

/// The sum over the last (action) dimension of a `*_dims` term.
pub fn sum_actions(per_dim: Tensor) -> Tensor {
    per_dim.sum_dim_intlist(-1, false, Kind::Float)
}

/// KL(old ‖ new) of diagonal Gaussians, summed over the last dimension:
/// Σ_j ln(σ_new/σ_old) + (σ_old² + (μ_old − μ_new)²) / (2σ_new²) − ½.
/// This is `torch.distributions.kl_divergence(Normal(old), Normal(new)).sum(-1)` as used by
/// rsl_rl's adaptive schedule.
pub fn gaussian_kl(
    old_mean: &Tensor,
    old_std: &Tensor,
    new_mean: &Tensor,
    new_std: &Tensor,
) -> Tensor {
    sum_actions(gaussian_kl_dims(old_mean, old_std, new_mean, new_std))
}

/// [`gaussian_kl`] before the sum.
pub fn gaussian_kl_dims(
    old_mean: &Tensor,
    old_std: &Tensor,
    new_mean: &Tensor,
    new_std: &Tensor,
) -> Tensor {
    // Same expression as torch's `_kl_normal_normal`: ½ (r + d² − 1 − ln r) with
    // r = (σ_old/σ_new)² and d = (μ_old − μ_new)/σ_new.
    let var_ratio = (old_std / new_std).square();
    let d2 = ((old_mean - new_mean) / new_std).square();
    (&var_ratio + d2 - 1.0 - var_ratio.log()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dims() -> ModelDims {
        ModelDims {
            obs_dim: 5,
            critic_obs_dim: 7,
            action_dim: 3,
        }
    }

    fn small() -> ModelConfig {
        ModelConfig {
            actor_hidden_dims: vec![8, 6],
            critic_hidden_dims: vec![9],
            ..Default::default()
        }
    }

    #[test]
    fn names_and_shapes_follow_sequential_numbering() {
        let ac = ActorCritic::new(&small(), dims(), Device::Cpu, 0).unwrap();
        let names: Vec<String> = ac.named_state().into_iter().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            [
                "actor.0.bias",
                "actor.0.weight",
                "actor.2.bias",
                "actor.2.weight",
                "actor.4.bias",
                "actor.4.weight",
                "critic.0.bias",
                "critic.0.weight",
                "critic.2.bias",
                "critic.2.weight",
                "log_std"
            ]
        );
        assert_eq!(ac.policy.mlp.dims(), vec![5, 8, 6, 3]);
        assert_eq!(ac.policy.std().double_value(&[0]), 1.0);
        let v = ac.value(&Tensor::zeros([4, 7], (Kind::Float, Device::Cpu)));
        assert_eq!(v.size(), vec![4]);
    }

    #[test]
    fn init_is_seeded_and_in_pytorch_bounds() {
        let a = ActorCritic::new(&small(), dims(), Device::Cpu, 3).unwrap();
        let b = ActorCritic::new(&small(), dims(), Device::Cpu, 3).unwrap();
        let c = ActorCritic::new(&small(), dims(), Device::Cpu, 4).unwrap();
        let w = |ac: &ActorCritic| ac.policy.mlp.layers[0].weight.shallow_clone();
        assert!(w(&a).equal(&w(&b)));
        assert!(!w(&a).equal(&w(&c)));
        let bound = 1.0 / 5f64.sqrt();
        assert!(w(&a).abs().max().double_value(&[]) <= bound);
    }

    #[test]
    fn log_prob_entropy_kl_match_closed_forms() {
        let mean = Tensor::from_slice(&[0.5f32, -1.0]).view([1, 2]);
        let log_std = Tensor::from_slice(&[0.1f32, -0.3]);
        let a = Tensor::from_slice(&[1.0f32, 0.0]).view([1, 2]);
        let lp = gaussian_log_prob(&a, &mean, &log_std).double_value(&[0]);
        let hand: f64 = [(1.0, 0.5, 0.1f64), (0.0, -1.0, -0.3)]
            .iter()
            .map(|&(x, m, ls)| {
                let s = f64::exp(ls);
                -0.5 * ((x - m) / s).powi(2) - ls - 0.5 * (2.0 * std::f64::consts::PI).ln()
            })
            .sum();
        assert!((lp - hand).abs() < 1e-5, "{lp} {hand}");
        let h = gaussian_entropy(&log_std).double_value(&[]);
        let hand_h = 2.0 * (0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln()) + 0.1 - 0.3;
        assert!((h - hand_h).abs() < 1e-5);
        let (s0, s1) = (
            Tensor::from_slice(&[1.0f32, 2.0]),
            Tensor::from_slice(&[1.5f32, 0.5]),
        );
        let (m0, m1) = (
            Tensor::from_slice(&[0.0f32, 1.0]),
            Tensor::from_slice(&[0.5f32, 0.0]),
        );
        let kl = gaussian_kl(&m0, &s0, &m1, &s1).double_value(&[]);
        let hand_kl: f64 = [(0.0, 1.0, 0.5, 1.5f64), (1.0, 2.0, 0.0, 0.5)]
            .iter()
            .map(|&(mo, so, mn, sn)| {
                (sn / so).ln() + (so * so + (mo - mn) * (mo - mn)) / (2.0 * sn * sn) - 0.5
            })
            .sum();
        assert!((kl - hand_kl).abs() < 1e-5, "{kl} {hand_kl}");
        assert!(gaussian_kl(&m0, &s0, &m0, &s0).double_value(&[]).abs() < 1e-7);
    }

    #[test]
    fn normalizer_matches_batch_statistics() {
        let cfg = ModelConfig {
            actor_obs_normalization: true,
            ..small()
        };
        let mut ac = ActorCritic::new(&cfg, dims(), Device::Cpu, 0).unwrap();
        let x = Tensor::randn([100, 5], (Kind::Float, Device::Cpu)) * 3.0 + 2.0;
        ac.update_normalizers(
            &x.narrow(0, 0, 30),
            &Tensor::zeros([30, 7], (Kind::Float, Device::Cpu)),
        );
        ac.update_normalizers(
            &x.narrow(0, 30, 70),
            &Tensor::zeros([70, 7], (Kind::Float, Device::Cpu)),
        );
        let n = ac.policy.obs_norm.as_ref().unwrap();
        let diff_m = (&n.mean - x.mean_dim(0, false, Kind::Float))
            .abs()
            .max()
            .double_value(&[]);
        let diff_v = (&n.var - x.var_correction(0, 0, false))
            .abs()
            .max()
            .double_value(&[]);
        assert!(diff_m < 1e-4 && diff_v < 1e-3, "{diff_m} {diff_v}");
        assert_eq!(n.count.int64_value(&[]), 100);
    }

    #[test]
    fn policy_snapshot_roundtrip() {
        let cfg = ModelConfig {
            actor_obs_normalization: true,
            ..small()
        };
        let mut ac = ActorCritic::new(&cfg, dims(), Device::Cpu, 0).unwrap();
        let x = Tensor::randn([50, 5], (Kind::Float, Device::Cpu));
        ac.update_normalizers(&x, &Tensor::zeros([50, 7], (Kind::Float, Device::Cpu)));
        let bytes = ac.policy.to_safetensors_bytes(&[]).unwrap();
        let p = Policy::from_safetensors_bytes(&bytes, Device::Cpu).unwrap();
        assert!(p.act_inference(&x).equal(&ac.policy.act_inference(&x)));
        assert_eq!(p.spec(), ac.policy.spec());
    }
}
