//! Helpers shared by the integration tests.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use learner::TrainConfig;

/// A fresh, empty directory under Cargo's per-target temp dir.
pub fn temp_dir(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "learner-{name}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The project's Python (same torch as our libtorch). Missing Python is a failure, not a skip:
/// these tests are the evidence that exported policies load in torch and onnxruntime.
pub fn python() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let py = root.join(".venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: run scripts/setup.sh to create the project virtualenv (torch, numpy, safetensors, onnx, onnxruntime)",
        py.display()
    );
    py
}

pub fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(name)
}

/// Small, fast config for tests: one libtorch thread, [64, 64] networks.
pub fn small_config(seed: u64) -> TrainConfig {
    let mut c = TrainConfig {
        seed,
        num_threads: 1,
        ..Default::default()
    };
    c.model.actor_hidden_dims = vec![64, 64];
    c.model.critic_hidden_dims = vec![64, 64];
    c
}

pub fn write_f32(path: &Path, v: &[f32]) {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

/// A CPU actor-critic sized for `env`'s observations and actions.
pub fn model_for(
    config: &learner::ModelConfig,
    env: &sim_core::task::PoseTrackingEnv,
    seed: u64,
) -> learner::ActorCritic {
    learner::ActorCritic::new(
        config,
        learner::ModelDims {
            obs_dim: env.obs_dim(),
            critic_obs_dim: env.critic_obs_dim(),
            action_dim: env.action_dim(),
        },
        tch::Device::Cpu,
        seed,
    )
    .unwrap()
}
