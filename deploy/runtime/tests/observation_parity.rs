//! The deployment observation against training's, index by index: a sim-core
//! `PoseTrackingEnv` (flat terrain, randomisation and noise off) is stepped, and from each
//! step's simulator state, command and previous action the runtime must rebuild exactly the
//! vector the env hands the policy. Then the same closed loop with `Policy::act` driving the
//! env (clipping, the stored previous action and episode resets included).
mod common;

use std::path::Path;
use std::sync::Arc;

use common::{temp_dir, RandomBundle};
use nalgebra::{Isometry3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_core::env::{BankConfig, InitialStateBank};
use sim_core::physics::{PhysicsConfig, RobotState as SimState};
use sim_core::robot::Robot;
use sim_core::task::config::{ActionMode, CommandConfig, RandomizationConfig};
use sim_core::task::{PoseTrackingEnv, TaskConfig, Workspace};
use sim_core::terrain::{Terrain, TerrainConfig, TerrainKind};
use wbc_deploy::{Expectations, Policy, Pose, Quat, RobotState};

const TOL: f32 = 1e-5;

fn quat(q: &UnitQuaternion<f64>) -> Quat {
    Quat::from_wxyz([q.w, q.i, q.j, q.k])
}

fn pose(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    Pose::new([t.x, t.y, t.z], quat(&p.rotation))
}

/// What a state estimator would report for the simulated robot.
fn fill_state(s: &SimState, target: &Isometry3<f64>, out: &mut RobotState) {
    out.base_pose = Pose::new(
        [s.base_pos.x, s.base_pos.y, s.base_pos.z],
        quat(&s.base_rot),
    );
    out.base_lin_vel = [s.base_lin_vel.x, s.base_lin_vel.y, s.base_lin_vel.z];
    out.base_ang_vel = [s.base_ang_vel.x, s.base_ang_vel.y, s.base_ang_vel.z];
    out.joint_pos.copy_from_slice(&s.q);
    out.joint_vel.copy_from_slice(&s.qd);
    out.ee_pose = pose(&s.ee_pose);
    out.ee_target = pose(target);
}

struct Fixture {
    robot: Arc<Robot>,
    terrain: Arc<Terrain>,
    bank: Arc<InitialStateBank>,
    workspace: Arc<Workspace>,
    physics: PhysicsConfig,
}

fn task_config(joint_velocities: bool, near_keypoint_error: Option<f64>) -> TaskConfig {
    let mut c = TaskConfig {
        randomization: RandomizationConfig::none(),
        commands: CommandConfig {
            workspace_samples: 1000,
            workspace_max_tries: 300_000,
            ..Default::default()
        },
        // Small enough that the random policies below are clipped often.
        action_clip: 1.0,
        ..Default::default()
    };
    c.observations.noise = false;
    c.observations.joint_velocities = joint_velocities;
    c.observations.near_keypoint_error = near_keypoint_error;
    c.curriculum.enabled = false;
    c
}

fn fixture() -> Fixture {
    let robot = Arc::new(
        Robot::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/robots/alma/robot.toml"
        )))
        .unwrap(),
    );
    let terrain = Arc::new(
        Terrain::generate(&TerrainConfig::one_column_per_kind(&[TerrainKind::Flat], 1)).unwrap(),
    );
    let physics = PhysicsConfig::default();
    let tiles: Vec<usize> = (0..terrain.tiles().len()).collect();
    let bank = Arc::new(InitialStateBank::build(
        &robot,
        &terrain,
        &tiles,
        &physics,
        &BankConfig {
            drops_per_tile: 1,
            spread: 0.0,
            ..Default::default()
        },
    ));
    let workspace = Arc::new(Workspace::sample(
        &robot,
        &task_config(false, None).commands,
    ));
    Fixture {
        robot,
        terrain,
        bank,
        workspace,
        physics,
    }
}

/// An env with `config` and a random-weight bundle with the env's layout and robot fields (as
/// `learner::cluster::robot_info` writes them).
fn env_and_policy(f: &Fixture, config: TaskConfig, name: &str) -> (PoseTrackingEnv, Policy) {
    let env = PoseTrackingEnv::new(
        f.robot.clone(),
        f.terrain.clone(),
        f.bank.clone(),
        f.workspace.clone(),
        config.clone(),
        f.physics.clone(),
        1,
        5,
    )
    .unwrap();
    let joint_names: Vec<String> = f.robot.joints.iter().map(|j| j.name.clone()).collect();
    let bundle = RandomBundle {
        layout: env
            .shared
            .policy_layout
            .groups
            .iter()
            .map(|&(g, n)| {
                let name = serde_json::to_value(g).unwrap();
                (name.as_str().unwrap().to_string(), n)
            })
            .collect(),
        joint_names: joint_names.clone(),
        default_q: f.robot.default_positions(),
        hidden: vec![32],
        activation: "elu",
        normalizer: true,
        action_scale: vec![config.action_scale],
        action_clip: config.action_clip,
        cube_side: config.cube_side,
        near_keypoint_scale: config.observations.near_keypoint_error,
        velocity: env.max_rates().map(|rates| {
            let limits = (0..f.robot.num_joints())
                .map(|i| sim_core::task::ik::joint_limits(&f.robot, i))
                .collect();
            (rates.to_vec(), limits)
        }),
        output_gain: 6.0,
        seed: 3,
    };
    let dir = temp_dir(name);
    bundle.write(&dir);
    let policy = Policy::load_checked(
        &dir,
        &Expectations {
            joint_names: Some(joint_names),
            policy_rate_hz: Some(1.0 / env.control_dt()),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(policy.obs_dim(), env.obs_dim());
    (env, policy)
}

/// Asserts every index within TOL; returns the largest difference.
fn assert_close(got: &[f32], want: &[f32], what: &str) -> f32 {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let mut worst = 0f32;
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= TOL,
            "{what}: index {i} is {a}, training has {b}\n deploy {got:?}\n train  {want:?}"
        );
        worst = worst.max((a - b).abs());
    }
    worst
}

/// Random actions into the env; `Policy::observation` from its state + the clipped action.
fn random_actions(env: &mut PoseTrackingEnv, policy: &Policy, steps: usize, label: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let n = policy.action_dim();
    let clip = policy.action_clip();
    let mut state = policy.new_state();
    let mut prev = vec![0.0f64; n];
    let mut obs = vec![0.0f32; policy.obs_dim()];
    let (mut resets, mut worst) = (0, 0f32);
    for step in 0..steps {
        fill_state(env.sim(0).state(), &env.target(0), &mut state);
        assert_eq!(policy.observation(&state, &prev, &mut obs), 0);
        worst = worst.max(assert_close(
            &obs,
            &env.observations()[..policy.obs_dim()],
            &format!("{label} step {step}"),
        ));
        let a: Vec<f32> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let out = env.step(&a);
        if out.terminated[0] != 0 || out.truncated[0] != 0 {
            prev.iter_mut().for_each(|p| *p = 0.0);
            resets += 1;
        } else {
            for (p, &x) in prev.iter_mut().zip(&a) {
                *p = (x as f64).clamp(-clip, clip);
            }
        }
    }
    eprintln!(
        "{label}: {steps} random-action steps match, max |Δ| = {worst:.1e} ({resets} resets)"
    );
}

/// `Policy::act` drives the env; its internal observation must be the env's every step.
fn closed_loop(env: &mut PoseTrackingEnv, policy: &mut Policy, steps: usize, label: &str) {
    // A new episode on both sides: previous action 0.
    env.reset_all();
    policy.reset();
    let mut state = policy.new_state();
    let (mut resets, mut clipped, mut worst) = (0, 0, 0f32);
    for step in 0..steps {
        fill_state(env.sim(0).state(), &env.target(0), &mut state);
        let targets = policy.try_act(&state).unwrap().to_vec();
        worst = worst.max(assert_close(
            policy.last_observation(),
            &env.observations()[..policy.obs_dim()],
            &format!("{label} closed loop step {step}"),
        ));
        let raw = policy.last_output().to_vec();
        for i in 0..raw.len() {
            let a = (raw[i] as f64).clamp(-policy.action_clip(), policy.action_clip());
            clipped += (a != raw[i] as f64) as usize;
            assert_eq!(policy.last_action()[i], a);
            let want = policy.action_scale()[i] * a + policy.default_joint_positions()[i];
            assert_eq!(targets[i], want);
        }
        let out = env.step(&raw);
        if out.terminated[0] != 0 || out.truncated[0] != 0 {
            policy.reset();
            resets += 1;
        }
    }
    assert!(
        clipped > 0,
        "the test policy should exceed the clip sometimes"
    );
    assert_eq!(policy.stats().sanitized_observations, 0);
    eprintln!(
        "{label}: {steps} closed-loop steps match, max |Δ| = {worst:.1e} ({resets} resets, {clipped} clipped outputs)"
    );
}

#[test]
fn observation_matches_training_index_by_index() {
    let f = fixture();
    for (jv, near, dim, label) in [
        (false, None, 54, "default layout"),
        (true, None, 72, "with joint_vel"),
        (false, Some(0.02), 63, "with keypoint_error_near"),
    ] {
        let (mut env, mut policy) =
            env_and_policy(&f, task_config(jv, near), label.replace(' ', "-").as_str());
        assert_eq!(policy.obs_dim(), dim);
        random_actions(&mut env, &policy, 60, label);
        closed_loop(&mut env, &mut policy, 120, label);
    }
}

/// A target-velocity bundle with a faster arm (one bound per joint in the manifest): the
/// runtime's targets must integrate the outputs exactly as the env's do (clipped to ±1, within
/// the joint limits), and its observation (whose `prev_actions` is the applied target) must
/// stay the env's index by index.
#[test]
fn target_velocity_actions_match_training() {
    let f = fixture();
    let config = TaskConfig {
        action_mode: ActionMode::TargetVelocity {
            max_rate: 1.8,
            group_max_rate: [("arm".to_string(), 3.5)].into(),
        },
        ..task_config(false, None)
    };
    let (mut env, mut policy) = env_and_policy(&f, config, "target-velocity");
    env.reset_all();
    policy.reset();
    let mut state = policy.new_state();
    let (mut saturated, mut resets) = (0, 0);
    for step in 0..120 {
        fill_state(env.sim(0).state(), &env.target(0), &mut state);
        let targets = policy.try_act(&state).unwrap().to_vec();
        assert_close(
            policy.last_observation(),
            &env.observations()[..policy.obs_dim()],
            &format!("target-velocity step {step}"),
        );
        let raw = policy.last_output().to_vec();
        saturated += raw.iter().filter(|r| r.abs() > 1.0).count();
        let out = env.step(&raw);
        let ended = out.terminated[0] != 0 || out.truncated[0] != 0;
        if ended {
            policy.reset();
            resets += 1;
        } else {
            for (j, (&a, &b)) in targets.iter().zip(env.joint_targets(0)).enumerate() {
                assert!(
                    (a - b).abs() < 1e-12,
                    "step {step} joint {j}: {a} vs env {b}"
                );
            }
        }
    }
    assert!(
        saturated > 0,
        "the random policy should exceed ±1 sometimes"
    );
    eprintln!("target-velocity: 120 closed-loop steps match ({saturated} saturated outputs, {resets} resets)");
}
