//! The plain-Rust network against torch on the committed learner bundles (tests/data/, rebuilt
//! by tests/data/regenerate.sh): TorchScript `policy.pt` outputs for the bundle's own
//! activation, and torch.nn.functional outputs of the same weights for every other activation.
mod common;

use std::path::Path;
use std::process::Command;

use common::{copy_bundle, data_dir, edit_manifest, read_json};
use serde_json::Value;
use wbc_deploy::Policy;

const TOL: f32 = 1e-5;

fn rows(v: &Value) -> Vec<Vec<f32>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect()
        })
        .collect()
}

/// Largest |forward(obs) − expected| over the rows.
fn max_diff(policy: &Policy, obs: &[Vec<f32>], expected: &[Vec<f32>]) -> f32 {
    assert_eq!(obs.len(), expected.len());
    let mut out = vec![0f32; policy.action_dim()];
    let mut worst = 0f32;
    for (o, e) in obs.iter().zip(expected) {
        policy.forward(o, &mut out);
        for (a, b) in out.iter().zip(e) {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}

fn check_bundle(dir: &Path, name: &str) {
    let expected = read_json(&dir.join("expected.json"));
    let obs = rows(&expected["obs"]);
    let policy = Policy::load(dir).unwrap();
    assert_eq!(policy.manifest().network.activation, expected["activation"]);
    // null for bundles without policy.pt (random-weight ones): functional outputs only.
    if !expected["torchscript"].is_null() {
        let d = max_diff(&policy, &obs, &rows(&expected["torchscript"]));
        eprintln!(
            "{name}: vs TorchScript ({}) max |Δ| = {d:.2e}",
            expected["activation"]
        );
        assert!(d <= TOL, "{name}: differs from TorchScript by {d}");
    }

    for (act, want) in expected["by_activation"].as_object().unwrap() {
        let tmp = copy_bundle(dir, &format!("{name}-{act}"));
        edit_manifest(&tmp, |m| {
            m["network"]["activation"] = Value::from(act.as_str())
        });
        let p = Policy::load(&tmp).unwrap();
        let d = max_diff(&p, &obs, &rows(want));
        eprintln!("{name}: vs torch.nn.functional {act}: max |Δ| = {d:.2e}");
        assert!(d <= TOL, "{name} with {act}: differs from torch by {d}");
    }
}

#[test]
fn smoke_bundle_matches_torchscript_and_every_activation() {
    check_bundle(&data_dir("smoke"), "smoke");
}

#[test]
fn normalised_bundle_matches_torchscript_and_every_activation() {
    let dir = data_dir("norm");
    let p = Policy::load(&dir).unwrap();
    assert!(
        p.network().normalizer.is_some(),
        "the norm bundle has obs_norm.*"
    );
    check_bundle(&dir, "norm");
}

/// The same check on a bundle the current learner exports now (not the committed snapshot):
/// `cargo test -p wbc-deploy -- --ignored` (needs target/debug/wbc — built here if missing —
/// and the project .venv).
#[test]
#[ignore = "runs the learner and Python torch; `cargo test -p wbc-deploy -- --ignored`"]
fn fresh_learner_bundle_matches_torchscript() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let py = root.join(".venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: run scripts/setup.sh",
        py.display()
    );
    let wbc = root.join("target/debug/wbc");
    if !wbc.exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let st = Command::new(cargo)
            .current_dir(&root)
            .args(["build", "-p", "learner", "--bin", "wbc", "-p", "actor"])
            .status()
            .unwrap();
        assert!(st.success(), "building the wbc binary failed");
    }
    let run = common::temp_dir("fresh-run");
    let out = Command::new(&wbc)
        .current_dir(&root)
        .args([
            "train",
            "--local",
            "--config",
            "configs/smoke.toml",
            "--run-dir",
        ])
        .arg(&*run)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "wbc train failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let export = run.join("export");
    let st = Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/expected.py"))
        .arg(&export)
        .arg(export.join("expected.json"))
        .args(["16", "3"])
        .status()
        .unwrap();
    assert!(st.success(), "expected.py failed");
    check_bundle(&export, "fresh");
}

/// The deployment-size network [512, 256, 128] (random weights, normaliser on) against
/// torch.nn.functional: f32 accumulation over 512-wide layers still stays within 1e-5.
#[test]
#[ignore = "runs Python torch; `cargo test -p wbc-deploy -- --ignored`"]
fn real_size_network_matches_torch() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let py = root.join(".venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: run scripts/setup.sh",
        py.display()
    );
    let dir = common::temp_dir("real-size");
    common::RandomBundle::alma_like(&[512, 256, 128]).write(&dir);
    let st = Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/expected.py"))
        .arg(&*dir)
        .arg(dir.join("expected.json"))
        .args(["64", "5"])
        .status()
        .unwrap();
    assert!(st.success(), "expected.py failed");
    check_bundle(&dir, "real-size");
}
