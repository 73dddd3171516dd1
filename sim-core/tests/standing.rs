//! The robot holds its default stance under the PD/DC-motor controllers.

use nalgebra::{Isometry3, Vector3};
use sim_core::physics::{flat_tile, PhysicsConfig, RobotSim};
use sim_core::robot::Robot;
use std::path::Path;

fn alma() -> Robot {
    Robot::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/robots/alma/robot.toml"
    )))
    .unwrap()
}

fn feet_xy(robot: &Robot, sim: &RobotSim) -> Vec<Vector3<f64>> {
    robot
        .feet
        .iter()
        .map(|&b| sim.body_pose(b).translation.vector)
        .collect()
}

#[test]
fn stands_ten_seconds_on_flat_ground() {
    let robot = alma();
    let config = PhysicsConfig::default();
    let control_dt = config.dt * config.decimation as f64;
    let mut sim = RobotSim::new(
        &robot,
        &flat_tile(8.0),
        config,
        Isometry3::translation(0.0, 0.0, robot.config.init_height),
    );
    let settle = (1.0 / control_dt) as usize;
    for _ in 0..settle {
        assert!(!sim.step().failed);
    }
    let z0 = sim.state().base_pos.z;
    let feet0 = feet_xy(&robot, &sim);
    let mut force_sum = 0.0;
    let mut samples = 0;
    let steps = (9.0 / control_dt) as usize;
    for i in 0..steps {
        assert!(!sim.step().failed, "physics failure at step {i}");
        let s = sim.state();
        assert!(
            !s.knee_contact && !s.base_contact,
            "knee/base touched the ground at step {i}"
        );
        if i >= steps - 100 {
            force_sum += s.foot_force.iter().sum::<f64>();
            samples += 1;
        }
    }
    let s = sim.state();
    let drift = (s.base_pos.z - z0).abs();
    assert!(
        drift < 0.03,
        "base height drifted {drift:.4} m (from {z0:.3})"
    );
    assert!(
        s.tilt().to_degrees() < 5.0,
        "tilt {:.2}°",
        s.tilt().to_degrees()
    );
    for (a, b) in feet0.iter().zip(feet_xy(&robot, &sim)) {
        let slide = (a.xy() - b.xy()).norm();
        assert!(slide < 0.01, "a foot slid {slide:.4} m");
    }
    assert_eq!(s.feet_in_contact(1.0), 4);
    let weight = sim.total_mass() * 9.81;
    let mean = force_sum / samples as f64;
    assert!(
        (mean - weight).abs() / weight < 0.02,
        "foot forces {mean:.1} N vs weight {weight:.1} N"
    );
}

#[test]
fn applied_torque_follows_the_dc_motor_law() {
    let robot = alma();
    let config = PhysicsConfig {
        decimation: 1,
        ..Default::default()
    };
    let mut sim = RobotSim::new(
        &robot,
        &flat_tile(8.0),
        config,
        Isometry3::translation(0.0, 0.0, robot.config.init_height),
    );
    let mut targets = robot.default_positions();
    // Large target offsets so that some joints saturate on the torque-speed envelope.
    for (i, t) in targets.iter_mut().enumerate() {
        *t += if i % 2 == 0 { 0.8 } else { -0.3 };
    }
    sim.set_targets(&targets);
    let mut saturated = 0;
    for _ in 0..40 {
        let (q, qd) = (sim.state().q.clone(), sim.state().qd.clone());
        sim.step();
        for (i, j) in robot.joints.iter().enumerate() {
            let expect = j.motor.torque(targets[i], q[i], qd[i]);
            assert!(
                (sim.state().tau[i] - expect).abs() < 1e-9,
                "joint {}: {} vs {}",
                j.name,
                sim.state().tau[i],
                expect
            );
            if (expect.abs() - j.motor.effort_limit).abs() < 1e-9 {
                saturated += 1;
            }
        }
    }
    assert!(saturated > 0, "the test should exercise the clipping");
}

#[test]
fn a_reset_robot_does_not_report_the_contacts_of_the_pose_it_left() {
    let robot = alma();
    let good = Isometry3::translation(0.0, 0.0, robot.config.init_height);
    let mut sim = RobotSim::new(&robot, &flat_tile(8.0), PhysicsConfig::default(), good);
    let q0 = robot.default_positions();
    // Fold the knees until a knee hits the ground.
    let mut t = q0.clone();
    for j in [2, 5, 8, 11] {
        t[j] = if j < 6 { -2.6 } else { 2.6 };
    }
    sim.set_targets(&t);
    assert!((0..200).any(|_| {
        sim.step();
        sim.state().knee_contact
    }));
    sim.reset(&good, &q0, &[0.0; 18]);
    sim.step();
    assert!(
        !sim.state().knee_contact,
        "stale knee contact right after the reset"
    );
}

#[test]
fn a_held_base_stays_put_while_the_joints_move() {
    let robot = alma();
    let config = PhysicsConfig::default();
    let start = Isometry3::translation(0.0, 0.0, robot.config.init_height);
    let mut sim = RobotSim::new(&robot, &flat_tile(8.0), config, start);
    sim.set_hold_base(true);
    assert!(sim.holds_base());
    let base0 = sim.body_pose(0);
    // Bend every joint 0.4 rad away from its default: the arm swings, the legs push.
    let targets: Vec<f64> = robot.default_positions().iter().map(|q| q + 0.4).collect();
    sim.set_targets(&targets);
    for _ in 0..50 {
        assert!(!sim.step().failed);
    }
    let base = sim.body_pose(0);
    assert!(
        (base.translation.vector - base0.translation.vector).norm() < 1e-4,
        "base moved {:?} -> {:?}",
        base0.translation,
        base.translation
    );
    assert!(base.rotation.angle_to(&base0.rotation) < 1e-4);
    assert!(sim.state().base_lin_vel.norm() < 1e-6);
    let moved = sim
        .state()
        .q
        .iter()
        .zip(robot.default_positions())
        .filter(|(q, d)| (*q - d).abs() > 0.2)
        .count();
    assert!(moved >= 12, "only {moved} joints followed their targets");

    // A reset re-takes the held pose; releasing the base lets it fall again.
    let elsewhere = Isometry3::translation(1.0, 0.5, robot.config.init_height + 0.2);
    let q = robot.default_positions();
    sim.reset(&elsewhere, &q, &vec![0.0; q.len()]);
    for _ in 0..10 {
        sim.step();
    }
    assert!((sim.body_pose(0).translation.vector - elsewhere.translation.vector).norm() < 1e-4);
    sim.set_hold_base(false);
    for _ in 0..25 {
        sim.step();
    }
    assert!(sim.body_pose(0).translation.z < elsewhere.translation.z - 0.05);
}

/// The arm held out ahead (SH_FLE 0.3, EL_FLE 0.6: the hand 0.7 m in front of the trunk).
fn arm_out(robot: &Robot) -> Vec<f64> {
    let mut q = robot.default_positions();
    let arm = robot.group("arm");
    q[arm.start + 1] = 0.3;
    q[arm.start + 2] = 0.6;
    q
}

/// Drops the robot in `posture` (from the stance's 1 cm, so the feet land where it puts them
/// and no swing of the arm slides them) with `payload` kg on the end effector, holds `targets`
/// for 3 s and returns the state.
fn settle_in(
    robot: &Robot,
    config: &PhysicsConfig,
    posture: &[f64],
    targets: &[f64],
    payload: f64,
) -> sim_core::physics::RobotState {
    let mut sim = RobotSim::new(
        robot,
        &flat_tile(8.0),
        config.clone(),
        Isometry3::translation(0.0, 0.0, robot.config.init_height),
    );
    let drop = Isometry3::translation(0.0, 0.0, robot.config.init_height);
    sim.reset(&drop, posture, &vec![0.0; robot.num_joints()]);
    sim.set_added_mass(robot.model.frame("ee").unwrap().body, payload);
    sim.set_targets(targets);
    let control_dt = config.dt * config.decimation as f64;
    for _ in 0..(3.0 / control_dt) as usize {
        assert!(!sim.step().failed);
    }
    sim.state().clone()
}

/// With the drives' damping implicit (the default), an arm held out ahead stands still.
/// Explicit, its flexion joints settle into a two-step limit cycle instead: velocities of
/// 1-2 rad/s flipping sign every physics step, ±50 N m of torque, the joints standing 0.15 rad
/// off where the PD alone would hold them (`PhysicsConfig::implicit_damping`).
#[test]
fn an_arm_held_out_stands_still() {
    let robot = alma();
    let config = PhysicsConfig::default();
    assert!(
        config.implicit_damping,
        "the default physics damps implicitly"
    );
    let q = arm_out(&robot);
    let s = settle_in(&robot, &config, &q, &q, 0.0);
    for j in robot.group("arm") {
        assert!(
            s.qd[j].abs() < 0.01,
            "{} still moves at {:.3} rad/s",
            robot.joints[j].name,
            s.qd[j]
        );
    }
    // The same with the old explicit damping: a flexion joint still reported fast after 3 s.
    let explicit = PhysicsConfig {
        implicit_damping: false,
        ..config
    };
    let s = settle_in(&robot, &explicit, &q, &q, 0.0);
    let fastest = robot
        .group("arm")
        .map(|j| s.qd[j].abs())
        .fold(0.0, f64::max);
    assert!(
        fastest > 0.5,
        "explicit damping: the arm's fastest joint at {fastest:.3} rad/s, no limit cycle"
    );
}

/// The statics model (`sim_core::task::statics`) gives the PD targets that hold a posture:
/// led by their holding torques over kp, the joints settle on the posture asked for, where
/// targets on the posture itself leave the knees a quarter of a radian short; for the default
/// stance and for the arm held out ahead with a payload (a load that shifts the trunk's weight
/// onto the front legs).
#[test]
fn holding_lead_holds_the_posture_asked_for() {
    use sim_core::task::statics::Statics;
    let robot = alma();
    let statics = Statics::new(&robot);
    let config = PhysicsConfig::default();
    let ee = robot.model.frame("ee").unwrap().body;
    let gravity = Vector3::new(0.0, 0.0, -config.gravity);
    for (posture, payload) in [(robot.default_positions(), 0.0), (arm_out(&robot), 2.0)] {
        let mut lead = vec![0.0; robot.num_joints()];
        statics.holding_lead(&robot, &posture, &gravity, (ee, payload), &mut lead);
        let led: Vec<f64> = posture.iter().zip(&lead).map(|(q, l)| q + l).collect();
        // The joint furthest from the posture, and how far.
        let miss = |s: &sim_core::physics::RobotState| {
            robot
                .joints
                .iter()
                .enumerate()
                .map(|(k, j)| ((s.q[k] - posture[k]).abs(), j.name.clone()))
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .unwrap()
        };
        let with = settle_in(&robot, &config, &posture, &led, payload);
        let (off, joint) = miss(&with);
        let (without, _) = miss(&settle_in(&robot, &config, &posture, &posture, payload));
        // Measured (session 35): 0.018 rad (default stance) and 0.063 (arm out, 2 kg) with the
        // lead, 0.27 and 0.40 without. The legs' residual is the internal forces the feet's
        // landing locks in (any set holds the posture; the model takes the least-sag one), not
        // the statics: the arm's is 2 mrad at most (SH_FLE with the payload, from the trunk's
        // residual tilt, which the lead computed for a level trunk does not see).
        assert!(
            off < 0.08,
            "payload {payload} kg: led by the holding torques, {joint} settles {off:.4} rad off"
        );
        for j in robot.group("arm") {
            assert!(
                (with.q[j] - posture[j]).abs() < 0.004,
                "payload {payload} kg: {} settles {:.4} rad off",
                robot.joints[j].name,
                with.q[j] - posture[j]
            );
        }
        assert!(without > 0.2, "without the lead: {without:.4} rad off");
        assert!(
            with.projected_gravity.z < -0.999,
            "the trunk tilts: projected gravity {:?}",
            with.projected_gravity
        );
    }
}
