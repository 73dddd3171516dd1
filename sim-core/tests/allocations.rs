//! The simulator step allocates nothing in steady state: a counting global allocator around
//! control steps of ALMA swinging its arm on flat ground (rapier patch 4 removed the last five
//! allocations per physics step, patch 6 the first semi-implicit step's; see
//! `third_party/rapier3d/PATCHES.md`). One test in its own
//! binary, so no other test's allocations are counted. `cargo test --release -p sim-core --test
//! allocations` checks the release build, where nothing at all may allocate.

use nalgebra::Isometry3;
use sim_core::physics::{flat_tile, PhysicsConfig, RobotSim};
use sim_core::setup::load_robot;

mod support {
    pub mod counting_alloc;
}
use support::counting_alloc;

#[test]
fn a_steady_physics_step_allocates_nothing() {
    let robot = load_robot("builtin:alma").unwrap();
    let config = PhysicsConfig::default();
    let physics_per_control = config.decimation;
    let new_sim = || {
        RobotSim::new(
            &robot,
            &flat_tile(8.0),
            config.clone(),
            Isometry3::translation(0.0, 0.0, robot.config.init_height),
        )
    };
    // Settled on the ground first, then started again from that stance at rest, so the
    // standing warm-up below has no landing (fast enough for semi-implicit forces) in it.
    let mut sim = new_sim();
    for _ in 0..100 {
        assert!(!sim.step().failed, "the robot fell while landing");
    }
    let s = sim.state().clone();
    let stance = s.base_pose();
    let mut sim = new_sim();
    sim.reset(&stance, &s.q, &vec![0.0; s.q.len()]);
    let q0 = robot.default_positions();
    let arm = robot.group("arm");
    let mut targets = q0.clone();
    // The arm's targets swing with `amplitude` [rad] (0: held at the stance).
    let mut control = |sim: &mut RobotSim, s: usize, amplitude: f64| {
        let phase = s as f64 * 0.02 * std::f64::consts::TAU * 0.5;
        for j in arm.clone() {
            targets[j] = q0[j] + amplitude * (phase + j as f64).sin();
        }
        sim.set_targets(&targets);
        assert!(!sim.step().failed, "the robot fell or the physics failed");
    };
    let count = |sim: &mut RobotSim, control: &mut dyn FnMut(&mut RobotSim, usize, f64), steps| {
        let before = counting_alloc::allocations();
        for s in steps {
            control(sim, s, 0.5);
        }
        counting_alloc::allocations() - before
    };
    // Warm-up standing: contacts made, and every step with explicit velocity-product forces
    // (`CoriolisMode::Adaptive` while the robot barely moves). The arm sways by 0.01 rad, so
    // its colliders have left their boxes in the broad phase's tree once before the count:
    // parry's BVH sizes its list of freed node slots on the first leaf it re-inserts (one
    // allocation per tree, which the swing's first steps made once the drives' damping was
    // implicit, session 34). Sways of 0.005-0.03 rad do it and stay explicit; 0.04 does not.
    for s in 0..100 {
        control(&mut sim, s, 0.01);
    }
    // The swing's first steps switch to semi-implicit forces, whose buffers must already be
    // sized: rapier patch 6 (without it, 21 allocations here in release).
    let steps = 100;
    let physics_steps = steps * physics_per_control;
    // With debug assertions (the test profile) rapier's own shadow validators of its contact
    // graph run every step, and three of their copies allocate (`maintain_solver_contact_graph`:
    // `debug_validate_body_qualify_info` clones its table, and two more like it). Before patch 4
    // the test profile made eight per step, release five.
    let allowed = if cfg!(debug_assertions) { 3 } else { 0 };
    let (total, explicit) = sim.coriolis_steps();
    assert_eq!(explicit, total, "a standing warm-up step was semi-implicit");
    let first = count(&mut sim, &mut control, 0..steps);
    let (total, explicit) = sim.coriolis_steps();
    assert!(
        explicit < total,
        "the swing never switched to semi-implicit forces"
    );
    assert!(
        first <= allowed * physics_steps,
        "{first} heap allocations in the first {physics_steps} physics steps of the swing \
         (allowed {allowed} per step)"
    );
    // Steady swinging: nothing beyond the budget at all.
    let n = count(&mut sim, &mut control, steps..2 * steps);
    assert!(
        n <= allowed * physics_steps,
        "{n} heap allocations in {physics_steps} physics steps (allowed {allowed} per step)"
    );
}
