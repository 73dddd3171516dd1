//! Observation layout (named groups, in order) and how a group's values are built from the
//! robot state. The layout travels in the exported policy's manifest, so deployment builds the
//! same vector index by index.

use nalgebra::{Isometry3, Point3, UnitQuaternion};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::config::ObservationConfig;
use crate::physics::RobotState;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsGroup {
    /// Gravity direction in the base frame.
    ProjectedGravity,
    /// Base linear velocity in the base frame [m/s].
    BaseLinVel,
    /// Base angular velocity in the base frame [rad/s].
    BaseAngVel,
    /// Joint positions minus the default stance, policy joint order [rad].
    JointPos,
    /// Joint velocities [rad/s] (off by default, as in the paper).
    JointVel,
    /// The previous policy action (before scaling).
    PrevActions,
    /// Measured minus target keypoints, base frame, keypoint-major (k0 xyz, k1 xyz, k2 xyz) [m].
    KeypointError,
    /// `KeypointError`'s vectors each divided by their length plus
    /// `ObservationConfig::near_keypoint_error` (see [`keypoint_error_near`]).
    KeypointErrorNear,
    /// Where the command's feet-kept plan puts the trunk, in the trunk's frame: position [m]
    /// then rotation vector [rad] (zeros on the plan).
    TrunkPlan,
    /// The plan's arm joints minus the measured ones [rad].
    ArmPlan,
    /// Privileged (critic only): added end-effector mass [kg].
    AddedMass,
    /// Privileged (critic only): normal force per foot [N / 100].
    FootForces,
    /// Privileged (critic only): terrain level / number of levels.
    TerrainLevel,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsLayout {
    pub groups: Vec<(ObsGroup, usize)>,
}

impl ObsLayout {
    pub fn policy(config: &ObservationConfig, num_joints: usize) -> Self {
        let mut groups = vec![
            (ObsGroup::ProjectedGravity, 3),
            (ObsGroup::BaseLinVel, 3),
            (ObsGroup::BaseAngVel, 3),
            (ObsGroup::JointPos, num_joints),
        ];
        if config.joint_velocities {
            groups.push((ObsGroup::JointVel, num_joints));
        }
        groups.push((ObsGroup::PrevActions, num_joints));
        groups.push((ObsGroup::KeypointError, 9));
        if config.near_keypoint_error.is_some() {
            groups.push((ObsGroup::KeypointErrorNear, 9));
        }
        if config.trunk_plan {
            groups.push((ObsGroup::TrunkPlan, 6));
        }
        if config.arm_plan {
            groups.push((ObsGroup::ArmPlan, num_arm_joints(num_joints)));
        }
        Self { groups }
    }

    pub fn critic(config: &ObservationConfig, num_joints: usize, num_feet: usize) -> Self {
        let mut layout = Self::policy(config, num_joints);
        if config.privileged_critic {
            layout.groups.push((ObsGroup::AddedMass, 1));
            layout.groups.push((ObsGroup::FootForces, num_feet));
            layout.groups.push((ObsGroup::TerrainLevel, 1));
        }
        layout
    }

    pub fn dim(&self) -> usize {
        self.groups.iter().map(|g| g.1).sum()
    }

    /// Offset of a group in the vector, if present.
    pub fn offset(&self, group: ObsGroup) -> Option<usize> {
        self.columns(group).map(|c| c.start)
    }

    /// The columns a group takes in the vector, if present.
    pub fn columns(&self, group: ObsGroup) -> Option<std::ops::Range<usize>> {
        let mut at = 0;
        for &(g, n) in &self.groups {
            if g == group {
                return Some(at..at + n);
            }
            at += n;
        }
        None
    }
}

/// The arm's joints are the policy order's last six (legs first, then arm; the env refuses
/// `arm_plan` on a robot whose arm group is not).
fn num_arm_joints(num_joints: usize) -> usize {
    num_joints.min(6)
}

/// The `TrunkPlan` group: `plan` (a world pose) seen from the trunk at `base`, as position
/// then rotation vector, into `out[..6]`.
pub fn trunk_plan(base: &Isometry3<f64>, plan: &Isometry3<f64>, out: &mut [f32]) {
    let rel = base.inverse() * plan;
    let r = rel.rotation.scaled_axis();
    for i in 0..3 {
        out[i] = rel.translation.vector[i] as f32;
        out[3 + i] = r[i] as f32;
    }
}

/// The `KeypointError` group: measured minus target keypoints, rotated into the base frame
/// by `base_inv`, keypoint-major, into `out[..9]`.
pub fn keypoint_error(
    base_inv: &UnitQuaternion<f64>,
    ee: &[Point3<f64>; 3],
    target: &[Point3<f64>; 3],
    out: &mut [f32],
) {
    for k in 0..3 {
        let d = base_inv * (ee[k] - target[k]);
        (0..3).for_each(|i| out[3 * k + i] = d[i] as f32);
    }
}

/// The `KeypointErrorNear` group from `KeypointError`'s nine values, in place: each keypoint's
/// vector `d` becomes `d / (|d| + scale)`. About `d / scale` within a few centimetres of the
/// target, a unit vector far from it: the raw error of a 2 cm miss is a twentieth of a 40 cm
/// one's and easy for a network to ignore beside it; this one is half of it.
pub fn keypoint_error_near(scale: f64, values: &mut [f32]) {
    for d in values.chunks_exact_mut(3) {
        let len = d.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        let gain = 1.0 / (len + scale);
        d.iter_mut().for_each(|v| *v = (*v as f64 * gain) as f32);
    }
}

/// What an observation is built from besides the robot state.
pub struct ObsInputs<'a> {
    pub state: &'a RobotState,
    pub default_q: &'a [f64],
    pub prev_action: &'a [f64],
    pub ee_keypoints: &'a [Point3<f64>; 3],
    pub target_keypoints: &'a [Point3<f64>; 3],
    pub added_mass: f64,
    pub terrain_level: f64,
    /// `ObservationConfig::near_keypoint_error` (read only by `KeypointErrorNear`).
    pub near_keypoint_scale: f64,
    /// The command's plan: the trunk's world pose and the joints (policy order), read by
    /// `TrunkPlan` and `ArmPlan`; `None` (zeros written) where the env plans none.
    pub plan: Option<(&'a Isometry3<f64>, &'a [f64])>,
}

/// Writes the observation into `out` (length `layout.dim()`); adds uniform noise when `noise`
/// is given. Non-finite values are written as 0 and reported through the return value.
pub fn build<R: Rng>(
    layout: &ObsLayout,
    inp: &ObsInputs,
    noise: Option<(&ObservationConfig, &mut R)>,
    out: &mut [f32],
) -> bool {
    let base_inv: UnitQuaternion<f64> = inp.state.base_rot.inverse();
    let s = inp.state;
    let mut at = 0;
    let mut finite = true;
    let mut noise = noise;
    for &(group, n) in &layout.groups {
        let dst = &mut out[at..at + n];
        let amp = |c: &ObservationConfig| match group {
            ObsGroup::ProjectedGravity => c.noise_gravity,
            ObsGroup::BaseLinVel => c.noise_lin_vel,
            ObsGroup::BaseAngVel => c.noise_ang_vel,
            ObsGroup::JointPos => c.noise_joint_pos,
            ObsGroup::JointVel => c.noise_joint_vel,
            _ => 0.0,
        };
        let mut put = |i: usize, v: f64| dst[i] = v as f32;
        match group {
            ObsGroup::ProjectedGravity => (0..3).for_each(|i| put(i, s.projected_gravity[i])),
            ObsGroup::BaseLinVel => (0..3).for_each(|i| put(i, s.base_lin_vel[i])),
            ObsGroup::BaseAngVel => (0..3).for_each(|i| put(i, s.base_ang_vel[i])),
            ObsGroup::JointPos => (0..n).for_each(|i| put(i, s.q[i] - inp.default_q[i])),
            ObsGroup::JointVel => (0..n).for_each(|i| put(i, s.qd[i])),
            ObsGroup::PrevActions => (0..n).for_each(|i| put(i, inp.prev_action[i])),
            ObsGroup::KeypointError => {
                keypoint_error(&base_inv, inp.ee_keypoints, inp.target_keypoints, dst)
            }
            ObsGroup::KeypointErrorNear => {
                keypoint_error(&base_inv, inp.ee_keypoints, inp.target_keypoints, dst);
                keypoint_error_near(inp.near_keypoint_scale, dst);
            }
            ObsGroup::TrunkPlan => match inp.plan {
                Some((trunk, _)) => trunk_plan(&s.base_pose(), trunk, dst),
                None => dst.fill(0.0),
            },
            ObsGroup::ArmPlan => match inp.plan {
                Some((_, q)) => {
                    let from = q.len() - n;
                    (0..n).for_each(|i| put(i, q[from + i] - s.q[from + i]))
                }
                None => dst.fill(0.0),
            },
            ObsGroup::AddedMass => put(0, inp.added_mass),
            ObsGroup::FootForces => (0..n).for_each(|i| put(i, s.foot_force[i] / 100.0)),
            ObsGroup::TerrainLevel => put(0, inp.terrain_level),
        }
        if let Some((c, rng)) = noise.as_mut() {
            let a = amp(c) as f32;
            if a > 0.0 {
                dst.iter_mut().for_each(|v| *v += rng.random_range(-a..=a));
            }
        }
        for v in dst.iter_mut() {
            if !v.is_finite() {
                *v = 0.0;
                finite = false;
            }
        }
        at += n;
    }
    finite
}
