//! Regearing a checkpoint (`learner::regear`, `wbc regear`): the chosen actions' means scale by
//! the gain and nothing else moves, the Adam moments follow, the result resumes, and bad
//! requests are refused.

mod common;

use learner::model::ModelDims;
use learner::regear::regear_checkpoint;
use learner::Ppo;
use tch::{Kind, Tensor};

const DIMS: ModelDims = ModelDims {
    obs_dim: 10,
    critic_obs_dim: 12,
    action_dim: 5,
};

#[test]
fn regeared_actions_scale_by_the_gain_and_the_rest_stays() {
    tch::manual_seed(3);
    let cfg = common::small_config(5);
    let ppo = Ppo::new(&cfg, DIMS).unwrap();
    let mut ckpt = ppo.checkpoint(&cfg, 40).unwrap();
    for (_, m, v) in ckpt.adam.iter_mut() {
        *m = Tensor::randn(m.size(), (Kind::Float, tch::Device::Cpu));
        *v = Tensor::rand(v.size(), (Kind::Float, tch::Device::Cpu)) + 0.1;
    }
    let regeared = regear_checkpoint(&ckpt, 2..5, 2.5).unwrap();
    assert_eq!(regeared.meta, ckpt.meta);
    let mut resumed = Ppo::new(&cfg, DIMS).unwrap();
    resumed
        .restore(&regeared)
        .expect("the regeared checkpoint resumes");

    let obs = Tensor::randn([64, 12], (Kind::Float, tch::Device::Cpu));
    let actor_obs = obs.narrow(1, 0, 10);
    let before = ppo.model.policy.action_mean(&actor_obs);
    let after = resumed.model.policy.action_mean(&actor_obs);
    let gap = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
    assert!(gap(&before.narrow(1, 0, 2), &after.narrow(1, 0, 2)) < 1e-6);
    assert!(gap(&(before.narrow(1, 2, 3) * 2.5), &after.narrow(1, 2, 3)) < 1e-5);
    assert!(
        before.narrow(1, 2, 3).abs().max().double_value(&[]) > 1e-4,
        "the scaled actions are not all zero, so the check above means something"
    );
    assert!(gap(&ppo.model.value(&obs), &resumed.model.value(&obs)) < 1e-6);

    // The output layer's moments follow the reparametrisation: m / k and v / k² on its scaled
    // rows; every other moment is copied.
    let moments = |c: &learner::Checkpoint, name: &str| {
        let (_, m, v) = c.adam.iter().find(|(n, _, _)| n == name).unwrap();
        (m.shallow_clone(), v.shallow_clone())
    };
    let last = ckpt
        .model
        .iter()
        .filter_map(|(n, _)| {
            n.strip_prefix("actor.")?
                .strip_suffix(".weight")?
                .parse::<usize>()
                .ok()
        })
        .max()
        .unwrap();
    for part in ["weight", "bias"] {
        let name = format!("actor.{last}.{part}");
        let ((m0, v0), (m1, v1)) = (moments(&ckpt, &name), moments(&regeared, &name));
        assert!(
            gap(&m0.narrow(0, 0, 2), &m1.narrow(0, 0, 2)) == 0.0,
            "{name}"
        );
        assert!(
            gap(&(m0.narrow(0, 2, 3) / 2.5), &m1.narrow(0, 2, 3)) < 1e-6,
            "{name}"
        );
        assert!(
            gap(&(v0.narrow(0, 2, 3) / 6.25), &v1.narrow(0, 2, 3)) < 1e-6,
            "{name}"
        );
    }
    let (m0, _) = moments(&ckpt, "actor.0.weight");
    let (m1, _) = moments(&regeared, "actor.0.weight");
    assert!(m0.equal(&m1), "a hidden layer's moments changed");
}

#[test]
fn regearing_refuses_bad_gains_and_columns() {
    let cfg = common::small_config(5);
    let ckpt = Ppo::new(&cfg, DIMS).unwrap().checkpoint(&cfg, 1).unwrap();
    for gain in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = regear_checkpoint(&ckpt, 0..5, gain)
            .unwrap_err()
            .to_string();
        assert!(e.contains("gain"), "{gain}: {e}");
    }
    for cols in [3..7, 2..2] {
        let e = regear_checkpoint(&ckpt, cols.clone(), 2.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("5 actions"), "{cols:?}: {e}");
    }
}

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The shipped policy's arm regeared by the CLI, and what the CLI refuses.
#[test]
fn regear_cli_scales_the_shipped_policys_arm() {
    let dir = common::temp_dir("regear");
    let run_dir = dir.join("run");
    let regear = |config: &str, group: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_wbc"))
            .current_dir(root())
            .args([
                "regear",
                "--config",
                config,
                "--checkpoint",
                "assets/policies/default/checkpoint/ckpt_000001400.ckpt",
                "--group",
                group,
                "--gain",
                "2.5",
                "--run-dir",
            ])
            .arg(&run_dir)
            .output()
            .unwrap()
    };
    let shipped = "assets/policies/default/config.toml";
    let out = regear(shipped, "arm");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("actions 12..18 (arm) x 2.5"), "{err}");
    let (_, ckpt) = learner::CheckpointManager::new(run_dir.join("checkpoints"), 3)
        .unwrap()
        .load_latest_valid(tch::Device::Cpu)
        .unwrap()
        .expect("a regeared checkpoint");
    assert_eq!(ckpt.meta.iteration, 1400);
    let original = learner::Checkpoint::load(
        &root().join("assets/policies/default/checkpoint/ckpt_000001400.ckpt"),
        tch::Device::Cpu,
    )
    .unwrap();
    let bias = |c: &learner::Checkpoint| {
        let (_, t) = c.model.iter().find(|(n, _)| n == "actor.6.bias").unwrap();
        Vec::<f32>::try_from(t.shallow_clone()).unwrap()
    };
    let (b0, b1) = (bias(&original), bias(&ckpt));
    for j in 0..18 {
        let want = if j >= 12 { 2.5 * b0[j] } else { b0[j] };
        assert!((b1[j] - want).abs() < 1e-6, "bias {j}: {} vs {want}", b1[j]);
    }

    let again = regear(shipped, "arm");
    assert!(String::from_utf8_lossy(&again.stderr).contains("already holds checkpoints"));
    let _ = std::fs::remove_dir_all(&run_dir);
    let tail = regear(shipped, "tail");
    assert!(!tail.status.success());
    assert!(String::from_utf8_lossy(&tail.stderr).contains("no joint group \"tail\""));
    let position = regear("configs/smoke.toml", "arm");
    assert!(!position.status.success());
    assert!(String::from_utf8_lossy(&position.stderr).contains("target_velocity"));
}
