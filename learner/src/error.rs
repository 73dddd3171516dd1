//! One error type for the crate, so callers (the distributed layer, the CLI) can match on the
//! failure class: a bad config, a refused checkpoint, a shape mismatch in rollout data, I/O.
use std::path::PathBuf;

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is out of range or inconsistent.
    #[error("invalid config: {0}")]
    Config(String),

    /// Rollout / environment data has the wrong shape or is incomplete.
    #[error("invalid data: {0}")]
    Data(String),

    /// A checkpoint could not be used. `path` is the file, `reason` says why (truncated,
    /// checksum mismatch, unknown format version, shape mismatch with the current model...).
    #[error("checkpoint {path}: {reason}")]
    Checkpoint { path: PathBuf, reason: String },

    /// The environment could not restore its saved state.
    #[error("environment: {0}")]
    Env(String),

    /// Export failed (bad manifest fields, file writes, tracing).
    #[error("export: {0}")]
    Export(String),

    #[error("I/O error on {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),

    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn ckpt(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::Checkpoint {
            path: path.into(),
            reason: reason.into(),
        }
    }
}
