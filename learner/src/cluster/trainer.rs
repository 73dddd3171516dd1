//! The learner's iteration loop: gather one chunk per actor (sync) or enough recent chunks
//! (async), assemble a rollout, run PPO, broadcast the new weights, log and checkpoint. It runs
//! on its own thread because libtorch calls block.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tch::{Device, Tensor};
use wbc_metrics::{EventWriter, MetricKind, Progress, Registry};
use wbc_net::v1::PolicyUpdate;
use wbc_net::Chunk;

use super::config::{Mode, RunConfig};
use super::service::{Shared, SlotState};
use crate::anchor::ImitationAnchor;
use crate::checkpoint::{Checkpoint, CheckpointManager};
use crate::error::{Error, Result};
use crate::model::{ModelDims, Policy};
use crate::ppo::Ppo;
use crate::storage::{HostStep, Rollout, RolloutSpec};

/// What one iteration did, for logs and tests.
#[derive(Clone, Debug)]
pub struct IterationReport {
    pub iteration: u64,
    pub actors: usize,
    pub envs: usize,
    pub samples: usize,
    pub stale_dropped: usize,
    pub wait_s: f64,
    pub update_s: f64,
    pub stats: BTreeMap<String, f64>,
}

pub struct Trainer {
    pub shared: Arc<Shared>,
    rx: Receiver<Chunk>,
    pub ppo: Ppo,
    config: RunConfig,
    pub iteration: u64,
    pub total_samples: u64,
    checkpoints: CheckpointManager,
    events: Option<EventWriter>,
    pub metrics: Registry,
    progress: Progress,
    /// Chunks that arrived early for the next iteration (async mode keeps them).
    backlog: Vec<Chunk>,
}

fn encode(policy: &Policy, version: u64) -> Result<PolicyUpdate> {
    let named = policy.named_tensors();
    let mut host = Vec::with_capacity(named.len());
    for (name, t) in &named {
        let shape: Vec<usize> = t.size().iter().map(|&d| d as usize).collect();
        let data = Vec::<f32>::try_from(
            t.to_device(Device::Cpu)
                .to_kind(tch::Kind::Float)
                .flatten(0, -1),
        )?;
        host.push((name.clone(), shape, data));
    }
    let spec = serde_json::to_string(&policy.spec())?;
    Ok(wbc_net::encode_policy(
        version,
        host.iter()
            .map(|(n, s, d)| (n.as_str(), s.as_slice(), d.as_slice())),
        spec,
    ))
}

impl Trainer {
    /// Builds the PPO learner and, when the run directory holds a valid checkpoint, resumes from
    /// the newest one (weights, optimizer, learning rate, iteration, curriculum).
    pub fn new(shared: Arc<Shared>, rx: Receiver<Chunk>, config: RunConfig) -> Result<Self> {
        config.train.apply_process_settings();
        let d = shared.dims;
        let dims = ModelDims {
            obs_dim: d.obs_dim,
            critic_obs_dim: d.critic_obs_dim,
            action_dim: d.action_dim,
        };
        let mut ppo = Ppo::new(&config.train, dims)?;
        let run_dir = config.cluster.run_dir.clone();
        let checkpoints =
            CheckpointManager::new(run_dir.join("checkpoints"), config.train.runner.keep_last)?;
        let mut iteration = 0;
        let mut total_samples = 0;
        if let Some((path, ckpt)) = checkpoints.load_latest_valid(ppo.model.device())? {
            ppo.restore(&ckpt)?;
            iteration = ckpt.meta.iteration;
            total_samples = ckpt.meta.total_env_steps;
            let slots: BTreeMap<usize, SlotState> =
                serde_json::from_slice(&ckpt.env_state).unwrap_or_default();
            shared.slots.lock().expect("slots lock").state = slots;
            tracing::info!(path = %path.display(), iteration, "resumed from checkpoint");
        }
        // Refused here, before a TensorBoard file is opened or the server binds its port.
        // Equal is allowed: it writes the checkpoint and the export and stops (`--iterations
        // 0` on a new run dir is how the Kubernetes validation builds a model).
        let to = config.train.runner.max_iterations;
        if to < iteration {
            return Err(Error::Config(format!(
                "{} is already at iteration {iteration}, past iteration {to}, the one to train \
                 up to (train.runner.max_iterations or --iterations, counted from the run's \
                 first): pass a larger --iterations, or `wbc export` to export it as it is",
                run_dir.display()
            )));
        }
        ppo.apply_noise_std_override()?;
        let adapter = &config.train.ppo.actor_adapter_groups;
        if !adapter.is_empty() {
            let (layout, _, _) = super::layouts_of(&config).map_err(Error::Config)?;
            let mut columns = Vec::new();
            for &group in adapter {
                let Some(of_group) = layout.columns(group) else {
                    return Err(Error::Config(format!(
                        "ppo.actor_adapter_groups: the policy observes no {group:?} group \
                         (turn it on in [sim.task.observations])"
                    )));
                };
                columns.extend(of_group);
            }
            ppo.set_actor_adapter(&columns)?;
            tracing::info!(
                ?adapter,
                ?columns,
                "only the actor's inputs of these groups train"
            );
        }
        if config.train.arm_driver == crate::config::ArmDriverKind::ArmRate {
            // The actors execute the arm expert's arm actions, not the policy's samples.
            let arm = super::joint_group(&config, "arm").map_err(Error::Config)?;
            let executed: Vec<usize> = (0..ppo.model.dims.action_dim)
                .filter(|j| !arm.contains(j))
                .collect();
            ppo.set_executed_actions(&executed)?;
            tracing::info!(
                ?executed,
                "the arm is driven by its expert: only these actions train"
            );
        }
        if config.train.ppo.imitation_coef > 0.0 {
            // The group first: a config error should not wait for a large file to load.
            let columns = config
                .train
                .ppo
                .imitation_joints
                .as_deref()
                .map(|group| super::joint_group(&config, group))
                .transpose()
                .map_err(|e| Error::Config(format!("ppo.imitation_joints: {e}")))?;
            let path = run_dir.join(ImitationAnchor::FILE);
            if !path.exists() {
                return Err(Error::Config(format!(
                    "ppo.imitation_coef > 0 needs {}, which `wbc pretrain` writes into the run \
                     directory it starts (its --anchor-rows > 0)",
                    path.display()
                )));
            }
            let mut anchor = ImitationAnchor::load(&path, ppo.model.device())?;
            if let Some(c) = columns {
                anchor = anchor.fit_only(c)?;
            }
            let (rows, columns) = (anchor.len(), anchor.columns());
            ppo.set_imitation_anchor(anchor)
                .map_err(|e| Error::Data(format!("{}: {e}", path.display())))?;
            tracing::info!(rows, ?columns, path = %path.display(), "imitation anchor loaded");
        }
        shared.iteration.store(iteration, Ordering::Relaxed);
        let events = match EventWriter::create(&run_dir.join("tb")) {
            Ok(w) => Some(w),
            Err(e) => {
                tracing::warn!(error = %e, "no TensorBoard log");
                None
            }
        };
        let metrics = Registry::new();
        metrics.describe(
            "wbc_iteration",
            "completed training iterations",
            MetricKind::Gauge,
        );
        metrics.describe(
            "wbc_samples_total",
            "transitions trained on",
            MetricKind::Counter,
        );
        metrics.describe(
            "wbc_chunks_stale_total",
            "chunks dropped for an old policy version",
            MetricKind::Counter,
        );
        let progress = Progress::new(config.train.runner.max_iterations);
        let mut t = Self {
            shared,
            rx,
            ppo,
            config,
            iteration,
            total_samples,
            checkpoints,
            events,
            metrics,
            progress,
            backlog: Vec::new(),
        };
        t.publish()?;
        Ok(t)
    }

    /// Current policy version: completed iterations + 1 (0 means "no policy yet").
    pub fn version(&self) -> u64 {
        self.iteration + 1
    }

    fn publish(&mut self) -> Result<()> {
        let update = encode(&self.ppo.model.policy, self.version())?;
        self.shared
            .policy
            .publish(update)
            .map_err(|e| Error::Data(format!("publishing the policy: {e}")))
    }

    fn usable(&self, chunk: &Chunk) -> bool {
        let v = self.version();
        match self.config.cluster.mode {
            Mode::Sync => chunk.policy_version == v,
            Mode::Async => {
                chunk.policy_version + self.config.cluster.max_policy_lag >= v
                    && chunk.policy_version <= v
            }
        }
    }

    /// Waits for this iteration's data. Returns the chunks, the stale ones dropped and the wait.
    fn gather(&mut self) -> Result<(Vec<Chunk>, usize, f64)> {
        let start = Instant::now();
        let timeout = Duration::from_secs_f64(self.config.cluster.straggler_timeout_s);
        let mut chunks: Vec<Chunk> = Vec::new();
        let mut stale = 0;
        let mut first: Option<Instant> = None;
        let mut pending: Vec<Chunk> = std::mem::take(&mut self.backlog);
        loop {
            for c in pending.drain(..) {
                if !self.usable(&c) {
                    stale += 1;
                    continue;
                }
                if self.config.cluster.mode == Mode::Sync
                    && chunks.iter().any(|k| k.actor_id == c.actor_id)
                {
                    // A second chunk from one actor belongs to a later iteration.
                    self.backlog.push(c);
                    continue;
                }
                first.get_or_insert_with(Instant::now);
                chunks.push(c);
            }
            // Done when every live actor has delivered (or, async, enough envs are covered).
            let live = self.shared.registry.actor_infos();
            let have: usize = chunks.iter().map(|c| c.layout.num_envs).sum();
            let want: usize = live.iter().map(|a| a.num_envs as usize).sum();
            let all_in = !chunks.is_empty()
                && match self.config.cluster.mode {
                    Mode::Sync => live
                        .iter()
                        .all(|a| chunks.iter().any(|c| c.actor_id == a.actor_id)),
                    Mode::Async => have >= want,
                };
            if all_in {
                break;
            }
            if let Some(f) = first {
                if f.elapsed() >= timeout {
                    tracing::warn!(
                        got = chunks.len(),
                        live = live.len(),
                        "straggler timeout: training on the chunks that arrived"
                    );
                    break;
                }
            }
            if self.shared.shutdown.load(Ordering::Relaxed) {
                return Err(Error::Data("shutdown while waiting for data".into()));
            }
            // Drop actors that went silent, so a crashed one does not hold every iteration.
            for gone in self
                .shared
                .registry
                .expire(Duration::from_secs_f64(self.config.cluster.actor_timeout_s))
            {
                tracing::warn!(actor = gone.actor_id, name = %gone.name, "actor timed out; dropped");
                self.shared
                    .slots
                    .lock()
                    .expect("slots lock")
                    .by_actor
                    .remove(&gone.actor_id);
            }
            match self.rx.recv_timeout(Duration::from_millis(200)) {
                Ok(c) => pending.push(c),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(Error::Data("chunk channel closed".into()))
                }
            }
        }
        Ok((chunks, stale, start.elapsed().as_secs_f64()))
    }

    fn rollout(&self, chunks: &[Chunk]) -> Result<Rollout> {
        let d = self.shared.dims;
        let spec = RolloutSpec {
            num_steps: d.steps,
            num_envs: chunks.iter().map(|c| c.layout.num_envs).sum(),
            obs_dim: d.obs_dim,
            critic_obs_dim: d.critic_obs_dim,
            action_dim: d.action_dim,
        };
        let mut rollout = Rollout::new(spec, self.ppo.model.device())?;
        let mut offset = 0;
        for c in chunks {
            let n = c.layout.num_envs;
            for t in 0..d.steps {
                let v = c.step(t);
                let boot = if v.truncated.iter().any(|&b| b) {
                    c.dense_bootstrap_step(t)
                } else {
                    Vec::new()
                };
                rollout.write_host_step(
                    t,
                    offset,
                    &HostStep {
                        obs: v.obs,
                        critic_obs: v.critic_obs,
                        actions: v.actions,
                        log_prob: v.log_prob,
                        action_mean: v.action_mean,
                        action_std: v.action_std,
                        reward: v.reward,
                        terminated: v.terminated,
                        truncated: v.truncated,
                        bootstrap_critic_obs: &boot,
                    },
                )?;
            }
            let last =
                Tensor::from_slice(&c.last_critic_obs).view([n as i64, d.critic_obs_dim as i64]);
            rollout.set_last_critic_obs(offset, &last)?;
            offset += n;
        }
        Ok(rollout)
    }

    /// One iteration: gather, update, publish, log, checkpoint.
    pub fn iterate(&mut self) -> Result<IterationReport> {
        let (chunks, stale, wait_s) = self.gather()?;
        let t = Instant::now();
        let rollout = self.rollout(&chunks)?;
        let update = self.ppo.update(&rollout)?;
        let update_s = t.elapsed().as_secs_f64();
        self.iteration += 1;
        self.shared
            .iteration
            .store(self.iteration, Ordering::Relaxed);
        self.publish()?;

        // Env statistics and each slot's curriculum levels.
        let mut stats = wbc_net::EpisodeStats::default();
        {
            let mut slots = self.shared.slots.lock().expect("slots lock");
            for c in &chunks {
                stats.merge(&c.stats);
                if let (Some(&slot), Some(levels)) = (
                    slots.by_actor.get(&c.actor_id),
                    c.stats.series.get("terrain_level"),
                ) {
                    slots.state.insert(
                        slot,
                        SlotState {
                            levels: levels.iter().map(|&l| l as u32).collect(),
                        },
                    );
                }
            }
        }
        let samples = rollout.spec().batch_size();
        self.total_samples += samples as u64;
        let mut report = IterationReport {
            iteration: self.iteration,
            actors: chunks.len(),
            envs: rollout.spec().num_envs,
            samples,
            stale_dropped: stale,
            wait_s,
            update_s,
            stats: BTreeMap::new(),
        };
        for name in stats.sums.keys() {
            if let Some(m) = stats.mean(name) {
                report.stats.insert(name.clone(), m);
            }
        }
        for (k, v) in [
            ("loss/surrogate", update.surrogate_loss),
            ("loss/value", update.value_loss),
            ("loss/entropy", update.entropy),
            ("policy/kl", update.kl),
            ("policy/behaviour_kl", update.behaviour_kl),
            ("policy/clip_fraction", update.clip_fraction),
            ("policy/learning_rate", update.learning_rate),
            ("policy/step_lr_mean", update.step_learning_rate_mean),
            ("policy/step_lr_max", update.step_learning_rate_max),
            ("policy/action_std", update.mean_action_std),
            ("perf/wait_s", wait_s),
            ("perf/update_s", update_s),
            // The share of this iteration the learner spent waiting for chunks.
            ("perf/learner_wait", wait_s / (wait_s + update_s).max(1e-9)),
            (
                "perf/samples_per_s",
                samples as f64 / (wait_s + update_s).max(1e-9),
            ),
            ("perf/actors", chunks.len() as f64),
        ] {
            report.stats.insert(k.into(), v);
        }
        if self.config.train.ppo.imitation_coef > 0.0 {
            report
                .stats
                .insert("loss/imitation".into(), update.imitation_loss);
            report
                .stats
                .insert("policy/imitation_coef".into(), update.imitation_coef);
        }
        self.log(&report, stale);
        let every = self.config.train.runner.save_interval.max(1);
        if self.iteration.is_multiple_of(every) {
            self.save_checkpoint()?;
        }
        Ok(report)
    }

    fn log(&mut self, r: &IterationReport, stale: usize) {
        let step = self.total_samples as i64;
        if let Some(ev) = &mut self.events {
            let values: Vec<(&str, f64)> = r.stats.iter().map(|(k, v)| (k.as_str(), *v)).collect();
            ev.add_scalars(step, &values);
            ev.add_scalar("perf/iteration", r.iteration as f64, step);
        }
        self.metrics
            .gauge_set("wbc_iteration", &[], r.iteration as f64);
        self.metrics
            .counter_add("wbc_samples_total", &[], r.samples as f64);
        self.metrics
            .counter_add("wbc_chunks_stale_total", &[], stale as f64);
        for (k, v) in &r.stats {
            self.metrics.gauge_set(&format!("wbc_{k}"), &[], *v);
        }
        self.progress.tick(r.iteration);
        let fmt = |k: &str, scale: f64, unit: &str| {
            r.stats
                .get(k)
                .map(|v| format!("{:.2}{unit}", v * scale))
                .unwrap_or_else(|| "--".into())
        };
        let line = self.progress.line(
            r.iteration,
            r.stats["perf/samples_per_s"],
            &[
                ("pos", fmt("command/pos_error_m", 100.0, " cm")),
                ("ori", fmt("command/ori_error_deg", 1.0, "°")),
                ("return", fmt("episode/return", 1.0, "")),
                ("level", fmt("curriculum/level", 1.0, "")),
                ("actors", r.actors.to_string()),
                ("actor busy", fmt("perf/actor_busy", 100.0, " %")),
            ],
        );
        eprintln!("{line}");
    }

    fn checkpoint(&self) -> Result<Checkpoint> {
        let mut ckpt = self.ppo.checkpoint(&self.config.train, self.iteration)?;
        ckpt.meta.total_env_steps = self.total_samples;
        ckpt.meta.runner_state = serde_json::json!({ "run_config_hash": self.config.hash() });
        let slots = self.shared.slots.lock().expect("slots lock").state.clone();
        ckpt.env_state = serde_json::to_vec(&slots)?;
        Ok(ckpt)
    }

    pub fn save_checkpoint(&mut self) -> Result<PathBuf> {
        let path = self.checkpoints.save(&self.checkpoint()?)?;
        if let Some(ev) = &mut self.events {
            let _ = ev.flush();
        }
        tracing::info!(path = %path.display(), iteration = self.iteration, "checkpoint written");
        Ok(path)
    }

    /// Runs until `max_iterations`, checkpointing at the end.
    pub fn run(&mut self, mut on_iteration: impl FnMut(&IterationReport)) -> Result<()> {
        while self.iteration < self.config.train.runner.max_iterations {
            let r = self.iterate()?;
            on_iteration(&r);
        }
        self.save_checkpoint()?;
        Ok(())
    }
}
