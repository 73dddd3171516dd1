//! Cross-checks against Python torch / onnxruntime, run with the project's `.venv/bin/python`.
//! A missing virtualenv fails these tests with a message to run scripts/setup.sh.
mod common;

use std::io::Write;
use std::process::{Command, Stdio};

use learner::export::{export_bundle, ObsGroup, RobotInfo};
use learner::optim::Adam;
use learner::{Activation, ActorCritic, ModelConfig, ModelDims};
use tch::{Device, Kind, Tensor};

fn robot(obs_dim: usize, act_dim: usize) -> RobotInfo {
    RobotInfo {
        robot: "test-bot".into(),
        observation_layout: vec![
            ObsGroup {
                name: "projected_gravity".into(),
                size: 3,
            },
            ObsGroup {
                name: "rest".into(),
                size: obs_dim - 3,
            },
        ],
        joint_names: (0..act_dim).map(|i| format!("joint_{i}")).collect(),
        default_joint_positions: vec![0.1; act_dim],
        action_scale: vec![0.5],
        stiffness: vec![40.0; act_dim],
        damping: vec![5.0; act_dim],
        policy_rate_hz: 50.0,
        extra: Default::default(),
    }
}

fn export_and_check(activation: Activation, normalize: bool, name: &str) {
    tch::set_num_threads(1);
    let (obs_dim, act_dim) = (54usize, 18usize);
    let cfg = ModelConfig {
        actor_hidden_dims: vec![64, 32, 16],
        critic_hidden_dims: vec![8],
        activation,
        actor_obs_normalization: normalize,
        ..Default::default()
    };
    let dims = ModelDims {
        obs_dim,
        critic_obs_dim: 10,
        action_dim: act_dim,
    };
    let mut ac = ActorCritic::new(&cfg, dims, Device::Cpu, 42).unwrap();
    tch::manual_seed(0);
    if normalize {
        // Non-trivial statistics so the baked-in normaliser matters.
        let x = Tensor::randn([500, obs_dim as i64], (Kind::Float, Device::Cpu)) * 2.5 + 0.7;
        ac.update_normalizers(&x, &Tensor::zeros([500, 10], (Kind::Float, Device::Cpu)));
    }
    let obs = Tensor::randn([33, obs_dim as i64], (Kind::Float, Device::Cpu)) * 2.0;
    let actions = ac.policy.act_inference(&obs);

    let dir = common::temp_dir(name);
    let bundle = export_bundle(
        &ac.policy,
        &robot(obs_dim, act_dim),
        &"ab".repeat(32),
        7,
        &dir.join("bundle"),
    )
    .unwrap();
    assert_eq!(bundle.manifest.network.hidden_dims, vec![64, 32, 16]);

    // The TorchScript module also loads back in Rust.
    let m = tch::CModule::load(dir.join("bundle/policy.pt")).unwrap();
    let back = m.forward_ts(&[&obs]).unwrap();
    let diff = (&back - &actions).abs().max().double_value(&[]);
    assert!(diff <= 1e-6, "Rust CModule reload differs by {diff}");

    let obs_path = dir.join("obs.f32");
    let act_path = dir.join("actions.f32");
    common::write_f32(
        &obs_path,
        &Vec::<f32>::try_from(obs.flatten(0, -1)).unwrap(),
    );
    common::write_f32(
        &act_path,
        &Vec::<f32>::try_from(actions.flatten(0, -1)).unwrap(),
    );
    let out = Command::new(common::python())
        .arg(common::script("check_export.py"))
        .arg(dir.join("bundle"))
        .args([&obs_path, &act_path])
        .args(["33", &obs_dim.to_string(), &act_dim.to_string()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{name}: {stdout}");
    assert!(
        out.status.success(),
        "python check failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    for k in [
        "torchscript_max_abs",
        "torchscript_batch1_max_abs",
        "onnx_max_abs",
        "numpy_max_abs",
    ] {
        assert!(report[k].as_f64().unwrap() <= 1e-5, "{k} = {}", report[k]);
    }
    let ops: Vec<&str> = report["onnx_ops"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(ops.iter().filter(|o| **o == "Gemm").count(), 4);
    assert_eq!(ops.contains(&"Sub") && ops.contains(&"Div"), normalize);
    let names = report["safetensors_names"].as_array().unwrap();
    assert!(names.iter().any(|n| n == "actor.0.weight"));
    assert_eq!(names.iter().any(|n| n == "obs_norm.std"), normalize);
}

#[test]
fn export_elu_with_normalizer_matches_in_torch_and_onnxruntime() {
    export_and_check(Activation::Elu, true, "export-elu-norm");
}

#[test]
fn export_tanh_without_normalizer_matches_in_torch_and_onnxruntime() {
    export_and_check(Activation::Tanh, false, "export-tanh");
}

#[test]
fn export_rejects_inconsistent_robot_info() {
    let ac = ActorCritic::new(
        &ModelConfig {
            actor_hidden_dims: vec![8],
            critic_hidden_dims: vec![8],
            ..Default::default()
        },
        ModelDims {
            obs_dim: 5,
            critic_obs_dim: 5,
            action_dim: 2,
        },
        Device::Cpu,
        0,
    )
    .unwrap();
    let dir = common::temp_dir("export-bad");
    let e = export_bundle(&ac.policy, &robot(6, 2), "h", 0, &dir)
        .unwrap_err()
        .to_string();
    assert!(e.contains("observation_layout sums to 6"), "{e}");
    let mut r = robot(5, 2);
    r.stiffness.pop();
    let e = export_bundle(&ac.policy, &r, "h", 0, &dir)
        .unwrap_err()
        .to_string();
    assert!(e.contains("stiffness has 1 entries"), "{e}");
}

/// Our Adam against torch.optim.Adam (single-tensor path) over several steps with a changing
/// learning rate, as the adaptive schedule produces.
#[test]
fn adam_matches_torch_optim_adam() {
    tch::set_num_threads(1);
    let p0: Vec<Vec<f32>> = vec![vec![0.5, -1.5, 2.0], vec![0.25]];
    let grads: Vec<Vec<Vec<f32>>> = (0..6)
        .map(|k| {
            let k = k as f32;
            vec![
                vec![0.3 - 0.1 * k, 1.0 / (1.0 + k), -2.0 + k * 0.7],
                vec![(k - 2.5) * 1e-3],
            ]
        })
        .collect();
    let lrs = [1e-3, 1.5e-3, 2.25e-3, 1.5e-3, 1e-2, 1e-5];
    let params: Vec<(String, Tensor)> = p0
        .iter()
        .enumerate()
        .map(|(i, v)| {
            (
                format!("p{i}"),
                Tensor::from_slice(v).set_requires_grad(true),
            )
        })
        .collect();
    let mut adam = Adam::new(
        params
            .iter()
            .map(|(n, t)| (n.clone(), t.shallow_clone()))
            .collect(),
        0.9,
        0.999,
        1e-8,
    );
    for (g, &lr) in grads.iter().zip(lrs.iter()) {
        adam.zero_grad();
        for ((_, p), gv) in params.iter().zip(g) {
            (p * Tensor::from_slice(gv)).sum(Kind::Float).backward();
        }
        adam.step(lr);
    }
    let spec = serde_json::json!({"params": p0, "grads": grads, "lrs": lrs, "betas": [0.9, 0.999], "eps": 1e-8});
    let mut child = Command::new(common::python())
        .arg(common::script("torch_adam.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(spec.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for (i, (_, p)) in params.iter().enumerate() {
        let ours = Vec::<f32>::try_from(p.detach()).unwrap();
        let theirs: Vec<f64> = v["params"][i]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        for (a, b) in ours.iter().zip(theirs.iter()) {
            assert!(
                (*a as f64 - b).abs() <= 1e-7 + 1e-6 * b.abs(),
                "param {i}: {ours:?} vs {theirs:?}"
            );
        }
    }
}
