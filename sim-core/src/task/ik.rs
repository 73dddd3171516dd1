//! Damped-least-squares inverse kinematics of the arm with the base fixed: the model-based
//! baseline a fixed-base command set reduces to, and the scripted solution the tests use.

use nalgebra::{DMatrix, DVector, Isometry3, Vector3, Vector6};

use crate::robot::Robot;

#[derive(Clone, Debug)]
pub struct IkConfig {
    pub damping: f64,
    pub iterations: usize,
    /// Stop when the position error is below this [m] and the orientation error below
    /// `tol_rot` [rad].
    pub tol_pos: f64,
    pub tol_rot: f64,
    /// Weight of the orientation error against the position error [m/rad].
    pub rot_weight: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            damping: 0.1,
            iterations: 100,
            tol_pos: 5e-4,
            tol_rot: 2e-3,
            rot_weight: 0.3,
        }
    }
}

/// End-effector pose in the base frame for joint positions `q` (policy order).
pub fn ee_in_base(robot: &Robot, q: &[f64]) -> Isometry3<f64> {
    let ee = robot
        .model
        .frame(robot.config.ee_link.as_deref().expect("ee_link"))
        .expect("ee frame");
    robot.model.forward_kinematics(&robot.to_model_order(q))[ee.body] * ee.pose
}

fn error(target: &Isometry3<f64>, at: &Isometry3<f64>, w: f64) -> Vector6<f64> {
    let dp = target.translation.vector - at.translation.vector;
    let dr = (target.rotation * at.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, w * dr.x, w * dr.y, w * dr.z)
}

/// Solves for the arm joints (the `arm` group) that put the end effector at `target` (base
/// frame), starting from `q` (policy order, updated in place; other joints untouched), within
/// the joint limits. Returns the remaining (position, orientation) error.
pub fn solve(robot: &Robot, target: &Isometry3<f64>, q: &mut [f64], c: &IkConfig) -> (f64, f64) {
    let arm: Vec<usize> = robot.group("arm").collect();
    let limits: Vec<(f64, f64)> = arm
        .iter()
        .map(|&i| {
            let j = &robot.model.joints[robot.joints[i].model_joint];
            if j.is_limited() {
                (j.lower, j.upper)
            } else {
                (f64::NEG_INFINITY, f64::INFINITY)
            }
        })
        .collect();
    let n = arm.len();
    let h = 1e-6;
    for _ in 0..c.iterations {
        let at = ee_in_base(robot, q);
        let e = error(target, &at, c.rot_weight);
        let (pe, re) = (
            Vector3::new(e[0], e[1], e[2]).norm(),
            e.fixed_rows::<3>(3).norm() / c.rot_weight,
        );
        if pe < c.tol_pos && re < c.tol_rot {
            break;
        }
        let mut jac = DMatrix::zeros(6, n);
        for (k, &i) in arm.iter().enumerate() {
            let q0 = q[i];
            q[i] = q0 + h;
            let de = error(&ee_in_base(robot, q), &at, c.rot_weight);
            q[i] = q0;
            jac.set_column(k, &(de / h));
        }
        let jt = jac.transpose();
        let a = &jac * &jt + DMatrix::identity(6, 6) * (c.damping * c.damping);
        let Some(y) = a.lu().solve(&DVector::from_column_slice(e.as_slice())) else {
            break;
        };
        let dq = jt * y;
        for (k, &i) in arm.iter().enumerate() {
            q[i] = (q[i] + dq[k].clamp(-0.3, 0.3)).clamp(limits[k].0, limits[k].1);
        }
    }
    let e = error(target, &ee_in_base(robot, q), 1.0);
    (
        Vector3::new(e[0], e[1], e[2]).norm(),
        e.fixed_rows::<3>(3).norm(),
    )
}
