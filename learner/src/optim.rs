//! Adam written out over the model's tensors, plus global-norm gradient clipping.
//!
//! tch's `nn::Optimizer` hides Adam's moment estimates, so a checkpoint could not restore them and
//! a resumed run would diverge from an uninterrupted one. Here the first and second moments and
//! the step count are plain tensors we own and checkpoint. The arithmetic follows
//! `torch.optim.Adam` (single-tensor path, no weight decay, no amsgrad):
//!
//! ```text
//! t  ← t + 1
//! m  ← β1·m + (1 − β1)·g            (torch: m.lerp_(g, 1 − β1))
//! v  ← β2·v + (1 − β2)·g²
//! p  ← p − lr/(1 − β1ᵗ) · m / (√v / √(1 − β2ᵗ) + ε)
//! ```
use tch::{Kind, Tensor};

use crate::error::{Error, Result};

/// Adam state for a fixed, named list of parameters.
#[derive(Debug)]
pub struct Adam {
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Number of steps taken (torch keeps one per parameter; ours are always equal).
    pub step: i64,
    params: Vec<(String, Tensor)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl Adam {
    pub fn new(params: Vec<(String, Tensor)>, beta1: f64, beta2: f64, eps: f64) -> Self {
        let m = params
            .iter()
            .map(|(_, p)| p.zeros_like().detach())
            .collect();
        let v = params
            .iter()
            .map(|(_, p)| p.zeros_like().detach())
            .collect();
        Adam {
            beta1,
            beta2,
            eps,
            step: 0,
            params,
            m,
            v,
        }
    }

    pub fn parameters(&self) -> &[(String, Tensor)] {
        &self.params
    }

    /// Forgets the moments of `param` (after it was set by hand). Returns whether `param` is
    /// one of the optimized parameters (the same storage, not an equal copy).
    pub fn reset_moments_of(&mut self, param: &Tensor) -> bool {
        match self
            .params
            .iter()
            .position(|(_, p)| p.data_ptr() == param.data_ptr())
        {
            Some(i) => {
                tch::no_grad(|| {
                    let _ = self.m[i].zero_();
                    let _ = self.v[i].zero_();
                });
                true
            }
            None => false,
        }
    }

    /// Sets every parameter's gradient to zero (keeps the buffers allocated).
    pub fn zero_grad(&mut self) {
        for (_, p) in &mut self.params {
            p.zero_grad();
        }
    }

    /// One Adam step with learning rate `lr` on the gradients currently held by the parameters.
    /// Parameters without a gradient are skipped, as in torch.
    pub fn step(&mut self, lr: f64) {
        self.step_each(|_| lr)
    }

    /// One Adam step where parameter `i` (in construction order) uses learning rate `lr_of(i)`:
    /// parameter groups, as torch's optimizers have them.
    pub fn step_each(&mut self, lr_of: impl Fn(usize) -> f64) {
        tch::no_grad(|| {
            self.step += 1;
            let t = self.step as i32;
            let bias_correction1 = 1.0 - self.beta1.powi(t);
            let bias_correction2_sqrt = (1.0 - self.beta2.powi(t)).sqrt();
            for (i, ((_, p), (m, v))) in self
                .params
                .iter()
                .zip(self.m.iter_mut().zip(self.v.iter_mut()))
                .enumerate()
            {
                let step_size = lr_of(i) / bias_correction1;
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = m.lerp_(&g, 1.0 - self.beta1);
                let _ = v.g_mul_scalar_(self.beta2);
                let _ = v.g_add_(&(g.square() * (1.0 - self.beta2)));
                let denom = v.sqrt() / bias_correction2_sqrt + self.eps;
                let mut p = p.shallow_clone();
                let _ = p.g_sub_(&(&*m / denom * step_size));
            }
        })
    }

    /// `(name, m, v)` for checkpoints.
    pub fn moments(&self) -> impl Iterator<Item = (&str, &Tensor, &Tensor)> {
        self.params
            .iter()
            .zip(self.m.iter().zip(self.v.iter()))
            .map(|((n, _), (m, v))| (n.as_str(), m, v))
    }

    /// Restores moments saved by [`Adam::moments`]; `get(name)` returns the saved `(m, v)`.
    pub fn load_moments(
        &mut self,
        step: i64,
        mut get: impl FnMut(&str) -> Option<(Tensor, Tensor)>,
    ) -> Result<()> {
        for (i, (name, p)) in self.params.iter().enumerate() {
            let (m, v) = get(name).ok_or_else(|| {
                Error::Data(format!("saved optimizer state lacks moments of {name:?}"))
            })?;
            if m.size() != p.size() || v.size() != p.size() {
                return Err(Error::Data(format!(
                    "saved Adam moments of {name:?} have the wrong shape"
                )));
            }
            tch::no_grad(|| {
                self.m[i].copy_(&m);
                self.v[i].copy_(&v);
            });
        }
        self.step = step;
        Ok(())
    }
}

/// Scales the gradients of `params` in place so their global L2 norm is at most `max_norm`,
/// like `torch.nn.utils.clip_grad_norm_`: total = ‖(‖g₁‖, …, ‖gₙ‖)‖₂, coefficient
/// min(1, max_norm / (total + 1e-6)). Returns the norm before clipping.
pub fn clip_grad_norm(params: &[(String, Tensor)], max_norm: f64) -> f64 {
    tch::no_grad(|| {
        let grads: Vec<Tensor> = params
            .iter()
            .map(|(_, p)| p.grad())
            .filter(|g| g.defined())
            .collect();
        if grads.is_empty() {
            return 0.0;
        }
        let norms: Vec<Tensor> = grads.iter().map(|g| g.norm()).collect();
        let total = Tensor::stack(&norms, 0).norm().double_value(&[]);
        let coef = max_norm / (total + 1e-6);
        if coef < 1.0 {
            for mut g in grads {
                let _ = g.g_mul_scalar_(coef);
            }
        }
        total
    })
}

/// Global L2 norm of the gradients (diagnostics).
pub fn grad_norm(params: &[(String, Tensor)]) -> f64 {
    tch::no_grad(|| {
        params
            .iter()
            .map(|(_, p)| p.grad())
            .filter(|g| g.defined())
            .map(|g| g.square().sum(Kind::Double).double_value(&[]))
            .sum::<f64>()
            .sqrt()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(v: &[f32]) -> Tensor {
        Tensor::from_slice(v).set_requires_grad(true)
    }

    fn set_grad(p: &Tensor, g: &[f32]) {
        // d/dp (p · g) = g
        let mut p = p.shallow_clone();
        p.zero_grad();
        (&p * Tensor::from_slice(g)).sum(Kind::Float).backward();
    }

    #[test]
    fn adam_matches_hand_steps() {
        let (b1, b2, eps, lr) = (0.9, 0.999, 1e-8, 1e-2);
        let p = param(&[1.0, -2.0]);
        let mut adam = Adam::new(vec![("p".into(), p.shallow_clone())], b1, b2, eps);
        let grads = [[0.5f32, -1.0], [0.1, 2.0], [-0.3, 0.0]];
        let (mut hp, mut hm, mut hv) = ([1.0f64, -2.0], [0.0f64; 2], [0.0f64; 2]);
        for (k, g) in grads.iter().enumerate() {
            set_grad(&p, g);
            adam.step(lr);
            let t = (k + 1) as i32;
            for j in 0..2 {
                let gj = g[j] as f64;
                hm[j] = b1 * hm[j] + (1.0 - b1) * gj;
                hv[j] = b2 * hv[j] + (1.0 - b2) * gj * gj;
                let mhat = hm[j] / (1.0 - b1.powi(t));
                let vhat = hv[j] / (1.0 - b2.powi(t));
                hp[j] -= lr * mhat / (vhat.sqrt() + eps);
            }
            for (j, &h) in hp.iter().enumerate() {
                let got = p.double_value(&[j as i64]);
                assert!((got - h).abs() < 1e-6, "step {t} p[{j}]: {got} vs {h}");
            }
        }
        assert_eq!(adam.step, 3);
    }

    #[test]
    fn clipping_uses_the_global_norm() {
        let a = param(&[3.0, 0.0]);
        let b = param(&[0.0]);
        set_grad(&a, &[3.0, 0.0]);
        set_grad(&b, &[4.0]);
        let params = vec![
            ("a".to_string(), a.shallow_clone()),
            ("b".to_string(), b.shallow_clone()),
        ];
        let total = clip_grad_norm(&params, 1.0);
        assert!((total - 5.0).abs() < 1e-6);
        let ga = a.grad().double_value(&[0]);
        let gb = b.grad().double_value(&[0]);
        assert!((ga - 3.0 / (5.0 + 1e-6)).abs() < 1e-6 && (gb - 4.0 / (5.0 + 1e-6)).abs() < 1e-6);
        assert!((grad_norm(&params) - 1.0).abs() < 1e-5);
        // Below the threshold nothing changes.
        assert!((clip_grad_norm(&params, 10.0) - 1.0).abs() < 1e-5);
        assert!((a.grad().double_value(&[0]) - ga).abs() < 1e-12);
    }
}
