//! The deployment bundle: what a robot (or a sim-to-sim check) loads.
//!
//! ```text
//! <dir>/policy.pt            TorchScript module: actions = actor_mlp((obs − mean) / (std + eps))
//! <dir>/policy.onnx          the same graph in ONNX (opset 17): Sub/Div, Gemm, activation
//! <dir>/policy.safetensors   weights: actor.{2i}.weight|bias, log_std, obs_norm.mean|std
//! <dir>/manifest.json        [`Manifest`]: robot-side fields + what the learner knows
//! ```
//!
//! The learner does not know the robot, so the caller supplies a [`RobotInfo`] (observation
//! layout, joint order, default joint positions, action scale, PD gains, policy rate); the
//! learner adds the network description and the training-config hash.
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{CModule, Device, Tensor};

use crate::checkpoint::write_atomic;
use crate::config::Activation;
use crate::error::{Error, Result};
use crate::model::Policy;
use crate::onnx;

pub const MANIFEST_FORMAT_VERSION: u32 = 1;

/// One named block of the observation vector, in order.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ObsGroup {
    pub name: String,
    pub size: usize,
}

/// Robot/environment-side fields of the manifest (supplied by the env side).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct RobotInfo {
    pub robot: String,
    /// Observation groups in the order they are concatenated; sizes sum to `obs_dim`.
    pub observation_layout: Vec<ObsGroup>,
    /// Actuated joints in action order.
    pub joint_names: Vec<String>,
    /// `q_target = default_joint_positions + action_scale · action`.
    pub default_joint_positions: Vec<f64>,
    /// One value for all joints, or one per joint.
    pub action_scale: Vec<f64>,
    /// PD gains per joint.
    pub stiffness: Vec<f64>,
    pub damping: Vec<f64>,
    pub policy_rate_hz: f64,
    /// Anything else the deployment side wants to carry (clip limits, torque limits, ...).
    #[serde(default)]
    pub extra: BTreeMap<String, serde_json::Value>,
}

/// What the learner knows about the network.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct NetworkInfo {
    pub obs_dim: usize,
    pub action_dim: usize,
    pub hidden_dims: Vec<usize>,
    pub activation: Activation,
    /// `Some(eps)`: the normaliser `(obs − obs_norm.mean) / (obs_norm.std + eps)` is baked in.
    pub obs_normalization_eps: Option<f64>,
    pub input_name: String,
    pub output_name: String,
    /// Output is the Gaussian mean (deterministic action), before `action_scale`.
    pub output: String,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct BundleFiles {
    pub torchscript: String,
    pub onnx: String,
    pub weights: String,
}

/// `manifest.json`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Manifest {
    pub format_version: u32,
    pub producer: String,
    #[serde(flatten)]
    pub robot: RobotInfo,
    pub network: NetworkInfo,
    /// [`crate::config::TrainConfig::hash`] of the run.
    pub training_config_hash: String,
    /// Training iteration the weights come from.
    pub iteration: u64,
    pub files: BundleFiles,
}

impl RobotInfo {
    /// `extra.target_max_rate` as one bound per joint [rad/s], parsed as the deployment runtime
    /// parses it; none for position actions.
    pub fn target_max_rates(&self) -> Result<Option<Vec<f64>>> {
        wbc_deploy::target_max_rates(&self.extra, self.joint_names.len())
            .map_err(|e| Error::Export(e.to_string()))
    }

    /// Checks the robot fields against the policy's dimensions.
    pub fn validate(&self, obs_dim: usize, action_dim: usize) -> Result<()> {
        let e = |m: String| Err(Error::Export(m));
        let total: usize = self.observation_layout.iter().map(|g| g.size).sum();
        if total != obs_dim {
            return e(format!(
                "observation_layout sums to {total}, the policy takes {obs_dim} observations"
            ));
        }
        for (name, n) in [
            ("joint_names", self.joint_names.len()),
            (
                "default_joint_positions",
                self.default_joint_positions.len(),
            ),
            ("stiffness", self.stiffness.len()),
            ("damping", self.damping.len()),
        ] {
            if n != action_dim {
                return e(format!(
                    "{name} has {n} entries, the policy has {action_dim} actions"
                ));
            }
        }
        if !(self.action_scale.len() == 1 || self.action_scale.len() == action_dim) {
            return e(format!(
                "action_scale must have 1 or {action_dim} entries, has {}",
                self.action_scale.len()
            ));
        }
        if self.policy_rate_hz.is_nan() || self.policy_rate_hz <= 0.0 {
            return e(format!(
                "policy_rate_hz must be > 0, got {}",
                self.policy_rate_hz
            ));
        }
        Ok(())
    }
}

/// Paths of a written bundle.
#[derive(Debug, Clone)]
pub struct Bundle {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

/// Traces the deterministic actor into a TorchScript module (weights become constants of the
/// traced graph; the batch dimension stays dynamic because no shape is read during tracing).
pub fn trace_policy(policy: &Policy) -> Result<CModule> {
    let p = policy.detached_copy();
    let example = Tensor::zeros([1, p.obs_dim() as i64], (tch::Kind::Float, p.device()));
    let module = tch::no_grad(|| {
        CModule::create_by_tracing(
            "Policy",
            "forward",
            &[example],
            &mut |inputs: &[Tensor]| vec![p.action_mean(&inputs[0])],
        )
    })?;
    Ok(module)
}

/// Exports the policy of a checkpoint, with its config hash and iteration.
pub fn export_checkpoint(
    ckpt: &crate::checkpoint::Checkpoint,
    robot: &RobotInfo,
    dir: &Path,
) -> Result<Bundle> {
    let ac = crate::model::ActorCritic::from_checkpoint(ckpt, Device::Cpu)?;
    export_bundle(
        &ac.policy,
        robot,
        &ckpt.meta.config.hash(),
        ckpt.meta.iteration,
        dir,
    )
}

/// Writes the deployment bundle into `dir` (created if needed; existing files are replaced).
pub fn export_bundle(
    policy: &Policy,
    robot: &RobotInfo,
    training_config_hash: &str,
    iteration: u64,
    dir: &Path,
) -> Result<Bundle> {
    let spec = policy.spec();
    robot.validate(spec.obs_dim, spec.action_dim)?;
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // Export from a CPU copy so the bundle does not depend on the training device.
    let cpu = Policy::from_safetensors_bytes(&policy.to_safetensors_bytes(&[])?, Device::Cpu)?;

    let files = BundleFiles {
        torchscript: "policy.pt".into(),
        onnx: "policy.onnx".into(),
        weights: "policy.safetensors".into(),
    };
    let manifest = Manifest {
        format_version: MANIFEST_FORMAT_VERSION,
        producer: format!("learner {}", env!("CARGO_PKG_VERSION")),
        robot: robot.clone(),
        network: NetworkInfo {
            obs_dim: spec.obs_dim,
            action_dim: spec.action_dim,
            hidden_dims: spec.hidden_dims.clone(),
            activation: spec.activation,
            obs_normalization_eps: spec.obs_norm_eps,
            input_name: "obs".into(),
            output_name: "actions".into(),
            output: "gaussian mean (deterministic action), unscaled".into(),
        },
        training_config_hash: training_config_hash.to_string(),
        iteration,
        files: files.clone(),
    };

    let ts_path = dir.join(&files.torchscript);
    let ts_tmp = dir.join(format!(".{}.tmp", files.torchscript));
    trace_policy(&cpu)?.save(&ts_tmp)?;
    fs::rename(&ts_tmp, &ts_path).map_err(|e| Error::io(&ts_path, e))?;

    let meta = vec![
        (
            "training_config_hash".to_string(),
            training_config_hash.to_string(),
        ),
        ("iteration".to_string(), iteration.to_string()),
    ];
    write_atomic(&dir.join(&files.onnx), &onnx::policy_to_onnx(&cpu, &meta)?)?;
    let st_meta: Vec<(&str, String)> = meta.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    write_atomic(
        &dir.join(&files.weights),
        &cpu.to_safetensors_bytes(&st_meta)?,
    )?;
    write_atomic(
        &dir.join("manifest.json"),
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )?;
    Ok(Bundle {
        dir: dir.to_path_buf(),
        manifest,
    })
}
