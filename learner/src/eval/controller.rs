//! The trained policy as an evaluation controller.

use std::path::Path;

use rayon::prelude::*;
use sim_core::eval::Controller;
use sim_core::task::PoseTrackingEnv;
use wbc_deploy::mlp::Scratch;
use wbc_deploy::{Activation, Network};

use crate::model::Policy;

/// Deterministic (mean) actions of a policy, computed by the deployment runtime's plain-Rust
/// network (`wbc_deploy`) rather than libtorch. Its sums run in one fixed order on every CPU,
/// so an evaluation gives the same figures on any machine: libtorch's f32 kernels take
/// CPU-specific paths, and over a 12 s closed loop their last-bit differences grew into
/// 0.04 cm at 0–2 kg and 1.9 cm at 4.5 kg between an Intel and an AMD host (docs/RESULTS.md,
/// session 9). It is also the code a robot runs (matched to libtorch to 1e-5 by
/// `deploy/runtime/tests/torch_parity.rs`).
pub struct PolicyController {
    net: Network,
}

impl PolicyController {
    pub fn new(policy: &Policy) -> Result<Self, String> {
        let spec = policy.spec();
        let bytes = policy
            .to_safetensors_bytes(&[])
            .map_err(|e| format!("policy weights: {e}"))?;
        let mut dims = vec![spec.obs_dim];
        dims.extend(&spec.hidden_dims);
        dims.push(spec.action_dim);
        let activation = Activation::from_name(spec.activation.name()).ok_or_else(|| {
            format!(
                "activation {} unknown to the runtime",
                spec.activation.name()
            )
        })?;
        let net = Network::from_safetensors(
            &bytes,
            Path::new("<policy in memory>"),
            &dims,
            activation,
            spec.obs_norm_eps,
        )
        .map_err(|e| e.to_string())?;
        Ok(Self { net })
    }
}

impl Controller for PolicyController {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let (od, ad) = (env.obs_dim(), env.action_dim());
        let net = &self.net;
        // One scratch per rayon task; rows are independent, so the split does not change a bit.
        actions
            .par_chunks_mut(ad)
            .zip(env.observations().par_chunks(od))
            .for_each_init(
                || net.scratch(),
                |s: &mut Scratch, (a, o)| net.forward_with(o, a, s),
            );
    }
}
