//! Helpers shared by the integration tests and the benchmark.
#![allow(dead_code)]
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::TensorView;
use safetensors::Dtype;
use serde_json::{json, Value};

/// A committed bundle under tests/data/.
pub fn data_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A directory removed when dropped.
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fresh, empty directory (under the system temp dir, unique per process and call).
pub fn temp_dir(name: &str) -> TempDir {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "wbc-deploy-{name}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    TempDir(d)
}

/// Copies a bundle's manifest and weights into a fresh temp dir.
pub fn copy_bundle(src: &Path, name: &str) -> TempDir {
    let d = temp_dir(name);
    for f in ["manifest.json", "policy.safetensors"] {
        std::fs::copy(src.join(f), d.join(f)).unwrap();
    }
    d
}

pub fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Rewrites `dir/manifest.json` through `edit`.
pub fn edit_manifest(dir: &Path, edit: impl FnOnce(&mut Value)) {
    let p = dir.join("manifest.json");
    let mut v = read_json(&p);
    edit(&mut v);
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

/// `[lower, upper]` per joint.
pub type JointLimits = Vec<(f64, f64)>;

/// A bundle with random weights, in the learner's format.
pub struct RandomBundle {
    pub layout: Vec<(String, usize)>,
    pub joint_names: Vec<String>,
    pub default_q: Vec<f64>,
    pub hidden: Vec<usize>,
    pub activation: &'static str,
    pub normalizer: bool,
    pub action_scale: Vec<f64>,
    pub action_clip: f64,
    pub cube_side: f64,
    /// `extra.near_keypoint_scale` [m] (layouts with `keypoint_error_near`).
    pub near_keypoint_scale: Option<f64>,
    /// Target-velocity bundles: `extra.target_max_rate` [rad/s] (one entry: written as a
    /// number, for every joint) and `joint_position_limits`.
    pub velocity: Option<(Vec<f64>, JointLimits)>,
    /// Multiplies the last layer, to push outputs past the clip.
    pub output_gain: f32,
    pub seed: u64,
}

impl RandomBundle {
    /// The ALMA-sized default: 18 joints, the training layout (54 observations).
    pub fn alma_like(hidden: &[usize]) -> RandomBundle {
        let nj = 18;
        RandomBundle {
            layout: vec![
                ("projected_gravity".into(), 3),
                ("base_lin_vel".into(), 3),
                ("base_ang_vel".into(), 3),
                ("joint_pos".into(), nj),
                ("prev_actions".into(), nj),
                ("keypoint_error".into(), 9),
            ],
            joint_names: (0..nj).map(|i| format!("joint_{i}")).collect(),
            default_q: (0..nj).map(|i| 0.1 * (i % 3) as f64 - 0.1).collect(),
            hidden: hidden.to_vec(),
            activation: "elu",
            normalizer: true,
            action_scale: vec![0.5],
            action_clip: 100.0,
            cube_side: 0.3,
            near_keypoint_scale: None,
            velocity: None,
            output_gain: 1.0,
            seed: 7,
        }
    }

    pub fn write(&self, dir: &Path) {
        std::fs::create_dir_all(dir).unwrap();
        let nj = self.joint_names.len();
        let obs_dim: usize = self.layout.iter().map(|g| g.1).sum();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut dims = vec![obs_dim];
        dims.extend(&self.hidden);
        dims.push(nj);
        let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = Vec::new();
        let last = dims.len() - 2;
        for (i, w) in dims.windows(2).enumerate() {
            let bound = 1.0 / (w[0] as f32).sqrt();
            let gain = if i == last { self.output_gain } else { 1.0 };
            let mut u = |n: usize| -> Vec<f32> {
                (0..n)
                    .map(|_| gain * rng.random_range(-bound..bound))
                    .collect()
            };
            tensors.push((
                format!("actor.{}.weight", 2 * i),
                vec![w[1], w[0]],
                u(w[0] * w[1]),
            ));
            tensors.push((format!("actor.{}.bias", 2 * i), vec![w[1]], u(w[1])));
        }
        tensors.push(("log_std".into(), vec![nj], vec![0.0; nj]));
        if self.normalizer {
            let mean = (0..obs_dim).map(|_| rng.random_range(-0.5..0.5)).collect();
            let std = (0..obs_dim).map(|_| rng.random_range(0.05..2.0)).collect();
            tensors.push(("obs_norm.mean".into(), vec![obs_dim], mean));
            tensors.push(("obs_norm.std".into(), vec![obs_dim], std));
        }
        write_safetensors(&dir.join("policy.safetensors"), &tensors);
        let mut extra =
            json!({"action_clip": self.action_clip, "keypoint_cube_side": self.cube_side});
        if let Some(scale) = self.near_keypoint_scale {
            extra["near_keypoint_scale"] = json!(scale);
        }
        if let Some((r, limits)) = &self.velocity {
            let f = |v: f64| v.is_finite().then_some(v);
            extra["target_max_rate"] = match r.as_slice() {
                [one] => json!(one),
                all => json!(all),
            };
            extra["joint_position_limits"] = json!(limits
                .iter()
                .map(|&(l, h)| json!([f(l), f(h)]))
                .collect::<Vec<_>>());
        }
        let manifest = json!({
            "format_version": 1,
            "producer": "wbc-deploy tests",
            "robot": "test-bot",
            "observation_layout": self.layout.iter().map(|(n, s)| json!({"name": n, "size": s})).collect::<Vec<_>>(),
            "joint_names": self.joint_names,
            "default_joint_positions": self.default_q,
            "action_scale": self.action_scale,
            "stiffness": vec![80.0; nj],
            "damping": vec![2.0; nj],
            "policy_rate_hz": 50.0,
            "extra": extra,
            "network": {
                "obs_dim": obs_dim,
                "action_dim": nj,
                "hidden_dims": self.hidden,
                "activation": self.activation,
                "obs_normalization_eps": if self.normalizer { json!(0.01) } else { Value::Null },
                "input_name": "obs",
                "output_name": "actions",
                "output": "gaussian mean (deterministic action), unscaled",
            },
            "training_config_hash": "00".repeat(32),
            "iteration": 0,
            "files": {"torchscript": "policy.pt", "onnx": "policy.onnx", "weights": "policy.safetensors"},
        });
        std::fs::write(
            dir.join("manifest.json"),
            serde_json::to_string_pretty(&manifest).unwrap(),
        )
        .unwrap();
    }
}

/// Writes F32 tensors as safetensors.
pub fn write_safetensors(path: &Path, tensors: &[(String, Vec<usize>, Vec<f32>)]) {
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .zip(&bytes)
        .map(|((name, shape, _), b)| {
            (
                name.clone(),
                TensorView::new(Dtype::F32, shape.clone(), b).unwrap(),
            )
        })
        .collect();
    let out = safetensors::serialize(views, None::<HashMap<String, String>>).unwrap();
    std::fs::write(path, out).unwrap();
}

/// Reads a safetensors file back as (name, shape, f32 values), in name order.
pub fn read_safetensors(path: &Path) -> Vec<(String, Vec<usize>, Vec<f32>)> {
    let bytes = std::fs::read(path).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut v: Vec<_> = st
        .tensors()
        .into_iter()
        .map(|(n, t)| {
            let data = t
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            (n, t.shape().to_vec(), data)
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}
