//! Checkpoints: exact resume, damage detection, newest-valid fallback, keep-last-K.
mod common;

use learner::checkpoint::{Checkpoint, CheckpointManager};
use learner::tasks::PointMass;
use learner::{OnPolicyRunner, TrainConfig};
use tch::Device;

fn config() -> TrainConfig {
    let mut c = common::small_config(11);
    c.model.actor_hidden_dims = vec![32, 32];
    c.model.critic_hidden_dims = vec![32, 32];
    // Cover the normaliser state and the adaptive learning rate in the checkpoint.
    c.model.actor_obs_normalization = true;
    c.model.critic_obs_normalization = true;
    c.runner.save_interval = 3;
    c.runner.keep_last = 3;
    c
}

/// Every tensor of the learner, bitwise.
fn assert_same_learner(a: &OnPolicyRunner<PointMass>, b: &OnPolicyRunner<PointMass>) {
    let (sa, sb) = (a.ppo.model.named_state(), b.ppo.model.named_state());
    assert_eq!(sa.len(), sb.len());
    for ((na, ta), (nb, tb)) in sa.iter().zip(sb.iter()) {
        assert_eq!(na, nb);
        assert!(ta.equal(tb), "model tensor {na} differs");
    }
    for ((n, ma, va), (_, mb, vb)) in a.ppo.optimizer.moments().zip(b.ppo.optimizer.moments()) {
        assert!(ma.equal(mb) && va.equal(vb), "Adam moments of {n} differ");
    }
    assert_eq!(a.ppo.optimizer.step, b.ppo.optimizer.step);
    assert_eq!(a.ppo.learning_rate.to_bits(), b.ppo.learning_rate.to_bits());
    assert_eq!(a.ppo.rng_state(), b.ppo.rng_state());
    assert_eq!(a.iteration, b.iteration);
    assert_eq!(a.total_env_steps, b.total_env_steps);
}

#[test]
fn two_n_iterations_equal_n_plus_resume_plus_n_bitwise() {
    tch::set_num_threads(1);
    const N: u64 = 6;
    let dir_a = common::temp_dir("resume-a");
    let dir_b = common::temp_dir("resume-b");

    let mut straight = OnPolicyRunner::new(PointMass::new(32, 2), config(), Some(&dir_a)).unwrap();
    straight.learn(2 * N, |_| {}).unwrap();

    let mut first = OnPolicyRunner::new(PointMass::new(32, 2), config(), Some(&dir_b)).unwrap();
    first.learn(N, |_| {}).unwrap();
    let lr_at_n = first.ppo.learning_rate;
    drop(first);

    // A fresh process would start from a differently seeded env: the env state must come from
    // the checkpoint, not from construction.
    let mut resumed = OnPolicyRunner::new(PointMass::new(32, 777), config(), Some(&dir_b)).unwrap();
    let path = resumed
        .resume_latest()
        .unwrap()
        .expect("a checkpoint to resume from");
    assert!(
        path.ends_with(format!("ckpt_{N:09}.ckpt")),
        "{}",
        path.display()
    );
    assert_eq!(resumed.iteration, N);
    assert_eq!(resumed.ppo.learning_rate, lr_at_n);
    // `train` runs up to runner.max_iterations, counting the restored iterations.
    resumed.config.runner.max_iterations = 2 * N;
    resumed.train(|_| {}).unwrap();

    assert_same_learner(&straight, &resumed);
    // Sanity: the run moved the weights and the schedule changed the learning rate.
    let fresh = OnPolicyRunner::new(PointMass::new(32, 2), config(), None).unwrap();
    let w = |r: &OnPolicyRunner<PointMass>| r.ppo.model.policy.mlp.layers[0].weight.shallow_clone();
    assert!(!w(&fresh).equal(&w(&straight)));
    assert_ne!(straight.ppo.learning_rate, config().ppo.learning_rate);

    // keep_last = 3 with saves at 3, 6, 9, 12 → 6, 9, 12 remain in dir_a; no temp files remain.
    let names: Vec<String> = std::fs::read_dir(&dir_a)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut names = names;
    names.sort();
    assert_eq!(
        names,
        [
            "ckpt_000000006.ckpt",
            "ckpt_000000009.ckpt",
            "ckpt_000000012.ckpt"
        ]
    );
}

#[test]
fn checkpoint_holds_config_env_state_and_version() {
    tch::set_num_threads(1);
    let dir = common::temp_dir("contents");
    let mut r = OnPolicyRunner::new(PointMass::new(4, 1), config(), Some(&dir)).unwrap();
    r.learn(1, |_| {}).unwrap();
    let mgr = CheckpointManager::new(&dir, 3).unwrap();
    let (_, c) = mgr.load_latest_valid(Device::Cpu).unwrap().unwrap();
    assert_eq!(
        c.meta.format_version,
        learner::checkpoint::CHECKPOINT_FORMAT_VERSION
    );
    assert_eq!(c.meta.config, config());
    assert_eq!(c.meta.iteration, 1);
    assert!(!c.env_state.is_empty());
    assert!(c.meta.rng.contains_key("minibatch") && c.meta.rng.contains_key("action_noise"));
    assert!(c.model.iter().any(|(n, _)| n == "actor_obs_norm.mean"));
    assert_eq!(c.adam.len(), r.ppo.optimizer.parameters().len());

    // The checkpoint's policy is the runner's policy, and exports with the run's config hash.
    let ac = learner::ActorCritic::from_checkpoint(&c, Device::Cpu).unwrap();
    let obs = tch::Tensor::randn([7, 4], (tch::Kind::Float, Device::Cpu));
    assert!(ac
        .policy
        .act_inference(&obs)
        .equal(&r.ppo.model.policy.act_inference(&obs)));
    let robot = learner::RobotInfo {
        observation_layout: vec![learner::ObsGroup {
            name: "all".into(),
            size: 4,
        }],
        joint_names: vec!["x".into(), "y".into()],
        default_joint_positions: vec![0.0; 2],
        action_scale: vec![1.0],
        stiffness: vec![1.0; 2],
        damping: vec![0.1; 2],
        policy_rate_hz: 10.0,
        ..Default::default()
    };
    let bundle = learner::export::export_checkpoint(&c, &robot, &dir.join("bundle")).unwrap();
    assert_eq!(bundle.manifest.training_config_hash, config().hash());
    assert_eq!(bundle.manifest.iteration, 1);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("bundle/manifest.json")).unwrap()).unwrap();
    assert_eq!(json["network"]["obs_normalization_eps"], 0.01);
    assert_eq!(json["joint_names"][1], "y");
    for f in ["policy.pt", "policy.onnx", "policy.safetensors"] {
        assert!(dir.join("bundle").join(f).exists(), "{f}");
    }
}

#[test]
fn damaged_checkpoints_are_refused_and_resume_takes_the_newest_valid() {
    tch::set_num_threads(1);
    let dir = common::temp_dir("damaged");
    let mut cfg = config();
    cfg.runner.save_interval = 1;
    cfg.runner.keep_last = 5;
    let mut r = OnPolicyRunner::new(PointMass::new(4, 1), cfg.clone(), Some(&dir)).unwrap();
    r.learn(3, |_| {}).unwrap();
    let mgr = CheckpointManager::new(&dir, 5).unwrap();
    let files = mgr.list().unwrap();
    assert_eq!(files.iter().map(|f| f.0).collect::<Vec<_>>(), [1, 2, 3]);

    // Truncate the newest.
    let newest = &files[2].1;
    let bytes = std::fs::read(newest).unwrap();
    std::fs::write(newest, &bytes[..bytes.len() - 100]).unwrap();
    let e = Checkpoint::load(newest, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("truncated") && e.contains("ckpt_000000003"),
        "{e}"
    );

    // Flip one bit in the payload of the second newest.
    let second = &files[1].1;
    let mut bytes = std::fs::read(second).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0x10;
    std::fs::write(second, &bytes).unwrap();
    let e = Checkpoint::load(second, Device::Cpu)
        .unwrap_err()
        .to_string();
    assert!(e.contains("checksum mismatch"), "{e}");

    // Very short file and foreign file.
    let junk = dir.join("junk.bin");
    std::fs::write(&junk, b"LRN").unwrap();
    assert!(Checkpoint::load(&junk, Device::Cpu)
        .unwrap_err()
        .to_string()
        .contains("shorter than"));
    std::fs::write(&junk, vec![7u8; 200]).unwrap();
    assert!(Checkpoint::load(&junk, Device::Cpu)
        .unwrap_err()
        .to_string()
        .contains("bad magic"));

    // Resume skips 3 and 2 and lands on 1.
    let mut resumed = OnPolicyRunner::new(PointMass::new(4, 1), cfg.clone(), Some(&dir)).unwrap();
    let p = resumed.resume_latest().unwrap().unwrap();
    assert!(p.ends_with("ckpt_000000001.ckpt"), "{}", p.display());
    assert_eq!(resumed.iteration, 1);

    // Only damaged files: a clear error, not a silent fresh start.
    std::fs::remove_file(&files[0].1).unwrap();
    let mut r2 = OnPolicyRunner::new(PointMass::new(4, 1), cfg, Some(&dir)).unwrap();
    let e = r2.resume_latest().unwrap_err().to_string();
    assert!(e.contains("no valid checkpoint"), "{e}");
}

#[test]
fn resume_refuses_a_different_model() {
    tch::set_num_threads(1);
    let dir = common::temp_dir("mismatch");
    let mut r = OnPolicyRunner::new(PointMass::new(4, 1), config(), Some(&dir)).unwrap();
    r.learn(1, |_| {}).unwrap();
    let mut other = config();
    other.model.actor_hidden_dims = vec![16];
    let mut r2 = OnPolicyRunner::new(PointMass::new(4, 1), other, Some(&dir)).unwrap();
    let e = r2.resume_latest().unwrap_err().to_string();
    assert!(e.contains("model config"), "{e}");
}
