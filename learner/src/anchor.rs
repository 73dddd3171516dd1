//! An imitation term beside the PPO loss: expert-labelled states near their command, saved by
//! `wbc pretrain`, that PPO keeps fitting while it learns from its own returns.
//!
//! Alternating DAgger and PPO (docs/RESULTS.md, sessions 15 and 19) loses what imitation
//! teaches near the command: DAgger doubles the share of commands met within 5 cm and 10°, and
//! the next 150–200 PPO iterations give most of it back while they lower the mean. This keeps a
//! weighted behaviour-cloning loss in every PPO mini-batch instead, in the manner of DAPG
//! (Rajeswaran et al., 2018) and kickstarting (Schmitt et al., 2018): λ times the part of the
//! policy's negative log-likelihood of the expert's action that depends on the mean,
//!
//!   L_im = Σᵢ wᵢ Σⱼ (μⱼ(oᵢ) − aᵢⱼ)² / (2σⱼ²) / Σᵢ wᵢ,
//!
//! σ the policy's current std, held constant (so the term does not shrink the exploration
//! noise). In these units an expert row pulls like a sample of advantage ≈ 1 in the surrogate,
//! so λ ≈ 0.1–1 is a share of PPO's own signal rather than a scale to search over.
//! The rows are those `wbc pretrain` saw nearer its command than `--near-distance`, with the
//! loss weights it fitted them with. `ppo.imitation_joints` restricts the sum over j to one
//! joint group's actions (the arm's, say), leaving the others to PPO alone.

use std::ops::Range;
use std::path::Path;

use tch::{Device, Kind, Tensor};

use crate::error::{Error, Result};
use crate::model::Policy;
use crate::tensor_io;

/// Expert-labelled rows: observations `[n, obs_dim]`, actions `[n, act_dim]`, weights `[n]`;
/// the loss fits the action columns `columns` (all of them unless [`Self::fit_only`]).
#[derive(Debug)]
pub struct ImitationAnchor {
    obs: Tensor,
    act: Tensor,
    weight: Tensor,
    columns: Range<usize>,
}

impl ImitationAnchor {
    /// Its file name in a run directory.
    pub const FILE: &'static str = "imitation_near.safetensors";

    /// Checks shapes, that every value is finite and that every weight is > 0.
    pub fn new(obs: Tensor, act: Tensor, weight: Tensor) -> Result<Self> {
        let bad = |what: String| Err(Error::Data(format!("imitation anchor: {what}")));
        let (os, acs, ws) = (obs.size(), act.size(), weight.size());
        if os.len() != 2 || acs.len() != 2 || ws.len() != 1 {
            return bad(format!(
                "want obs [n, o], act [n, a], weight [n]; got {os:?}, {acs:?}, {ws:?}"
            ));
        }
        if os[0] == 0 || os[0] != acs[0] || os[0] != ws[0] {
            return bad(format!(
                "row counts differ or are zero: {} / {} / {}",
                os[0], acs[0], ws[0]
            ));
        }
        let finite = |t: &Tensor| bool::try_from(t.isfinite().all()).unwrap_or(false);
        if !(finite(&obs) && finite(&act) && finite(&weight)) {
            return bad("a value is NaN or infinite".into());
        }
        if !bool::try_from(weight.gt(0.0).all()).unwrap_or(false) {
            return bad("a weight is <= 0".into());
        }
        let f = |t: Tensor| t.to_kind(Kind::Float);
        Ok(Self {
            obs: f(obs),
            act: f(act),
            weight: f(weight),
            columns: 0..acs[1] as usize,
        })
    }

    /// Fits only the action columns `columns` (a joint group's range); the others get no
    /// gradient from the term.
    pub fn fit_only(mut self, columns: Range<usize>) -> Result<Self> {
        if columns.is_empty() || columns.end > self.action_dim() {
            return Err(Error::Data(format!(
                "imitation anchor: action columns {columns:?} are empty or beyond its {} actions",
                self.action_dim()
            )));
        }
        self.columns = columns;
        Ok(self)
    }

    /// The action columns the loss fits.
    pub fn columns(&self) -> Range<usize> {
        self.columns.clone()
    }

    pub fn len(&self) -> usize {
        self.weight.size()[0] as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn obs_dim(&self) -> usize {
        self.obs.size()[1] as usize
    }

    pub fn action_dim(&self) -> usize {
        self.act.size()[1] as usize
    }

    /// Observations, actions and weights.
    pub fn tensors(&self) -> (&Tensor, &Tensor, &Tensor) {
        (&self.obs, &self.act, &self.weight)
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let named = [
            ("obs".to_string(), self.obs.shallow_clone()),
            ("act".to_string(), self.act.shallow_clone()),
            ("weight".to_string(), self.weight.shallow_clone()),
        ];
        let bytes = tensor_io::to_safetensors(&named, None)?;
        std::fs::write(path, bytes)
            .map_err(|e| Error::Data(format!("writing {}: {e}", path.display())))
    }

    /// Reads `path` onto `device` (whether its rows fit a policy is
    /// [`crate::Ppo::set_imitation_anchor`]'s check).
    pub fn load(path: &Path, device: Device) -> Result<Self> {
        let bytes = std::fs::read(path)
            .map_err(|e| Error::Data(format!("reading {}: {e}", path.display())))?;
        let (mut t, _) = tensor_io::from_safetensors(&bytes, device)
            .map_err(|e| Error::Data(format!("{}: {e}", path.display())))?;
        let mut take = |name: &str| {
            t.remove(name)
                .ok_or_else(|| Error::Data(format!("{}: no tensor named {name:?}", path.display())))
        };
        Self::new(take("obs")?, take("act")?, take("weight")?)
            .map_err(|e| Error::Data(format!("{}: {e}", path.display())))
    }

    /// L_im (module docs) on the rows `idx`, differentiable in the policy's mean.
    pub fn loss(&self, policy: &Policy, idx: &Tensor) -> Tensor {
        let (start, len) = (self.columns.start as i64, self.columns.len() as i64);
        let obs = self.obs.index_select(0, idx);
        let act = self.act.index_select(0, idx).narrow(1, start, len);
        let w = self.weight.index_select(0, idx);
        let inv_two_var = (policy.log_std().detach().narrow(-1, start, len) * -2.0).exp() * 0.5;
        let mean = policy.action_mean(&obs).narrow(1, start, len);
        let per_row = ((mean - act).square() * inv_two_var).sum_dim_intlist(-1, false, Kind::Float);
        (per_row * &w).sum(Kind::Float) / w.sum(Kind::Float)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(obs_dim: usize, action_dim: usize) -> Policy {
        let cfg = crate::config::ModelConfig {
            init_noise_std: 0.5,
            ..Default::default()
        };
        let dims = crate::model::ModelDims {
            obs_dim,
            critic_obs_dim: obs_dim,
            action_dim,
        };
        crate::model::ActorCritic::new(&cfg, dims, Device::Cpu, 1)
            .unwrap()
            .policy
    }

    /// The loss is Σⱼ (μⱼ − aⱼ)² / (2σ²) per row, weighted: a weight of k counts as k copies.
    #[test]
    fn loss_is_the_weighted_gaussian_mean_term() {
        let p = policy(3, 2);
        let obs = Tensor::from_slice(&[0.1f32, -0.2, 0.3, 1.0, 0.5, -0.7]).view([2, 3]);
        let act = Tensor::from_slice(&[0.4f32, -0.4, 1.0, 2.0]).view([2, 2]);
        let a = ImitationAnchor::new(
            obs.shallow_clone(),
            act.shallow_clone(),
            Tensor::from_slice(&[3f32, 1.0]),
        )
        .unwrap();
        let got = tch::no_grad(|| {
            a.loss(&p, &Tensor::from_slice(&[0i64, 1]))
                .double_value(&[])
        });
        let mu = Vec::<f32>::try_from(tch::no_grad(|| p.action_mean(&obs)).view([-1])).unwrap();
        let act = Vec::<f32>::try_from(act.view([-1])).unwrap();
        let row = |i: usize| {
            (0..2)
                .map(|j| ((mu[2 * i + j] - act[2 * i + j]) as f64).powi(2) / (2.0 * 0.25))
                .sum::<f64>()
        };
        let hand = (3.0 * row(0) + row(1)) / 4.0;
        assert!((got - hand).abs() < 1e-5 * hand.max(1.0), "{got} vs {hand}");
    }

    /// With `fit_only`, the columns outside the range neither count nor pull: the loss is the
    /// formula on the kept columns, whatever the other labels say.
    #[test]
    fn fit_only_sums_over_its_columns() {
        let p = policy(2, 3);
        let obs = Tensor::from_slice(&[0.3f32, -0.6]).view([1, 2]);
        let mu = Vec::<f32>::try_from(tch::no_grad(|| p.action_mean(&obs)).view([-1])).unwrap();
        let loss = |labels: [f32; 3]| {
            let a = ImitationAnchor::new(
                obs.shallow_clone(),
                Tensor::from_slice(&labels).view([1, 3]),
                Tensor::from_slice(&[2f32]),
            )
            .unwrap()
            .fit_only(1..3)
            .unwrap();
            assert_eq!(a.columns(), 1..3);
            tch::no_grad(|| a.loss(&p, &Tensor::from_slice(&[0i64])).double_value(&[]))
        };
        let hand = |l: [f32; 3]| {
            (1..3)
                .map(|j| ((mu[j] - l[j]) as f64).powi(2) / (2.0 * 0.25))
                .sum::<f64>()
        };
        let (a, b) = ([0.5f32, 0.1, -0.2], [-9.0f32, 0.1, -0.2]);
        assert!(
            (loss(a) - hand(a)).abs() < 1e-5,
            "{} vs {}",
            loss(a),
            hand(a)
        );
        assert_eq!(
            loss(a),
            loss(b),
            "a label outside the columns moved the loss"
        );
        let anchor = || {
            ImitationAnchor::new(
                obs.shallow_clone(),
                Tensor::zeros([1, 3], (Kind::Float, Device::Cpu)),
                Tensor::ones([1], (Kind::Float, Device::Cpu)),
            )
            .unwrap()
        };
        for bad in [1..1, 2..4] {
            let err = anchor().fit_only(bad.clone()).unwrap_err();
            assert!(
                format!("{err}").contains("beyond its 3 actions"),
                "{bad:?}: {err}"
            );
        }
    }

    #[test]
    fn refuses_bad_rows_and_files() {
        let ok = || {
            (
                Tensor::zeros([4, 3], (Kind::Float, Device::Cpu)),
                Tensor::zeros([4, 2], (Kind::Float, Device::Cpu)),
                Tensor::ones([4], (Kind::Float, Device::Cpu)),
            )
        };
        let (o, a, _) = ok();
        let err = ImitationAnchor::new(o, a, Tensor::from_slice(&[1f32, 1.0, 0.0, 1.0]));
        assert!(format!("{}", err.unwrap_err()).contains("weight is <= 0"));
        let (o, _, w) = ok();
        let nan = Tensor::from_slice(&[0f32, f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).view([4, 2]);
        let err = ImitationAnchor::new(o, nan, w);
        assert!(format!("{}", err.unwrap_err()).contains("NaN"));
        let (o, _, w) = ok();
        let err = ImitationAnchor::new(o, Tensor::zeros([3, 2], (Kind::Float, Device::Cpu)), w);
        assert!(format!("{}", err.unwrap_err()).contains("row counts"));

        let dir = std::env::temp_dir().join(format!("wbc-anchor-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(ImitationAnchor::FILE);
        let (o, a, w) = ok();
        ImitationAnchor::new(o, a, w).unwrap().save(&path).unwrap();
        let back = ImitationAnchor::load(&path, Device::Cpu).unwrap();
        assert_eq!((back.len(), back.obs_dim(), back.action_dim()), (4, 3, 2));
        // Rows of another width do not fit the policy.
        let mut cfg = crate::TrainConfig::default();
        cfg.model.actor_hidden_dims = vec![8];
        cfg.model.critic_hidden_dims = vec![8];
        let dims = crate::model::ModelDims {
            obs_dim: 5,
            critic_obs_dim: 5,
            action_dim: 2,
        };
        let mut ppo = crate::Ppo::new(&cfg, dims).unwrap();
        let err = ppo.set_imitation_anchor(back).unwrap_err();
        assert!(format!("{err}").contains("3→2, the policy 5→2"), "{err}");
        std::fs::write(&path, b"not safetensors").unwrap();
        assert!(ImitationAnchor::load(&path, Device::Cpu).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
