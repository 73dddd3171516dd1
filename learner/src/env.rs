//! The vectorised-environment interface the local runner drives. The learner core does not
//! depend on the simulator or the transport; the small tasks in [`crate::tasks`] implement this
//! trait for tests, and the distributed layer will fill [`crate::storage::Rollout`]s directly.
use crate::error::Result;

/// Sizes of a vectorised environment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvSpec {
    pub num_envs: usize,
    pub obs_dim: usize,
    /// Critic ("privileged") observation size; equal to `obs_dim` for symmetric tasks.
    pub critic_obs_dim: usize,
    pub action_dim: usize,
}

/// Row-major `[num_envs, dim]` observations.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observations {
    pub obs: Vec<f32>,
    pub critic_obs: Vec<f32>,
}

/// Result of one vectorised step. Environments that finished (terminated or truncated) have
/// already been reset: `obs`/`critic_obs` are the first observations of their new episodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepResult {
    pub obs: Vec<f32>,
    pub critic_obs: Vec<f32>,
    pub reward: Vec<f32>,
    /// Terminal state reached (no bootstrapping).
    pub terminated: Vec<bool>,
    /// Time limit reached in a non-terminal state (bootstrap with V(final state)).
    pub truncated: Vec<bool>,
    /// `[num_envs, critic_obs_dim]` critic observation of the final, pre-reset state. Rows are
    /// only read where `truncated`; the others may hold anything (e.g. the current observation).
    pub bootstrap_critic_obs: Vec<f32>,
}

/// A batch of environments stepped together.
pub trait VecEnv {
    fn spec(&self) -> EnvSpec;

    /// Resets every environment.
    fn reset(&mut self) -> Observations;

    /// Applies `actions` (`[num_envs, action_dim]`, raw policy samples; the environment clips
    /// and scales them) and advances every environment by one policy step.
    fn step(&mut self, actions: &[f32]) -> StepResult;

    /// Opaque environment-side state for checkpoints (curriculum levels, RNG, ...).
    /// The default saves nothing.
    fn save_state(&self) -> Vec<u8> {
        Vec::new()
    }

    /// Restores [`VecEnv::save_state`] output and returns the current observations. The default
    /// ignores the blob and resets. The test tasks restore their exact state, which is what makes
    /// a resumed run bitwise identical to an uninterrupted one.
    fn load_state(&mut self, state: &[u8]) -> Result<Observations> {
        let _ = state;
        Ok(self.reset())
    }
}
