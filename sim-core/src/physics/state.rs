//! What the task can sense of the robot after a step. One buffer per env, refilled in place.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

#[derive(Clone, Debug)]
pub struct RobotState {
    /// Base position in the world (tile-local) frame.
    pub base_pos: Vector3<f64>,
    pub base_rot: UnitQuaternion<f64>,
    /// Base linear and angular velocity in the base frame.
    pub base_lin_vel: Vector3<f64>,
    pub base_ang_vel: Vector3<f64>,
    /// Gravity direction (unit) in the base frame; (0, 0, -1) when level.
    pub projected_gravity: Vector3<f64>,
    /// Joint positions, velocities and last applied torques, in policy order.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub tau: Vec<f64>,
    /// Normal contact force magnitude per foot [N] at the last physics step.
    pub foot_force: Vec<f64>,
    /// Whether a knee / the base / any other non-foot collider touched the ground during the
    /// last control step (any physics substep).
    pub knee_contact: bool,
    pub base_contact: bool,
    pub other_contact: bool,
    /// End-effector frame in the world frame (identity for robots without one).
    pub ee_pose: Isometry3<f64>,
}

impl RobotState {
    pub fn new(num_joints: usize, num_feet: usize) -> Self {
        Self {
            base_pos: Vector3::zeros(),
            base_rot: UnitQuaternion::identity(),
            base_lin_vel: Vector3::zeros(),
            base_ang_vel: Vector3::zeros(),
            projected_gravity: -Vector3::z(),
            q: vec![0.0; num_joints],
            qd: vec![0.0; num_joints],
            tau: vec![0.0; num_joints],
            foot_force: vec![0.0; num_feet],
            knee_contact: false,
            base_contact: false,
            other_contact: false,
            ee_pose: Isometry3::identity(),
        }
    }

    /// The base's pose in the world (tile-local) frame.
    pub fn base_pose(&self) -> Isometry3<f64> {
        Isometry3::from_parts(self.base_pos.into(), self.base_rot)
    }

    /// Tilt of the base from upright [rad].
    pub fn tilt(&self) -> f64 {
        (-self.projected_gravity.z).clamp(-1.0, 1.0).acos()
    }

    pub fn feet_in_contact(&self, threshold: f64) -> usize {
        self.foot_force.iter().filter(|&&f| f > threshold).count()
    }

    pub fn is_finite(&self) -> bool {
        let v = |x: &Vector3<f64>| x.iter().all(|c| c.is_finite());
        v(&self.base_pos)
            && v(&self.base_lin_vel)
            && v(&self.base_ang_vel)
            && self.base_rot.coords.iter().all(|c| c.is_finite())
            && self
                .q
                .iter()
                .chain(&self.qd)
                .chain(&self.tau)
                .all(|c| c.is_finite())
    }
}
