//! The pose-tracking task, declared as data: every number is a config value whose default is
//! the paper's (Portela et al., ICRA 2025) or, where the paper is silent, Isaac Lab's.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::robot::Robot;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    /// Episode length [s] (3 commands).
    pub episode_length: f64,
    /// A new command every this many seconds.
    pub command_period: f64,
    /// The tracking reward and the reported errors cover the last `tracking_window` seconds of
    /// each command (T_r).
    pub tracking_window: f64,
    /// Side of the keypoint cube [m].
    pub cube_side: f64,
    /// Joint targets = action_scale · a + q_default.
    pub action_scale: f64,
    /// Actions are clipped to ±action_clip before scaling (legged_gym's 100).
    pub action_clip: f64,
    /// How actions become joint targets (absent: `position`, the paper's).
    #[serde(skip_serializing_if = "ActionMode::is_position")]
    pub action_mode: ActionMode,
    pub commands: CommandConfig,
    pub observations: ObservationConfig,
    pub rewards: RewardConfig,
    pub randomization: RandomizationConfig,
    pub curriculum: CurriculumConfig,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            episode_length: 12.0,
            command_period: 4.0,
            tracking_window: 2.0,
            cube_side: 0.3,
            action_scale: 0.5,
            action_clip: 100.0,
            action_mode: ActionMode::Position,
            commands: CommandConfig::default(),
            observations: ObservationConfig::default(),
            rewards: RewardConfig::default(),
            randomization: RandomizationConfig::default(),
            curriculum: CurriculumConfig::default(),
        }
    }
}

/// How an action becomes joint position targets. In both modes the `prev_actions` observation
/// is the applied target in position-action units, `(q_target - q_default) / action_scale`, so
/// a policy always sees where its targets are.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case")]
pub enum ActionMode {
    /// `q_target = q_default + action_scale · clip(a, ±action_clip)` (the paper, legged_gym).
    Position,
    /// `q_target += max_rate · dt · clip(a, ±1)`, kept within the joint limits: the action is
    /// each target's speed as a fraction of `max_rate` [rad/s]. Targets move at a bounded rate
    /// (an arm that jumps to its solution swings the trunk), and an expert's label near its
    /// goal, `(goal - q_target) / (max_rate · dt)`, is a local, smooth function of the state,
    /// where a position label of the goal is the global inverse-kinematics map (session 7: the
    /// policy MLP fitted that to 0.4 rad RMS after 4 passes, 0.2 rad after 50; docs/RESULTS.md).
    TargetVelocity {
        max_rate: f64,
        /// Per joint group (the robot config's group names, e.g. `arm = 3.0`), a bound that
        /// replaces `max_rate` for that group's joints. Session 15 found the policy late on
        /// commands its arm alone reaches; session 16 that a faster policy's falls grow with
        /// the arm's bound and not the legs' (docs/RESULTS.md).
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        group_max_rate: BTreeMap<String, f64>,
    },
}

impl ActionMode {
    /// Target-velocity mode with one bound for every joint.
    pub fn target_velocity(max_rate: f64) -> Self {
        ActionMode::TargetVelocity {
            max_rate,
            group_max_rate: BTreeMap::new(),
        }
    }

    pub fn is_position(&self) -> bool {
        *self == ActionMode::Position
    }

    /// Each joint target's speed bound [rad/s], in the robot's actuated joint order, in
    /// target-velocity mode; none in position mode. Errors on a group the robot lacks.
    pub fn joint_max_rates(&self, robot: &Robot) -> Result<Option<Vec<f64>>, String> {
        let ActionMode::TargetVelocity {
            max_rate,
            group_max_rate,
        } = self
        else {
            return Ok(None);
        };
        let mut rates = vec![*max_rate; robot.joints.len()];
        for (group, &rate) in group_max_rate {
            let range = robot.group_ranges.get(group).ok_or_else(|| {
                format!(
                    "task.action_mode.group_max_rate.{group}: the robot has no joint group \
                     `{group}` (it has {:?})",
                    robot.group_ranges.keys().collect::<Vec<_>>()
                )
            })?;
            rates[range.clone()].fill(rate);
        }
        Ok(Some(rates))
    }
}

/// What the command asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandMode {
    /// Full pose as 3 keypoints (the paper).
    Pose,
    /// Position only: the three keypoints collapse onto the end-effector point (ablation).
    PositionOnly,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CommandConfig {
    pub mode: CommandMode,
    /// Pre-sampled fixed-base workspace poses kept.
    pub workspace_samples: usize,
    /// Concentric cylinders about the base z axis that the samples are balanced over.
    pub workspace_bins: usize,
    /// Arm configurations tried at most while filling the bins.
    pub workspace_max_tries: usize,
    /// Random body transform T∆ applied to each sampled pose.
    pub body_x: [f64; 2],
    pub body_y: [f64; 2],
    pub body_z: [f64; 2],
    /// Roll, pitch and yaw range [rad] (±π/6).
    pub body_rpy: [f64; 2],
    /// A command below the coarse terrain height + this is resampled [m].
    pub terrain_clearance: f64,
    pub max_resamples: usize,
    /// Seed of the workspace sweep (part of the cache key).
    pub workspace_seed: u64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        let s = std::f64::consts::FRAC_PI_6;
        Self {
            mode: CommandMode::Pose,
            workspace_samples: 10_000,
            workspace_bins: 5,
            workspace_max_tries: 2_000_000,
            body_x: [-0.2, 0.2],
            body_y: [-0.2, 0.2],
            body_z: [-0.3, 0.1],
            body_rpy: [-s, s],
            terrain_clearance: 0.08,
            max_resamples: 50,
            workspace_seed: 0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationConfig {
    /// Joint velocities are not in the paper's observation; on = the ablation.
    pub joint_velocities: bool,
    /// Uniform noise on the policy observation (off in evaluation).
    pub noise: bool,
    /// Half-widths of the uniform noise per group (Isaac Lab's locomotion levels).
    pub noise_lin_vel: f64,
    pub noise_ang_vel: f64,
    pub noise_gravity: f64,
    pub noise_joint_pos: f64,
    pub noise_joint_vel: f64,
    /// Asymmetric critic: add added mass, foot contact forces and terrain level to the critic's
    /// (noise-free) observation.
    pub privileged_critic: bool,
    /// Adds the `keypoint_error_near` group: each keypoint's error divided by its length plus
    /// this [m], so a centimetre near the target moves the input as much as tens of centimetres
    /// far from it (the raw error is kept). Off (absent) in the paper's layout.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub near_keypoint_error: Option<f64>,
    /// Adds the `trunk_plan` group: where the command's feet-kept plan puts the trunk
    /// (`ReachSolver::plan`), in the trunk's frame. Not in the paper (off, and then absent).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub trunk_plan: bool,
    /// Adds the `arm_plan` group: the plan's arm joints minus the measured ones. Not in the
    /// paper (off, and then absent).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub arm_plan: bool,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            joint_velocities: false,
            noise: true,
            noise_lin_vel: 0.1,
            noise_ang_vel: 0.2,
            noise_gravity: 0.05,
            noise_joint_pos: 0.01,
            noise_joint_vel: 1.5,
            privileged_critic: false,
            near_keypoint_error: None,
            trunk_plan: false,
            arm_plan: false,
        }
    }
}

/// How the tracking term measures the error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingKernel {
    /// Σ over keypoints of exp(−‖Δk‖/σ) (the paper).
    Keypoints,
    /// exp(−(Δpos + Δrot)/σ) with separate position [m] and orientation [rad] errors (the
    /// paper's comparison variant, σ = 0.15).
    PositionOrientation,
}

/// One reward term: its weight and its kernel width where it has one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Term {
    pub weight: f64,
    #[serde(default)]
    pub sigma: f64,
}

impl Term {
    const fn new(weight: f64, sigma: f64) -> Self {
        Self { weight, sigma }
    }

    /// Weight and width both zero: the term is off and says nothing.
    fn is_off(&self) -> bool {
        self.weight == 0.0 && self.sigma == 0.0
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    pub tracking_kernel: TrackingKernel,
    pub tracking: Term,
    pub progress: Term,
    /// Mean keypoint distance [m] at every step (a rate); `sigma` unused. Not in the paper
    /// (default weight 0); training run 4 uses a negative weight as a dense shaping term.
    pub keypoint_distance: Term,
    /// Feet contact force: Σ max(F − threshold, 0) when all feet touch; `sigma` unused.
    pub feet_contact_force: Term,
    pub feet_contact_threshold: f64,
    pub initial_leg_joints: Term,
    pub joint_torque: Term,
    pub joint_acceleration: Term,
    pub action_rate: Term,
    pub joint_target_limits: Term,
    /// Added once when an episode ends in failure (knee/base contact). Not in the paper
    /// (weight 0 by default); without it, a policy whose per-step penalties outweigh its
    /// rewards early in training learns to end episodes as fast as it can.
    pub termination: Term,
    /// Squared trunk speed in the tracking window (`rewards::base_motion`); `sigma` unused. Not
    /// in the paper (weight 0 by default, and then left out of the serialised config so that
    /// the hashes of configs without it stay as they were).
    #[serde(skip_serializing_if = "Term::is_off")]
    pub base_motion: Term,
    /// The trunk's nearness to the pose a feet-kept whole-body solve plans for the command
    /// (`rewards::trunk_plan`), at every step. Not in the paper (weight 0 by default, and then
    /// left out of the serialised config); on, every command costs the env the solves
    /// (4.4 ms, about 10 % of an env's step time: `benches/task.rs`).
    #[serde(skip_serializing_if = "Term::is_off")]
    pub trunk_plan: Term,
    /// Multiply every term by the policy step (Isaac Lab / legged_gym convention), so weights
    /// are per second and returns do not depend on the control rate.
    pub scale_by_dt: bool,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            tracking_kernel: TrackingKernel::Keypoints,
            tracking: Term::new(13.0, 0.05),
            progress: Term::new(80.0, 0.0),
            keypoint_distance: Term::new(0.0, 0.0),
            feet_contact_force: Term::new(0.015, 0.0),
            feet_contact_threshold: 1.0,
            initial_leg_joints: Term::new(0.4, 0.05),
            joint_torque: Term::new(-3e-5, 0.0),
            joint_acceleration: Term::new(-3e-6, 0.0),
            action_rate: Term::new(-5e-2, 0.0),
            joint_target_limits: Term::new(-1.3, 0.0),
            termination: Term::new(0.0, 0.0),
            base_motion: Term::new(0.0, 0.0),
            trunk_plan: Term::new(0.0, 0.0),
            scale_by_dt: true,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomizationConfig {
    /// Added end-effector mass U(range) [kg], inertia scaled by the mass ratio.
    pub ee_mass: bool,
    pub ee_mass_range: [f64; 2],
    /// Force impulses on the end effector, each axis U(±ee_force) [N], held one control step,
    /// every U(ee_force_interval) seconds.
    pub ee_force: bool,
    pub ee_force_max: f64,
    pub ee_force_interval: [f64; 2],
    /// Base pushes: velocity change U(±push_velocity) [m/s] in x and y every
    /// U(push_interval) seconds.
    pub base_push: bool,
    pub push_velocity: f64,
    pub push_interval: [f64; 2],
}

impl Default for RandomizationConfig {
    fn default() -> Self {
        Self {
            ee_mass: true,
            ee_mass_range: [0.0, 2.0],
            ee_force: true,
            ee_force_max: 10.0,
            ee_force_interval: [3.0, 4.0],
            base_push: true,
            push_velocity: 0.5,
            push_interval: [10.0, 15.0],
        }
    }
}

impl RandomizationConfig {
    /// Everything off (evaluation).
    pub fn none() -> Self {
        Self {
            ee_mass: false,
            ee_force: false,
            base_push: false,
            ..Default::default()
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurriculumConfig {
    /// On: the game-based curriculum moves each robot a level up or down after each episode.
    /// Off: each robot stays on the level it started on (Isaac Lab's `curriculum = False` with
    /// `max_init_level` = levels − 1: fixed random difficulties).
    pub enabled: bool,
    /// New robots start uniformly in 0..=max_init_level.
    pub max_init_level: usize,
    /// Promote when the episode's mean errors are below both [m, deg].
    pub promote_position: f64,
    pub promote_orientation_deg: f64,
    /// Demote when above both [m, deg].
    pub demote_position: f64,
    pub demote_orientation_deg: f64,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            max_init_level: 5,
            promote_position: 0.2,
            promote_orientation_deg: 20.0,
            demote_position: 0.8,
            demote_orientation_deg: 120.0,
        }
    }
}

impl TaskConfig {
    /// Whether each command needs a whole-body plan: for the `trunk_plan` reward term or for
    /// an observation group that reads the plan.
    pub fn plans_commands(&self) -> bool {
        self.rewards.trunk_plan.weight != 0.0
            || self.observations.trunk_plan
            || self.observations.arm_plan
    }

    /// Checks the values a typo could make meaningless; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("episode_length", self.episode_length),
            ("command_period", self.command_period),
            ("tracking_window", self.tracking_window),
            ("cube_side", self.cube_side),
            ("action_scale", self.action_scale),
            ("action_clip", self.action_clip),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("task.{name} must be finite and > 0, got {v}"));
            }
        }
        if let ActionMode::TargetVelocity {
            max_rate,
            group_max_rate,
        } = &self.action_mode
        {
            let rates = std::iter::once(("max_rate".to_string(), *max_rate)).chain(
                group_max_rate
                    .iter()
                    .map(|(g, &r)| (format!("group_max_rate.{g}"), r)),
            );
            for (name, rate) in rates {
                if !(rate.is_finite() && rate > 0.0) {
                    return Err(format!(
                        "task.action_mode.{name} must be finite and > 0 [rad/s], got {rate}"
                    ));
                }
            }
        }
        if let Some(scale) = self.observations.near_keypoint_error {
            if !(scale.is_finite() && scale > 0.0) {
                return Err(format!(
                    "task.observations.near_keypoint_error must be finite and > 0 [m], got {scale}"
                ));
            }
        }
        if self.tracking_window > self.command_period {
            return Err("task.tracking_window must not exceed task.command_period".into());
        }
        let c = &self.commands;
        for (name, r) in [
            ("commands.body_x", c.body_x),
            ("commands.body_y", c.body_y),
            ("commands.body_z", c.body_z),
            ("commands.body_rpy", c.body_rpy),
            (
                "randomization.ee_mass_range",
                self.randomization.ee_mass_range,
            ),
            (
                "randomization.ee_force_interval",
                self.randomization.ee_force_interval,
            ),
            (
                "randomization.push_interval",
                self.randomization.push_interval,
            ),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]) {
                return Err(format!(
                    "task.{name} must be a finite [low, high] with low <= high"
                ));
            }
        }
        if c.workspace_bins == 0 || c.workspace_samples < c.workspace_bins {
            return Err("task.commands.workspace_samples must be >= workspace_bins >= 1".into());
        }
        if self.rewards.trunk_plan.weight != 0.0
            && self.rewards.trunk_plan.sigma.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return Err(
                "task.rewards: trunk_plan.sigma must be > 0 when its weight is not 0".into(),
            );
        }
        if self.rewards.tracking.sigma <= 0.0 || self.rewards.initial_leg_joints.sigma <= 0.0 {
            return Err(
                "task.rewards: tracking.sigma and initial_leg_joints.sigma must be > 0".into(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A term added after runs were recorded stays out of the serialised config while it is
    /// off, so the recorded run hashes do not move; once on, it is written and read back.
    #[test]
    fn base_motion_is_serialised_only_when_on() {
        let off = toml::to_string(&RewardConfig::default()).unwrap();
        assert!(!off.contains("base_motion"), "{off}");
        let on = RewardConfig {
            base_motion: Term::new(-5.0, 0.0),
            ..RewardConfig::default()
        };
        let text = toml::to_string(&on).unwrap();
        assert!(text.contains("base_motion"), "{text}");
        assert_eq!(toml::from_str::<RewardConfig>(&text).unwrap(), on);
        let parsed: RewardConfig = toml::from_str("base_motion = { weight = -2.0 }").unwrap();
        assert_eq!(parsed.base_motion, Term::new(-2.0, 0.0));
    }

    /// The trunk plan is written only when on, and refused on without a width (it would pay
    /// exp(−d/0)).
    #[test]
    fn trunk_plan_is_serialised_only_when_on_and_needs_a_width() {
        assert!(!toml::to_string(&RewardConfig::default())
            .unwrap()
            .contains("trunk_plan"));
        let mut c = TaskConfig::default();
        c.rewards.trunk_plan = Term::new(4.0, 0.2);
        assert!(c.validate().is_ok());
        let text = toml::to_string(&c.rewards).unwrap();
        assert!(text.contains("trunk_plan"), "{text}");
        for sigma in [0.0, -1.0, f64::NAN] {
            c.rewards.trunk_plan.sigma = sigma;
            let e = c.validate().unwrap_err();
            assert!(e.contains("trunk_plan.sigma"), "{e}");
        }
    }

    #[test]
    fn plan_observations_are_serialised_only_when_on_and_make_the_env_plan() {
        let mut c = TaskConfig::default();
        assert!(!c.plans_commands());
        let off = toml::to_string(&c.observations).unwrap();
        assert!(!off.contains("plan"), "{off}");
        c.observations.arm_plan = true;
        assert!(c.plans_commands());
        let on = toml::to_string(&c.observations).unwrap();
        assert!(
            on.contains("arm_plan = true") && !on.contains("trunk_plan"),
            "{on}"
        );
        let back: ObservationConfig = toml::from_str(&on).unwrap();
        assert_eq!(back, c.observations);
    }
}
