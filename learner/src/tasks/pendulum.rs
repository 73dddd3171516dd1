//! Pendulum swing-up (the classic Gym `Pendulum-v1` dynamics): start anywhere, swing up and
//! balance upright with a torque too weak to lift the pendulum directly.
//!
//! - obs (3): cos θ, sin θ, θ̇/8.
//! - action (1): torque = 2·clip(a, −1, 1).
//! - reward: −(θ² + 0.1 θ̇² + 0.001 u²), θ wrapped to [−π, π).
//! - truncation only, after 200 steps (10 s).
//!
//! A random policy scores about −1200 per episode; a swing-up-and-balance policy about −150..−250.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f32::consts::PI;

use super::{StateReader, StateWriter};
use crate::env::{EnvSpec, Observations, StepResult, VecEnv};
use crate::error::Result;

const MAX_SPEED: f32 = 8.0;
const MAX_TORQUE: f32 = 2.0;
const DT: f32 = 0.05;
const G: f32 = 10.0;
pub const EPISODE_LENGTH: u32 = 200;

pub struct Pendulum {
    n: usize,
    theta: Vec<f32>,
    theta_dot: Vec<f32>,
    t: Vec<u32>,
    rng: ChaCha8Rng,
}

fn wrap(x: f32) -> f32 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Pendulum {
    pub fn new(num_envs: usize, seed: u64) -> Self {
        let mut env = Pendulum {
            n: num_envs,
            theta: vec![0.0; num_envs],
            theta_dot: vec![0.0; num_envs],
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
        self.theta[i] = self.rng.random_range(-PI..PI);
        self.theta_dot[i] = self.rng.random_range(-1.0..1.0);
        self.t[i] = 0;
    }

    fn write_obs(&self, i: usize, out: &mut [f32]) {
        out[0] = self.theta[i].cos();
        out[1] = self.theta[i].sin();
        out[2] = self.theta_dot[i] / MAX_SPEED;
    }

    fn observations(&self) -> Observations {
        let mut obs = vec![0.0; 3 * self.n];
        for i in 0..self.n {
            self.write_obs(i, &mut obs[3 * i..3 * i + 3]);
        }
        Observations {
            critic_obs: obs.clone(),
            obs,
        }
    }
}

impl VecEnv for Pendulum {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            num_envs: self.n,
            obs_dim: 3,
            critic_obs_dim: 3,
            action_dim: 1,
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
            obs: vec![0.0; 3 * n],
            critic_obs: Vec::new(),
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            bootstrap_critic_obs: vec![0.0; 3 * n],
        };
        for (i, &a) in actions.iter().enumerate().take(n) {
            let u = MAX_TORQUE * a.clamp(-1.0, 1.0);
            let (th, thd) = (self.theta[i], self.theta_dot[i]);
            r.reward[i] = -(wrap(th).powi(2) + 0.1 * thd * thd + 0.001 * u * u);
            let thd =
                (thd + (3.0 * G / 2.0 * th.sin() + 3.0 * u) * DT).clamp(-MAX_SPEED, MAX_SPEED);
            self.theta[i] = th + thd * DT;
            self.theta_dot[i] = thd;
            self.t[i] += 1;
            self.write_obs(i, &mut r.bootstrap_critic_obs[3 * i..3 * i + 3]);
            if self.t[i] >= EPISODE_LENGTH {
                r.truncated[i] = true;
                self.reset_env(i);
            }
            self.write_obs(i, &mut r.obs[3 * i..3 * i + 3]);
        }
        r.critic_obs = r.obs.clone();
        r
    }

    fn save_state(&self) -> Vec<u8> {
        let mut w = StateWriter::default();
        w.u64(self.n as u64);
        w.f32s(&self.theta);
        w.f32s(&self.theta_dot);
        w.u32s(&self.t);
        w.rng(&self.rng);
        w.0
    }

    fn load_state(&mut self, state: &[u8]) -> Result<Observations> {
        let mut r = StateReader::new(state, "pendulum");
        let n = r.u64()? as usize;
        if n != self.n {
            return Err(crate::Error::Env(format!(
                "pendulum state has {n} envs, this env has {}",
                self.n
            )));
        }
        self.theta = r.f32s(n)?;
        self.theta_dot = r.f32s(n)?;
        self.t = r.u32s(n)?;
        self.rng = r.rng()?;
        r.finish()?;
        Ok(self.observations())
    }
}
