//! The run config: everything a training run is, in one TOML file. `[sim]` is what actors build
//! their environments from (sent to them verbatim at registration), `[train]` the PPO learner,
//! `[cluster]` how learner and actors cooperate.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use sim_core::setup::SimConfig;

use crate::config::TrainConfig;

/// The embedded default: the paper's task on the full terrain mix, sized for a 2-core machine.
pub const DEFAULT_CONFIG: &str = include_str!("../../../configs/default.toml");

/// Synchronous (exact on-policy) or asynchronous (bounded policy lag) iterations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Sync,
    Async,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClusterConfig {
    pub mode: Mode,
    /// Async mode: chunks collected with a policy up to this many versions old are used.
    pub max_policy_lag: u64,
    /// An iteration waits this long after its first chunk for the other actors' chunks;
    /// stragglers are dropped from it (DD-PPO-style preemption).
    pub straggler_timeout_s: f64,
    /// Actors silent for this long are dropped from the registry.
    pub actor_timeout_s: f64,
    /// gRPC listen address of the learner.
    pub bind: String,
    /// Prometheus `/metrics` address (none: off).
    pub metrics_bind: Option<String>,
    /// Where checkpoints, logs and the exported policy go.
    pub run_dir: PathBuf,
    /// `train --local`: actor processes and envs per actor.
    pub local_actors: usize,
    pub envs_per_actor: usize,
    /// Physics threads per actor process (rayon) and libtorch threads for its inference.
    pub actor_threads: usize,
    /// Largest message part on the wire [bytes].
    pub max_part_bytes: usize,
}

impl Default for ClusterConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Sync,
            max_policy_lag: 1,
            straggler_timeout_s: 60.0,
            actor_timeout_s: 120.0,
            bind: "127.0.0.1:50051".into(),
            metrics_bind: None,
            run_dir: PathBuf::from("runs/default"),
            local_actors: 2,
            envs_per_actor: 32,
            actor_threads: 1,
            max_part_bytes: 1 << 20,
        }
    }
}

/// Omitted sections and keys take the code defaults (the same numbers the embedded file states).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    pub sim: SimConfig,
    pub train: TrainConfig,
    pub cluster: ClusterConfig,
}

impl RunConfig {
    /// The embedded default run (`configs/default.toml`).
    pub fn embedded() -> Self {
        Self::from_toml(DEFAULT_CONFIG).expect("the embedded default config parses")
    }

    pub fn from_toml(text: &str) -> Result<Self, String> {
        let c: RunConfig = toml::from_str(text).map_err(|e| format!("run config: {e}"))?;
        c.validate()?;
        Ok(c)
    }

    pub fn validate(&self) -> Result<(), String> {
        self.sim.task.validate()?;
        self.sim.terrain.validate().map_err(|e| e.to_string())?;
        self.train.validate().map_err(|e| e.to_string())?;
        let c = &self.cluster;
        if !(c.straggler_timeout_s.is_finite() && c.straggler_timeout_s > 0.0) {
            return Err("cluster.straggler_timeout_s must be > 0".into());
        }
        if c.envs_per_actor == 0 || c.local_actors == 0 {
            return Err("cluster.envs_per_actor and cluster.local_actors must be >= 1".into());
        }
        Ok(())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a run config always serialises")
    }

    /// Short hash of the whole config (what a checkpoint and an exported policy record).
    pub fn hash(&self) -> String {
        let d = Sha256::digest(self.to_toml().as_bytes());
        d[..8].iter().map(|b| format!("{b:02x}")).collect()
    }
}
