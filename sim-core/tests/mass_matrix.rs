//! The patched rapier (`third_party/rapier3d`) assembles the multibody mass matrix only over
//! each link's own chain of DoFs. Its result must equal the dense textbook assembly
//! M = Σᵢ Jᵢᵀ·Mᵢ·Jᵢ + armature, here compared through diag(M⁻¹) (the one view of M that
//! rapier makes public), in the default stance and in tilted, bent configurations. That view
//! goes through the patch's tree factorisation of M (`MassFactorization`), which is also
//! checked on its own against nalgebra's dense LU, fallbacks included.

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
    let (rapier, dense, tree) = sim.inverse_inertia_check();
    assert!(tree, "rapier fell back to the dense LU for this robot");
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

use rapier3d::dynamics::{MassFactorization, NO_PARENT_DOF};
use rapier3d::na::{DMatrix, LU};

/// A random matrix with the tree's sparsity, diagonally dominant, not symmetric.
fn tree_matrix(parents: &[usize], seed: u64) -> DMatrix<f32> {
    let n = parents.len();
    let mut state = seed;
    let mut rand = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) as f32) / ((1u64 << 31) as f32) - 0.5
    };
    let mut a = DMatrix::zeros(n, n);
    for k in 0..n {
        a[(k, k)] = 4.0 + n as f32;
        let mut i = parents[k];
        while i != NO_PARENT_DOF {
            a[(k, i)] = rand();
            a[(i, k)] = rand();
            i = parents[i];
        }
    }
    a
}

/// ALMA's DoF tree: a 6-DoF free root, four 3-DoF legs and a 6-DoF arm, each on the root.
fn alma_like_parents() -> Vec<usize> {
    let mut p = vec![NO_PARENT_DOF, 0, 1, 2, 3, 4];
    for branch in [3, 3, 3, 3, 6] {
        for k in 0..branch {
            let id = p.len();
            p.push(if k == 0 { 5 } else { id - 1 });
        }
    }
    p
}

#[test]
fn tree_factorization_solves_like_dense_lu() {
    let parents = alma_like_parents();
    let n = parents.len();
    let a = tree_matrix(&parents, 7);
    let mut f = MassFactorization::default();
    f.factorize(a.as_view(), Some(&parents));
    assert!(f.is_tree());
    let b = DMatrix::from_fn(n, 3, |r, c| (r as f32 * 0.37 + c as f32).sin());
    let mut x = b.clone();
    assert!(f.solve_mut(&mut x));
    let mut x_dense = b.clone();
    assert!(LU::new(a.clone()).solve_mut(&mut x_dense));
    let err = (&x - &x_dense).amax();
    assert!(err < 1e-5, "tree vs dense solve differ by {err}");
    assert!((&a * &x - &b).amax() < 1e-4);
    // Entries off the tree's pattern are not part of the matrix it factorises: a pattern that
    // misses some (here, the arm cut off the root) must show up as a wrong solve.
    let mut wrong = parents.clone();
    wrong[n - 6] = NO_PARENT_DOF;
    f.factorize(a.as_view(), Some(&wrong));
    let mut y = b.clone();
    f.solve_mut(&mut y);
    assert!((&a * &y - &b).amax() > 1e-3);
}

/// Patch 5: the symmetric elimination (`A = Lᵀ·D·L`, used for the mass matrix itself)
/// solves a symmetric tree matrix like dense LU, and one factorisation object alternating
/// with unsymmetric matrices (as the semi-implicit step's two matrices do not, but a
/// multibody switching Coriolis treatment does) keeps no stale factor.
#[test]
fn symmetric_tree_factorization_solves_like_dense_lu() {
    let parents = alma_like_parents();
    let n = parents.len();
    let unsym = tree_matrix(&parents, 11);
    let sym = (&unsym + unsym.transpose()) * 0.5;
    let b = DMatrix::from_fn(n, 2, |r, c| (r as f32 * 0.61 - c as f32).cos());
    let mut f = MassFactorization::default();
    for round in 0..2 {
        f.factorize_symmetric(sym.as_view(), Some(&parents));
        assert!(f.is_tree());
        let mut x = b.clone();
        assert!(f.solve_mut(&mut x));
        let mut x_dense = b.clone();
        assert!(LU::new(sym.clone()).solve_mut(&mut x_dense));
        let err = (&x - &x_dense).amax();
        assert!(
            err < 1e-5,
            "round {round}: symmetric tree vs dense differ by {err}"
        );
        // Then an unsymmetric matrix through the same object.
        f.factorize(unsym.as_view(), Some(&parents));
        let mut y = b.clone();
        assert!(f.solve_mut(&mut y));
        let residual = (&unsym * &y - &b).amax();
        assert!(
            residual < 1e-4,
            "round {round}: unsymmetric residual {residual}"
        );
    }
    // Given an unsymmetric matrix it factorises its lower triangle's mirror: a different
    // matrix, so the solve is wrong (the test can tell the two apart).
    f.factorize_symmetric(unsym.as_view(), Some(&parents));
    let mut z = b.clone();
    f.solve_mut(&mut z);
    assert!((&unsym * &z - &b).amax() > 1e-3);
}

#[test]
fn tree_factorization_falls_back_to_dense_lu() {
    let parents = alma_like_parents();
    let n = parents.len();
    let mut a = tree_matrix(&parents, 3);
    // A leaf DoF with a zero diagonal: fine for pivoting LU, not for the tree order.
    a[(n - 1, n - 1)] = 0.0;
    let mut f = MassFactorization::default();
    f.factorize(a.as_view(), Some(&parents));
    assert!(!f.is_tree());
    let b = DMatrix::from_fn(n, 1, |r, _| r as f32 + 1.0);
    let mut x = b.clone();
    assert!(f.solve_mut(&mut x));
    let residual = (&a * &x - &b).amax();
    assert!(
        residual < 1e-5 * b.amax() * a.amax(),
        "dense fallback residual {residual}"
    );
    // No tree (rows not numbered parents first) or a tree of the wrong size: dense; then
    // back to the tree once it is given again.
    let a = tree_matrix(&parents, 5);
    f.factorize(a.as_view(), None);
    assert!(!f.is_tree());
    f.factorize(a.as_view(), Some(&parents[1..]));
    assert!(!f.is_tree());
    f.factorize(a.as_view(), Some(&parents));
    assert!(f.is_tree());
}
