//! PPO learner for the actor–learner system (tch / libtorch).
//!
//! - [`config`]: [`TrainConfig`] = model + PPO + runner settings (Isaac Lab ANYmal-D defaults).
//! - [`model`]: [`ActorCritic`] (separate MLPs, Gaussian policy, optional obs normalisers) and
//!   [`Policy`], the actor alone (what actors run and what gets exported).
//! - [`storage`]: [`Rollout`], the batch the distributed layer fills; GAE.
//! - [`ppo`]: [`Ppo::update`], the clipped-surrogate update with the adaptive learning rate.
//! - [`optim`]: Adam with inspectable (checkpointable) moments; gradient clipping.
//! - [`checkpoint`]: exact-resume checkpoints, atomic writes, checksums, keep-last-K.
//! - [`export`]: deployment bundle (TorchScript, ONNX, safetensors, manifest).
//! - [`imitation`]: DAgger warm start of the policy from a model-based expert (`wbc pretrain`).
//! - [`env`], [`tasks`], [`runner`]: a local on-policy loop over a vectorised env trait and two
//!   small tasks used by the tests and the `ppo-demo` example.
//!
//! The learner does not depend on the simulator or the transport.
pub mod anchor;
pub mod checkpoint;
pub mod cluster;
pub mod config;
pub mod env;
pub mod error;
pub mod eval;
pub mod export;
pub mod imitation;
pub mod model;
pub mod onnx;
pub mod optim;
pub mod perf;
pub mod ppo;
pub mod regear;
pub mod rng;
pub mod runner;
pub mod storage;
pub mod tasks;
pub mod tensor_io;
pub mod widen;

pub use checkpoint::{Checkpoint, CheckpointManager};
pub use config::{Activation, LrSchedule, ModelConfig, PpoConfig, RunnerConfig, TrainConfig};
pub use env::{EnvSpec, Observations, StepResult, VecEnv};
pub use error::{Error, Result};
pub use export::{export_bundle, Manifest, ObsGroup, RobotInfo};
pub use model::{ActorCritic, ModelDims, Policy, PolicyOutput};
pub use ppo::{Ppo, UpdateStats};
pub use runner::{IterationLog, OnPolicyRunner};
pub use storage::{HostStep, Rollout, RolloutSpec, StepData};
