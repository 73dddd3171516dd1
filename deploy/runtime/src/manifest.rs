//! `manifest.json` as the learner writes it (`learner::export::Manifest`, format version 1), read
//! without depending on the learner (which links libtorch).
//!
//! The learner's struct flattens its `RobotInfo` into the top level; this one lists the same
//! fields flat. Unknown fields are ignored (a same-version manifest may carry more), while
//! `format_version` is checked before anything else is parsed, so a future format fails with
//! [`LoadError::UnsupportedFormatVersion`] rather than a parse error.
use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::LoadError;

/// The `format_version` this runtime reads (`learner::export::MANIFEST_FORMAT_VERSION`).
pub const SUPPORTED_FORMAT_VERSION: u32 = 1;

/// One named block of the observation vector (`name` is the snake_case `ObsGroup` name).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ObsGroupSpec {
    pub name: String,
    pub size: usize,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct NetworkInfo {
    pub obs_dim: usize,
    pub action_dim: usize,
    pub hidden_dims: Vec<usize>,
    /// `learner::config::Activation` serde name: elu, selu, relu, leaky_relu, tanh, sigmoid.
    pub activation: String,
    /// `Some(eps)`: the network input is `(obs − obs_norm.mean) / (obs_norm.std + eps)`.
    pub obs_normalization_eps: Option<f64>,
    #[serde(default)]
    pub input_name: String,
    #[serde(default)]
    pub output_name: String,
    #[serde(default)]
    pub output: String,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct BundleFiles {
    pub torchscript: String,
    pub onnx: String,
    /// The file this runtime reads.
    pub weights: String,
}

/// `manifest.json`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Manifest {
    pub format_version: u32,
    pub producer: String,
    pub robot: String,
    /// Groups in the order they are concatenated; sizes sum to `network.obs_dim`.
    pub observation_layout: Vec<ObsGroupSpec>,
    /// Actuated joints in action (and observation) order.
    pub joint_names: Vec<String>,
    pub default_joint_positions: Vec<f64>,
    /// `q_target = default_joint_positions + action_scale · clip(a, ±action_clip)`; 1 or N values.
    pub action_scale: Vec<f64>,
    /// PD gains the policy was trained with (the robot's joint controllers must use them).
    pub stiffness: Vec<f64>,
    pub damping: Vec<f64>,
    pub policy_rate_hz: f64,
    /// `keypoint_cube_side` [m], `action_clip`, `effort_limit` [N m], ...
    #[serde(default)]
    pub extra: BTreeMap<String, serde_json::Value>,
    pub network: NetworkInfo,
    pub training_config_hash: String,
    pub iteration: u64,
    pub files: BundleFiles,
}

impl Manifest {
    /// Reads and parses `path`, refusing other format versions first.
    pub fn read(path: &Path) -> Result<Manifest, LoadError> {
        let text = std::fs::read_to_string(path).map_err(|source| LoadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses manifest text (`path` only names the source in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Manifest, LoadError> {
        let json_err = |source| LoadError::ManifestJson {
            path: path.to_path_buf(),
            source,
        };
        let value: serde_json::Value = serde_json::from_str(text).map_err(json_err)?;
        let version = value
            .get("format_version")
            .ok_or_else(|| invalid("format_version", "missing"))?;
        let found = version.as_u64().ok_or_else(|| {
            invalid(
                "format_version",
                format!("must be a non-negative integer, got {version}"),
            )
        })?;
        if found != SUPPORTED_FORMAT_VERSION as u64 {
            return Err(LoadError::UnsupportedFormatVersion {
                found,
                supported: SUPPORTED_FORMAT_VERSION,
            });
        }
        serde_json::from_value(value).map_err(json_err)
    }

    /// A number from `extra`, if present.
    pub fn extra_f64(&self, key: &str) -> Result<Option<f64>, LoadError> {
        match self.extra.get(key) {
            None => Ok(None),
            Some(v) => v.as_f64().map(Some).ok_or_else(|| {
                invalid(format!("extra.{key}"), format!("must be a number, got {v}"))
            }),
        }
    }
}

pub(crate) fn invalid(field: impl Into<String>, reason: impl Into<String>) -> LoadError {
    LoadError::InvalidManifest {
        field: field.into(),
        reason: reason.into(),
    }
}

/// `extra.target_max_rate` [rad/s] of a manifest whose policy has `n` joints: one number for
/// every joint, or an array of one per joint (a bound per joint group); each finite and > 0.
/// Absent: position actions.
pub fn target_max_rates(
    extra: &BTreeMap<String, serde_json::Value>,
    n: usize,
) -> Result<Option<Vec<f64>>, LoadError> {
    const FIELD: &str = "extra.target_max_rate";
    let rates = match extra.get("target_max_rate") {
        None => return Ok(None),
        Some(serde_json::Value::Array(v)) => {
            if v.len() != n {
                return Err(invalid(
                    FIELD,
                    format!(
                        "must be one number or an array of {n}, has {} entries",
                        v.len()
                    ),
                ));
            }
            v.iter()
                .enumerate()
                .map(|(i, r)| {
                    r.as_f64()
                        .ok_or_else(|| invalid(FIELD, format!("entry {i} is not a number: {r}")))
                })
                .collect::<Result<Vec<_>, _>>()?
        }
        Some(v) => {
            let r = v
                .as_f64()
                .ok_or_else(|| invalid(FIELD, format!("must be a number, got {v}")))?;
            vec![r; n]
        }
    };
    match rates.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        Some(r) => Err(invalid(
            FIELD,
            format!("must be finite and > 0 [rad/s], got {r}"),
        )),
        None => Ok(Some(rates)),
    }
}
