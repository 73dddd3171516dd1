//! Widening a checkpoint to an observation layout with more groups (`learner::widen`, `wbc
//! widen`): the widened networks compute what the old ones did, whatever the new inputs hold,
//! the new inputs can still be learned, and what cannot be widened is refused.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use learner::checkpoint::CheckpointManager;
use learner::model::ModelDims;
use learner::widen::{added_groups, column_map, widen_checkpoint};
use learner::Ppo;
use sim_core::task::{ObsGroup, ObsLayout};
use tch::{Kind, Tensor};

const NJ: usize = 4;

fn layout(joint_vel: bool, privileged: bool) -> ObsLayout {
    let mut groups = vec![(ObsGroup::ProjectedGravity, 3), (ObsGroup::JointPos, NJ)];
    if joint_vel {
        groups.push((ObsGroup::JointVel, NJ));
    }
    groups.push((ObsGroup::PrevActions, NJ));
    groups.push((ObsGroup::KeypointError, 9));
    if privileged {
        groups.push((ObsGroup::AddedMass, 1));
    }
    ObsLayout { groups }
}

fn dims(actor: &ObsLayout, critic: &ObsLayout) -> ModelDims {
    ModelDims {
        obs_dim: actor.dim(),
        critic_obs_dim: critic.dim(),
        action_dim: NJ,
    }
}

/// `old` `[B, old.dim()]` laid out as `new`, the new groups' columns filled from `fill`.
fn relayout(old_obs: &Tensor, old: &ObsLayout, new: &ObsLayout, fill: &Tensor) -> Tensor {
    let map = column_map(old, new).unwrap();
    let cols: Vec<Tensor> = map
        .iter()
        .enumerate()
        .map(|(j, from)| match from {
            Some(i) => old_obs.narrow(1, *i as i64, 1),
            None => fill.narrow(1, j as i64, 1),
        })
        .collect();
    Tensor::cat(&cols, 1)
}

#[test]
fn widened_networks_act_as_before_whatever_the_new_inputs_hold() {
    tch::manual_seed(7);
    let mut cfg = common::small_config(11);
    cfg.model.actor_obs_normalization = true;
    cfg.model.critic_obs_normalization = true;
    let (old_a, old_c) = (layout(false, false), layout(false, true));
    let (new_a, new_c) = (layout(true, false), layout(true, true));
    assert_eq!(added_groups(&old_a, &new_a), vec![ObsGroup::JointVel]);

    let mut old = Ppo::new(&cfg, dims(&old_a, &old_c)).unwrap();
    // Statistics far from the 0 / 1 a fresh normaliser holds, so a misplaced column shows.
    let batch =
        Tensor::randn([256, old_c.dim() as i64], (Kind::Float, tch::Device::Cpu)) * 3.0 + 2.0;
    old.model
        .update_normalizers(&batch.narrow(1, 0, old_a.dim() as i64), &batch);
    let mut ckpt = old.checkpoint(&cfg, 225).unwrap();
    ckpt.meta.total_env_steps = 123_456;
    // Non-zero Adam moments, to see them follow their weights.
    for (_, m, v) in ckpt.adam.iter_mut() {
        *m = Tensor::randn(m.size(), (Kind::Float, tch::Device::Cpu));
        *v = Tensor::rand(v.size(), (Kind::Float, tch::Device::Cpu));
    }

    let widened = widen_checkpoint(&ckpt, (&old_a, &new_a), (&old_c, &new_c), cfg.clone()).unwrap();
    assert_eq!(widened.meta.model_dims, dims(&new_a, &new_c));
    assert_eq!(widened.meta.iteration, 225);
    assert_eq!(widened.meta.total_env_steps, 123_456);
    let mut new = Ppo::new(&cfg, dims(&new_a, &new_c)).unwrap();
    new.restore(&widened)
        .expect("the widened checkpoint resumes");

    let obs = Tensor::randn([32, old_c.dim() as i64], (Kind::Float, tch::Device::Cpu));
    let junk = Tensor::randn([32, new_c.dim() as i64], (Kind::Float, tch::Device::Cpu)) * 50.0;
    let old_actor_obs = obs.narrow(1, 0, old_a.dim() as i64);
    let new_actor_obs = relayout(&old_actor_obs, &old_a, &new_a, &junk);
    let new_critic_obs = relayout(&obs, &old_c, &new_c, &junk);
    let before = old.model.policy.action_mean(&old_actor_obs);
    let after = new.model.policy.action_mean(&new_actor_obs);
    let gap = (&before - &after).abs().max().double_value(&[]);
    assert!(gap < 1e-5, "actions moved by {gap} after widening");
    let gap = (old.model.value(&obs) - new.model.value(&new_critic_obs))
        .abs()
        .max()
        .double_value(&[]);
    assert!(gap < 1e-4, "values moved by {gap} after widening");

    // The new inputs' weights and moments start at zero; the old ones are where they were.
    let at = new_a.offset(ObsGroup::JointVel).unwrap() as i64;
    let w = &new.model.policy.mlp.layers[0].weight;
    // Σ|x| over the new group's columns.
    let new_columns = |t: &Tensor| {
        t.narrow(1, at, NJ as i64)
            .abs()
            .sum(Kind::Float)
            .double_value(&[])
    };
    assert_eq!(new_columns(w), 0.0);
    let moments = |ckpt: &learner::Checkpoint, name: &str| {
        let (_, m, v) = ckpt.adam.iter().find(|(n, _, _)| n == name).unwrap();
        (m.shallow_clone(), v.shallow_clone())
    };
    let (m_old, _) = moments(&ckpt, "actor.0.weight");
    let (m_new, v_new) = moments(&widened, "actor.0.weight");
    assert_eq!(new_columns(&m_new), 0.0);
    assert_eq!(new_columns(&v_new), 0.0);
    let kp_old = old_a.offset(ObsGroup::KeypointError).unwrap() as i64;
    let kp_new = new_a.offset(ObsGroup::KeypointError).unwrap() as i64;
    assert!(m_old
        .narrow(1, kp_old, 9)
        .equal(&m_new.narrow(1, kp_new, 9)));

    // Zero weights do not block learning: the loss has a gradient on them.
    let loss = new
        .model
        .policy
        .action_mean(&new_actor_obs)
        .square()
        .sum(Kind::Float);
    loss.backward();
    assert!(
        new_columns(&w.grad()) > 0.0,
        "no gradient reaches the new inputs' weights"
    );
}

#[test]
fn widening_refuses_layouts_it_cannot_map() {
    let cfg = common::small_config(3);
    let (a, c) = (layout(false, false), layout(false, true));
    let ckpt = Ppo::new(&cfg, dims(&a, &c))
        .unwrap()
        .checkpoint(&cfg, 1)
        .unwrap();
    // A group dropped.
    let dropped = ObsLayout {
        groups: vec![(ObsGroup::JointPos, NJ), (ObsGroup::PrevActions, NJ)],
    };
    let err = widen_checkpoint(&ckpt, (&a, &dropped), (&c, &c), cfg.clone()).unwrap_err();
    assert!(
        err.to_string().contains("drops group ProjectedGravity"),
        "{err}"
    );
    // A group resized.
    let mut resized = layout(false, false);
    resized.groups[1].1 = NJ + 1;
    let err = widen_checkpoint(&ckpt, (&a, &resized), (&c, &c), cfg.clone()).unwrap_err();
    assert!(err.to_string().contains("JointPos has 4 values"), "{err}");
    // The checkpoint was not trained on the layout it is said to have.
    let wide = layout(true, false);
    let err = widen_checkpoint(&ckpt, (&wide, &wide), (&c, &c), cfg).unwrap_err();
    assert!(
        err.to_string().contains("pass the run's own config"),
        "{err}"
    );
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The shipped policy widened to the joint-velocity fine-tune, as session 18's run 28 started.
#[test]
fn widen_cli_starts_a_joint_velocity_run_from_the_shipped_checkpoint() {
    let dir = common::temp_dir("widen");
    let run_dir = dir.join("run");
    let widen = |from: &str| {
        Command::new(env!("CARGO_BIN_EXE_wbc"))
            .current_dir(root())
            .args([
                "widen",
                "--config",
                "configs/finetune/fast_arm_joint_vel.toml",
                "--checkpoint",
                "assets/policies/default/checkpoint/ckpt_000001400.ckpt",
                "--from",
                from,
                "--run-dir",
            ])
            .arg(&run_dir)
            .output()
            .unwrap()
    };
    let out = widen("assets/policies/default/config.toml");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("actor 54 -> 72 inputs"), "{err}");
    let (_, ckpt) = CheckpointManager::new(run_dir.join("checkpoints"), 3)
        .unwrap()
        .load_latest_valid(tch::Device::Cpu)
        .unwrap()
        .expect("a widened checkpoint");
    assert_eq!(ckpt.meta.iteration, 1400);
    assert_eq!(ckpt.meta.model_dims.obs_dim, 72);
    assert_eq!(ckpt.meta.model_dims.critic_obs_dim, 72);

    let again = widen("assets/policies/default/config.toml");
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("already holds checkpoints"));
    let same = widen("configs/finetune/fast_arm_joint_vel.toml");
    assert!(!same.status.success());
    assert!(String::from_utf8_lossy(&same.stderr).contains("no widening needed"));
}
