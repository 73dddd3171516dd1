//! The trained policy as an evaluation controller.

use sim_core::eval::Controller;
use sim_core::task::PoseTrackingEnv;
use tch::{Device, Kind, Tensor};

use crate::model::Policy;

/// Deterministic (mean) actions of a policy for the whole batch: the observations of every env
/// go through one forward pass per control step.
pub struct PolicyController<'a> {
    policy: &'a Policy,
}

impl<'a> PolicyController<'a> {
    pub fn new(policy: &'a Policy) -> Self {
        Self { policy }
    }
}

impl Controller for PolicyController<'_> {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let (n, od) = (env.num_envs(), env.obs_dim());
        let obs = Tensor::from_slice(env.observations())
            .view([n as i64, od as i64])
            .to_device(self.policy.device());
        let a = self
            .policy
            .act_inference(&obs)
            .to_device(Device::Cpu)
            .to_kind(Kind::Float)
            .contiguous();
        a.copy_data(actions, actions.len());
    }
}
