//! What a command needs of a robot that keeps its feet where they stand: the kinematic floor
//! under any controller that does not step. For a target in the heading frame of the robot in
//! its default stance on flat ground:
//! - the arm alone, the trunk and legs at the stance;
//! - the whole body with the trunk bounded by the imitation expert's small bounds, and by the
//!   command sampler's body perturbation ([`CommandConfig`]'s `body_*`), each leg checked
//!   after the solve for whether it reaches its foot (diagnostics: the second ignores that
//!   the legs bound the trunk);
//! - the whole body with the feet as constraints inside the solve
//!   ([`ik::solve_feet_kept`]), within the sampler's bounds, started from the arm's own
//!   solution.
//!
//! A command is [`Need::Arm`] if the arm alone meets it, [`Need::Trunk`] if only the
//! feet-kept whole body does, else [`Need::Step`] (within [`MET_POS`] and [`MET_ORI_DEG`],
//! every foot within [`FOOT_TOLERANCE`], no knee on the ground). A local solve can miss a
//! solution that exists, so `Step` is an upper bound on the commands that need a step.
//! Nothing is simulated: an evaluation starts each command from wherever the last one left
//! the robot, so the class is that of the stance the command was drawn for, not of the
//! robot's own state then. [`ReachSolver::need`] makes only the solves the class needs;
//! [`ReachSolver::reach`] makes them all.
//!
//! [`ReachSolver::plan`] turns the same solves into a trunk pose for a robot standing anywhere:
//! the feet-kept solve's trunk, placed in the world through the frame in which the robot's
//! actual feet stand as the solver's stance's do ([`ReachSolver::stance_frame`]). The training
//! reward's `trunk_plan` term pays the trunk for being there (`rewards::trunk_plan`).

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use super::config::CommandConfig;
use super::ik::{self, IkConfig, WholeBodyIkConfig};
use crate::robot::Frame;
use crate::robot::Robot;

/// A solve meets its command within this position [m] and orientation [deg] residual.
pub const MET_POS: f64 = 0.01;
pub const MET_ORI_DEG: f64 = 5.0;
/// How far a foot may end from where it stands [m] for its leg to count as reaching.
pub const FOOT_TOLERANCE: f64 = 0.01;
/// The knee collider's radius about the knee joint and the foot sphere's radius [m]
/// (`assets/robots/alma/alma.urdf`): a feet-kept pose whose knee joint is nearer the ground
/// than the first would touch it, which ends an episode; the ground lies the second below the
/// foot points.
const KNEE_RADIUS: f64 = 0.071;
const FOOT_RADIUS: f64 = 0.031455;

/// A command's whole-body plan with the feet kept where they stand ([`ReachSolver::plan`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub need: Need,
    /// The trunk's displacement from the stance.
    pub trunk: Isometry3<f64>,
    /// The joints of the solve, policy order: the arm-only solve's for an *arm* command (legs
    /// at the stance), else the feet-kept solve's.
    pub q: Vec<f64>,
}

/// What meeting a command takes, feet kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Need {
    /// The arm alone, the trunk at its stance.
    Arm,
    /// The trunk moved too, every foot where it stands.
    Trunk,
    /// Neither: some foot would have to move.
    Step,
}

impl Need {
    pub const ALL: [Need; 3] = [Need::Arm, Need::Trunk, Need::Step];

    pub fn name(self) -> &'static str {
        match self {
            Need::Arm => "arm",
            Need::Trunk => "trunk",
            Need::Step => "step",
        }
    }

    pub fn title(self) -> &'static str {
        match self {
            Need::Arm => "the arm alone",
            Need::Trunk => "the trunk too, feet kept",
            Need::Step => "a step",
        }
    }
}

/// A solve's residual: position [m], orientation [rad], and the worst foot's miss [m] (0 for
/// the arm alone).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Residual {
    pub pos: f64,
    pub ori: f64,
    pub foot_miss: f64,
}

impl Residual {
    /// The residual of the end effector at `at` against `target` (both nominal base frame).
    fn at(target: &Isometry3<f64>, at: &Isometry3<f64>, foot_miss: f64) -> Self {
        Self {
            pos: (target.translation.vector - at.translation.vector).norm(),
            ori: (target.rotation * at.rotation.inverse()).angle(),
            foot_miss,
        }
    }

    pub fn meets(&self) -> bool {
        self.pos < MET_POS && self.ori.to_degrees() < MET_ORI_DEG
    }
}

/// One command's solves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    pub arm: Residual,
    /// The expert's own (small) trunk bounds.
    pub expert: Residual,
    /// The sampler's bounds, the legs checked after the solve.
    pub wide: Residual,
    /// The sampler's bounds, the feet kept inside the solve.
    pub kept: Residual,
    /// In `kept`'s pose, the lowest knee collider's height above the ground [m]; below zero
    /// the knee would touch it.
    pub kept_knee_clearance: f64,
}

impl Reach {
    pub fn need(&self) -> Need {
        if self.arm.meets() {
            Need::Arm
        } else {
            kept_need(&self.kept, self.kept_knee_clearance)
        }
    }
}

/// The class of a command the arm alone does not meet, from the feet-kept solve.
fn kept_need(kept: &Residual, knee_clearance: f64) -> Need {
    if kept.meets() && kept.foot_miss <= FOOT_TOLERANCE && knee_clearance >= 0.0 {
        Need::Trunk
    } else {
        Need::Step
    }
}

/// The solver for one robot and command sampler.
pub struct ReachSolver {
    robot: Arc<Robot>,
    q0: Vec<f64>,
    feet: Vec<Frame>,
    knees: Vec<Frame>,
    chains: Vec<Vec<usize>>,
    stance: Vec<Vector3<f64>>,
    /// The ground's height in the nominal base frame [m]: under the lowest foot point.
    ground: f64,
    arm: IkConfig,
    expert: WholeBodyIkConfig,
    wide: WholeBodyIkConfig,
}

impl ReachSolver {
    /// The solver for the default stance's kinematics (the evaluation's classes).
    pub fn new(robot: Arc<Robot>, sampler: &CommandConfig) -> Self {
        let q0 = robot.default_positions();
        Self::with_stance(robot, sampler, q0)
    }

    /// The stance whose feet are kept (policy order).
    pub fn stance(&self) -> &[f64] {
        &self.q0
    }

    /// The solver for the stance `q0` (policy order; e.g. `env::standing_posture`, the stance
    /// as gravity leaves it): its feet are the ones kept and its trunk the nominal base frame.
    pub fn with_stance(robot: Arc<Robot>, sampler: &CommandConfig, q0: Vec<f64>) -> Self {
        let feet = ik::foot_frames(&robot);
        let chains = feet.iter().map(|f| ik::chain_to(&robot, f.body)).collect();
        let stance = ik::feet_in_base(&robot, &feet, &q0);
        let ground = stance.iter().map(|p| p.z).fold(f64::INFINITY, f64::min) - FOOT_RADIUS;
        let knees = robot
            .config
            .knees
            .iter()
            .map(|l| *robot.model.frame(l).expect("validated by Robot::new"))
            .collect();
        let expert = WholeBodyIkConfig::default();
        let wide = WholeBodyIkConfig {
            base_x: sampler.body_x,
            base_y: sampler.body_y,
            base_z: sampler.body_z,
            base_tilt: sampler.body_rpy[1],
            base_yaw: sampler.body_rpy[1],
            ..WholeBodyIkConfig::default()
        };
        Self {
            robot,
            q0,
            feet,
            knees,
            chains,
            stance,
            ground,
            arm: IkConfig {
                iterations: 300,
                ..IkConfig::default()
            },
            expert,
            wide,
        }
    }

    /// A whole-body solve from the arm joints `start` (the trunk at its stance).
    fn whole_body(
        &self,
        target: &Isometry3<f64>,
        wb: &WholeBodyIkConfig,
        start: &[f64],
    ) -> Residual {
        let robot = &*self.robot;
        let mut q = start.to_vec();
        let delta = ik::solve_whole_body(robot, target, &mut q, wb);
        let to_trunk = delta.inverse();
        let mut miss: f64 = 0.0;
        for ((f, chain), p) in self.feet.iter().zip(&self.chains).zip(&self.stance) {
            miss = miss.max(ik::solve_foot(
                robot,
                chain,
                f,
                &(to_trunk * Point3::from(*p)).coords,
                &mut q,
            ));
        }
        Residual::at(target, &(delta * ik::ee_in_base(robot, &q)), miss)
    }

    /// The arm-only solve: its residual and joints (the start of the whole-body solves, so
    /// the trunk makes up only what the arm leaves).
    fn arm_only(&self, target: &Isometry3<f64>) -> (Residual, Vec<f64>) {
        let mut q = self.q0.clone();
        let (pos, ori) = ik::solve(&self.robot, target, &mut q, &self.arm);
        let arm = Residual {
            pos,
            ori,
            foot_miss: 0.0,
        };
        (arm, q)
    }

    /// The feet-kept solve from `start`: its residual, the lowest knee's clearance [m],
    /// the trunk's displacement δ from its stance and the solve's joints.
    fn feet_kept(
        &self,
        target: &Isometry3<f64>,
        start: Vec<f64>,
    ) -> (Residual, f64, Isometry3<f64>, Vec<f64>) {
        let robot = &*self.robot;
        let mut q = start;
        let (delta, foot_miss) = ik::solve_feet_kept(robot, target, &mut q, &self.wide);
        let kept = Residual::at(target, &(delta * ik::ee_in_base(robot, &q)), foot_miss);
        // `feet_in_base` gives any frames' origins; the knee frames' are the knee joints.
        let clearance = ik::feet_in_base(robot, &self.knees, &q)
            .iter()
            .map(|p| (delta * Point3::from(*p)).z - self.ground - KNEE_RADIUS)
            .fold(f64::INFINITY, f64::min);
        (kept, clearance, delta, q)
    }

    /// The pose of the nominal base frame (the frame the solves take targets in) for a robot
    /// whose trunk is at `base` with joints `q` (policy order): where the trunk would stand if
    /// its feet, where they are, stood as the stance's do, with its roll and pitch
    /// dropped as the command sampler's heading frame drops them.
    pub fn stance_frame(&self, base: &Isometry3<f64>, q: &[f64]) -> Isometry3<f64> {
        let feet: Vec<Vector3<f64>> = ik::feet_in_base(&self.robot, &self.feet, q)
            .iter()
            .map(|p| (base * Point3::from(*p)).coords)
            .collect();
        super::commands::heading_frame(&ik::fit_rigid(&self.stance, &feet))
    }

    /// What `target` (nominal base frame) needs and the whole-body pose that meets it: the
    /// trunk as its displacement from the stance (the identity where the arm alone meets it,
    /// else the feet-kept solve's trunk; for a *step* command, the best it found: the trunk
    /// leaning as far toward the target as the feet allow) and the joints of that solve.
    pub fn plan(&self, target: &Isometry3<f64>) -> Plan {
        let (arm, start) = self.arm_only(target);
        if arm.meets() {
            return Plan {
                need: Need::Arm,
                trunk: Isometry3::identity(),
                q: start,
            };
        }
        let (kept, clearance, trunk, q) = self.feet_kept(target, start);
        Plan {
            need: kept_need(&kept, clearance),
            trunk,
            q,
        }
    }

    /// What `target` needs, with only the solves that decide it.
    pub fn need(&self, target: &Isometry3<f64>) -> Need {
        self.plan(target).need
    }

    /// Every solve for one target (heading frame of the default stance).
    pub fn reach(&self, target: &Isometry3<f64>) -> Reach {
        let (arm, start) = self.arm_only(target);
        let expert = self.whole_body(target, &self.expert, &start);
        let wide = self.whole_body(target, &self.wide, &start);
        let (kept, kept_knee_clearance, ..) = self.feet_kept(target, start);
        Reach {
            arm,
            expert,
            wide,
            kept,
            kept_knee_clearance,
        }
    }

    /// Every target's solves, in parallel on the current rayon pool.
    pub fn reach_all(&self, targets: &[Isometry3<f64>]) -> Vec<Reach> {
        targets.par_iter().map(|t| self.reach(t)).collect()
    }

    /// Every target's class, in parallel on the current rayon pool.
    pub fn need_all(&self, targets: &[Isometry3<f64>]) -> Vec<Need> {
        targets.par_iter().map(|t| self.need(t)).collect()
    }
}

/// The end effector of the default stance's arm stretched out as far forward as it goes (the
/// elbow straight, the shoulder swept in 0.05 rad steps), moved `beyond` [m] further ahead in
/// the base frame: past the arm's reach for `beyond` > 0, within the trunk's for a few cm
/// (the tests' trunk-class target).
pub fn past_the_arm(robot: &Robot, beyond: f64) -> Isometry3<f64> {
    let joint = |n: &str| robot.joints.iter().position(|j| j.name == n);
    let (Some(sh), Some(el)) = (joint("SH_FLE"), joint("EL_FLE")) else {
        return ik::ee_in_base(robot, &robot.default_positions());
    };
    let mut q = robot.default_positions();
    q[el] = 0.0;
    let forward = |s: f64| {
        let mut q = q.clone();
        q[sh] = s;
        ik::ee_in_base(robot, &q).translation.x
    };
    q[sh] = (-30..=30)
        .map(|k| k as f64 * 0.05)
        .max_by(|a, b| forward(*a).total_cmp(&forward(*b)))
        .unwrap_or(q[sh]);
    let mut target = ik::ee_in_base(robot, &q);
    target.translation.x += beyond;
    target
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::load_robot;

    #[test]
    fn a_pose_the_arm_reaches_needs_the_arm_one_past_its_reach_the_trunk_one_far_off_a_step() {
        let robot = Arc::new(load_robot("builtin:alma").unwrap());
        let solver = ReachSolver::new(robot.clone(), &CommandConfig::default());
        let joint = |n: &str| robot.joints.iter().position(|j| j.name == n).unwrap();
        let (sh, el) = (joint("SH_FLE"), joint("EL_FLE"));

        // The default arm bent a little: the arm alone meets it, exactly.
        let mut q = robot.default_positions();
        q[sh] += 0.3;
        q[el] -= 0.4;
        let target = ik::ee_in_base(&robot, &q);
        let r = solver.reach(&target);
        assert!(r.arm.pos < 1e-3, "{r:?}");
        assert_eq!(r.need(), Need::Arm);
        assert_eq!(solver.need(&target), Need::Arm);

        // The arm stretched out as far forward as it goes, then the target 6 cm further on:
        // past the arm's reach, within the trunk's.
        let mut target = past_the_arm(&robot, 0.06);
        let r = solver.reach(&target);
        assert!(r.arm.pos > 0.03, "{r:?}");
        assert!(
            r.kept.meets() && r.kept.foot_miss <= FOOT_TOLERANCE,
            "{r:?}"
        );
        assert!(r.kept_knee_clearance > 0.0, "{r:?}");
        assert_eq!(r.need(), Need::Trunk);
        assert_eq!(solver.need(&target), Need::Trunk);

        // Two metres ahead: no stance reaches it.
        target.translation.x += 2.0;
        let r = solver.reach(&target);
        assert!(r.kept.pos > 1.0, "{r:?}");
        assert_eq!(r.need(), Need::Step);
        assert_eq!(solver.need(&target), Need::Step);
    }

    #[test]
    fn the_stance_frame_is_the_trunk_of_a_default_stance_and_a_plan_meets_its_target() {
        let robot = Arc::new(load_robot("builtin:alma").unwrap());
        let solver = ReachSolver::new(robot.clone(), &CommandConfig::default());
        let q0 = robot.default_positions();
        let at = Isometry3::from_parts(
            nalgebra::Translation3::new(1.0, -2.0, 0.3),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 0.8),
        );
        let frame = solver.stance_frame(&at, &q0);
        assert!((frame.translation.vector - at.translation.vector).norm() < 1e-9);
        assert!(frame.rotation.angle_to(&at.rotation) < 1e-9);
        // The trunk tilted and lowered with the feet where they were: the frame stays with the
        // feet, level, at the heading they give.
        let mut q = q0.clone();
        let mut dq = q.clone();
        let delta = Isometry3::from_parts(
            nalgebra::Translation3::new(0.03, 0.0, -0.05),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.1, 0.0),
        );
        let to_trunk = delta.inverse();
        for (f, chain) in solver.feet.iter().zip(&solver.chains) {
            let p = ik::feet_in_base(&robot, std::slice::from_ref(f), &q0)[0];
            ik::solve_foot(
                &robot,
                chain,
                f,
                &(to_trunk * Point3::from(p)).coords,
                &mut dq,
            );
        }
        q.copy_from_slice(&dq);
        let moved = solver.stance_frame(&(at * delta), &q);
        assert!(
            (moved.translation.vector - at.translation.vector).norm() < 2e-3,
            "{moved:?}"
        );
        assert!(moved.rotation.angle_to(&at.rotation) < 1e-3);

        // A target 6 cm past the arm stretched forward: the planned trunk carries the arm there.
        let target = past_the_arm(&robot, 0.06);
        let plan = solver.plan(&target);
        let delta = plan.trunk;
        assert_eq!(plan.need, Need::Trunk);
        // Mostly by pitching the trunk forward, nose down: the arm's mount is high above it.
        assert!(
            delta.translation.vector.norm() + delta.rotation.angle() > 0.1,
            "{delta:?}"
        );
        assert!((delta.rotation * Vector3::x()).z < -0.1, "{delta:?}");
        let plan = solver.plan(&ik::ee_in_base(&robot, &q0));
        assert_eq!((plan.need, plan.trunk), (Need::Arm, Isometry3::identity()));
        // The arm-only solve of the arm's own pose leaves the arm where it is.
        let arm: Vec<usize> = robot.group("arm").collect();
        assert!(
            arm.iter().all(|&j| (plan.q[j] - q0[j]).abs() < 1e-3),
            "{:?}",
            plan.q
        );
    }
}
