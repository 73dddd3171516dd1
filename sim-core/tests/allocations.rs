//! The simulator step allocates nothing in steady state: a counting global allocator around
//! control steps of ALMA swinging its arm on flat ground (rapier patch 4 removed the last five
//! allocations per physics step; see `third_party/rapier3d/PATCHES.md`). One test in its own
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
    let mut sim = RobotSim::new(
        &robot,
        &flat_tile(8.0),
        config,
        Isometry3::translation(0.0, 0.0, robot.config.init_height),
    );
    let q0 = robot.default_positions();
    let arm = robot.group("arm");
    let mut targets = q0.clone();
    let mut swing = |sim: &mut RobotSim, s: usize| {
        let phase = s as f64 * 0.02 * std::f64::consts::TAU * 0.5;
        for j in arm.clone() {
            targets[j] = q0[j] + 0.5 * (phase + j as f64).sin();
        }
        sim.set_targets(&targets);
        assert!(!sim.step().failed, "the robot fell or the physics failed");
    };
    // Warm-up: contacts made, every buffer at its working size.
    for s in 0..100 {
        swing(&mut sim, s);
    }
    let steps = 100;
    let before = counting_alloc::allocations();
    for s in 100..100 + steps {
        swing(&mut sim, s);
    }
    let n = counting_alloc::allocations() - before;
    let physics_steps = steps * physics_per_control;
    // With debug assertions (the test profile) rapier's own shadow validators of its contact
    // graph run every step, and three of their copies allocate (`maintain_solver_contact_graph`:
    // `debug_validate_body_qualify_info` clones its table, and two more like it). Before patch 4
    // the test profile made eight per step, release five.
    let allowed = if cfg!(debug_assertions) { 3 } else { 0 };
    assert!(
        n <= allowed * physics_steps,
        "{n} heap allocations in {physics_steps} physics steps (allowed {allowed} per step)"
    );
}
