//! A local on-policy loop over a [`VecEnv`]: collect `num_steps_per_env` steps, update, log,
//! checkpoint. It is the reference for what the distributed layer does across machines, and
//! what the tests use to check that the learner learns and resumes exactly.
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::checkpoint::{Checkpoint, CheckpointManager};
use crate::config::TrainConfig;
use crate::env::{Observations, VecEnv};
use crate::error::{Error, Result};
use crate::model::ModelDims;
use crate::ppo::{Ppo, UpdateStats};
use crate::rng::{self, RngState};
use crate::storage::{Rollout, RolloutSpec, StepData};

/// One line of training progress.
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct IterationLog {
    /// Completed iterations after this one.
    pub iteration: u64,
    pub total_env_steps: u64,
    /// Mean undiscounted return of the episodes that ended during this iteration.
    pub mean_episode_return: Option<f64>,
    pub mean_episode_length: Option<f64>,
    pub episodes: usize,
    pub collect_s: f64,
    /// Environment steps per second over collection and update.
    pub steps_per_s: f64,
    pub update: UpdateStats,
}

#[derive(Serialize, Deserialize, Default)]
struct RunnerState {
    ep_return_bits: Vec<u64>,
    ep_len: Vec<u64>,
}

pub struct OnPolicyRunner<E: VecEnv> {
    pub env: E,
    pub ppo: Ppo,
    pub config: TrainConfig,
    rollout: Rollout,
    obs: Tensor,
    critic_obs: Tensor,
    noise_rng: ChaCha8Rng,
    /// Completed iterations.
    pub iteration: u64,
    pub total_env_steps: u64,
    ep_return: Vec<f64>,
    ep_len: Vec<u64>,
    checkpoints: Option<CheckpointManager>,
}

impl<E: VecEnv> OnPolicyRunner<E> {
    /// Builds the learner for `env`; `checkpoint_dir` enables saving (and [`Self::resume_latest`]).
    /// Applies `config.num_threads` to libtorch.
    pub fn new(mut env: E, config: TrainConfig, checkpoint_dir: Option<&Path>) -> Result<Self> {
        config.validate()?;
        config.apply_process_settings();
        let s = env.spec();
        let dims = ModelDims {
            obs_dim: s.obs_dim,
            critic_obs_dim: s.critic_obs_dim,
            action_dim: s.action_dim,
        };
        let ppo = Ppo::new(&config, dims)?;
        let device = ppo.model.device();
        let rollout = Rollout::new(
            RolloutSpec {
                num_steps: config.ppo.num_steps_per_env,
                num_envs: s.num_envs,
                obs_dim: s.obs_dim,
                critic_obs_dim: s.critic_obs_dim,
                action_dim: s.action_dim,
            },
            device,
        )?;
        let first = env.reset();
        let checkpoints = checkpoint_dir
            .map(|d| CheckpointManager::new(d, config.runner.keep_last))
            .transpose()?;
        let mut r = OnPolicyRunner {
            env,
            ppo,
            rollout,
            obs: Tensor::new(),
            critic_obs: Tensor::new(),
            noise_rng: rng::stream(config.seed, rng::Stream::ActionNoise),
            config,
            iteration: 0,
            total_env_steps: 0,
            ep_return: vec![0.0; s.num_envs],
            ep_len: vec![0; s.num_envs],
            checkpoints,
        };
        r.set_observations(&first)?;
        Ok(r)
    }

    fn device(&self) -> Device {
        self.ppo.model.device()
    }

    fn set_observations(&mut self, o: &Observations) -> Result<()> {
        let s = self.env.spec();
        let n = s.num_envs as i64;
        if o.obs.len() != s.num_envs * s.obs_dim
            || o.critic_obs.len() != s.num_envs * s.critic_obs_dim
        {
            return Err(Error::Data(
                "environment returned observations of the wrong size".into(),
            ));
        }
        self.obs = Tensor::from_slice(&o.obs)
            .view([n, s.obs_dim as i64])
            .to_device(self.device());
        self.critic_obs = Tensor::from_slice(&o.critic_obs)
            .view([n, s.critic_obs_dim as i64])
            .to_device(self.device());
        Ok(())
    }

    /// Collects one rollout with the current policy; returns (episode returns, lengths) that ended.
    fn collect(&mut self) -> Result<(Vec<f64>, Vec<u64>)> {
        let s = self.env.spec();
        let (n, cd) = (s.num_envs as i64, s.critic_obs_dim as i64);
        let mut finished = (Vec::new(), Vec::new());
        self.rollout.clear();
        for t in 0..self.config.ppo.num_steps_per_env {
            let out = self
                .ppo
                .model
                .policy
                .act_with_rng(&self.obs, &mut self.noise_rng);
            let actions_host =
                Vec::<f32>::try_from(out.actions.to_device(Device::Cpu).flatten(0, -1))?;
            let step = self.env.step(&actions_host);
            if step.reward.len() != s.num_envs
                || step.terminated.len() != s.num_envs
                || step.truncated.len() != s.num_envs
                || step.bootstrap_critic_obs.len() != s.num_envs * s.critic_obs_dim
            {
                return Err(Error::Data(
                    "environment step returned arrays of the wrong size".into(),
                ));
            }
            let flags = |v: &[bool]| {
                Tensor::from_slice(&v.iter().map(|&b| b as u8 as f32).collect::<Vec<_>>())
            };
            let dev = self.device();
            let data = StepData {
                obs: self.obs.shallow_clone(),
                critic_obs: self.critic_obs.shallow_clone(),
                actions: out.actions,
                log_prob: out.log_prob,
                action_mean: out.mean,
                action_std: out.std,
                reward: Tensor::from_slice(&step.reward).to_device(dev),
                terminated: flags(&step.terminated).to_device(dev),
                truncated: flags(&step.truncated).to_device(dev),
                bootstrap_critic_obs: step.truncated.iter().any(|&b| b).then(|| {
                    Tensor::from_slice(&step.bootstrap_critic_obs)
                        .view([n, cd])
                        .to_device(dev)
                }),
            };
            self.rollout.write_step(t, 0, &data)?;
            for i in 0..s.num_envs {
                self.ep_return[i] += step.reward[i] as f64;
                self.ep_len[i] += 1;
                if step.terminated[i] || step.truncated[i] {
                    finished.0.push(self.ep_return[i]);
                    finished.1.push(self.ep_len[i]);
                    self.ep_return[i] = 0.0;
                    self.ep_len[i] = 0;
                }
            }
            self.set_observations(&Observations {
                obs: step.obs,
                critic_obs: step.critic_obs,
            })?;
        }
        self.rollout.set_last_critic_obs(0, &self.critic_obs)?;
        self.total_env_steps += (s.num_envs * self.config.ppo.num_steps_per_env) as u64;
        Ok(finished)
    }

    /// One iteration: collect, update.
    pub fn iterate(&mut self) -> Result<IterationLog> {
        let t0 = Instant::now();
        let (returns, lengths) = self.collect()?;
        let collect_s = t0.elapsed().as_secs_f64();
        let update = self.ppo.update(&self.rollout)?;
        self.iteration += 1;
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let steps = (self.env.spec().num_envs * self.config.ppo.num_steps_per_env) as f64;
        Ok(IterationLog {
            iteration: self.iteration,
            total_env_steps: self.total_env_steps,
            mean_episode_return: mean(&returns),
            mean_episode_length: mean(&lengths.iter().map(|&l| l as f64).collect::<Vec<_>>()),
            episodes: returns.len(),
            collect_s,
            steps_per_s: steps / t0.elapsed().as_secs_f64(),
            update,
        })
    }

    /// Runs `num_iterations` iterations, calling `on_iteration` after each; checkpoints every
    /// `runner.save_interval` iterations and at the end (if a checkpoint directory was given).
    pub fn learn(
        &mut self,
        num_iterations: u64,
        mut on_iteration: impl FnMut(&IterationLog),
    ) -> Result<()> {
        for _ in 0..num_iterations {
            let log = self.iterate()?;
            on_iteration(&log);
            let interval = self.config.runner.save_interval;
            if interval > 0 && self.iteration.is_multiple_of(interval) {
                self.save_checkpoint()?;
            }
        }
        let last_saved = self
            .checkpoints
            .as_ref()
            .map(|m| m.path_for(self.iteration).exists())
            .unwrap_or(true);
        if !last_saved {
            self.save_checkpoint()?;
        }
        Ok(())
    }

    /// Runs until `runner.max_iterations` iterations are complete (counting iterations restored
    /// from a checkpoint), so "resume, then train" finishes the planned run.
    pub fn train(&mut self, on_iteration: impl FnMut(&IterationLog)) -> Result<()> {
        let remaining = self
            .config
            .runner
            .max_iterations
            .saturating_sub(self.iteration);
        self.learn(remaining, on_iteration)
    }

    /// Snapshot of everything the next iteration depends on.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        let mut c = self.ppo.checkpoint(&self.config, self.iteration)?;
        c.meta.rng.insert(
            "action_noise".to_string(),
            RngState::capture(&self.noise_rng),
        );
        c.meta.total_env_steps = self.total_env_steps;
        c.meta.runner_state = serde_json::to_value(RunnerState {
            ep_return_bits: self.ep_return.iter().map(|x| x.to_bits()).collect(),
            ep_len: self.ep_len.clone(),
        })?;
        c.env_state = self.env.save_state();
        Ok(c)
    }

    /// Writes a checkpoint into the checkpoint directory; `None` if there is none.
    pub fn save_checkpoint(&mut self) -> Result<Option<PathBuf>> {
        let Some(mgr) = self.checkpoints.clone() else {
            return Ok(None);
        };
        let path = mgr.save(&self.checkpoint()?)?;
        tracing::info!("saved checkpoint {}", path.display());
        Ok(Some(path))
    }

    /// Restores a checkpoint. The model shape must match; other config differences (e.g. a
    /// larger `max_iterations`) are allowed and the current config is kept, with a warning when
    /// PPO or model settings differ from the checkpoint's.
    pub fn restore(&mut self, ckpt: &Checkpoint) -> Result<()> {
        let m = &ckpt.meta;
        if m.config.ppo != self.config.ppo || m.config.seed != self.config.seed {
            tracing::warn!("resuming with PPO settings or seed that differ from the checkpoint's");
        }
        self.ppo.restore(ckpt)?;
        self.noise_rng = m
            .rng
            .get("action_noise")
            .and_then(|s| s.restore())
            .ok_or_else(|| Error::Data("checkpoint lacks a valid action-noise RNG state".into()))?;
        let rs: RunnerState = serde_json::from_value(m.runner_state.clone())?;
        let n = self.env.spec().num_envs;
        if rs.ep_len.len() == n && rs.ep_return_bits.len() == n {
            self.ep_return = rs
                .ep_return_bits
                .iter()
                .map(|&b| f64::from_bits(b))
                .collect();
            self.ep_len = rs.ep_len;
        }
        self.iteration = m.iteration;
        self.total_env_steps = m.total_env_steps;
        let obs = self.env.load_state(&ckpt.env_state)?;
        self.set_observations(&obs)?;
        Ok(())
    }

    /// Restores the newest valid checkpoint in the checkpoint directory. Returns its path, or
    /// `None` when there is nothing to resume from.
    pub fn resume_latest(&mut self) -> Result<Option<PathBuf>> {
        let Some(mgr) = self.checkpoints.clone() else {
            return Ok(None);
        };
        match mgr.load_latest_valid(self.device())? {
            Some((path, ckpt)) => {
                self.restore(&ckpt)?;
                self.ppo.apply_noise_std_override()?;
                tracing::info!(
                    "resumed from {} (iteration {})",
                    path.display(),
                    self.iteration
                );
                Ok(Some(path))
            }
            None => Ok(None),
        }
    }
}

/// Mean undiscounted episode return of `policy` (its mean actions), or of uniform random actions
/// in [−1, 1] when `policy` is `None`, over `episodes_per_env` full episodes in every env. The
/// first episode of each env is discarded (environments may start mid-episode). Used by the tests
/// to compare a trained policy against a random one on the same task.
pub fn evaluate<E: VecEnv>(
    env: &mut E,
    policy: Option<&crate::model::Policy>,
    episodes_per_env: usize,
    seed: u64,
) -> Result<f64> {
    use rand::{Rng, SeedableRng};
    let s = env.spec();
    let mut obs = env.reset().obs;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut acc = vec![0.0f64; s.num_envs];
    // Episodes finished per env; the first (possibly partial) one is not counted.
    let mut done = vec![0usize; s.num_envs];
    let wanted = episodes_per_env + 1;
    let mut total = 0.0;
    let mut count = 0usize;
    while done.iter().any(|&d| d < wanted) {
        let actions: Vec<f32> = match policy {
            Some(p) => {
                let o = Tensor::from_slice(&obs)
                    .view([s.num_envs as i64, s.obs_dim as i64])
                    .to_device(p.device());
                Vec::<f32>::try_from(p.act_inference(&o).to_device(Device::Cpu).flatten(0, -1))?
            }
            None => (0..s.num_envs * s.action_dim)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
        };
        let r = env.step(&actions);
        for i in 0..s.num_envs {
            acc[i] += r.reward[i] as f64;
            if r.terminated[i] || r.truncated[i] {
                if (1..wanted).contains(&done[i]) {
                    total += acc[i];
                    count += 1;
                }
                done[i] += 1;
                acc[i] = 0.0;
            }
        }
        obs = r.obs;
    }
    Ok(total / count as f64)
}
