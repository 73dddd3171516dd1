//! A 2-D point mass pushed towards a random goal.
//!
//! - obs (4): goal − position, velocity. The critic also sees the episode-time fraction (5),
//!   which makes its value of a time-limited episode learnable (asymmetric actor-critic).
//! - action (2): force, clipped to [−1, 1].
//! - reward: −‖goal − position‖ − 0.01‖a‖² per step.
//! - termination: leaving the arena (‖position‖ > 2.5), with a −10 penalty.
//! - truncation: 50 steps.
//!
//! A random policy scores about −55 per episode; reaching and holding the goal about −10.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{StateReader, StateWriter};
use crate::env::{EnvSpec, Observations, StepResult, VecEnv};
use crate::error::Result;

const DT: f32 = 0.1;
const FORCE: f32 = 3.0;
const DAMPING: f32 = 0.9;
const ARENA: f32 = 2.5;
pub const EPISODE_LENGTH: u32 = 50;

pub struct PointMass {
    n: usize,
    pos: Vec<f32>,
    vel: Vec<f32>,
    goal: Vec<f32>,
    t: Vec<u32>,
    rng: ChaCha8Rng,
}

impl PointMass {
    pub fn new(num_envs: usize, seed: u64) -> Self {
        let mut env = PointMass {
            n: num_envs,
            pos: vec![0.0; 2 * num_envs],
            vel: vec![0.0; 2 * num_envs],
            goal: vec![0.0; 2 * num_envs],
            t: vec![0; num_envs],
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        env.reset();
        env
    }

    /// Starts every env at a random point of its first episode so that time-outs are spread
    /// over iterations instead of all envs resetting on the same step (rsl_rl's
    /// `init_at_random_ep_len`); synchronised resets make whole rollouts correlated.
    fn randomize_episode_phase(&mut self) {
        for i in 0..self.n {
            self.t[i] = self.rng.random_range(0..EPISODE_LENGTH);
        }
    }

    fn reset_env(&mut self, i: usize) {
        for k in 0..2 {
            self.pos[2 * i + k] = self.rng.random_range(-1.0..1.0);
            self.goal[2 * i + k] = self.rng.random_range(-1.0..1.0);
            self.vel[2 * i + k] = 0.0;
        }
        self.t[i] = 0;
    }

    fn write_obs(&self, i: usize, obs: &mut [f32], critic: &mut [f32]) {
        let o = [
            self.goal[2 * i] - self.pos[2 * i],
            self.goal[2 * i + 1] - self.pos[2 * i + 1],
            self.vel[2 * i],
            self.vel[2 * i + 1],
        ];
        obs.copy_from_slice(&o);
        critic[..4].copy_from_slice(&o);
        critic[4] = self.t[i] as f32 / EPISODE_LENGTH as f32;
    }

    fn observations(&self) -> Observations {
        let mut o = Observations {
            obs: vec![0.0; 4 * self.n],
            critic_obs: vec![0.0; 5 * self.n],
        };
        for i in 0..self.n {
            self.write_obs(
                i,
                &mut o.obs[4 * i..4 * i + 4],
                &mut o.critic_obs[5 * i..5 * i + 5],
            );
        }
        o
    }
}

impl VecEnv for PointMass {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            num_envs: self.n,
            obs_dim: 4,
            critic_obs_dim: 5,
            action_dim: 2,
        }
    }

    /// Resets every env, at a random phase of its first episode.
    fn reset(&mut self) -> Observations {
        for i in 0..self.n {
            self.reset_env(i);
        }
        self.randomize_episode_phase();
        self.observations()
    }

    fn step(&mut self, actions: &[f32]) -> StepResult {
        let n = self.n;
        let mut r = StepResult {
            obs: vec![0.0; 4 * n],
            critic_obs: vec![0.0; 5 * n],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            bootstrap_critic_obs: vec![0.0; 5 * n],
        };
        for i in 0..n {
            let mut effort = 0.0;
            for k in 0..2 {
                let a = actions[2 * i + k].clamp(-1.0, 1.0);
                effort += a * a;
                let j = 2 * i + k;
                self.vel[j] = DAMPING * self.vel[j] + DT * FORCE * a;
                self.pos[j] += DT * self.vel[j];
            }
            self.t[i] += 1;
            let (dx, dy) = (
                self.goal[2 * i] - self.pos[2 * i],
                self.goal[2 * i + 1] - self.pos[2 * i + 1],
            );
            let mut reward = -(dx * dx + dy * dy).sqrt() - 0.01 * effort;
            let out = self.pos[2 * i].hypot(self.pos[2 * i + 1]) > ARENA;
            if out {
                reward -= 10.0;
                r.terminated[i] = true;
            } else if self.t[i] >= EPISODE_LENGTH {
                r.truncated[i] = true;
            }
            r.reward[i] = reward;
            let mut scratch = [0f32; 4];
            self.write_obs(
                i,
                &mut scratch,
                &mut r.bootstrap_critic_obs[5 * i..5 * i + 5],
            );
            if r.terminated[i] || r.truncated[i] {
                self.reset_env(i);
            }
            self.write_obs(
                i,
                &mut r.obs[4 * i..4 * i + 4],
                &mut r.critic_obs[5 * i..5 * i + 5],
            );
        }
        r
    }

    fn save_state(&self) -> Vec<u8> {
        let mut w = StateWriter::default();
        w.u64(self.n as u64);
        w.f32s(&self.pos);
        w.f32s(&self.vel);
        w.f32s(&self.goal);
        w.u32s(&self.t);
        w.rng(&self.rng);
        w.0
    }

    fn load_state(&mut self, state: &[u8]) -> Result<Observations> {
        let mut r = StateReader::new(state, "point-mass");
        let n = r.u64()? as usize;
        if n != self.n {
            return Err(crate::Error::Env(format!(
                "point-mass state has {n} envs, this env has {}",
                self.n
            )));
        }
        self.pos = r.f32s(2 * n)?;
        self.vel = r.f32s(2 * n)?;
        self.goal = r.f32s(2 * n)?;
        self.t = r.u32s(n)?;
        self.rng = r.rng()?;
        r.finish()?;
        Ok(self.observations())
    }
}
