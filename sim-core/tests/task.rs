//! The pose-tracking task end to end: observation layout, the command sampler, episode
//! bookkeeping, and a scripted IK controller that must track a reachable command.

use std::path::Path;
use std::sync::Arc;

use nalgebra::Isometry3;
use rand::SeedableRng;
use sim_core::env::{BankConfig, InitialStateBank};
use sim_core::physics::PhysicsConfig;
use sim_core::robot::Robot;
use sim_core::task::commands::sample_command;
use sim_core::task::config::{CommandConfig, RandomizationConfig};
use sim_core::task::ik::{self, IkConfig};
use sim_core::task::keypoints::pose_error;
use sim_core::task::workspace::CollisionChecker;
use sim_core::task::{EpisodeEnd, ObsGroup, PoseTrackingEnv, TaskConfig, Workspace};
use sim_core::terrain::{Terrain, TerrainConfig, TerrainKind};

fn alma() -> Arc<Robot> {
    Arc::new(
        Robot::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/robots/alma/robot.toml"
        )))
        .unwrap(),
    )
}

fn small_workspace_config() -> CommandConfig {
    CommandConfig {
        workspace_samples: 1000,
        workspace_max_tries: 300_000,
        ..Default::default()
    }
}

fn quiet_task() -> TaskConfig {
    let mut c = TaskConfig {
        randomization: RandomizationConfig::none(),
        commands: small_workspace_config(),
        ..Default::default()
    };
    c.observations.noise = false;
    c.curriculum.enabled = false;
    c
}

fn make_env(kinds: &[TerrainKind], config: TaskConfig, n: usize) -> PoseTrackingEnv {
    make_env_levels(kinds, config, n, 1)
}

fn make_env_levels(
    kinds: &[TerrainKind],
    config: TaskConfig,
    n: usize,
    levels: usize,
) -> PoseTrackingEnv {
    let robot = alma();
    let terrain =
        Arc::new(Terrain::generate(&TerrainConfig::one_column_per_kind(kinds, levels)).unwrap());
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
    let ws = Arc::new(Workspace::sample(&robot, &config.commands));
    PoseTrackingEnv::new(robot, terrain, bank, ws, config, physics, n, 11).unwrap()
}

/// With the curriculum on, every robot's level moves after its episode; with it off robots
/// keep the levels they were spread over at the start.
#[test]
fn curriculum_off_keeps_the_random_start_levels() {
    let run = |enabled: bool| {
        let mut c = quiet_task();
        c.curriculum.enabled = enabled;
        c.curriculum.max_init_level = 3;
        // Everyone moves: up when a window closed (any error promotes), down when none did.
        c.curriculum.promote_position = 1e3;
        c.curriculum.promote_orientation_deg = 1e3;
        c.episode_length = 1.0;
        c.command_period = 1.0;
        c.tracking_window = 0.5;
        let mut env = make_env_levels(&[TerrainKind::Flat], c, 16, 4);
        let start = env.levels();
        let zeros = vec![0.0f32; 16 * env.action_dim()];
        for _ in 0..60 {
            env.step(&zeros);
        }
        (start, env.levels())
    };
    let (start, end) = run(false);
    let mut distinct = start.clone();
    distinct.sort();
    distinct.dedup();
    assert!(distinct.len() >= 2, "start levels {start:?} are not spread");
    assert_eq!(start, end, "without a curriculum no robot changes level");
    let (start, end) = run(true);
    let moved = start.iter().zip(&end).filter(|(a, b)| a != b).count();
    assert!(
        moved > 0,
        "the curriculum moved nobody: {start:?} -> {end:?}"
    );
}

#[test]
fn collision_checker_accepts_the_default_and_refuses_a_folded_arm() {
    let robot = alma();
    let checker = CollisionChecker::new(&robot);
    let q = robot.default_positions();
    assert!(!checker.collides(&robot.model.forward_kinematics(&robot.to_model_order(&q))));
    // Any arm configuration that puts the end effector inside the trunk must collide.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let arm = robot.group("arm");
    let mut found = 0;
    for _ in 0..20000 {
        let mut q = q.clone();
        for j in arm.clone() {
            q[j] = rand::Rng::random_range(&mut rng, -1.8..1.8);
        }
        let ee = ik::ee_in_base(&robot, &q).translation.vector;
        if ee.x.abs() < 0.35 && ee.y.abs() < 0.06 && ee.z > -0.1 && ee.z < 0.12 {
            found += 1;
            assert!(
                checker.collides(&robot.model.forward_kinematics(&robot.to_model_order(&q))),
                "arm through the trunk at {q:?}"
            );
        }
    }
    assert!(
        found > 0,
        "the search should find arm poses through the trunk"
    );
}

#[test]
fn workspace_bins_are_balanced_and_cached() {
    let robot = alma();
    let c = small_workspace_config();
    let ws = Workspace::sample(&robot, &c);
    assert_eq!(ws.bins.len(), 5);
    for b in &ws.bins {
        assert_eq!(b.len(), 200, "each bin holds samples/bins poses");
    }
    // Raw occupancy falls off towards the outer cylinder (the paper: 51/21/13/6/2 %).
    assert!(ws.raw_fraction[0] > ws.raw_fraction[4]);
    // Every pose sits in the bin its radius names. (Freedom from self-collision is checked on
    // the checker itself in `collision_checker_accepts_the_default_and_refuses_a_folded_arm`;
    // the workspace keeps no joint angles to re-check here.)
    for (i, b) in ws.bins.iter().enumerate() {
        for p in b {
            let r = p.translation.vector.xy().norm() / ws.max_radius * 5.0;
            assert!(r >= i as f64 - 1e-9 && (r < (i + 1) as f64 + 1e-9 || i == 4));
        }
    }
    let dir = std::env::temp_dir().join(format!("wbc-ws-{}", std::process::id()));
    let a = Workspace::load_or_sample(&robot, &c, Some(&dir));
    let path = Workspace::cache_path(&robot, &c, &dir);
    assert!(path.exists());
    let b = Workspace::load_or_sample(&robot, &c, Some(&dir));
    assert_eq!(a, b, "the cached workspace reads back identical");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn commands_stay_above_the_terrain() {
    let robot = alma();
    let c = small_workspace_config();
    let ws = Workspace::sample(&robot, &c);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let base = Isometry3::translation(0.0, 0.0, 0.55);
    // A ground 0.6 m high under x > 0: commands there must come out above 0.68 m.
    let ground = |x: f64, _y: f64| if x > 0.0 { 0.6 } else { 0.0 };
    for _ in 0..500 {
        let (t, _) = sample_command(&ws, &c, &base, ground, &mut rng);
        let p = t.translation.vector;
        assert!(
            p.z >= ground(p.x, p.y) + 0.08 - 1e-12,
            "command at {p:?} is below terrain + 0.08"
        );
    }
}

#[test]
fn observation_layout_matches_the_documented_order() {
    let env = make_env(&[TerrainKind::Flat], quiet_task(), 1);
    let l = &env.shared.policy_layout;
    assert_eq!(l.dim(), 54);
    let expected = [
        (ObsGroup::ProjectedGravity, 0),
        (ObsGroup::BaseLinVel, 3),
        (ObsGroup::BaseAngVel, 6),
        (ObsGroup::JointPos, 9),
        (ObsGroup::PrevActions, 27),
        (ObsGroup::KeypointError, 45),
    ];
    for (g, at) in expected {
        assert_eq!(l.offset(g), Some(at), "{g:?}");
    }
    assert_eq!(
        l.offset(ObsGroup::JointVel),
        None,
        "joint velocities are off by default"
    );
    // Values index by index against the state.
    let o = env.observations();
    let s = env.sim(0).state();
    for i in 0..3 {
        assert!((o[i] as f64 - s.projected_gravity[i]).abs() < 1e-6);
        assert!((o[3 + i] as f64 - s.base_lin_vel[i]).abs() < 1e-6);
    }
    let q0 = env.shared.robot.default_positions();
    for j in 0..18 {
        assert!((o[9 + j] as f64 - (s.q[j] - q0[j])).abs() < 1e-6);
        assert_eq!(o[27 + j], 0.0, "no previous action after a reset");
    }
    let kp = sim_core::task::keypoints::keypoints(&s.ee_pose, 0.3);
    let tk = sim_core::task::keypoints::keypoints(&env.target(0), 0.3);
    let d = s.base_rot.inverse() * (kp[1] - tk[1]);
    for i in 0..3 {
        assert!((o[45 + 3 + i] as f64 - d[i]).abs() < 1e-5);
    }
    let mut ablation = quiet_task();
    ablation.observations.joint_velocities = true;
    ablation.observations.privileged_critic = true;
    let env = make_env(&[TerrainKind::Flat], ablation, 1);
    assert_eq!(env.obs_dim(), 72);
    assert_eq!(env.critic_obs_dim(), 72 + 1 + 4 + 1);
}

/// The near channel: the raw keypoint error's vectors `d` as `d / (|d| + scale)`, after it.
#[test]
fn near_keypoint_error_magnifies_small_errors_after_the_raw_ones() {
    let mut config = quiet_task();
    config.observations.near_keypoint_error = Some(0.02);
    let env = make_env(&[TerrainKind::Flat], config.clone(), 1);
    let l = &env.shared.policy_layout;
    assert_eq!(l.dim(), 63);
    assert_eq!(l.offset(ObsGroup::KeypointErrorNear), Some(54));
    let o = env.observations();
    let mut worst = 0f64;
    for k in 0..3 {
        let d: Vec<f64> = (0..3).map(|i| o[45 + 3 * k + i] as f64).collect();
        let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            len > 0.0,
            "the reset command should not sit on the end effector"
        );
        for i in 0..3 {
            let want = d[i] / (len + 0.02);
            worst = worst.max((o[54 + 3 * k + i] as f64 - want).abs());
        }
    }
    assert!(worst < 1e-6, "near channel off by {worst}");
    // A 1 cm miss reads a third of a unit vector, a 1 m miss nearly one.
    let mut v = [0.01f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0];
    sim_core::task::observation::keypoint_error_near(0.02, &mut v);
    assert!((v[0] - 1.0 / 3.0).abs() < 1e-6 && v[3..6] == [0.0; 3]);
    assert!((v[7] + 1.0 / 1.02).abs() < 1e-6);
    config.observations.near_keypoint_error = Some(0.0);
    let err = config.validate().unwrap_err();
    assert!(err.contains("near_keypoint_error"), "{err}");
}

#[test]
fn episodes_time_out_as_truncations_after_twelve_seconds() {
    let mut env = make_env(&[TerrainKind::Flat], quiet_task(), 2);
    let zeros = vec![0.0f32; 2 * 18];
    // Two episodes per env, drained once at the end: an episode that ends between drains is
    // kept, not overwritten by the next (an evaluation drains only when it is done).
    for step in 1..=1200 {
        let out = env.step(&zeros);
        assert!(out.rewards.iter().all(|r| r.is_finite()));
        assert!(out.obs.iter().all(|v| v.is_finite()));
        if step % 600 != 0 {
            assert_eq!(
                out.truncated,
                &[0, 0],
                "no time-out before 12 s (step {step})"
            );
        } else {
            assert_eq!(out.truncated, &[1, 1]);
            assert_eq!(out.terminated, &[0, 0]);
        }
    }
    let ends = env.drain_finished();
    assert_eq!(ends.len(), 4);
    assert!(env.drain_finished().is_empty(), "a drain empties the list");
    for e in &ends {
        assert_eq!(e.end, EpisodeEnd::TimeOut);
        assert_eq!(e.steps, 600);
        assert_eq!(e.command_errors.len(), 3, "three commands per episode");
    }
}

#[test]
fn nan_actions_are_neutralised_and_counted() {
    let mut env = make_env(&[TerrainKind::Flat], quiet_task(), 1);
    let mut a = vec![0.0f32; 18];
    a[4] = f32::NAN;
    let out = env.step(&a);
    assert!(out.obs.iter().all(|v| v.is_finite()));
    assert_eq!(env.bad_actions, 1);
}

/// Closed-loop IK on the arm with the legs at their default targets: the tracking reward must
/// be near its maximum and the error below 1 cm / 1° by the end of the window; zero actions
/// must not track.
#[test]
fn scripted_ik_tracks_a_reachable_command() {
    let c = quiet_task();
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 1);
    let robot = env.shared.robot.clone();
    let q0 = robot.default_positions();
    let arm = robot.group("arm");
    // A command the arm reaches from the stance: the end effector at moderately moved arm joints.
    let mut q_cmd = env.sim(0).state().q.clone();
    for (k, j) in arm.clone().enumerate() {
        q_cmd[j] += [0.5, 0.3, -0.4, 0.3, 0.4, 0.5][k];
    }
    let s = env.sim(0).state();
    let base0 = s.base_pose();
    let target = base0 * ik::ee_in_base(&robot, &q_cmd);
    env.set_target(0, target);

    let mut offset = [0.0; 18];
    let mut q_ik = env.sim(0).state().q.clone();
    let mut q_ref: Option<Vec<f64>> = None;
    let (mut err_pos, mut err_rot, mut n) = (0.0, 0.0, 0);
    let mut tracking = 0.0f32;
    for step in 1..=200 {
        let s = env.sim(0).state().clone();
        let base = s.base_pose();
        // Each solve starts from the first solution, so the redundant shoulder/forearm rotation
        // cannot drift along the null space from step to step.
        if let Some(r) = &q_ref {
            q_ik.copy_from_slice(r);
        }
        q_ik[..12].copy_from_slice(&s.q[..12]);
        ik::solve(
            &robot,
            &(base.inverse() * target),
            &mut q_ik,
            &IkConfig::default(),
        );
        q_ref.get_or_insert_with(|| q_ik.clone());
        let mut action = vec![0.0f32; 18];
        for j in arm.clone() {
            // Integral action removes the PD's steady-state sag under gravity; only near the
            // solution, so the first large move does not wind it up.
            let e = q_ik[j] - s.q[j];
            if e.abs() < 0.05 {
                offset[j] = (offset[j] + 0.1 * e).clamp(-0.2, 0.2);
            }
            action[j] = ((q_ik[j] + offset[j] - q0[j]) / c.action_scale) as f32;
        }
        let r = env.step(&action).rewards[0];
        if step > 150 {
            let (p, o) = pose_error(&env.sim(0).state().ee_pose, &target);
            err_pos += p;
            err_rot += o;
            n += 1;
            tracking += r;
        }
    }
    let (p, o) = (err_pos / n as f64, (err_rot / n as f64).to_degrees());
    assert!(
        p < 0.01 && o < 1.0,
        "IK tracking error {:.2} cm / {:.2}°",
        p * 100.0,
        o
    );
    // The tracking term's maximum per step is 13 · 3 / T_r · dt = 0.39; the penalties are small.
    let mean = tracking / n as f32;
    assert!(
        mean > 0.3,
        "mean reward {mean} should be near the tracking maximum 0.39"
    );

    let mut env = make_env(&[TerrainKind::Flat], c, 1);
    env.set_target(0, target);
    let mut e = 0.0;
    for step in 1..=200 {
        env.step(&[0.0; 18]);
        if step > 150 {
            e += pose_error(&env.sim(0).state().ee_pose, &target).0;
        }
    }
    assert!(
        e / 50.0 > 0.05,
        "zero actions should not track ({:.3} m)",
        e / 50.0
    );
}

#[test]
fn evaluation_scores_every_command_and_ik_beats_standing_still() {
    use sim_core::eval::{self, ArmIk, ZeroAction};
    let c = quiet_task();
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 4);
    let commands = eval::command_set(&env.shared.workspace, &c.commands, 8, 42);
    assert_eq!(
        commands,
        eval::command_set(&env.shared.workspace, &c.commands, 8, 42),
        "seeded"
    );
    let mut ik = ArmIk::new(4);
    let r_ik = eval::run(&mut env, &mut ik, &commands, |_, _| {});
    assert_eq!(
        r_ik.len(),
        8,
        "{:?}",
        r_ik.iter().map(|r| (r.id, r.errors())).collect::<Vec<_>>()
    );
    assert_eq!(
        r_ik.iter().map(|r| r.id.unwrap()).collect::<Vec<_>>(),
        (0..8).collect::<Vec<_>>()
    );
    let mut env = make_env(&[TerrainKind::Flat], c, 4);
    let r_zero = eval::run(&mut env, &mut ZeroAction, &commands, |_, _| {});
    let (a, b) = (eval::summarize(&r_ik), eval::summarize(&r_zero));
    assert!(a.pos_mean_cm < b.pos_mean_cm, "IK {a:?} vs zero {b:?}");
}

/// The whole-body solve reaches a pose the arm alone cannot (the stretched arm's pose carried
/// 6 cm further along the arm by a trunk motion, plus a tilt), the leg IK keeps the feet in
/// place under that trunk motion, and the rigid fit recovers the trunk pose from the feet.
#[test]
fn whole_body_ik_moves_the_trunk_where_the_arm_falls_short() {
    use sim_core::task::ik::WholeBodyIkConfig;
    let robot = alma();
    let q0 = robot.default_positions();
    let arm = robot.group("arm");
    let mut q_cmd = q0.clone();
    // Elbow straight: the arm at full reach.
    q_cmd[arm.clone()].copy_from_slice(&[0.3, -0.3, 0.0, 0.2, 0.3, -0.4]);
    let fk0 = robot.model.forward_kinematics(&robot.to_model_order(&q0));
    let shoulder = fk0[robot.model.joints[robot.joints[arm.start].model_joint].child]
        .translation
        .vector;
    let ee = ik::ee_in_base(&robot, &q_cmd);
    let along = (ee.translation.vector - shoulder).normalize() * 0.06;
    let moved = Isometry3::from_parts(
        nalgebra::Translation3::from(along),
        nalgebra::UnitQuaternion::from_euler_angles(0.05, 0.08, -0.1),
    );
    let target = moved * ee;
    let mut q_arm = q0.clone();
    let (arm_pos, _) = ik::solve(&robot, &target, &mut q_arm, &IkConfig::default());
    // Pure reach: wide trunk bounds, no balance term.
    let config = WholeBodyIkConfig {
        base_x: [-0.1, 0.1],
        base_y: [-0.1, 0.1],
        base_z: [-0.1, 0.05],
        base_tilt: 0.2,
        base_yaw: 0.25,
        com_weight: 0.0,
        ..Default::default()
    };
    let mut q = q0.clone();
    let delta = ik::solve_whole_body(&robot, &target, &mut q, &config);
    let (pos, ori) = pose_error(&(delta * ik::ee_in_base(&robot, &q)), &target);
    assert!(pos < 0.005 && ori < 0.01, "whole body {pos} m / {ori} rad");
    assert!(arm_pos > 0.03, "arm alone {arm_pos} m");
    // With the trunk held (all bounds zero) the solve is the arm's alone.
    let mut q_held = q0.clone();
    let held = ik::solve_whole_body(&robot, &target, &mut q_held, &WholeBodyIkConfig::arm_only());
    assert_eq!(held, Isometry3::identity());
    // Legs: the feet stay put in the world while the trunk moves by `delta`.
    let feet = ik::foot_frames(&robot);
    let stance = ik::feet_in_base(&robot, &feet, &q0);
    for (f, p) in feet.iter().zip(&stance) {
        let chain = ik::chain_to(&robot, f.body);
        assert_eq!(chain.len(), 3, "a leg has three actuated joints");
        let want = (delta.inverse() * nalgebra::Point3::from(*p)).coords;
        let left = ik::solve_foot(&robot, &chain, f, &want, &mut q);
        assert!(left < 1e-3, "foot on body {} misses by {left} m", f.body);
    }
    // The trunk pose that puts the default stance where the moved legs' feet are is `delta`⁻¹.
    let fit = ik::fit_rigid(&stance, &ik::feet_in_base(&robot, &feet, &q));
    let (p, o) = pose_error(&fit, &delta.inverse());
    assert!(p < 2e-3 && o < 5e-3, "rigid fit off by {p} m / {o} rad");
}

/// The balance term keeps the centre of mass near the support centre: reaching far to the
/// side with it on leaves the centre of mass closer to the stance than without it.
#[test]
fn whole_body_ik_balance_term_pulls_the_centre_of_mass_in() {
    use sim_core::task::ik::WholeBodyIkConfig;
    let robot = alma();
    let q0 = robot.default_positions();
    let mut q_cmd = q0.clone();
    q_cmd[robot.group("arm")].copy_from_slice(&[1.5, -0.3, 0.0, 0.2, 0.3, -0.4]);
    let target = Isometry3::translation(0.0, 0.05, -0.05) * ik::ee_in_base(&robot, &q_cmd);
    let stance = ik::feet_in_base(&robot, &ik::foot_frames(&robot), &q0);
    let centre = (stance.iter().sum::<nalgebra::Vector3<f64>>() / 4.0).xy();
    let com_off = |com_weight: f64| {
        let c = WholeBodyIkConfig {
            com_margin: 0.0,
            com_weight,
            ..Default::default()
        };
        let mut q = q0.clone();
        let d = ik::solve_whole_body(&robot, &target, &mut q, &c);
        ((d * nalgebra::Point3::from(ik::com_in_base(&robot, &q)))
            .coords
            .xy()
            - centre)
            .norm()
    };
    let (free, balanced) = (com_off(0.0), com_off(3.0));
    assert!(
        balanced < free - 0.003,
        "balanced {balanced} m vs free {free} m"
    );
}

/// Wraps a controller and records the fastest arm joint it has seen move.
struct PeakArmSpeed<C> {
    inner: C,
    peak: f64,
}

impl<C: sim_core::eval::Controller> sim_core::eval::Controller for PeakArmSpeed<C> {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let arm = env.shared.robot.group("arm");
        for i in 0..env.num_envs() {
            let qd = &env.sim(i).state().qd;
            self.peak = arm.clone().map(|j| qd[j].abs()).fold(self.peak, f64::max);
        }
        self.inner.act(env, actions);
    }
}

/// In closed loop on flat ground, the rate-limited arm IK moves the arm without the whip of the
/// arm IK baseline whose targets jump to each solution: its fastest arm joint moves an order of
/// magnitude slower than the baseline's (measured: 4.1 against 40 rad/s, the rate bound 1.8
/// plus the PD's overshoot and the wrist's jitter), and it fails no more commands. (With kd 2 on the legs
/// the baseline's whip threw the robot over: 82 of 256 commands failed against 33, docs/RESULTS.md.
/// Since session 12's kd 5 neither fails these 16.)
#[test]
fn rate_limited_arm_ik_moves_without_the_whip_of_arm_ik() {
    use sim_core::eval::{self, ArmIk, WholeBodyIk};
    use sim_core::task::ik::WholeBodyIkConfig;
    let c = quiet_task();
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 8);
    let commands = eval::command_set(&env.shared.workspace, &c.commands, 16, 7);
    let mut arm = PeakArmSpeed {
        inner: ArmIk::new(8),
        peak: 0.0,
    };
    let r_arm = eval::run(&mut env, &mut arm, &commands, |_, _| {});
    let mut env = make_env(&[TerrainKind::Flat], c, 8);
    let mut smooth = PeakArmSpeed {
        inner: WholeBodyIk::new(8, WholeBodyIkConfig::arm_only()),
        peak: 0.0,
    };
    let r_smooth = eval::run(&mut env, &mut smooth, &commands, |_, _| {});
    let (a, w) = (eval::summarize(&r_arm), eval::summarize(&r_smooth));
    assert_eq!(r_smooth.len(), 16);
    assert!(
        smooth.peak < 0.2 * arm.peak && w.failed <= a.failed,
        "rate-limited peak {} rad/s {w:?} vs arm IK peak {} rad/s {a:?}",
        smooth.peak,
        arm.peak
    );
}

/// Every queued command is recorded exactly once, scored or failed, even when an episode fails
/// on a command boundary. With a one-step command period every step is a boundary, so every
/// failure lands on one (an evaluation once lost the command drawn at such a step).
#[test]
fn queued_commands_are_each_recorded_once_when_episodes_fail_on_a_boundary() {
    let mut config = quiet_task();
    config.command_period = 0.02;
    config.tracking_window = 0.02;
    config.episode_length = 2.0;
    let n_envs = 2;
    let mut env = make_env(&[TerrainKind::Flat], config, n_envs);
    let per_env = 300;
    for i in 0..n_envs {
        let commands = (0..per_env).map(|k| (i * per_env + k, Isometry3::identity()));
        env.queue_commands(i, commands);
    }
    // Leg targets far off their stance: the robot collapses onto its knees or base.
    let mut actions = vec![0.0f32; n_envs * 18];
    for (j, a) in actions.iter_mut().enumerate() {
        if j % 18 < 12 {
            *a = if j % 3 == 2 { 8.0 } else { -8.0 };
        }
    }
    let mut records = Vec::new();
    let mut ends = Vec::new();
    for _ in 0..2000 {
        env.step(&actions);
        records.extend(env.drain_command_records());
        ends.extend(env.drain_finished());
        if (0..n_envs).all(|i| env.queued(i) == 0) {
            break;
        }
    }
    assert!(
        (0..n_envs).all(|i| env.queued(i) == 0),
        "queues not drained"
    );
    let failures = ends.iter().filter(|e| e.end != EpisodeEnd::TimeOut).count();
    assert!(
        failures > 0,
        "no episode failed: the test would prove nothing"
    );
    let mut counts = std::collections::HashMap::new();
    for r in &records {
        if let Some(id) = r.id {
            *counts.entry(id).or_insert(0usize) += 1;
        }
    }
    // The commands still running at the end are not recorded yet: one per env at most.
    let missing: Vec<usize> = (0..n_envs * per_env)
        .filter(|id| !counts.contains_key(id))
        .collect();
    assert!(
        missing.len() <= n_envs,
        "{} queued commands never recorded ({failures} failed episodes): {:?}",
        missing.len(),
        &missing[..missing.len().min(10)]
    );
    assert!(counts.values().all(|&c| c == 1), "a command recorded twice");
}

/// In target-velocity mode an action of 1 moves every target by max_rate · dt per step, up to
/// the joint limit, and `prev_actions` reports the applied target in position-action units.
#[test]
fn target_velocity_actions_integrate_within_the_joint_limits() {
    use sim_core::task::config::ActionMode;
    let c = TaskConfig {
        action_mode: ActionMode::target_velocity(1.8),
        ..quiet_task()
    };
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 1);
    let at = env
        .shared
        .policy_layout
        .offset(ObsGroup::PrevActions)
        .unwrap();
    let m = 1.8 * env.control_dt();
    let q0 = env.shared.robot.default_positions();
    // Joint 0 runs toward its lower limit, every other one is asked for 2 (clipped to 1) or 0.
    let lo = sim_core::task::ik::joint_limits(&env.shared.robot, 0).0;
    let steps_to_limit = ((q0[0] - lo) / m).ceil() as usize;
    let mut a = [0.0f32; 18];
    a[0] = -1.0;
    a[17] = 2.0;
    for k in 1..=steps_to_limit + 2 {
        let obs = env.step(&a).obs[at..at + 18].to_vec();
        let t = env.joint_targets(0);
        assert!(
            (t[0] - (q0[0] - k as f64 * m).max(lo)).abs() < 1e-9,
            "step {k}: {}",
            t[0]
        );
        assert!((t[17] - (q0[17] + k as f64 * m).min(ik_upper(&env, 17))).abs() < 1e-9);
        assert_eq!(t[5], q0[5]);
        for j in 0..18 {
            let want = (t[j] - q0[j]) / c.action_scale;
            assert!((obs[j] as f64 - want).abs() < 1e-5, "step {k} joint {j}");
        }
    }
    assert_eq!(env.joint_targets(0)[0], lo);
}

/// A group's own bound replaces `max_rate` for its joints only; a group the robot lacks is
/// refused, naming it.
#[test]
fn target_velocity_group_bounds_apply_to_their_joints() {
    use sim_core::task::config::ActionMode;
    let mode = |group: &str| ActionMode::TargetVelocity {
        max_rate: 1.8,
        group_max_rate: [(group.to_string(), 3.5)].into(),
    };
    let c = TaskConfig {
        action_mode: mode("arm"),
        ..quiet_task()
    };
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 1);
    let arm = env.shared.robot.group("arm");
    assert_eq!(arm, 12..18);
    let q0 = env.shared.robot.default_positions();
    let dt = env.control_dt();
    env.step(&[0.5f32; 18]);
    for (j, (&t, &q)) in env.joint_targets(0).iter().zip(&q0).enumerate() {
        let rate = if arm.contains(&j) { 3.5 } else { 1.8 };
        let want = (q + 0.5 * rate * dt).min(ik_upper(&env, j));
        assert!((t - want).abs() < 1e-12, "joint {j}: {t} vs {want}");
    }
    assert_eq!(
        env.max_rates().unwrap(),
        [[1.8; 12].as_slice(), &[3.5; 6]].concat()
    );
    // `PoseTrackingEnv::new` resolves the bounds with this and returns its error.
    let e = mode("tail").joint_max_rates(&env.shared.robot).unwrap_err();
    assert!(
        e.contains("group_max_rate.tail") && e.contains("arm"),
        "{e}"
    );
}

fn ik_upper(env: &PoseTrackingEnv, j: usize) -> f64 {
    sim_core::task::ik::joint_limits(&env.shared.robot, j).1
}

/// Position controllers steered by `TowardGoal` in a target-velocity env: the rate-limited arm
/// IK tracks as it does when it bounds its own targets in a position env.
#[test]
fn rate_limited_arm_ik_tracks_alike_in_a_target_velocity_env() {
    use sim_core::eval::{self, TowardGoal, WholeBodyIk};
    use sim_core::task::config::ActionMode;
    use sim_core::task::ik::WholeBodyIkConfig;
    let c = quiet_task();
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 8);
    let commands = eval::command_set(&env.shared.workspace, &c.commands, 16, 7);
    let mut ik = WholeBodyIk::new(8, WholeBodyIkConfig::arm_only());
    let own = eval::summarize(&eval::run(&mut env, &mut ik, &commands, |_, _| {}));
    let mut env = make_env(
        &[TerrainKind::Flat],
        TaskConfig {
            action_mode: ActionMode::target_velocity(1.8),
            ..c
        },
        8,
    );
    let mut ik = TowardGoal(WholeBodyIk::new(8, WholeBodyIkConfig::arm_only()));
    let steered = eval::summarize(&eval::run(&mut env, &mut ik, &commands, |_, _| {}));
    eprintln!("position env: {own:?}\ntarget-velocity env: {steered:?}");
    assert!(
        steered.failed == own.failed
            && (steered.pos_mean_cm - own.pos_mean_cm).abs() < 0.5
            && (steered.ori_mean_deg - own.ori_mean_deg).abs() < 0.5,
        "target-velocity {steered:?} vs position {own:?}"
    );
}

/// The resolved-rate arm controller writes target velocities in a target-velocity env and
/// integrated targets in a position env, the same motion either way; and, with no goal solved,
/// it tracks the 16 commands no worse than the rate-limited arm IK, which steers toward a goal
/// re-solved each step (measured: 15.0 cm / 11.4° mean, 7.0 cm / 8.0° median, against 22.3 cm /
/// 21.3° and 23.7 cm / 19.5°).
#[test]
fn arm_rate_tracks_alike_in_both_action_modes() {
    use sim_core::eval::{self, ArmRate, ArmRateConfig, WholeBodyIk};
    use sim_core::task::config::ActionMode;
    use sim_core::task::ik::WholeBodyIkConfig;
    let c = quiet_task();
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 8);
    let commands = eval::command_set(&env.shared.workspace, &c.commands, 16, 7);
    let mut ik = WholeBodyIk::new(8, WholeBodyIkConfig::arm_only());
    let ik = eval::summarize(&eval::run(&mut env, &mut ik, &commands, |_, _| {}));
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 8);
    let mut rate = ArmRate::new(8, ArmRateConfig::default());
    let own = eval::summarize(&eval::run(&mut env, &mut rate, &commands, |_, _| {}));
    let mut env = make_env(
        &[TerrainKind::Flat],
        TaskConfig {
            action_mode: ActionMode::target_velocity(1.8),
            ..c
        },
        8,
    );
    let steered = eval::summarize(&eval::run(&mut env, &mut rate, &commands, |_, _| {}));
    eprintln!("rate-limited arm IK: {ik:?}\narm rate, position env: {own:?}\narm rate, target-velocity env: {steered:?}");
    assert!(
        steered.failed == own.failed
            && (steered.pos_mean_cm - own.pos_mean_cm).abs() < 0.5
            && (steered.ori_mean_deg - own.ori_mean_deg).abs() < 0.5,
        "target-velocity {steered:?} vs position {own:?}"
    );
    assert!(
        own.failed <= ik.failed
            && own.pos_mean_cm < ik.pos_mean_cm + 1.0
            && own.ori_mean_deg < ik.ori_mean_deg + 1.0,
        "arm rate {own:?} vs rate-limited arm IK {ik:?}"
    );
}

/// Relabelling for imitation: the keypoint-error part written for the env's own command is the
/// env's own observation, the resolved-rate expert's label for a drawn command is the action it
/// takes once that command is the env's, and a relabelled row's near channel is the drawn
/// command's (session 19: it was left as the env's own command's).
#[test]
fn arm_rate_relabels_consistently_with_the_env() {
    relabel_consistently(None);
    relabel_consistently(Some(0.02));
}

fn relabel_consistently(near: Option<f64>) {
    use rand::SeedableRng;
    use sim_core::eval::{ArmRate, ArmRateConfig, Controller, Relabel};
    use sim_core::task::config::ActionMode;
    let mut c = quiet_task();
    c.action_mode = ActionMode::target_velocity(1.8);
    c.observations.near_keypoint_error = near;
    let mut env = make_env(&[TerrainKind::Flat], c, 4);
    let layout = env.policy_layout().clone();
    let raw_at = layout.offset(ObsGroup::KeypointError).unwrap();
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let mut expert = ArmRate::new(4, ArmRateConfig::default());
    let mut actions = vec![0f32; 4 * ad];
    for _ in 0..20 {
        expert.act(&env, &mut actions);
        env.step(&actions);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for i in 0..4 {
        let own = env.observations()[i * od..(i + 1) * od].to_vec();
        let mut row = own.clone();
        env.observe_other_target(i, &env.target(i), &mut row);
        assert_eq!(row, own, "env {i}: own command rewritten differently");
        let mut label = vec![0f32; ad];
        let target = expert
            .relabel(&env, i, &mut rng, &mut row, &mut label)
            .expect("relabelled");
        assert_ne!(row, own);
        if let Some(scale) = near {
            let at = layout.offset(ObsGroup::KeypointErrorNear).unwrap();
            let mut want = row[raw_at..raw_at + 9].to_vec();
            sim_core::task::observation::keypoint_error_near(scale, &mut want);
            assert_eq!(
                row[at..at + 9],
                want[..],
                "env {i}: near channel not the drawn command's"
            );
        }
        env.set_target(i, target);
        expert.act(&env, &mut actions);
        let max_diff = label
            .iter()
            .zip(&actions[i * ad..(i + 1) * ad])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            max_diff < 1e-6,
            "env {i}: label vs action differ by {max_diff}"
        );
        assert!(
            label.iter().any(|v| v.abs() > 1e-3),
            "env {i}: label all zero"
        );
    }
}

/// `ArmRateConfig::trust_within`: the expert is trusted on a command its arm IK goal meets
/// (here the end effector's own pose) and not on one 3 m away; without the bound, on both.
#[test]
fn arm_rate_trusts_only_commands_its_arm_reaches() {
    use sim_core::eval::{ArmRate, ArmRateConfig, Controller, Relabel};
    let mut env = make_env(&[TerrainKind::Flat], quiet_task(), 2);
    let ad = env.action_dim();
    let here = env.sim(0).state().ee_pose;
    env.set_target(0, here);
    let mut far = env.sim(1).state().ee_pose;
    far.translation.vector.x += 3.0;
    env.set_target(1, far);
    let mut actions = vec![0f32; 2 * ad];
    let bounded = ArmRateConfig {
        trust_within: Some((0.02, 0.2)),
        ..ArmRateConfig::default()
    };
    let mut expert = ArmRate::new(2, bounded);
    expert.act(&env, &mut actions);
    assert!(
        expert.trusted(0),
        "the end effector's own pose is out of reach"
    );
    assert!(!expert.trusted(1), "a command 3 m away is trusted");
    let mut open = ArmRate::new(2, ArmRateConfig::default());
    open.act(&env, &mut actions);
    assert!(open.trusted(0) && open.trusted(1));
}

/// With `trust_within` the near relabels obey the same rule as the env's own command: a
/// command drawn around the end effector comes back only if the arm's IK goal meets it within
/// the bound; without the bound every near draw is labelled.
#[test]
fn arm_rate_relabels_near_commands_only_within_its_reach() {
    use sim_core::eval::{ArmRate, ArmRateConfig, Controller, Relabel};
    let env = make_env(&[TerrainKind::Flat], quiet_task(), 1);
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let bound = (0.02, 0.2);
    let near_only = |trust_within| ArmRateConfig {
        far_relabels: 0.0,
        trust_within,
        ..ArmRateConfig::default()
    };
    let mut actions = vec![0f32; ad];
    let mut bounded = ArmRate::new(1, near_only(Some(bound)));
    let mut open = ArmRate::new(1, near_only(None));
    bounded.act(&env, &mut actions);
    open.act(&env, &mut actions);
    let robot = env.shared.robot.clone();
    let arm_start = robot.group("arm").start;
    let s = env.sim(0).state().clone();
    let base = s.base_pose();
    let obs = env.observations()[..od].to_vec();
    let (mut row, mut label) = (obs.clone(), vec![0f32; ad]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let draws = 60;
    let mut kept = 0;
    for _ in 0..draws {
        row.copy_from_slice(&obs);
        let Some(target) = bounded.relabel(&env, 0, &mut rng, &mut row, &mut label) else {
            continue;
        };
        kept += 1;
        let mut goal = robot.default_positions();
        goal[..arm_start].copy_from_slice(&s.q[..arm_start]);
        let (pos, rot) = ik::solve(
            &robot,
            &(base.inverse() * target),
            &mut goal,
            &Default::default(),
        );
        assert!(
            pos <= bound.0 && rot <= bound.1,
            "a near relabel its arm misses by {pos:.3} m / {rot:.3} rad was kept"
        );
    }
    assert!(kept > 0, "no near relabel within reach in {draws} draws");
    assert!(
        kept < draws,
        "every near relabel kept: the bound was not applied"
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..draws {
        row.copy_from_slice(&obs);
        assert!(
            open.relabel(&env, 0, &mut rng, &mut row, &mut label)
                .is_some(),
            "a near relabel without a bound was refused"
        );
    }
}

/// Each record carries where its command lay when it was drawn. Standing still (zero action,
/// no noise or pushes), the window's error is that starting distance and angle, and the
/// queued offsets (heading frame) come back as the target's radius from the trunk and, on flat
/// ground, as height differences.
#[test]
fn command_records_carry_the_geometry_they_were_drawn_with() {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use sim_core::eval::{self, ZeroAction};
    let mut env = make_env(&[TerrainKind::Flat], quiet_task(), 2);
    let turned = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1.0);
    let commands = [
        Isometry3::from_parts(Translation3::new(0.9, 0.0, 0.3), turned),
        Isometry3::from_parts(
            Translation3::new(0.0, 0.5, -0.1),
            UnitQuaternion::identity(),
        ),
        Isometry3::from_parts(Translation3::new(-0.6, 0.8, 0.0), turned),
        Isometry3::from_parts(Translation3::new(0.3, 0.0, 0.3), UnitQuaternion::identity()),
    ];
    let mut records = eval::run(&mut env, &mut ZeroAction, &commands, |_, _| {});
    records.sort_by_key(|r| r.id);
    assert_eq!(records.len(), 4);
    let radius = [0.9, 0.5, 1.0, 0.3];
    for (r, want) in records.iter().zip(radius) {
        let (pos, ori) = r.errors().expect("standing still, no command fails");
        let g = r.start;
        assert!((g.radius - want).abs() < 0.03, "radius {g:?}, want {want}");
        assert!(
            (pos - g.reach).abs() < 0.02,
            "window error {pos} vs reach {g:?}"
        );
        assert!(
            (ori - g.turn.to_degrees()).abs() < 3.0,
            "window error {ori}° vs turn {g:?}"
        );
    }
    // Commands 0 and 3 both sit 0.3 m above the trunk; 1 is 0.4 m below them.
    let h: Vec<f64> = records.iter().map(|r| r.start.height).collect();
    assert!(
        (h[0] - h[3]).abs() < 0.03 && (h[0] - h[1] - 0.4).abs() < 0.03,
        "{h:?}"
    );
}

/// The error over command time starts at each command's reach (the pose it was drawn at), is
/// counted for every command at every step while none fails, and averages over the tracking
/// window to what the command records score; an arm that tracks brings it down.
#[test]
fn evaluation_course_starts_at_the_reach_and_agrees_with_the_window() {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use sim_core::eval::{self, ArmIk, ZeroAction};
    let task = quiet_task();
    let turned = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.6);
    let commands = [
        Isometry3::from_parts(Translation3::new(0.6, 0.0, 0.3), turned),
        Isometry3::from_parts(Translation3::new(0.4, 0.3, 0.1), UnitQuaternion::identity()),
        Isometry3::from_parts(Translation3::new(0.5, -0.3, 0.2), turned),
        Isometry3::from_parts(Translation3::new(0.3, 0.0, 0.4), UnitQuaternion::identity()),
    ];
    let mut env = make_env(&[TerrainKind::Flat], task.clone(), 2);
    let zero = eval::run_traced(&mut env, &mut ZeroAction, &commands, |_, _| {});
    let period = (task.command_period / env.control_dt()).round() as usize;
    let points = zero.course.points();
    assert_eq!(points.len(), period, "every step of the command is seen");
    assert!(points.iter().all(|p| p.commands == 4), "{:?}", points[0]);
    let reach = zero.records.iter().map(|r| r.start.reach).sum::<f64>() / 4.0;
    assert!(
        (points[0].pos_mean_cm - 100.0 * reach).abs() < 1e-6,
        "start {:?} vs mean reach {reach}",
        points[0]
    );
    let from = ((task.command_period - task.tracking_window) / env.control_dt()).round() as usize;
    let window = &points[from + 1..];
    let course_mean = window.iter().map(|p| p.pos_mean_cm).sum::<f64>() / window.len() as f64;
    let record_mean = zero
        .records
        .iter()
        .map(|r| r.errors().unwrap().0)
        .sum::<f64>()
        / 4.0;
    assert!(
        (course_mean - 100.0 * record_mean).abs() < 0.5,
        "window: course {course_mean} cm vs records {} cm",
        100.0 * record_mean
    );
    let mut env = make_env(&[TerrainKind::Flat], task, 2);
    let ik = eval::run_traced(&mut env, &mut ArmIk::new(2), &commands, |_, _| {});
    let (first, last) = (
        ik.course.at(0.0).unwrap(),
        ik.course.at(f64::INFINITY).unwrap(),
    );
    assert!(
        last.pos_mean_cm < 0.3 * first.pos_mean_cm,
        "IK: {first:?} -> {last:?}"
    );
}

/// `ArmCorrection` is the resolved-rate law near the command only: nothing on the legs,
/// nothing beyond its radius, and run alone from 6 cm off it brings the end effector in; it
/// refuses a position env, where an action is not a speed.
#[test]
fn arm_correction_acts_only_near_the_command_and_closes_in() {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use sim_core::eval::{ArmCorrection, ArmCorrectionConfig, Controller, Relabel};
    use sim_core::task::config::ActionMode;
    let position = make_env(&[TerrainKind::Flat], quiet_task(), 1);
    let err = ArmCorrection::new(&position, ArmCorrectionConfig::default())
        .err()
        .expect("a position env");
    assert!(err.contains("target-velocity"), "{err}");

    let c = TaskConfig {
        action_mode: ActionMode::target_velocity(1.8),
        ..quiet_task()
    };
    let mut env = make_env(&[TerrainKind::Flat], c, 2);
    let ad = env.action_dim();
    let arm = env.shared.robot.group("arm");
    let config = ArmCorrectionConfig::default();
    assert!(ArmCorrection::new(
        &env,
        ArmCorrectionConfig {
            radius: 0.0,
            ..config.clone()
        }
    )
    .is_err());
    let mut corr = ArmCorrection::new(&env, config.clone()).unwrap();
    assert!(corr.corrects());
    let offset = |env: &PoseTrackingEnv, i: usize, by: f64| {
        let ee = env.sim(i).state().ee_pose;
        Isometry3::from_parts(
            Translation3::from(ee.translation.vector + Vector3::new(0.0, by, 0.0)),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.1) * ee.rotation,
        )
    };
    let near = offset(&env, 0, 0.06);
    let far = offset(&env, 1, config.radius + 0.05);
    env.set_target(0, near);
    env.set_target(1, far);
    let mut actions = vec![1f32; 2 * ad];
    corr.act(&env, &mut actions);
    let (a0, a1) = actions.split_at(ad);
    assert!(a1.iter().all(|&v| v == 0.0), "beyond the radius: {a1:?}");
    assert!(
        (0..ad).filter(|j| !arm.contains(j)).all(|j| a0[j] == 0.0),
        "legs corrected: {a0:?}"
    );
    assert!(
        arm.clone().any(|j| a0[j].abs() > 0.01),
        "no arm correction: {a0:?}"
    );

    let start = sim_core::task::keypoints::pose_error(&env.sim(0).state().ee_pose, &near);
    for _ in 0..100 {
        corr.act(&env, &mut actions);
        env.step(&actions);
    }
    let end = sim_core::task::keypoints::pose_error(&env.sim(0).state().ee_pose, &near);
    assert!(
        end.0 < 0.5 * start.0 && end.1 < 0.5 * start.1,
        "{start:?} -> {end:?}"
    );
}

/// With the `trunk_plan` term on, each command gets a trunk pose from where the feet stand:
/// the trunk's own stance for a command the arm reaches, a trunk moved toward one it does not;
/// a robot that stands still is paid the term fully for the first and less for the second.
#[test]
fn plan_observations_show_the_trunk_and_arm_the_plan_asks_for() {
    use sim_core::task::commands::heading_frame;
    use sim_core::task::reach::Need;
    let mut config = quiet_task();
    config.observations.noise = false;
    config.observations.trunk_plan = true;
    config.observations.arm_plan = true;
    // The reward term stays off: the observations alone make the env plan.
    assert_eq!(config.rewards.trunk_plan.weight, 0.0);
    let mut env = make_env(&[TerrainKind::Flat], config.clone(), 2);
    let layout = env.policy_layout().clone();
    let (tp, ap) = (
        layout
            .offset(ObsGroup::TrunkPlan)
            .expect("trunk_plan group"),
        layout.offset(ObsGroup::ArmPlan).expect("arm_plan group"),
    );
    // Appended after the paper's groups, so `wbc widen` can add them to a trained policy.
    assert_eq!((ap, layout.dim()), (tp + 6, tp + 12));
    assert_eq!(layout.columns(ObsGroup::ArmPlan), Some(ap..ap + 6));
    let s = env.sim(0).state();
    let reachable = heading_frame(&s.base_pose()).inverse() * s.ee_pose;
    let far = sim_core::task::reach::past_the_arm(&env.shared.robot, 0.06);
    env.queue_commands(0, [(0, reachable)]);
    env.queue_commands(1, [(1, far)]);
    let actions = vec![0.0f32; 2 * 18];
    for _ in 0..200 {
        env.step(&actions);
        if env.command_id(0) == Some(0) && env.command_id(1) == Some(1) {
            break;
        }
    }
    assert_eq!(env.trunk_plan_need(0), Some(Need::Arm));
    assert_eq!(env.trunk_plan_need(1), Some(Need::Trunk));
    let od = env.obs_dim();
    let row = |i: usize| env.observations()[i * od..(i + 1) * od].to_vec();
    for i in 0..2 {
        let (obs, st) = (row(i), env.sim(i).state());
        // The trunk group is the plan seen from the trunk: its length is the pose error.
        let (pos, rot) = pose_error(&st.base_pose(), &env.trunk_plan(i).unwrap());
        let t = &obs[tp..tp + 6];
        let norm = |v: &[f32]| v.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
        assert!((norm(&t[..3]) - pos).abs() < 1e-4, "{t:?} {pos}");
        assert!((norm(&t[3..]) - rot).abs() < 1e-4, "{t:?} {rot}");
        // The arm group is the plan's arm joints minus the measured ones.
        let q = env.plan_joints(i).unwrap();
        for k in 0..6 {
            let j = 12 + k;
            assert!(
                (obs[ap + k] as f64 - (q[j] - st.q[j])).abs() < 1e-5,
                "env {i} joint {j}"
            );
        }
    }
    // Standing with its hand on the target, the robot is on its plan: both groups near zero.
    let near = row(0);
    assert!(
        near[tp..ap + 6].iter().all(|v| v.abs() < 0.1),
        "{:?}",
        &near[tp..]
    );
    // For the far target the trunk is asked to pitch forward, nose down (a positive rotation
    // about the trunk's y axis), and the arm to move.
    let far_row = row(1);
    assert!(far_row[tp + 4] > 0.05, "{:?}", &far_row[tp..tp + 6]);
    assert!(
        far_row[ap..ap + 6].iter().any(|v| v.abs() > 0.05),
        "{:?}",
        &far_row[ap..]
    );

    // Off (the default): neither group, and no plan.
    let mut off = config;
    off.observations.trunk_plan = false;
    off.observations.arm_plan = false;
    let env = make_env(&[TerrainKind::Flat], off, 1);
    assert!(env.policy_layout().offset(ObsGroup::TrunkPlan).is_none());
    assert_eq!(env.policy_layout().dim(), tp);
    assert!(env.trunk_plan(0).is_none() && env.plan_joints(0).is_none());
}

#[test]
fn trunk_plan_keeps_the_stance_for_a_reachable_command_and_moves_it_for_a_far_one() {
    use sim_core::task::commands::heading_frame;
    use sim_core::task::rewards::TERM_NAMES;
    let mut config = quiet_task();
    config.episode_length = 1.0;
    config.command_period = 1.0;
    config.tracking_window = 0.5;
    config.rewards.trunk_plan.weight = 4.0;
    config.rewards.trunk_plan.sigma = 0.1;
    let term = TERM_NAMES.iter().position(|n| *n == "trunk_plan").unwrap();
    let mut env = make_env(&[TerrainKind::Flat], config.clone(), 2);
    let s = env.sim(0).state();
    let base = s.base_pose();
    let reachable = heading_frame(&base).inverse() * s.ee_pose;
    // 6 cm past the arm stretched as far forward as it goes: past the arm, within the trunk.
    let far = sim_core::task::reach::past_the_arm(&env.shared.robot, 0.06);
    env.queue_commands(0, [(0, reachable)]);
    env.queue_commands(1, [(1, far)]);
    // The commands queued now start with the next episode.
    let actions = vec![0.0f32; 2 * 18];
    let mut ends = Vec::new();
    for _ in 0..200 {
        env.step(&actions);
        ends.extend(env.drain_finished());
        if env.command_id(0) == Some(0) && env.command_id(1) == Some(1) {
            break;
        }
    }
    assert_eq!((env.command_id(0), env.command_id(1)), (Some(0), Some(1)));
    let plan = |i: usize| env.trunk_plan(i).expect("the term is on");
    let trunk = |i: usize| {
        let s = env.sim(i).state();
        s.base_pose()
    };
    let (near_pos, near_rot) = pose_error(&trunk(0), &plan(0));
    assert!(near_pos < 0.05 && near_rot < 0.1, "{near_pos} {near_rot}");
    use sim_core::task::reach::Need;
    assert_eq!(env.trunk_plan_need(0), Some(Need::Arm));
    assert_eq!(env.trunk_plan_need(1), Some(Need::Trunk));
    let (far_pos, far_rot) = pose_error(&trunk(1), &plan(1));
    assert!(
        far_pos + far_rot > 0.1,
        "the trunk should move for the far target: {far_pos} m, {far_rot} rad"
    );
    // Toward the target: the plan leans the trunk forward, nose down.
    let leaned = heading_frame(&trunk(1)).inverse() * plan(1);
    let nose = leaned.rotation * nalgebra::Vector3::x();
    assert!(nose.z < -0.1, "{leaned:?}");
    ends.clear();
    for _ in 0..60 {
        env.step(&actions);
        ends.extend(env.drain_finished());
        if ends.len() >= 2 {
            break;
        }
    }
    // Both episodes started together and time out together, in env order.
    assert_eq!(ends.len(), 2);
    assert!(ends.iter().all(|e| e.end == EpisodeEnd::TimeOut));
    let paid = |i: usize| ends[i].reward_terms[term];
    // The window records where the trunk ended from its plan.
    let records = env.drain_command_records();
    let last = |id: usize| {
        let r = records.iter().find(|r| r.id == Some(id)).unwrap();
        r.window.unwrap().trunk_plan_last.expect("planned")
    };
    assert!(last(0).0 < 0.05 && last(0).1 < 6.0, "{:?}", last(0));
    assert!(last(1).0 + last(1).1.to_radians() > 0.1, "{:?}", last(1));
    // A second at weight 4 pays at most 4; standing on its plan, nearly all of it.
    assert!(paid(0) > 3.0 && paid(0) <= 4.0 + 1e-9, "{}", paid(0));
    assert!(paid(0) > 1.2 * paid(1).max(0.0), "{} {}", paid(0), paid(1));

    // Off (the default): no plan, and the term pays nothing.
    config.rewards.trunk_plan.weight = 0.0;
    let mut env = make_env(&[TerrainKind::Flat], config, 1);
    assert!(env.trunk_plan(0).is_none() && env.trunk_plan_need(0).is_none());
    let mut ends = Vec::new();
    for _ in 0..60 {
        env.step(&[0.0f32; 18]);
        ends.extend(env.drain_finished());
    }
    assert!(!ends.is_empty() && ends.iter().all(|e| e.reward_terms[term] == 0.0));
}

/// The trunk correction moves only the legs (the arm too, toward the plan's arm joints, with an
/// arm gain), only on the classes it is set for, and carries a standing robot's trunk toward
/// its plan; it is refused where there is no plan to follow or at a gain out of range.
#[test]
fn trunk_correction_carries_the_trunk_toward_its_plan_with_the_legs_alone() {
    use sim_core::eval::{Controller, TrunkCorrection, TrunkCorrectionConfig};
    use sim_core::task::commands::heading_frame;
    use sim_core::task::config::ActionMode;
    let mut config = TaskConfig {
        action_mode: ActionMode::target_velocity(1.8),
        ..quiet_task()
    };
    config.episode_length = 3.0;
    config.command_period = 3.0;
    config.tracking_window = 0.5;
    let off = make_env(&[TerrainKind::Flat], config.clone(), 1);
    let err = TrunkCorrection::new(&off, TrunkCorrectionConfig::default())
        .err()
        .expect("no plan without the term");
    assert!(err.contains("trunk_plan"), "{err}");
    config.rewards.trunk_plan.weight = 4.0;
    config.rewards.trunk_plan.sigma = 0.2;
    let mut env = make_env(&[TerrainKind::Flat], config, 2);
    let bad = TrunkCorrectionConfig {
        gain: 0.0,
        ..TrunkCorrectionConfig::default()
    };
    assert!(TrunkCorrection::new(&env, bad).is_err());
    let ad = env.action_dim();
    let legs = env.shared.robot.group("legs");
    let s = env.sim(0).state();
    let reachable = heading_frame(&s.base_pose()).inverse() * s.ee_pose;
    let far = sim_core::task::reach::past_the_arm(&env.shared.robot, 0.06);
    env.queue_commands(0, [(0, reachable)]);
    env.queue_commands(1, [(1, far)]);
    let mut actions = vec![0.0f32; 2 * ad];
    for _ in 0..200 {
        env.step(&actions);
        if env.command_id(0) == Some(0) && env.command_id(1) == Some(1) {
            break;
        }
    }
    assert_eq!((env.command_id(0), env.command_id(1)), (Some(0), Some(1)));
    let mut corr = TrunkCorrection::new(
        &env,
        TrunkCorrectionConfig {
            on_arm: false,
            ..TrunkCorrectionConfig::default()
        },
    )
    .unwrap();
    actions.fill(1.0);
    corr.act(&env, &mut actions);
    let (a0, a1) = actions.split_at(ad);
    assert!(a0.iter().all(|&v| v == 0.0), "an arm command: {a0:?}");
    assert!(
        (0..ad).filter(|j| !legs.contains(j)).all(|j| a1[j] == 0.0),
        "the arm corrected: {a1:?}"
    );
    assert!(
        legs.clone().any(|j| a1[j].abs() > 0.01),
        "no leg correction: {a1:?}"
    );
    // With an arm gain the arm heads for the plan's arm joints too; still nothing on env 0.
    let arm_gain = 2.0;
    let mut whole = TrunkCorrection::new(
        &env,
        TrunkCorrectionConfig {
            on_arm: false,
            arm_gain,
            ..TrunkCorrectionConfig::default()
        },
    )
    .unwrap();
    let mut whole_actions = vec![1.0f32; 2 * ad];
    whole.act(&env, &mut whole_actions);
    let (w0, w1) = whole_actions.split_at(ad);
    assert!(w0.iter().all(|&v| v == 0.0), "an arm command: {w0:?}");
    assert!(
        legs.clone().all(|j| w1[j] == a1[j]),
        "the legs as without it"
    );
    let (plan_q, q) = (env.plan_joints(1).unwrap(), &env.sim(1).state().q);
    let rates = env.max_rates().unwrap();
    let arm: Vec<usize> = env.shared.robot.group("arm").collect();
    for &j in &arm {
        let want = (arm_gain * (plan_q[j] - q[j]) / rates[j]) as f32;
        assert!(
            (w1[j] - want).abs() < 1e-6,
            "arm joint {j}: {} vs {want}",
            w1[j]
        );
    }
    assert!(
        arm.iter().any(|&j| w1[j].abs() > 0.01),
        "no arm correction: {w1:?}"
    );
    let negative = TrunkCorrectionConfig {
        arm_gain: -1.0,
        ..TrunkCorrectionConfig::default()
    };
    assert!(TrunkCorrection::new(&env, negative).is_err());

    let from_plan = |env: &PoseTrackingEnv| {
        let (p, r) = pose_error(&env.sim(1).state().base_pose(), &env.trunk_plan(1).unwrap());
        p + r
    };
    let start = from_plan(&env);
    for _ in 0..50 {
        corr.act(&env, &mut actions);
        env.step(&actions);
    }
    assert_eq!(env.command_id(1), Some(1), "the command is still running");
    let end = from_plan(&env);
    assert!(end < 0.5 * start, "{start} -> {end}");
}

/// `ArmDriver` (the run's `train.arm_driver = "arm-rate"`): the legs keep the actions they were
/// given to the bit, the arm gets what the resolved-rate expert writes for the same state, and
/// so an arm-driven controller that holds its legs reaches where the same controller alone
/// does not.
#[test]
fn an_arm_driver_replaces_the_arm_actions_with_the_experts_and_keeps_the_legs() {
    use sim_core::eval::{
        self, ArmDriven, ArmDriver, ArmRate, ArmRateConfig, Controller, ZeroAction,
    };
    use sim_core::task::config::ActionMode;
    let c = TaskConfig {
        action_mode: ActionMode::target_velocity(1.8),
        ..quiet_task()
    };
    let mut env = make_env(&[TerrainKind::Flat], c.clone(), 4);
    let nj = env.action_dim();
    let arm = env.shared.robot.group("arm");
    // A few steps in, so the arm's joints are off their default and the expert has work to do.
    let mut rate = ArmRate::new(4, ArmRateConfig::default());
    let mut a = vec![0f32; 4 * nj];
    for _ in 0..10 {
        ZeroAction.act(&env, &mut a);
        env.step(&a);
    }
    let mut driver = ArmDriver::new(&env);
    let given: Vec<f32> = (0..4 * nj).map(|k| 0.01 * (k % 37) as f32 - 0.15).collect();
    let mut driven = given.clone();
    driver.drive(&env, &mut driven);
    let mut expert = vec![0f32; 4 * nj];
    rate.act(&env, &mut expert);
    let mut arm_moved = false;
    for k in 0..4 * nj {
        if arm.contains(&(k % nj)) {
            assert_eq!(driven[k], expert[k], "arm entry {k}");
            arm_moved |= driven[k] != given[k];
        } else {
            assert_eq!(driven[k].to_bits(), given[k].to_bits(), "leg entry {k}");
        }
    }
    assert!(arm_moved, "the expert left every arm action as given");

    let commands = eval::command_set(&env.shared.workspace, &c.commands, 8, 3);
    let mut still = make_env(&[TerrainKind::Flat], c.clone(), 4);
    let zero = eval::summarize(&eval::run(
        &mut still,
        &mut ZeroAction,
        &commands,
        |_, _| {},
    ));
    let mut env = make_env(&[TerrainKind::Flat], c, 4);
    let mut held_legs = ArmDriven(ZeroAction, ArmDriver::new(&env));
    let reach = eval::summarize(&eval::run(&mut env, &mut held_legs, &commands, |_, _| {}));
    eprintln!("zero action: {zero:?}\nits arm driven: {reach:?}");
    assert!(
        reach.pos_mean_cm < 0.5 * zero.pos_mean_cm && reach.ori_mean_deg < 0.5 * zero.ori_mean_deg,
        "driven {reach:?} vs zero {zero:?}"
    );
}
