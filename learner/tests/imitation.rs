//! DAgger (`learner::imitation`) and `wbc pretrain` on the smoke config's small terrain grid.
//!
//! The expert here is a fixed linear map of the observation, so it is exactly learnable and the
//! test measures the machinery (data aggregation, the β schedule, the regression), not whether
//! an MLP can represent inverse kinematics.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use learner::checkpoint::CheckpointManager;
use learner::cluster::RunConfig;
use learner::imitation::{imitate, ImitationConfig};
use sim_core::eval::{Controller, Relabel};
use sim_core::task::PoseTrackingEnv;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn smoke() -> RunConfig {
    let text = std::fs::read_to_string(root().join("configs/smoke.toml")).unwrap();
    let mut c = RunConfig::from_toml(&text).unwrap();
    c.sim.workspace_cache = Some(root().join(".cache/wbc"));
    c
}

/// A small DAgger set-up: 2 rounds of 20 steps, 5 epochs, every env driven by the expert.
fn small(seed: u64) -> ImitationConfig {
    ImitationConfig {
        rounds: 2,
        steps_per_round: 20,
        epochs: 5,
        mini_batch: 64,
        learning_rate: 3e-3,
        max_samples: 10_000,
        noise_std: 0.1,
        relabels: 0,
        expert_share: 1.0,
        near_weight: 1.0,
        near_distance: 0.15,
        anchor_rows: 0,
        seed,
    }
}

/// a_j = 0.5 · tanh(Σ_i w_ji · obs_i) with fixed pseudo-random weights; not trusted on the
/// envs below `distrust`.
struct LinearExpert {
    w: Vec<f32>,
    distrust: usize,
}

impl Relabel for LinearExpert {
    fn trusted(&self, i: usize) -> bool {
        i >= self.distrust
    }
}

impl Controller for LinearExpert {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let (od, ad) = (env.obs_dim(), env.action_dim());
        for (obs, a) in env.observations().chunks(od).zip(actions.chunks_mut(ad)) {
            for (j, a) in a.iter_mut().enumerate() {
                let s: f32 = (0..od).map(|i| self.w[j * od + i] * obs[i]).sum();
                *a = 0.5 * s.tanh();
            }
        }
    }
}

#[test]
fn dagger_fits_the_policy_to_the_expert_on_its_own_states() {
    tch::set_num_threads(1);
    let config = smoke();
    let assets = config.sim.assets().unwrap();
    let mut env = config.sim.make_env(&assets, 8, 3).unwrap();
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let model = common::model_for(&config.train.model, &env, 3);
    let w = (0..od * ad)
        .map(|k| ((k * 7919 % 101) as f32 / 101.0 - 0.5) * 0.6)
        .collect();
    let mut expert = LinearExpert { w, distrust: 0 };
    let c = ImitationConfig {
        rounds: 3,
        steps_per_round: 40,
        epochs: 30,
        ..small(3)
    };
    let mut seen = 0;
    let stats = imitate(&mut env, &mut expert, &model.policy, &c, |_| seen += 1)
        .unwrap()
        .rounds;
    assert_eq!(seen, 3);
    let betas: Vec<f64> = stats.iter().map(|s| s.expert_fraction).collect();
    assert_eq!(betas, [1.0, 0.5, 0.25]);
    assert_eq!(stats[2].env_steps, 3 * 40 * 8);
    assert_eq!(stats[2].samples, 3 * 40 * 8);
    // Round 0 scores the untrained policy on the expert's states; round 2 the trained policy on
    // the states it mostly drove into itself.
    assert!(
        stats[2].mse_new_states < 0.2 * stats[0].mse_new_states,
        "imitation error {} -> {}",
        stats[0].mse_new_states,
        stats[2].mse_new_states
    );
    assert!(stats.iter().all(|s| s.mse_after < s.mse_new_states));
    assert!(stats.iter().all(|s| s.self_labelled_fraction == 0.0));

    // The ring keeps the newest `max_samples` rows.
    let small = ImitationConfig {
        rounds: 1,
        max_samples: 100,
        epochs: 1,
        ..c
    };
    let stats = imitate(&mut env, &mut expert, &model.policy, &small, |_| {})
        .unwrap()
        .rounds;
    assert_eq!(stats[0].samples, 100);
    assert_eq!(stats[0].env_steps, 40 * 8);

    // A lower first share, with near weighting: the schedule starts at the share.
    let weighted = ImitationConfig {
        rounds: 2,
        expert_share: 0.5,
        near_weight: 8.0,
        ..c
    };
    let done = imitate(&mut env, &mut expert, &model.policy, &weighted, |_| {}).unwrap();
    assert!(done.anchor.is_none(), "anchor_rows 0 keeps none");
    let stats = done.rounds;
    let betas: Vec<f64> = stats.iter().map(|s| s.expert_fraction).collect();
    assert_eq!(betas, [0.5, 0.25]);
    assert!(stats.iter().all(|s| (0.0..=1.0).contains(&s.near_fraction)));

    // The anchor: at most `anchor_rows` rows, all nearer than `near_distance`, as wide as the
    // policy's observation, their weights those the regression used (> 1 under the bound).
    let anchored = ImitationConfig {
        rounds: 1,
        near_distance: 10.0,
        anchor_rows: 50,
        ..weighted
    };
    let anchor = imitate(&mut env, &mut expert, &model.policy, &anchored, |_| {})
        .unwrap()
        .anchor
        .expect("every row is nearer than 10 m");
    assert_eq!(
        (anchor.len(), anchor.obs_dim(), anchor.action_dim()),
        (50, od, ad)
    );
    let w = Vec::<f32>::try_from(anchor.tensors().2).unwrap();
    assert!(w.iter().all(|&w| w > 1.0 && w <= 8.0), "{w:?}");

    let bad = ImitationConfig {
        mini_batch: 0,
        ..ImitationConfig::default()
    };
    let err = imitate(&mut env, &mut expert, &model.policy, &bad, |_| {}).unwrap_err();
    assert!(err.to_string().contains("mini_batch"), "{err}");
}

/// `n` envs of the smoke config and a fresh model, both seeded; the envs' first observations
/// and the model's mean actions for them, to measure how far imitation moves the policy.
fn probed(
    n: usize,
    seed: u64,
) -> (
    PoseTrackingEnv,
    learner::ActorCritic,
    tch::Tensor,
    tch::Tensor,
) {
    tch::set_num_threads(1);
    let config = smoke();
    let assets = config.sim.assets().unwrap();
    let env = config.sim.make_env(&assets, n, seed).unwrap();
    let model = common::model_for(&config.train.model, &env, seed);
    let probe = tch::Tensor::from_slice(env.observations()).view([n as i64, env.obs_dim() as i64]);
    let before = model.policy.act_inference(&probe);
    (env, model, probe, before)
}

/// Where the expert is not trusted ([`Relabel::trusted`]) the policy's own action is the
/// label: a policy driving alone with no trusted env is fitted to itself and stays where it
/// is, while trusting half the envs moves it.
#[test]
fn an_untrusted_expert_leaves_the_policy_to_itself() {
    let n = 8;
    let (mut env, model, probe, before) = probed(n, 5);
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let w: Vec<f32> = (0..od * ad)
        .map(|k| ((k * 7919 % 101) as f32 / 101.0 - 0.5) * 0.6)
        .collect();
    let c = ImitationConfig {
        expert_share: 0.0,
        ..small(5)
    };
    let mut nobody = LinearExpert {
        w: w.clone(),
        distrust: n,
    };
    let stats = imitate(&mut env, &mut nobody, &model.policy, &c, |_| {})
        .unwrap()
        .rounds;
    assert!(stats.iter().all(|s| s.self_labelled_fraction == 1.0));
    assert!(stats.iter().all(|s| s.mse_new_states < 1e-10), "{stats:?}");
    let moved = (model.policy.act_inference(&probe) - &before)
        .abs()
        .max()
        .double_value(&[]);
    assert!(moved < 1e-6, "the self-labelled policy moved by {moved}");

    let mut half = LinearExpert { w, distrust: n / 2 };
    let stats = imitate(&mut env, &mut half, &model.policy, &c, |_| {})
        .unwrap()
        .rounds;
    assert!(stats.iter().all(|s| s.self_labelled_fraction == 0.5));
    let moved = (model.policy.act_inference(&probe) - &before)
        .abs()
        .max()
        .double_value(&[]);
    assert!(
        moved > 1e-3,
        "half the envs trusted, and the policy moved by only {moved}"
    );
}

/// Adds `by` to action column `column` of every env: a correction (`Relabel::corrects`).
struct Nudge {
    column: usize,
    by: f32,
}

impl Relabel for Nudge {
    fn corrects(&self) -> bool {
        true
    }
}

impl Controller for Nudge {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        for a in actions.chunks_mut(env.action_dim()) {
            a.fill(0.0);
            a[self.column] = self.by;
        }
    }
}

#[test]
fn a_correcting_expert_moves_the_policy_by_its_correction_only() {
    let n = 8;
    let (mut env, model, probe, before) = probed(n, 7);
    let ad = env.action_dim();
    let c = ImitationConfig {
        rounds: 1,
        steps_per_round: 30,
        epochs: 40,
        expert_share: 0.5,
        ..small(7)
    };
    // No correction: every label is the policy's own action, so nothing moves.
    let mut zero = Nudge { column: 2, by: 0.0 };
    let stats = imitate(&mut env, &mut zero, &model.policy, &c, |_| {})
        .unwrap()
        .rounds;
    assert!(stats[0].mse_new_states < 1e-10, "{stats:?}");
    let moved = (model.policy.act_inference(&probe) - &before)
        .abs()
        .max()
        .double_value(&[]);
    assert!(
        moved < 1e-6,
        "a zero correction moved the policy by {moved}"
    );

    // A correction of 0.2 on one column: that column rises by about 0.2, the others stay.
    let mut nudge = Nudge { column: 2, by: 0.2 };
    let stats = imitate(&mut env, &mut nudge, &model.policy, &c, |_| {})
        .unwrap()
        .rounds;
    assert!(
        (stats[0].mse_new_states - 0.04 / ad as f64).abs() < 1e-3,
        "the labels are the own action plus 0.2 on one of {ad} columns: {stats:?}"
    );
    let shift = model.policy.act_inference(&probe) - &before;
    let col = shift.select(1, 2).mean(tch::Kind::Float).double_value(&[]);
    assert!(
        (col - 0.2).abs() < 0.06,
        "the corrected column moved by {col}"
    );
    let others = shift
        .index_fill(1, &tch::Tensor::from_slice(&[2i64]), 0.0)
        .abs()
        .max()
        .double_value(&[]);
    assert!(
        others < 0.06,
        "the uncorrected columns moved by up to {others}"
    );

    // Over three rounds the teacher stays the starting policy plus 0.2. Fitted to it in round
    // 0, the policy already matches it on round 1's and 2's new states; a teacher built on the
    // policy being fitted would be 0.2 off again each round (MSE 0.04 / ad, as in round 0).
    let (mut env3, model3, _, _) = probed(n, 7);
    let three = ImitationConfig {
        rounds: 3,
        ..c.clone()
    };
    let stats = imitate(&mut env3, &mut nudge, &model3.policy, &three, |_| {})
        .unwrap()
        .rounds;
    assert!(stats[0].mse_new_states > 0.01 / ad as f64, "{stats:?}");
    for later in &stats[1..] {
        assert!(later.mse_new_states < 0.002 / ad as f64, "{stats:?}");
    }

    // Relabelled rows have no own action to add to.
    let relabelled = ImitationConfig { relabels: 2, ..c };
    let err = imitate(&mut env, &mut nudge, &model.policy, &relabelled, |_| {})
        .expect_err("relabels with a correcting expert")
        .to_string();
    assert!(err.contains("relabels = 0"), "{err}");
}

/// Asserts a `wbc` run succeeded and returns the newest checkpoint of its run dir.
fn succeeded_with_checkpoint(out: &std::process::Output, run_dir: &Path) -> learner::Checkpoint {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    CheckpointManager::new(run_dir.join("checkpoints"), 3)
        .unwrap()
        .load_latest_valid(tch::Device::Cpu)
        .unwrap()
        .expect("a checkpoint")
        .1
}

/// A checkpoint's model tensors whose names start with `prefix`, in name order.
fn params(c: &learner::Checkpoint, prefix: &str) -> Vec<Vec<f32>> {
    let m = c.model_map();
    let mut names: Vec<&String> = m.keys().filter(|n| n.starts_with(prefix)).collect();
    names.sort();
    assert!(!names.is_empty(), "no tensor named {prefix}*");
    names
        .iter()
        .map(|n| Vec::<f32>::try_from(&m[*n].view([-1])).unwrap())
        .collect()
}

/// Two DAgger rounds of ten steps on four envs, one epoch each.
const SMALL_RUN: [&str; 8] = [
    "--envs", "4", "--rounds", "2", "--steps", "10", "--epochs", "1",
];

/// `wbc pretrain` writes a loadable iteration-0 checkpoint that counts its env steps, and
/// refuses to start over a run that already has checkpoints.
#[test]
fn pretrain_cli_starts_a_run_and_refuses_to_overwrite_one() {
    let dir = std::env::temp_dir().join(format!("wbc-pretrain-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = |dir: &Path| {
        Command::new(env!("CARGO_BIN_EXE_wbc"))
            .current_dir(root())
            .args(["pretrain", "--config", "configs/smoke.toml", "--run-dir"])
            .arg(dir)
            .args(SMALL_RUN)
            .args(["--anchor-rows", "0"])
            .output()
            .unwrap()
    };
    let ckpt = succeeded_with_checkpoint(&run(&dir), &dir);
    assert_eq!(ckpt.meta.iteration, 0);
    assert_eq!(ckpt.meta.num_updates, 0);
    assert_eq!(ckpt.meta.total_env_steps, 2 * 10 * 4);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("pretrain.json")).unwrap()).unwrap();
    assert_eq!(report["rounds"].as_array().unwrap().len(), 2);
    assert!(
        !dir.join("imitation_near.safetensors").exists(),
        "--anchor-rows 0 keeps no rows"
    );

    let again = run(&dir);
    assert!(!again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("already holds checkpoints"), "{err}");

    // --init continues from that checkpoint: its env steps carry over, the schedule starts at
    // --expert-share, and the actor moves on from the loaded weights.
    let first = CheckpointManager::new(dir.join("checkpoints"), 3)
        .unwrap()
        .path_for(0);
    let dir2 = dir.with_extension("init");
    let _ = std::fs::remove_dir_all(&dir2);
    let init = |from: &Path| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_wbc"));
        cmd.current_dir(root())
            .args(["pretrain", "--config", "configs/smoke.toml", "--run-dir"])
            .arg(&dir2)
            .args(SMALL_RUN)
            .args(["--expert-share", "0.25", "--near-weight", "4", "--init"])
            .arg(from);
        cmd.output().unwrap()
    };
    let missing = init(&dir.join("no-such.ckpt"));
    assert!(!missing.status.success());
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        err.contains("--init") && err.contains("no-such.ckpt"),
        "{err}"
    );
    let cont = succeeded_with_checkpoint(&init(&first), &dir2);
    assert_eq!(cont.meta.total_env_steps, 2 * (2 * 10 * 4));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir2.join("pretrain.json")).unwrap())
            .unwrap();
    assert_eq!(report["rounds"][0]["expert_fraction"], 0.25);
    assert_eq!(report["config"]["near_weight"], 4.0);
    // The critic was loaded, not re-initialised (DAgger trains only the actor).
    assert_eq!(params(&ckpt, "critic"), params(&cont, "critic"));

    // --epochs 0 labels only: the rows are kept and the policy is the --init one, unchanged.
    // Without --init, or without rows to keep, it is refused before any work.
    let dir3 = dir.with_extension("label");
    let label_only = |extra: &[&str]| {
        let _ = std::fs::remove_dir_all(&dir3);
        Command::new(env!("CARGO_BIN_EXE_wbc"))
            .current_dir(root())
            .args(["pretrain", "--config", "configs/smoke.toml", "--run-dir"])
            .arg(&dir3)
            .args(&SMALL_RUN[..6])
            .args(["--epochs", "0", "--near-distance", "10"])
            .args(extra)
            .output()
            .unwrap()
    };
    let first_arg = first.to_str().unwrap();
    for (extra, why) in [
        (&["--anchor-rows", "30"][..], "--init"),
        (
            &["--anchor-rows", "0", "--init", first_arg][..],
            "anchor_rows",
        ),
    ] {
        let out = label_only(extra);
        assert!(!out.status.success(), "{extra:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(why), "{extra:?}: {err}");
    }
    let labelled = succeeded_with_checkpoint(
        &label_only(&["--anchor-rows", "30", "--init", first_arg]),
        &dir3,
    );
    let actor = |c| params(c, "actor");
    assert_eq!(
        actor(&ckpt),
        actor(&labelled),
        "--epochs 0 moved the policy"
    );
    assert_ne!(actor(&ckpt), actor(&cont), "one epoch should move it");
    let rows = learner::anchor::ImitationAnchor::load(
        &dir3.join("imitation_near.safetensors"),
        tch::Device::Cpu,
    )
    .unwrap();
    assert_eq!(rows.len(), 30);
    for d in [&dir, &dir2, &dir3] {
        let _ = std::fs::remove_dir_all(d);
    }
}
