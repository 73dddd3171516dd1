//! What the robot's state estimator provides ([`RobotState`]), and the policy observation built
//! from it exactly as `sim_core::task::observation::build` does in training (noise off).
//!
//! Frames and conventions:
//! - *world*: any gravity-aligned inertial frame (z up) the estimator and the command share
//!   (odometry frame). Only its orientation relative to gravity matters to the observation:
//!   the keypoint errors are world differences rotated into the base frame, so a constant
//!   offset or yaw drift common to the end-effector pose and the command cancels.
//! - *base*: the trunk frame of the URDF's base link (x forward, z up).
//! - Quaternions are Hamilton, `w` first in [`Quat`]; `q` maps frame-local vectors into the
//!   parent frame (`v_world = q · v_base`).
use crate::error::StateError;

/// Unit quaternion (Hamilton convention; normalised before use).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Quat {
    pub const IDENTITY: Quat = Quat {
        w: 1.0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    pub fn from_wxyz(q: [f64; 4]) -> Quat {
        Quat {
            w: q[0],
            x: q[1],
            y: q[2],
            z: q[3],
        }
    }

    /// ROS / Eigen-coefficient / scipy order.
    pub fn from_xyzw(q: [f64; 4]) -> Quat {
        Quat {
            w: q[3],
            x: q[0],
            y: q[1],
            z: q[2],
        }
    }

    pub fn norm(&self) -> f64 {
        (self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    pub fn normalized(&self) -> Quat {
        let n = self.norm();
        Quat {
            w: self.w / n,
            x: self.x / n,
            y: self.y / n,
            z: self.z / n,
        }
    }

    pub fn conjugate(&self) -> Quat {
        Quat {
            w: self.w,
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }

    /// Hamilton product `self · other`.
    pub fn mul(&self, o: &Quat) -> Quat {
        Quat {
            w: self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            x: self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            y: self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            z: self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        }
    }

    /// `q v q*` for a unit `q` (the same expression nalgebra uses).
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let u = [self.x, self.y, self.z];
        let t = cross(u, v).map(|c| 2.0 * c);
        let ut = cross(u, t);
        [0, 1, 2].map(|i| v[i] + self.w * t[i] + ut[i])
    }

    /// `q* v q`: a parent-frame vector in this frame.
    pub fn inverse_rotate(&self, v: [f64; 3]) -> [f64; 3] {
        self.conjugate().rotate(v)
    }

    pub fn is_finite(&self) -> bool {
        [self.w, self.x, self.y, self.z]
            .iter()
            .all(|v| v.is_finite())
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A rigid transform: `p_parent = orientation · p_local + position`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: [f64; 3],
    pub orientation: Quat,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        position: [0.0; 3],
        orientation: Quat::IDENTITY,
    };

    pub fn new(position: [f64; 3], orientation: Quat) -> Pose {
        Pose {
            position,
            orientation,
        }
    }

    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.orientation.normalized().rotate(p);
        [0, 1, 2].map(|i| r[i] + self.position[i])
    }

    /// `self ∘ other` (other expressed in self's frame → other in self's parent frame).
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            position: self.transform_point(other.position),
            orientation: self
                .orientation
                .normalized()
                .mul(&other.orientation.normalized()),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.position.iter().all(|v| v.is_finite()) && self.orientation.is_finite()
    }
}

/// What a state estimator provides each control step. Joint vectors are in the bundle's joint
/// order ([`crate::Policy::joint_names`]); build one with [`crate::Policy::new_state`] and refill
/// it in place.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotState {
    /// Base pose in the world frame. Only the orientation enters the observation (projected
    /// gravity, rotating keypoint errors into the base frame); the position is used by
    /// [`RobotState::set_ee_pose_in_base`].
    pub base_pose: Pose,
    /// Linear velocity of the base-frame origin, in the base frame [m/s].
    pub base_lin_vel: [f64; 3],
    /// Base angular velocity in the base frame [rad/s] (what the IMU gyro measures).
    pub base_ang_vel: [f64; 3],
    /// Joint positions [rad] (absolute, not minus the default).
    pub joint_pos: Vec<f64>,
    /// Joint velocities [rad/s] (used only when the layout has `joint_vel`).
    pub joint_vel: Vec<f64>,
    /// End-effector frame (the robot config's `ee_link`) in the **world** frame.
    pub ee_pose: Pose,
    /// The command: target end-effector pose in the **world** frame.
    pub ee_target: Pose,
}

impl RobotState {
    /// Standing still, level, end effector on its target.
    pub fn new(num_joints: usize) -> RobotState {
        RobotState {
            base_pose: Pose::IDENTITY,
            base_lin_vel: [0.0; 3],
            base_ang_vel: [0.0; 3],
            joint_pos: vec![0.0; num_joints],
            joint_vel: vec![0.0; num_joints],
            ee_pose: Pose::IDENTITY,
            ee_target: Pose::IDENTITY,
        }
    }

    /// Sets `ee_pose` from a base-frame end-effector pose (forward kinematics), using
    /// `base_pose`: set the base pose first.
    pub fn set_ee_pose_in_base(&mut self, ee_in_base: &Pose) {
        self.ee_pose = self.base_pose.compose(ee_in_base);
    }

    /// Lengths against `num_joints` and finiteness of every field.
    pub fn validate(&self, num_joints: usize) -> Result<(), StateError> {
        for (field, n) in [
            ("joint_pos", self.joint_pos.len()),
            ("joint_vel", self.joint_vel.len()),
        ] {
            if n != num_joints {
                return Err(StateError::Length {
                    field,
                    expected: num_joints,
                    found: n,
                });
            }
        }
        let checks: [(&'static str, bool); 7] = [
            (
                "base_pose",
                self.base_pose.is_finite() && self.base_pose.orientation.norm() > 1e-6,
            ),
            (
                "base_lin_vel",
                self.base_lin_vel.iter().all(|v| v.is_finite()),
            ),
            (
                "base_ang_vel",
                self.base_ang_vel.iter().all(|v| v.is_finite()),
            ),
            ("joint_pos", self.joint_pos.iter().all(|v| v.is_finite())),
            ("joint_vel", self.joint_vel.iter().all(|v| v.is_finite())),
            (
                "ee_pose",
                self.ee_pose.is_finite() && self.ee_pose.orientation.norm() > 1e-6,
            ),
            (
                "ee_target",
                self.ee_target.is_finite() && self.ee_target.orientation.norm() > 1e-6,
            ),
        ];
        match checks.iter().find(|c| !c.1) {
            Some(&(field, _)) => Err(StateError::NonFinite { field }),
            None => Ok(()),
        }
    }
}

/// Observation groups a robot can provide (`sim_core::task::ObsGroup`, snake_case names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsGroup {
    /// Gravity direction in the base frame (unit; (0, 0, −1) when level).
    ProjectedGravity,
    BaseLinVel,
    BaseAngVel,
    /// `q − q_default`.
    JointPos,
    JointVel,
    /// The previous action, clipped but not scaled.
    PrevActions,
    /// `R_baseᵀ (ee_keypoint_k − target_keypoint_k)`, k-major, 9 values.
    KeypointError,
    /// `KeypointError`'s vectors `d` each as `d / (|d| + extra.near_keypoint_scale)`.
    KeypointErrorNear,
}

impl ObsGroup {
    pub const ALL: [ObsGroup; 8] = [
        ObsGroup::ProjectedGravity,
        ObsGroup::BaseLinVel,
        ObsGroup::BaseAngVel,
        ObsGroup::JointPos,
        ObsGroup::JointVel,
        ObsGroup::PrevActions,
        ObsGroup::KeypointError,
        ObsGroup::KeypointErrorNear,
    ];
    pub const KNOWN_NAMES: [&'static str; 8] = [
        "projected_gravity",
        "base_lin_vel",
        "base_ang_vel",
        "joint_pos",
        "joint_vel",
        "prev_actions",
        "keypoint_error",
        "keypoint_error_near",
    ];
    /// Critic-only groups of training (privileged simulator quantities).
    pub const PRIVILEGED_NAMES: [&'static str; 3] = ["added_mass", "foot_forces", "terrain_level"];

    pub fn name(self) -> &'static str {
        Self::KNOWN_NAMES[self as usize]
    }

    pub fn from_name(name: &str) -> Option<ObsGroup> {
        Self::KNOWN_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Self::ALL[i])
    }

    /// Size the group must have for a robot with `num_joints` joints.
    pub fn size(self, num_joints: usize) -> usize {
        match self {
            ObsGroup::ProjectedGravity | ObsGroup::BaseLinVel | ObsGroup::BaseAngVel => 3,
            ObsGroup::JointPos | ObsGroup::JointVel | ObsGroup::PrevActions => num_joints,
            ObsGroup::KeypointError | ObsGroup::KeypointErrorNear => 9,
        }
    }
}

/// Keypoint offsets in the end-effector frame for a cube of side `side`
/// (`sim_core::task::keypoints::offsets`): three vertices pairwise joined by face diagonals.
pub fn keypoint_offsets(side: f64) -> [[f64; 3]; 3] {
    let a = side / 2.0;
    [[a, a, a], [-a, -a, a], [a, -a, -a]]
}

/// Everything besides the state that the observation needs (from the manifest).
#[derive(Clone, Debug)]
pub(crate) struct ObsSpec {
    pub layout: Vec<(ObsGroup, usize)>,
    pub default_q: Vec<f64>,
    pub offsets: [[f64; 3]; 3],
    /// `extra.near_keypoint_scale` [m] (read only by `KeypointErrorNear`).
    pub near_scale: f64,
}

impl ObsSpec {
    pub fn dim(&self) -> usize {
        self.layout.iter().map(|g| g.1).sum()
    }

    /// Writes the observation; returns how many non-finite values were replaced by 0 (training
    /// does the same and counts them).
    pub fn build(&self, s: &RobotState, prev_action: &[f64], out: &mut [f32]) -> usize {
        let nj = self.default_q.len();
        assert_eq!(out.len(), self.dim(), "observation buffer length");
        assert_eq!(s.joint_pos.len(), nj, "state.joint_pos length");
        assert_eq!(s.joint_vel.len(), nj, "state.joint_vel length");
        assert_eq!(prev_action.len(), nj, "prev_action length");
        let base = s.base_pose.orientation.normalized();
        let mut at = 0;
        let mut sanitized = 0;
        for &(group, n) in &self.layout {
            let dst = &mut out[at..at + n];
            let mut put3 = |v: [f64; 3]| (0..3).for_each(|i| dst[i] = v[i] as f32);
            match group {
                ObsGroup::ProjectedGravity => put3(base.inverse_rotate([0.0, 0.0, -1.0])),
                ObsGroup::BaseLinVel => put3(s.base_lin_vel),
                ObsGroup::BaseAngVel => put3(s.base_ang_vel),
                ObsGroup::JointPos => {
                    for ((d, q), q0) in dst.iter_mut().zip(&s.joint_pos).zip(&self.default_q) {
                        *d = (q - q0) as f32;
                    }
                }
                ObsGroup::JointVel => {
                    for (d, v) in dst.iter_mut().zip(&s.joint_vel) {
                        *d = *v as f32;
                    }
                }
                ObsGroup::PrevActions => {
                    for (d, a) in dst.iter_mut().zip(prev_action) {
                        *d = *a as f32;
                    }
                }
                ObsGroup::KeypointError | ObsGroup::KeypointErrorNear => {
                    for (k, o) in self.offsets.iter().enumerate() {
                        let m = s.ee_pose.transform_point(*o);
                        let t = s.ee_target.transform_point(*o);
                        let d = base.inverse_rotate([m[0] - t[0], m[1] - t[1], m[2] - t[2]]);
                        // Training rounds the error to f32 before scaling it; so do we.
                        let d = d.map(|v| v as f32 as f64);
                        let gain = match group {
                            ObsGroup::KeypointErrorNear => {
                                let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                                1.0 / (len + self.near_scale)
                            }
                            _ => 1.0,
                        };
                        (0..3).for_each(|i| dst[3 * k + i] = (d[i] * gain) as f32);
                    }
                }
            }
            for v in dst.iter_mut() {
                if !v.is_finite() {
                    *v = 0.0;
                    sanitized += 1;
                }
            }
            at += n;
        }
        sanitized
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_rotation_matches_the_matrix_form() {
        // 90° about z: x → y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = Quat::from_wxyz([h, 0.0, 0.0, h]);
        let v = q.rotate([1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12);
        let back = q.inverse_rotate(v);
        assert!((back[0] - 1.0).abs() < 1e-12 && back[1].abs() < 1e-12);
        assert_eq!(Quat::from_xyzw([0.0, 0.0, h, h]), q);
        // Composition: two 90° turns about z are 180°.
        let qq = q.mul(&q);
        let w = qq.rotate([1.0, 0.0, 0.0]);
        assert!((w[0] + 1.0).abs() < 1e-12 && w[1].abs() < 1e-12);
    }

    #[test]
    fn names_round_trip_and_sizes() {
        for g in ObsGroup::ALL {
            assert_eq!(ObsGroup::from_name(g.name()), Some(g));
        }
        assert_eq!(ObsGroup::from_name("added_mass"), None);
        assert_eq!(ObsGroup::KeypointError.size(18), 9);
        assert_eq!(ObsGroup::PrevActions.size(18), 18);
    }

    #[test]
    fn level_robot_on_target_observes_gravity_only() {
        let spec = ObsSpec {
            layout: vec![
                (ObsGroup::ProjectedGravity, 3),
                (ObsGroup::JointPos, 2),
                (ObsGroup::KeypointError, 9),
            ],
            default_q: vec![0.5, -0.5],
            offsets: keypoint_offsets(0.3),
            near_scale: 0.0,
        };
        let mut s = RobotState::new(2);
        s.joint_pos = vec![0.5, -0.5];
        s.base_pose.orientation = Quat::from_wxyz([2.0, 0.0, 0.0, 0.0]); // unnormalised identity
        let mut out = vec![9.0f32; 14];
        assert_eq!(spec.build(&s, &[0.0, 0.0], &mut out), 0);
        assert_eq!(&out[..3], &[0.0, 0.0, -1.0]);
        assert!(out[3..].iter().all(|v| *v == 0.0));
        // A pure translation error of the end effector: every keypoint error equals it.
        s.ee_pose.position = [0.1, -0.2, 0.05];
        spec.build(&s, &[0.0, 0.0], &mut out);
        for k in 0..3 {
            for (i, want) in [0.1f32, -0.2, 0.05].iter().enumerate() {
                assert!((out[5 + 3 * k + i] - want).abs() < 1e-7);
            }
        }
        // Non-finite inputs become 0 and are counted.
        s.base_lin_vel = [f64::NAN; 3];
        let spec2 = ObsSpec {
            layout: vec![(ObsGroup::BaseLinVel, 3)],
            ..spec.clone()
        };
        let mut out3 = [1.0f32; 3];
        assert_eq!(spec2.build(&s, &[0.0, 0.0], &mut out3), 3);
        assert_eq!(out3, [0.0; 3]);
        assert!(matches!(
            s.validate(2),
            Err(StateError::NonFinite {
                field: "base_lin_vel"
            })
        ));
    }
}
