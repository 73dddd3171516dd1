//! Why a bundle was refused, or why a robot state was.
use std::path::PathBuf;

/// A bundle this runtime refuses to run. Every variant names the offending field, group or
/// tensor; nothing in [`crate::Policy::load`] panics on bad input.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a valid manifest: {source}")]
    ManifestJson {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error(
        "manifest format_version {found} is not supported: this runtime reads version {supported}"
    )]
    UnsupportedFormatVersion { found: u64, supported: u32 },
    #[error("manifest field `{field}`: {reason}")]
    InvalidManifest { field: String, reason: String },
    #[error(
        "observation group #{index} {name:?} is unknown to this runtime (known: {known})",
        known = crate::observation::ObsGroup::KNOWN_NAMES.join(", ")
    )]
    UnknownObsGroup { index: usize, name: String },
    #[error("observation group {name:?} is privileged (critic-only); a robot cannot provide it")]
    PrivilegedObsGroup { name: String },
    #[error("observation group {name:?} appears more than once in the layout")]
    DuplicateObsGroup { name: String },
    #[error("observation group {name:?} has size {found}, expected {expected}")]
    ObsGroupSize {
        name: String,
        expected: usize,
        found: usize,
    },
    #[error(
        "observation layout sums to {layout_sum} but the network takes {obs_dim} observations"
    )]
    LayoutDimMismatch { layout_sum: usize, obs_dim: usize },
    #[error("unknown activation {0:?} (known: elu, selu, relu, leaky_relu, tanh, sigmoid)")]
    UnknownActivation(String),
    #[error("the bundle was trained for robot {found:?}, the caller expects {expected:?}")]
    RobotMismatch { expected: String, found: String },
    #[error("the bundle has {found} joints, the caller expects {expected}")]
    JointCountMismatch { expected: usize, found: usize },
    #[error("joint {index} of the bundle is {found:?}, the caller expects {expected:?}")]
    JointOrderMismatch {
        index: usize,
        expected: String,
        found: String,
    },
    #[error("the bundle runs at {found} Hz, the caller expects {expected} Hz")]
    PolicyRateMismatch { expected: f64, found: f64 },
    #[error("{path} is not valid safetensors: {source}")]
    Safetensors {
        path: PathBuf,
        #[source]
        source: safetensors::SafeTensorError,
    },
    #[error("the weights lack tensor {name:?}")]
    MissingTensor { name: String },
    #[error("tensor {name:?} has shape {found:?}, expected {expected:?}")]
    TensorShape {
        name: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    #[error("tensor {name:?} has dtype {found}; this runtime reads F32 (or F64) tensors")]
    TensorDtype { name: String, found: String },
    #[error("tensor {name:?} has a non-finite value at flat index {index}")]
    NonFiniteTensor { name: String, index: usize },
    #[error(
        "the weights contain {name:?}, which the manifest's network ({layers} linear layers) does not describe"
    )]
    UnexpectedTensor { name: String, layers: usize },
    #[error("observation normaliser: {0}")]
    NormalizerMismatch(String),
}

/// A robot state [`crate::Policy::try_act`] refuses (for [`crate::Policy::act`] the same
/// conditions are a panic for lengths and a sanitised 0 for non-finite values, as in training).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("state.{field} has {found} entries, the policy has {expected} joints")]
    Length {
        field: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("state.{field} is not finite")]
    NonFinite { field: &'static str },
}
