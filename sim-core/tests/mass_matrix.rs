//! The patched rapier (`third_party/rapier3d`) assembles the multibody mass matrix only over
//! each link's own chain of DoFs. Its result must equal the dense textbook assembly
//! M = Σᵢ Jᵢᵀ·Mᵢ·Jᵢ + armature, here compared through diag(M⁻¹) (the one view of M that
//! rapier makes public), in the default stance and in tilted, bent configurations.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use sim_core::physics::{flat_tile, PhysicsConfig, RobotSim};
use sim_core::robot::Robot;
use std::path::Path;

fn robot(name: &str) -> Robot {
    Robot::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../assets/robots/{name}/robot.toml")),
    )
    .unwrap()
}

fn check(robot: &Robot, base: Isometry3<f64>, q: &[f64]) {
    let mut sim = RobotSim::new(robot, &flat_tile(8.0), PhysicsConfig::default(), base);
    let qd = vec![0.0; q.len()];
    // One step so rapier has computed the world-frame mass properties, then the pose to test.
    sim.step();
    sim.reset(&base, q, &qd);
    let (rapier, dense) = sim.inverse_inertia_check();
    assert_eq!(rapier.len(), 6 + q.len());
    for (k, (a, b)) in rapier.iter().zip(&dense).enumerate() {
        assert!(a.is_finite() && *a > 0.0, "dof {k}: {a}");
        assert!(
            (a - b).abs() <= 1e-3 * b.abs(),
            "dof {k}: rapier diag(M⁻¹) {a} vs dense {b}"
        );
    }
}

#[test]
fn sparse_mass_matrix_equals_dense_assembly() {
    for name in ["alma", "go2"] {
        let robot = robot(name);
        let n = robot.joints.len();
        let stand = Isometry3::translation(0.0, 0.0, robot.config.init_height);
        check(&robot, stand, &robot.default_positions());
        // A tilted base and every joint away from its default, so no block is trivially zero.
        let tilted = Isometry3::from_parts(
            Vector3::new(0.3, -0.2, 1.0).into(),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
        );
        let bent: Vec<f64> = robot
            .default_positions()
            .iter()
            .enumerate()
            .map(|(i, q)| q + 0.3 * ((i as f64 * 1.7).sin()))
            .collect();
        assert_eq!(bent.len(), n);
        check(&robot, tilted, &bent);
    }
}
