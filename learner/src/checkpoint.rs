//! Checkpoints that resume exactly, and refuse to load when damaged.
//!
//! A checkpoint holds everything the next iteration depends on: model weights and normaliser
//! statistics, Adam's moments and step count, the current (adaptive) learning rate, the iteration
//! and update counters, the RNG states, an opaque environment blob (curriculum levels, or the
//! full state for the test tasks), runner bookkeeping, and the full config.
//!
//! File layout (little-endian):
//!
//! ```text
//! 0   8 bytes  magic  "LRNCKPT\0"
//! 8   u32      format version (CHECKPOINT_FORMAT_VERSION)
//! 12  u64      payload length in bytes
//! 20  32 bytes SHA-256 of the payload
//! 52  payload: safetensors — tensors `model/<name>`, `adam.m/<name>`, `adam.v/<name>`,
//!              `env_state` (u8), and the JSON [`CheckpointMeta`] under metadata key `meta`
//! ```
//!
//! Files are written atomically (temporary file in the same directory, fsync, rename, fsync of the
//! directory), so a crash leaves either the old set or the new file, never a half-written one
//! under the final name. A truncated or bit-flipped file fails the length or checksum test and is
//! refused with an error naming the file and the reason; [`CheckpointManager::load_latest_valid`]
//! then falls back to the next-newest file.
use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use tch::{Device, Tensor};

use crate::config::TrainConfig;
use crate::error::{Error, Result};
use crate::model::ModelDims;
use crate::rng::RngState;
use crate::tensor_io;

pub const CHECKPOINT_MAGIC: &[u8; 8] = b"LRNCKPT\0";
pub const CHECKPOINT_FORMAT_VERSION: u32 = 1;
const HEADER_LEN: usize = 8 + 4 + 8 + 32;

/// Scalar part of a checkpoint (JSON inside the payload). Floats that must round-trip exactly
/// are stored as their IEEE bits.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct CheckpointMeta {
    pub format_version: u32,
    /// Completed iterations.
    pub iteration: u64,
    /// Completed PPO updates (policy version).
    pub num_updates: u64,
    pub learning_rate_bits: u64,
    pub adam_step: i64,
    pub total_env_steps: u64,
    pub model_dims: ModelDims,
    pub config: TrainConfig,
    /// Named RNG streams (`minibatch`, `action_noise`, ...).
    pub rng: BTreeMap<String, RngState>,
    /// Free-form runner bookkeeping (episode accumulators for logging, ...).
    pub runner_state: serde_json::Value,
}

/// An in-memory checkpoint.
#[derive(Debug)]
pub struct Checkpoint {
    pub meta: CheckpointMeta,
    /// `ActorCritic::named_state()`.
    pub model: Vec<(String, Tensor)>,
    /// `(name, m, v)` per optimised parameter.
    pub adam: Vec<(String, Tensor, Tensor)>,
    pub env_state: Vec<u8>,
}

impl Checkpoint {
    pub fn learning_rate(&self) -> f64 {
        f64::from_bits(self.meta.learning_rate_bits)
    }

    /// Model state as a map (for `ActorCritic::load_named_state`).
    pub fn model_map(&self) -> HashMap<String, Tensor> {
        self.model
            .iter()
            .map(|(n, t)| (n.clone(), t.shallow_clone()))
            .collect()
    }

    /// Serialises to the on-disk byte layout.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let mut tensors: Vec<(String, Tensor)> = Vec::new();
        for (n, t) in &self.model {
            tensors.push((format!("model/{n}"), t.shallow_clone()));
        }
        for (n, m, v) in &self.adam {
            tensors.push((format!("adam.m/{n}"), m.shallow_clone()));
            tensors.push((format!("adam.v/{n}"), v.shallow_clone()));
        }
        tensors.push(("env_state".into(), Tensor::from_slice(&self.env_state)));
        let mut md = HashMap::new();
        md.insert("meta".to_string(), serde_json::to_string(&self.meta)?);
        let payload = tensor_io::to_safetensors(&tensors, Some(md))?;
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
        out.extend_from_slice(CHECKPOINT_MAGIC);
        out.extend_from_slice(&CHECKPOINT_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&Sha256::digest(&payload));
        out.extend_from_slice(&payload);
        Ok(out)
    }

    /// Parses and verifies bytes read from `path` (used in error messages only).
    pub fn from_bytes(bytes: &[u8], path: &Path, device: Device) -> Result<Self> {
        let bad = |r: String| Error::ckpt(path, r);
        if bytes.len() < HEADER_LEN {
            return Err(bad(format!(
                "truncated: {} bytes, shorter than the {HEADER_LEN}-byte header",
                bytes.len()
            )));
        }
        if &bytes[..8] != CHECKPOINT_MAGIC {
            return Err(bad("not a learner checkpoint (bad magic)".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != CHECKPOINT_FORMAT_VERSION {
            return Err(bad(format!(
                "format version {version}, this build reads version {CHECKPOINT_FORMAT_VERSION}"
            )));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
        let payload = &bytes[HEADER_LEN..];
        if payload.len() != len {
            return Err(bad(format!(
                "truncated or padded: payload is {} bytes, header says {len}",
                payload.len()
            )));
        }
        if Sha256::digest(payload).as_slice() != &bytes[20..52] {
            return Err(bad("checksum mismatch: the file is corrupted".into()));
        }
        let (mut tensors, md) =
            tensor_io::from_safetensors(payload, device).map_err(|e| bad(e.to_string()))?;
        let meta: CheckpointMeta = serde_json::from_str(
            md.get("meta")
                .ok_or_else(|| bad("payload lacks the `meta` record".into()))?,
        )
        .map_err(|e| bad(format!("meta: {e}")))?;
        let env_state = tensors
            .remove("env_state")
            .map(|t| tensor_io::tensor_bytes(&t))
            .ok_or_else(|| bad("payload lacks `env_state`".into()))?;
        let mut model = Vec::new();
        let mut ms = BTreeMap::new();
        let mut vs = BTreeMap::new();
        for (name, t) in tensors {
            if let Some(n) = name.strip_prefix("model/") {
                model.push((n.to_string(), t));
            } else if let Some(n) = name.strip_prefix("adam.m/") {
                ms.insert(n.to_string(), t);
            } else if let Some(n) = name.strip_prefix("adam.v/") {
                vs.insert(n.to_string(), t);
            } else {
                return Err(bad(format!("unknown tensor {name:?}")));
            }
        }
        model.sort_by(|a, b| a.0.cmp(&b.0));
        let mut adam = Vec::new();
        for (n, m) in ms {
            let v = vs
                .remove(&n)
                .ok_or_else(|| bad(format!("Adam second moment of {n:?} missing")))?;
            adam.push((n, m, v));
        }
        if let Some(n) = vs.keys().next() {
            return Err(bad(format!("Adam first moment of {n:?} missing")));
        }
        Ok(Checkpoint {
            meta,
            model,
            adam,
            env_state,
        })
    }

    pub fn load(path: &Path, device: Device) -> Result<Self> {
        let bytes = fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_bytes(&bytes, path, device)
    }
}

/// Writes `bytes` to `path` atomically: temp file in the same directory, fsync, rename, fsync dir.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| Error::io(path, std::io::ErrorKind::InvalidInput.into()))?;
    let tmp = dir.join(format!(
        ".{}.tmp.{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        // Make the rename itself durable.
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(|e| Error::io(path, e))
}

/// A directory of `ckpt_<iteration>.ckpt` files; keeps the newest `keep_last`.
#[derive(Debug, Clone)]
pub struct CheckpointManager {
    pub dir: PathBuf,
    pub keep_last: usize,
}

impl CheckpointManager {
    pub fn new(dir: impl Into<PathBuf>, keep_last: usize) -> Result<Self> {
        let dir = dir.into();
        fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        Ok(CheckpointManager {
            dir,
            keep_last: keep_last.max(1),
        })
    }

    pub fn path_for(&self, iteration: u64) -> PathBuf {
        self.dir.join(format!("ckpt_{iteration:09}.ckpt"))
    }

    /// `(iteration, path)` of the checkpoint files, oldest first.
    pub fn list(&self) -> Result<Vec<(u64, PathBuf)>> {
        let mut v = Vec::new();
        for e in fs::read_dir(&self.dir).map_err(|e| Error::io(&self.dir, e))? {
            let e = e.map_err(|e| Error::io(&self.dir, e))?;
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(it) = name
                .strip_prefix("ckpt_")
                .and_then(|s| s.strip_suffix(".ckpt"))
            {
                if let Ok(it) = it.parse::<u64>() {
                    v.push((it, e.path()));
                }
            }
        }
        v.sort();
        Ok(v)
    }

    /// Writes the checkpoint atomically, then deletes all but the newest `keep_last`.
    pub fn save(&self, ckpt: &Checkpoint) -> Result<PathBuf> {
        let path = self.path_for(ckpt.meta.iteration);
        write_atomic(&path, &ckpt.to_bytes()?)?;
        let all = self.list()?;
        if all.len() > self.keep_last {
            for (_, p) in &all[..all.len() - self.keep_last] {
                fs::remove_file(p).map_err(|e| Error::io(p, e))?;
            }
        }
        Ok(path)
    }

    /// The newest checkpoint that loads and verifies. Damaged files are skipped with a warning;
    /// `Ok(None)` if the directory holds no checkpoint, an error if it holds only damaged ones.
    pub fn load_latest_valid(&self, device: Device) -> Result<Option<(PathBuf, Checkpoint)>> {
        let all = self.list()?;
        let mut errors = Vec::new();
        for (_, path) in all.iter().rev() {
            match Checkpoint::load(path, device) {
                Ok(c) => return Ok(Some((path.clone(), c))),
                Err(e) => {
                    tracing::warn!("skipping checkpoint: {e}");
                    errors.push(e.to_string());
                }
            }
        }
        if errors.is_empty() {
            Ok(None)
        } else {
            Err(Error::ckpt(
                &self.dir,
                format!("no valid checkpoint: {}", errors.join("; ")),
            ))
        }
    }
}
