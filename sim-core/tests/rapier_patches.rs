//! Behaviour of rapier patches 3 and 5 (`third_party/rapier3d/PATCHES.md`): optional explicit
//! velocity-product forces and the adaptive switch between them and the semi-implicit ones,
//! forward kinematics only after a user change, and joint-limit rows that skip their solve
//! while the limit is not violated. Each test fails if its part of the
//! patch is wrong: under smooth motion the explicit robot must move like the semi-implicit one
//! (the explicit mode is not the default: hard arm motion destabilises it, see `CoriolisMode`),
//! a body the user moves between steps must stay moved and carry its links, and a limit must
//! still stop a joint without touching a joint inside its range.

use nalgebra::Isometry3;
use rapier3d::prelude::*;
use sim_core::physics::{flat_tile, CoriolisMode, PhysicsConfig, RobotSim};
use sim_core::robot::Robot;
use std::path::Path;

fn alma() -> Robot {
    Robot::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robots/alma/robot.toml"))
        .unwrap()
}

/// Per control step: the base position and the joint angles.
type Course = Vec<(Vec<f64>, Vec<f64>)>;

/// The robot standing while its arm swings through ±`amplitude` rad at 1 Hz for `steps`
/// control steps; the base position and joint angles after each step, and the sim's (physics
/// steps, explicit ones).
fn swing(
    robot: &Robot,
    coriolis: CoriolisMode,
    amplitude: f64,
    steps: usize,
) -> (Course, (u64, u64)) {
    let config = PhysicsConfig {
        coriolis,
        ..PhysicsConfig::default()
    };
    let start = Isometry3::translation(0.0, 0.0, robot.config.init_height);
    let mut sim = RobotSim::new(robot, &flat_tile(8.0), config, start);
    let q0 = robot.default_positions();
    let arm = robot.group("arm");
    let mut out = Vec::with_capacity(steps);
    for s in 0..steps {
        let mut q = q0.clone();
        for j in arm.clone() {
            q[j] += amplitude * (s as f64 * 0.02 * std::f64::consts::TAU + j as f64).sin();
        }
        sim.set_targets(&q);
        assert!(
            !sim.step().failed,
            "{coriolis:?}: physics failure at step {s}"
        );
        let st = sim.state();
        out.push((st.base_pos.iter().copied().collect(), st.q.clone()));
    }
    (out, sim.coriolis_steps())
}

#[test]
fn explicit_coriolis_moves_the_robot_like_semi_implicit() {
    let robot = alma();
    // 1 s with the arm swinging at 1 Hz: fast enough for the velocity-product terms to matter
    // (the arm's joints reach ≈ 3 rad/s), short enough that contact chaos does not dominate.
    let (explicit, (total, n_explicit)) = swing(&robot, CoriolisMode::Explicit, 0.5, 50);
    assert_eq!(n_explicit, total);
    let (semi, (_, n_explicit)) = swing(&robot, CoriolisMode::SemiImplicit, 0.5, 50);
    assert_eq!(n_explicit, 0);
    let mut worst_base: f64 = 0.0;
    let mut worst_joint: f64 = 0.0;
    for ((pe, qe), (ps, qs)) in explicit.iter().zip(&semi) {
        for (a, b) in pe.iter().zip(ps) {
            worst_base = worst_base.max((a - b).abs());
        }
        for (a, b) in qe.iter().zip(qs) {
            worst_joint = worst_joint.max((a - b).abs());
        }
    }
    assert!(worst_base < 0.01, "base positions differ by {worst_base} m");
    assert!(
        worst_joint < 0.03,
        "joint angles differ by {worst_joint} rad"
    );
    // And the two are different computations (the test would pass trivially otherwise).
    assert!(
        explicit.last() != semi.last(),
        "explicit and semi-implicit gave bit-identical states: the mode is not applied"
    );
}

/// Patch 5: the adaptive mode steps explicitly while the robot stands still or moves slowly
/// (`dt · max|v|` below `ADAPTIVE_EXPLICIT_BELOW`, 2 rad/s at 5 ms) and semi-implicitly while
/// its arm swings fast, and moves it as the semi-implicit mode does.
#[test]
fn adaptive_coriolis_is_explicit_only_while_the_robot_moves_slowly() {
    let robot = alma();
    let config = PhysicsConfig {
        coriolis: CoriolisMode::Adaptive,
        ..PhysicsConfig::default()
    };
    let start = Isometry3::translation(0.0, 0.0, robot.config.init_height);
    let mut sim = RobotSim::new(&robot, &flat_tile(8.0), config, start);
    // Settling after the drop, then 2 s of standing.
    for _ in 0..100 {
        assert!(!sim.step().failed);
    }
    let (total0, explicit0) = sim.coriolis_steps();
    for _ in 0..100 {
        assert!(!sim.step().failed);
    }
    let (total, explicit) = sim.coriolis_steps();
    let standing = (explicit - explicit0) as f64 / (total - total0) as f64;
    assert!(
        standing > 0.9,
        "standing: {:.0}% of physics steps explicit",
        100.0 * standing
    );
    assert!(explicit0 < total0, "the drop itself was all explicit");

    // The arm swinging at ≈ 3 rad/s (±0.5 rad at 1 Hz): semi-implicit nearly throughout, and
    // the same motion; at ≈ 0.6 rad/s (±0.1 rad) mostly explicit.
    for (amplitude, lo, hi) in [(0.5, 0.0, 0.2), (0.1, 0.6, 1.0)] {
        let (adaptive, (total, explicit)) = swing(&robot, CoriolisMode::Adaptive, amplitude, 50);
        let share = explicit as f64 / total as f64;
        assert!(
            (lo..=hi).contains(&share),
            "swinging ±{amplitude} rad: {explicit} of {total} physics steps explicit"
        );
        let (semi, _) = swing(&robot, CoriolisMode::SemiImplicit, amplitude, 50);
        let worst_joint = adaptive
            .iter()
            .zip(&semi)
            .flat_map(|((_, qa), (_, qs))| qa.iter().zip(qs).map(|(a, b)| (a - b).abs()))
            .fold(0.0f64, f64::max);
        assert!(
            worst_joint < 0.01,
            "swinging ±{amplitude} rad: joint angles differ by {worst_joint} rad"
        );
    }
}

/// A free-floating two-link multibody (no gravity): a root box and a child on a revolute joint.
struct TwoLinks {
    world: PhysicsWorld,
    root: RigidBodyHandle,
    child: RigidBodyHandle,
}

fn two_links(limits: Option<[f32; 2]>, fixed_root: bool) -> TwoLinks {
    let mut world = PhysicsWorld::new();
    world.gravity = if fixed_root {
        Vector::new(0.0, 0.0, -9.81)
    } else {
        Vector::ZERO
    };
    let root_builder = if fixed_root {
        RigidBodyBuilder::fixed()
    } else {
        RigidBodyBuilder::dynamic()
    };
    let root = world.insert_body(root_builder.translation(Vector::new(0.0, 0.0, 1.0)));
    world.insert_collider(ColliderBuilder::cuboid(0.1, 0.1, 0.1), Some(root));
    let child =
        world.insert_body(RigidBodyBuilder::dynamic().translation(Vector::new(0.5, 0.0, 1.0)));
    world.insert_collider(ColliderBuilder::cuboid(0.25, 0.05, 0.05), Some(child));
    let mut joint = RevoluteJointBuilder::new(Vector::Y)
        .local_anchor1(Vector::new(0.0, 0.0, 0.0))
        .local_anchor2(Vector::new(-0.5, 0.0, 0.0));
    if let Some(l) = limits {
        joint = joint.limits(l);
    }
    world
        .multibody_joints
        .insert(root, child, joint, true)
        .expect("a tree");
    TwoLinks { world, root, child }
}

fn multibody(t: &TwoLinks) -> &Multibody {
    let link = t.world.multibody_joints.rigid_body_link(t.child).unwrap();
    t.world
        .multibody_joints
        .get_multibody(link.multibody)
        .unwrap()
}

#[test]
fn a_root_moved_by_the_user_stays_moved_and_carries_its_links() {
    let mut t = two_links(None, false);
    for _ in 0..5 {
        t.world.step();
    }
    assert!(
        !multibody(&t).kinematics_stale(),
        "a step must end with current kinematics"
    );
    let before = *t.world.bodies[t.child].position();
    let shift = Vector::new(2.0, -1.0, 0.5);
    let moved = Pose::from_translation(t.world.bodies[t.root].translation() + shift);
    t.world.bodies[t.root].set_position(moved, true);
    t.world.step();
    let root_now = t.world.bodies[t.root].translation();
    assert!(
        (root_now - moved.translation).length() < 1e-3,
        "the root went back to {root_now:?} instead of staying at {:?}",
        moved.translation
    );
    let child_shift = t.world.bodies[t.child].translation() - before.translation;
    assert!(
        (child_shift - shift).length() < 1e-3,
        "the child moved by {child_shift:?}, the root by {shift:?}"
    );
    // Mutable access to the links marks the kinematics stale until a step recomputes it.
    let link = *t.world.multibody_joints.rigid_body_link(t.child).unwrap();
    let mb = t
        .world
        .multibody_joints
        .get_multibody_mut(link.multibody)
        .unwrap();
    mb.link_mut(link.id).unwrap();
    assert!(mb.kinematics_stale());
    t.world.step();
    assert!(!multibody(&t).kinematics_stale());
}

/// The child's angle about the joint axis (world y) after each of `steps` steps, swinging
/// under gravity from horizontal.
fn swing_angles(limits: Option<[f32; 2]>, steps: usize) -> Vec<f32> {
    let mut t = two_links(limits, true);
    (0..steps)
        .map(|_| {
            t.world.step();
            let (axis, angle) = t.world.bodies[t.child].rotation().to_axis_angle();
            angle * axis.y.signum()
        })
        .collect()
}

#[test]
fn joint_limits_stop_a_joint_and_leave_one_inside_its_range_alone() {
    // Falls freely from horizontal: within 0.15 s (9 steps of 1/60 s) it turns measurably
    // (≈ 0.03 rad with rapier's defaults for this light link).
    let free = swing_angles(None, 9);
    let wide = swing_angles(Some([-3.0, 3.0]), 9);
    let turned = free.last().unwrap().abs();
    assert!(turned > 0.01, "the pendulum did not fall ({turned} rad)");
    for (k, (a, b)) in free.iter().zip(&wide).enumerate() {
        assert!(
            (a - b).abs() < 1e-5,
            "step {k}: a limit far away changed the motion ({a} vs {b})"
        );
    }
    // A tight limit stops it near the limit, on whichever side gravity pushes it.
    let tight = swing_angles(Some([-0.1, 0.1]), 200);
    let end = tight.last().unwrap();
    assert!(
        (end.abs() - 0.1).abs() < 0.03,
        "the limited joint ended at {end} rad, not near its ±0.1 limit"
    );
    assert!(
        tight.iter().all(|a| a.abs() < 0.2),
        "the limit let the joint through: {tight:?}"
    );
}
