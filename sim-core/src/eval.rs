//! Evaluation on a fixed, seedable command set, so different controllers (a trained policy,
//! the IK baseline, ablations) are measured on the same commands. Commands are spread over the
//! env batch, three per 12 s episode as in training, and each is scored over its last 2 s.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::task::commands::body_transform;
use crate::task::config::CommandConfig;
use crate::task::ik::{self, IkConfig, WholeBodyIkConfig};
use crate::task::keypoints::pose_error;
use crate::task::reach::Need;
use crate::task::statics::Statics;
use crate::task::{CommandRecord, PoseTrackingEnv, Workspace};

/// `n` commands relative to the robot's heading frame at the moment each starts:
/// T∆ · (workspace pose), exactly as the training sampler draws them.
pub fn command_set(
    workspace: &Workspace,
    config: &CommandConfig,
    n: usize,
    seed: u64,
) -> Vec<Isometry3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| draw_command(workspace, config, &mut rng))
        .collect()
}

/// One command relative to the heading frame: T∆ · (workspace pose).
fn draw_command(
    workspace: &Workspace,
    config: &CommandConfig,
    rng: &mut ChaCha8Rng,
) -> Isometry3<f64> {
    body_transform(config, &mut *rng) * workspace.draw(&mut *rng)
}

/// Something that turns observations into actions for a whole batch.
pub trait Controller {
    /// Writes `env.num_envs() × env.action_dim()` actions for the current observations.
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]);
}

/// The zero action: the default stance with the arm raised.
pub struct ZeroAction;

impl Controller for ZeroAction {
    fn act(&mut self, _env: &PoseTrackingEnv, actions: &mut [f32]) {
        actions.iter_mut().for_each(|a| *a = 0.0);
    }
}

/// Model-based baseline: damped-least-squares IK of the arm alone, legs held at the default
/// stance, what a fixed-base command set reduces to. Each command's IK starts from the
/// default arm pose, so redundancy cannot drift; a small integral term removes the PD's sag.
pub struct ArmIk {
    config: IkConfig,
    state: Vec<(Isometry3<f64>, Vec<f64>, Vec<f64>)>,
}

impl ArmIk {
    pub fn new(num_envs: usize) -> Self {
        Self {
            config: IkConfig::default(),
            state: vec![(Isometry3::identity(), Vec::new(), Vec::new()); num_envs],
        }
    }
}

impl Controller for ArmIk {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let robot = &env.shared.robot;
        let q0 = robot.default_positions();
        let nj = q0.len();
        let scale = env.shared.config.action_scale;
        let legs = robot.group("legs").end;
        let config = &self.config;
        // Each env's solve is independent (up to 100 DLS iterations of the arm's kinematics),
        // and costs more than a physics step: spread the envs over the rayon pool like the
        // env step does.
        self.state
            .par_iter_mut()
            .zip(actions.par_chunks_mut(nj))
            .enumerate()
            .for_each(|(i, ((target, q_ref, offset), a))| {
                let s = env.sim(i).state();
                if *target != env.target(i) || q_ref.is_empty() {
                    *target = env.target(i);
                    *q_ref = q0.clone();
                    *offset = vec![0.0; nj];
                }
                let base = s.base_pose();
                let mut q = q_ref.clone();
                q[..legs].copy_from_slice(&s.q[..legs]);
                ik::solve(robot, &(base.inverse() * *target), &mut q, config);
                a.iter_mut().for_each(|v| *v = 0.0);
                for j in robot.group("arm") {
                    integrate_sag(&mut offset[j], q[j] - s.q[j]);
                    a[j] = ((q[j] + offset[j] - q0[j]) / scale) as f32;
                }
            });
    }
}

/// Integral action against the PD's steady-state sag under gravity, on joint error `e`; only
/// near the solution, so a large move does not wind it up.
fn integrate_sag(offset: &mut f64, e: f64) {
    if e.abs() < 0.05 {
        *offset = (*offset + 0.1 * e).clamp(-0.2, 0.2);
    }
}

/// Model-based controller with the feet fixed, the imitation expert: once per command a
/// weighted whole-body IK picks a trunk displacement (within bounds, dearer than the arm, the
/// centre of mass kept near the support centre) and arm joints that meet the command, and leg
/// IK turns the trunk pose into leg joints (shrinking the trunk motion until every foot can
/// stay put). Each step the arm re-solves from the measured trunk, warm-started at the plan, so
/// it absorbs the trunk's sag and sway without drifting along its null space; all joint targets
/// move toward their goals at a bounded rate (an arm that jumps to its solution throws the
/// robot over), with a small integral term on the arm against the PD's sag; in a
/// target-velocity env it returns the goals, for [`TowardGoal`] to steer toward. With
/// [`WholeBodyIkConfig::arm_only`] the trunk stays at its stance.
pub struct WholeBodyIk {
    config: WholeBodyIkConfig,
    state: Vec<WbState>,
}

#[derive(Clone, Default)]
struct WbState {
    target: Option<Isometry3<f64>>,
    /// The plan's joint targets (policy order).
    plan: Vec<f64>,
    /// The rate-limited targets sent so far.
    sent: Vec<f64>,
    /// Arm integral terms.
    offset: Vec<f64>,
}

impl WholeBodyIk {
    pub fn new(num_envs: usize, config: WholeBodyIkConfig) -> Self {
        Self {
            config,
            state: vec![WbState::default(); num_envs],
        }
    }
}

/// Joint targets (policy order) that put the end effector at `target` (world) with the feet
/// where they stand in `s`.
fn whole_body_plan(
    config: &WholeBodyIkConfig,
    robot: &crate::robot::Robot,
    s: &crate::physics::RobotState,
    target: &Isometry3<f64>,
) -> Vec<f64> {
    let q0 = robot.default_positions();
    let base = s.base_pose();
    // Points, not vectors: `Isometry * Vector3` would only rotate.
    let feet = ik::foot_frames(robot);
    let world: Vec<_> = ik::feet_in_base(robot, &feet, &s.q)
        .into_iter()
        .map(|p| (base * Point3::from(p)).coords)
        .collect();
    // The trunk pose that would put the default stance's feet where the feet are.
    let frame = ik::fit_rigid(&ik::feet_in_base(robot, &feet, &q0), &world);
    let local = frame.inverse() * target;
    let mut q_wb = q0.clone();
    let delta = ik::solve_whole_body(robot, &local, &mut q_wb, config);
    let chains: Vec<_> = feet.iter().map(|f| ik::chain_to(robot, f.body)).collect();
    // A trunk pose some foot cannot follow would drag that foot: shrink the trunk motion
    // toward none until every leg reaches, and let the arm make up the rest.
    let mut q = q_wb.clone();
    for share in [1.0, 0.7, 0.4, 0.0] {
        q.copy_from_slice(&q_wb);
        let d = Isometry3::identity().lerp_slerp(&delta, share);
        if share < 1.0 {
            ik::solve(robot, &(d.inverse() * local), &mut q, &config.arm);
        }
        let to_trunk = (frame * d).inverse();
        let mut worst: f64 = 0.0;
        for ((f, chain), w) in feet.iter().zip(&chains).zip(&world) {
            worst = worst.max(ik::solve_foot(
                robot,
                chain,
                f,
                &(to_trunk * Point3::from(*w)).coords,
                &mut q,
            ));
        }
        if worst < 5e-3 {
            break;
        }
    }
    q
}

impl Controller for WholeBodyIk {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let robot = &env.shared.robot;
        let q0 = robot.default_positions();
        let nj = q0.len();
        let scale = env.shared.config.action_scale;
        let config = &self.config;
        // In a target-velocity env the outputs are goals (see [`TowardGoal`]), which the env
        // approaches at its own bounded rate.
        let max_step = match env.max_rates() {
            Some(_) => f64::INFINITY,
            None => config.max_rate * env.control_dt(),
        };
        let legs = robot.group("legs").end;
        let arm_config = IkConfig::default();
        self.state
            .par_iter_mut()
            .zip(actions.par_chunks_mut(nj))
            .enumerate()
            .for_each(|(i, (st, a))| {
                let s = env.sim(i).state();
                let target = env.target(i);
                if st.target != Some(target) {
                    st.target = Some(target);
                    st.plan = whole_body_plan(config, robot, s, &target);
                    st.offset = vec![0.0; nj];
                    // A new episode starts from the bank's state, held by the zero action
                    // (default targets): rate-limit from those, not from the sagged joints.
                    if st.sent.is_empty() || env.command_index(i) == 0 {
                        st.sent = q0.clone();
                    }
                }
                let base = s.base_pose();
                let mut goal = st.plan.clone();
                goal[..legs].copy_from_slice(&s.q[..legs]);
                ik::solve(robot, &(base.inverse() * target), &mut goal, &arm_config);
                goal[..legs].copy_from_slice(&st.plan[..legs]);
                for j in 0..nj {
                    st.sent[j] += (goal[j] - st.sent[j]).clamp(-max_step, max_step);
                    // Integral action on the arm only, once its targets have arrived: the legs
                    // close a kinematic loop through the ground, where per-joint integrators
                    // fight each other and tipped the robot over.
                    if j >= legs && st.sent[j] == goal[j] {
                        integrate_sag(&mut st.offset[j], goal[j] - s.q[j]);
                    }
                    a[j] = ((st.sent[j] + st.offset[j] - q0[j]) / scale) as f32;
                }
            });
    }
}

/// Gains of [`ArmRate`].
#[derive(Clone, Debug)]
pub struct ArmRateConfig {
    /// The DLS step's damping and orientation weight, and the goal solve's iterations.
    pub arm: IkConfig,
    /// Target speed per unit of remaining joint-space step [1/s]: the end effector closes its
    /// error with this time constant's inverse while the targets' rate is not saturated.
    pub gain: f64,
    /// How far a target may lead its measured joint (the PD's sag under load needs some lead)
    /// before the lead beyond is bled off [rad], so a blocked joint does not wind up.
    pub lead: f64,
    /// The near zone: within this position [m] and orientation [rad] error only the local law
    /// acts; beyond twice either only the steering toward the goal; blended between. In task
    /// space, not joint space, so a wrist a whole turn from the goal's is not steered back.
    /// (64 flat evaluation commands, 0-2 kg: 0.3 m / 1 rad 14.1 cm / 13.2° with 6 failed, 0.5 m
    /// / 1.5 rad 14.7 cm / 13.5° with 2, 0.8 m / 2 rad 18.3 cm / 18.1°, the local law alone
    /// 27.9 cm / 26.5°; the wider zone makes more of each trajectory local, so learnable.)
    pub near_pos: f64,
    pub near_rot: f64,
    /// Joint speed bound in a position env [rad/s] (a target-velocity env has its own).
    pub max_rate: f64,
    /// The share of [`Relabel`] commands drawn from the whole workspace (the rest near the end
    /// effector).
    pub far_relabels: f64,
    /// Which commands the expert is trusted on ([`Relabel::trusted`]): those whose arm-only
    /// IK goal ends within this position [m] and orientation [rad] of the command. `None`
    /// trusts every command. An arm-only expert cannot meet a command its arm cannot reach;
    /// imitated there, it teaches a policy to stop using its trunk (docs/RESULTS.md,
    /// session 14).
    pub trust_within: Option<(f64, f64)>,
}

impl Default for ArmRateConfig {
    fn default() -> Self {
        Self {
            arm: IkConfig::default(),
            gain: 4.0,
            lead: 0.15,
            near_pos: 0.5,
            near_rot: 1.5,
            max_rate: 1.8,
            far_relabels: 0.25,
            trust_within: None,
        }
    }
}

/// Resolved-rate arm control (differential IK), the local expert: near the command every arm
/// target moves at `gain · Jᵀ(JJᵀ + λ²I)⁻¹ e`, with `e` the measured end-effector pose error in
/// the base frame and `J` the arm's Jacobian at the measured joints; far from it (in task
/// space, see [`ArmRateConfig::near_pos`]) the targets steer toward an IK solution solved once
/// per command from the default arm pose, because the local law alone stalls at joint limits
/// on commands behind and below the trunk. The legs' targets return to the stance; all target
/// speeds are bounded. Near the command its action is a function of the state at hand that is
/// zero where the error is zero: integrating it removes the PD's sag, and a policy imitating it inherits a fixed point
/// at the command rather than at its own estimate of an IK solution. It writes target
/// velocities in a target-velocity env and integrated targets in a position env (so it runs as
/// a baseline in either).
pub struct ArmRate {
    config: ArmRateConfig,
    /// Per env: its command's goal.
    goals: Vec<Goal>,
}

/// An [`ArmRate`] env's command and what was solved for it.
#[derive(Clone)]
struct Goal {
    target: Isometry3<f64>,
    /// The IK goal (policy order); empty until the first command.
    joints: Vec<f64>,
    /// See [`ArmRateConfig::trust_within`].
    trusted: bool,
}

impl ArmRate {
    pub fn new(num_envs: usize, config: ArmRateConfig) -> Self {
        Self {
            config,
            goals: vec![
                Goal {
                    target: Isometry3::identity(),
                    joints: Vec::new(),
                    trusted: true,
                };
                num_envs
            ],
        }
    }

    /// The IK goal (policy order) for `target` (env-world frame) from env `i`'s state: the arm
    /// solved from its default pose, the legs as they stand; and whether the expert is trusted
    /// on `target` (the goal's residual within [`ArmRateConfig::trust_within`]).
    fn goal_for(
        &self,
        env: &PoseTrackingEnv,
        i: usize,
        target: &Isometry3<f64>,
    ) -> (Vec<f64>, bool) {
        let robot = &env.shared.robot;
        let arm_start = robot.group("arm").start;
        let s = env.sim(i).state();
        let base = s.base_pose();
        let mut goal = robot.default_positions();
        goal[..arm_start].copy_from_slice(&s.q[..arm_start]);
        let (pos, rot) = ik::solve(
            robot,
            &(base.inverse() * target),
            &mut goal,
            &self.config.arm,
        );
        let trusted = self
            .config
            .trust_within
            .is_none_or(|(p, r)| pos <= p && rot <= r);
        (goal, trusted)
    }

    /// Env `i`'s action toward `target` (env-world frame) from the state at hand, given the
    /// target's IK goal (`None`: the local law only, and `false` back when the target lies
    /// outside the near zone, where the goal is needed).
    fn action(
        &self,
        env: &PoseTrackingEnv,
        i: usize,
        target: &Isometry3<f64>,
        goal: Option<&[f64]>,
        a: &mut [f32],
    ) -> bool {
        let config = &self.config;
        let robot = &env.shared.robot;
        let q0 = robot.default_positions();
        let c = &env.shared.config;
        let env_rates = env.max_rates();
        let arm = robot.group("arm");
        let s = env.sim(i).state();
        let t = env.joint_targets(i);
        let base = s.base_pose();
        let arm_joints: Vec<usize> = arm.clone().collect();
        let mut q = s.q.clone();
        let step = ik::dls_step(
            robot,
            &arm_joints,
            &(base.inverse() * target),
            &mut q,
            &config.arm,
        );
        // How far the end effector is from the command, in units of the near zone.
        let far = step.as_ref().map_or(f64::INFINITY, |(_, e)| {
            let pos = Vector3::new(e[0], e[1], e[2]).norm();
            let rot = e.fixed_rows::<3>(3).norm() / config.arm.rot_weight;
            (pos / config.near_pos).max(rot / config.near_rot)
        });
        let w = (far - 1.0).clamp(0.0, 1.0);
        if w > 0.0 && goal.is_none() {
            return false;
        }
        for j in 0..q0.len() {
            let rate = if arm.contains(&j) {
                let lead = t[j] - s.q[j];
                let excess = lead - lead.clamp(-config.lead, config.lead);
                let local = step
                    .as_ref()
                    .map_or(0.0, |(dq, _)| dq[j - arm.start] - excess);
                let toward = goal.map_or(0.0, |g| g[j] - t[j]);
                config.gain * (w * toward + (1.0 - w) * local)
            } else {
                config.gain * (q0[j] - t[j])
            };
            let max_rate = env_rates.map_or(config.max_rate, |r| r[j]);
            let r = rate.clamp(-max_rate, max_rate);
            a[j] = match env_rates {
                Some(_) => (r / max_rate) as f32,
                None => {
                    let (lo, hi) = ik::joint_limits(robot, j);
                    let next = (t[j] + r * env.control_dt()).clamp(lo, hi);
                    ((next - q0[j]) / c.action_scale) as f32
                }
            };
        }
        true
    }
}

impl Controller for ArmRate {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let nj = env.action_dim();
        let mut goals = std::mem::take(&mut self.goals);
        let this = &*self;
        goals
            .par_iter_mut()
            .zip(actions.par_chunks_mut(nj))
            .enumerate()
            .for_each(|(i, (g, a))| {
                if g.target != env.target(i) || g.joints.is_empty() {
                    g.target = env.target(i);
                    (g.joints, g.trusted) = this.goal_for(env, i, &g.target);
                }
                this.action(env, i, &g.target, Some(&g.joints), a);
            });
        self.goals = goals;
    }
}

/// An expert that can label the state at hand for commands other than the env's own, so
/// imitation sees many commands per visited state instead of the one being tracked (session 8:
/// with one command per trajectory the policy fitted its data to MSE 0.04 and its own new
/// states no better than a zero output).
pub trait Relabel: Controller {
    /// Draws another command for env `i`, rewrites the keypoint-error part of
    /// its observation row `obs` for it, writes the expert's action for it into `label`, and
    /// returns the command (env-world frame). Those that cannot (the default) return `None`.
    fn relabel(
        &self,
        _env: &PoseTrackingEnv,
        _i: usize,
        _rng: &mut ChaCha8Rng,
        _obs: &mut [f32],
        _label: &mut [f32],
    ) -> Option<Isometry3<f64>> {
        None
    }

    /// Whether the label the last [`Controller::act`] wrote for env `i` may be imitated:
    /// `false` where the expert cannot meet env `i`'s command itself (the default trusts
    /// every command).
    fn trusted(&self, _i: usize) -> bool {
        true
    }

    /// Whether an action of this expert is a correction to add to the imitating policy's own
    /// action (the label is then their sum; the env clips what it executes), rather than an
    /// action to copy.
    fn corrects(&self) -> bool {
        false
    }
}

/// A goal-steering expert's label depends on the goal it solved for its own command.
impl<C: Controller> Relabel for TowardGoal<C> {}

impl Relabel for ArmRate {
    fn trusted(&self, i: usize) -> bool {
        self.goals.get(i).is_none_or(|g| g.trusted)
    }

    /// A share `far_relabels` of commands drawn from the workspace as the evaluation draws them
    /// (their goal solved, the far law's labels), the rest within the near zone (the local law
    /// alone), position and angle offsets uniform in magnitude so small errors, where precision
    /// is won, are common. Either kind yields no label for a drawn command the expert is not
    /// trusted on ([`ArmRateConfig::trust_within`]).
    fn relabel(
        &self,
        env: &PoseTrackingEnv,
        i: usize,
        rng: &mut ChaCha8Rng,
        obs: &mut [f32],
        label: &mut [f32],
    ) -> Option<Isometry3<f64>> {
        use rand::Rng;
        if rng.random::<f64>() < self.config.far_relabels {
            let s = env.sim(i).state();
            let base = s.base_pose();
            let target = crate::task::commands::heading_frame(&base)
                * draw_command(&env.shared.workspace, &env.shared.config.commands, rng);
            let (goal, trusted) = self.goal_for(env, i, &target);
            if !trusted {
                return None;
            }
            self.action(env, i, &target, Some(&goal), label);
            env.observe_other_target(i, &target, obs);
            return Some(target);
        }
        let mut unit = || {
            let v = Vector3::<f64>::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            v / v.norm().max(1e-9)
        };
        let (dp, axis) = (unit(), unit());
        let ee = env.sim(i).state().ee_pose;
        let target = Isometry3::from_parts(
            nalgebra::Translation3::from(
                ee.translation.vector + dp * rng.random_range(0.0..self.config.near_pos),
            ),
            nalgebra::UnitQuaternion::from_scaled_axis(
                axis * rng.random_range(0.0..self.config.near_rot),
            ) * ee.rotation,
        );
        // The near zone reaches 0.5 m past the end effector, often beyond the arm's reach:
        // held to the same rule as the env's own command, so the local law's arm-only labels
        // do not teach the policy to leave its trunk still where the arm alone cannot meet
        // the command (docs/RESULTS.md, session 15).
        if self.config.trust_within.is_some() && !self.goal_for(env, i, &target).1 {
            return None;
        }
        if !self.action(env, i, &target, None, label) {
            return None;
        }
        env.observe_other_target(i, &target, obs);
        Some(target)
    }
}

/// Gains of [`ArmCorrection`].
#[derive(Clone, Debug)]
pub struct ArmCorrectionConfig {
    /// The DLS step's damping and orientation weight.
    pub arm: IkConfig,
    /// Target speed per unit of remaining joint-space step [1/s], as [`ArmRateConfig::gain`].
    pub gain: f64,
    /// Position error [m] at and beyond which the correction is zero; it grows linearly to
    /// its full size at the command.
    pub radius: f64,
}

impl Default for ArmCorrectionConfig {
    fn default() -> Self {
        // On top of the shipped policy (session 25, 1 000 flat commands): gain 4 within
        // 0.15 m or 2 within 0.3 m help; twice either rocks the arm about the command.
        Self {
            arm: IkConfig::default(),
            gain: 4.0,
            radius: 0.15,
        }
    }
}

/// A correction's actions are speeds to add to another controller's, so it needs a
/// target-velocity env: in a position env an action is a target.
fn takes_speeds(env: &PoseTrackingEnv, what: &str) -> Result<(), String> {
    match env.max_rates() {
        Some(_) => Ok(()),
        None => Err(format!(
            "the {what} needs a target-velocity env (an action is a speed to add to); this one \
             takes position targets"
        )),
    }
}

/// The resolved-rate arm law alone, as a correction to add to another controller's
/// target-velocity actions: near the command the arm targets get `gain · Jᵀ(JJᵀ + λ²I)⁻¹ e`
/// (the measured end-effector error in the base frame, the arm's Jacobian at the measured
/// joints) as a share of each target's speed bound, faded out linearly to zero at
/// [`ArmCorrectionConfig::radius`]; the legs get zero, as does every joint farther out. It is
/// zero where the error is zero, so a policy plus it has its fixed point nearer the command
/// than the policy alone: the teacher of a residual DAgger step ([`Relabel::corrects`]).
/// Its actions mean nothing alone, so it is not a baseline.
pub struct ArmCorrection {
    config: ArmCorrectionConfig,
}

impl ArmCorrection {
    /// Target-velocity envs only: in a position env an action is a target, not a speed to add
    /// to.
    pub fn new(env: &PoseTrackingEnv, config: ArmCorrectionConfig) -> Result<Self, String> {
        takes_speeds(env, "arm correction")?;
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !(positive(config.gain) && positive(config.radius)) {
            return Err(format!(
                "the arm correction's gain and radius must be finite and > 0, got {} and {} m",
                config.gain, config.radius
            ));
        }
        Ok(Self { config })
    }
}

impl Controller for ArmCorrection {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let robot = &env.shared.robot;
        let arm_joints: Vec<usize> = robot.group("arm").collect();
        let rates = env.max_rates().expect("checked by ArmCorrection::new");
        let c = &self.config;
        actions
            .par_chunks_mut(env.action_dim())
            .enumerate()
            .for_each(|(i, a)| {
                a.fill(0.0);
                let s = env.sim(i).state();
                let base = s.base_pose();
                let mut q = s.q.clone();
                let target = base.inverse() * env.target(i);
                let Some((dq, e)) = ik::dls_step(robot, &arm_joints, &target, &mut q, &c.arm)
                else {
                    return;
                };
                let w = (1.0 - e.fixed_rows::<3>(0).norm() / c.radius).max(0.0);
                for (k, &j) in arm_joints.iter().enumerate() {
                    a[j] = (w * c.gain * dq[k] / rates[j]) as f32;
                }
            });
    }
}

/// A correction is added to the policy's own action, whose relabelled rows it cannot write.
impl Relabel for ArmCorrection {
    fn corrects(&self) -> bool {
        true
    }
}

/// Gains of [`TrunkCorrection`].
#[derive(Clone, Debug)]
pub struct TrunkCorrectionConfig {
    /// Leg target speed per unit of remaining joint step to the plan's legs [1/s].
    pub gain: f64,
    /// Whether to correct toward the plan of a command that needs a step, whose plan leans the
    /// trunk as far as the feet allow (the plan of an *arm* command is the stance).
    pub on_step: bool,
    /// Whether to correct toward the stance on a command the arm alone meets.
    pub on_arm: bool,
    /// Arm target speed per unit of the arm joints' remaining step to the plan's [1/s]; 0
    /// (the default): the arm gets zero. The arm is an open chain, so this integrates the
    /// measured joints' error (its targets lead by whatever sag the load asks), as
    /// [`ArmCorrection`] does.
    pub arm_gain: f64,
    /// The leg targets' lead over the solved legs: the sag the load of the planned
    /// configuration asks (`task::statics`, with the episode's payload) instead of the
    /// standing stance's (session 30's law).
    pub statics: bool,
}

impl Default for TrunkCorrectionConfig {
    fn default() -> Self {
        Self {
            gain: 1.0,
            on_step: false,
            on_arm: true,
            arm_gain: 0.0,
            statics: false,
        }
    }
}

/// The legs' half of a whole-body correction, to add to another controller's target-velocity
/// actions: each step it solves the legs that would carry the trunk to the env's plan for the
/// command ([`PoseTrackingEnv::trunk_plan`], so the run's config must plan its commands:
/// `TaskConfig::plans_commands`) with every foot kept where it stands, and moves each leg
/// target toward that solution plus the standing sag (the target that holds a joint there
/// stands off it by what the settled stance is off the default one) at `gain` times the
/// remaining step. The arm gets zero, or with `arm_gain` > 0 moves toward the plan's arm
/// joints, so the whole body heads for the plan's configuration (which meets the command
/// kinematically). It is zero where the targets hold the trunk at its plan, so a policy plus
/// it has its fixed point nearer the plan than the policy alone; like [`ArmCorrection`] it means nothing
/// alone. An evaluation-time diagnostic (`examples/tracking_gap.rs`, `TRUNK_MIX`): on top of
/// the shipped policy it takes 0.3 cm off the mean and adds a point of share (docs/RESULTS.md,
/// session 30); driving the legs with it alone tips the robot over.
pub struct TrunkCorrection {
    config: TrunkCorrectionConfig,
    feet: Vec<crate::robot::Frame>,
    /// Each foot's joint chain (policy order).
    chains: Vec<Vec<usize>>,
    /// The PD's sag under the trunk's weight, per leg joint: the targets that hold a joint at q
    /// stand this far from it (default stance minus the planner's settled stance). A law on
    /// the targets with this lead, rather than an integrator on the joints, cannot wind up
    /// against the ground's closed loop.
    lead: Vec<f64>,
    /// With [`TrunkCorrectionConfig::statics`]: the lead of each solved configuration instead.
    statics: Option<Statics>,
}

impl TrunkCorrection {
    /// Target-velocity envs that plan their trunks only.
    pub fn new(env: &PoseTrackingEnv, config: TrunkCorrectionConfig) -> Result<Self, String> {
        takes_speeds(env, "trunk correction")?;
        let Some(planner) = env.shared.planner.as_ref() else {
            return Err(
                "the trunk correction follows the env's trunk plan, which it makes only \
                        with [sim.task.rewards.trunk_plan] on (weight != 0) or an observation \
                        group that reads the plan (observations.trunk_plan / arm_plan)"
                    .into(),
            );
        };
        if !(config.gain > 0.0 && config.gain.is_finite()) {
            return Err(format!(
                "the trunk correction's gain must be finite and > 0, got {}",
                config.gain
            ));
        }
        if !(config.arm_gain >= 0.0 && config.arm_gain.is_finite()) {
            return Err(format!(
                "the trunk correction's arm gain must be finite and >= 0, got {}",
                config.arm_gain
            ));
        }
        let robot = &env.shared.robot;
        let feet = ik::foot_frames(robot);
        let chains = feet.iter().map(|f| ik::chain_to(robot, f.body)).collect();
        let q0 = robot.default_positions();
        let lead = robot
            .group("legs")
            .map(|j| q0[j] - planner.stance()[j])
            .collect();
        let statics = config.statics.then(|| Statics::new(robot));
        Ok(Self {
            config,
            feet,
            chains,
            lead,
            statics,
        })
    }
}

impl Controller for TrunkCorrection {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let robot = &env.shared.robot;
        let rates = env.max_rates().expect("checked by TrunkCorrection::new");
        let (feet, chains, lead) = (&self.feet, &self.chains, &self.lead);
        let (c, statics) = (&self.config, &self.statics);
        actions
            .par_chunks_mut(env.action_dim())
            .enumerate()
            .for_each(|(i, a)| {
                a.fill(0.0);
                let (Some(plan), Some(need)) = (env.trunk_plan(i), env.trunk_plan_need(i)) else {
                    return;
                };
                if (need == Need::Step && !c.on_step) || (need == Need::Arm && !c.on_arm) {
                    return;
                }
                let s = env.sim(i).state();
                let base = s.base_pose();
                // The feet where they stand, seen from the planned trunk.
                let to_plan = plan.inverse() * base;
                let now = ik::feet_in_base(robot, feet, &s.q);
                let mut q = s.q.clone();
                for ((f, chain), p) in feet.iter().zip(chains).zip(&now) {
                    let goal = (to_plan * Point3::from(*p)).coords;
                    ik::solve_foot(robot, chain, f, &goal, &mut q);
                }
                let targets = env.joint_targets(i);
                let held = statics.as_ref().map(|st| {
                    // Gravity seen from the planned trunk, the payload as this episode's.
                    let g = env.sim(i).config.gravity;
                    let gravity = plan.rotation.inverse() * Vector3::new(0.0, 0.0, -g);
                    let mut l = vec![0.0; q.len()];
                    st.holding_lead(robot, &q, &gravity, env.added_mass(i), &mut l);
                    l
                });
                for (k, j) in robot.group("legs").enumerate() {
                    let lead = held.as_ref().map_or(lead[k], |l| l[j]);
                    a[j] = (c.gain * (q[j] + lead - targets[j]) / rates[j]) as f32;
                }
                if let (true, Some(plan_q)) = (c.arm_gain > 0.0, env.plan_joints(i)) {
                    for j in robot.group("arm") {
                        a[j] = (c.arm_gain * (plan_q[j] - s.q[j]) / rates[j]) as f32;
                    }
                }
            });
    }
}

/// A correction is added to the policy's own action (a residual DAgger step on the legs).
impl Relabel for TrunkCorrection {
    fn corrects(&self) -> bool {
        true
    }
}

/// A controller that writes position actions, in any env: in a target-velocity env its
/// actions are read as goals, and each joint target steers toward its goal at the env's full
/// rate, `a = clip((goal - q_target) / (max_rate · dt), ±1)` (so the arm IK becomes a
/// rate-limited arm IK); in a position env, the inner controller unchanged.
pub struct TowardGoal<C>(pub C);

impl<C: Controller> Controller for TowardGoal<C> {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        self.0.act(env, actions);
        let c = &env.shared.config;
        let Some(rates) = env.max_rates() else {
            return;
        };
        let dt = env.control_dt();
        let q0 = env.shared.robot.default_positions();
        for (i, a) in actions.chunks_mut(q0.len()).enumerate() {
            let targets = env.joint_targets(i);
            for (j, a) in a.iter_mut().enumerate() {
                let goal =
                    q0[j] + c.action_scale * (*a as f64).clamp(-c.action_clip, c.action_clip);
                *a = ((goal - targets[j]) / (rates[j] * dt)).clamp(-1.0, 1.0) as f32;
            }
        }
    }
}

/// The arm driven by the resolved-rate expert ([`ArmRate`]) whatever the policy asks of it:
/// [`ArmDriver::drive`] overwrites the arm's actions of a batch and leaves the legs' alone.
/// With it the legs can be trained (or measured) against an arm that closes the hand's error
/// itself, so moving the trunk toward where the arm can reach pays at once in the hand's error:
/// from a policy whose own arm is fitted to a trunk near the stance, PPO did not learn to move
/// the trunk (docs/RESULTS.md, sessions 29–31).
pub struct ArmDriver {
    expert: ArmRate,
    arm: std::ops::Range<usize>,
    /// The expert's whole-batch actions, reused from step to step.
    scratch: Vec<f32>,
}

impl ArmDriver {
    pub fn new(env: &PoseTrackingEnv) -> Self {
        Self {
            expert: ArmRate::new(env.num_envs(), ArmRateConfig::default()),
            arm: env.shared.robot.group("arm"),
            scratch: vec![0.0; env.num_envs() * env.action_dim()],
        }
    }

    /// Replaces the arm's entries of `actions` (`num_envs × action_dim`, the env's action
    /// order) with the expert's for the state at hand.
    pub fn drive(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        self.expert.act(env, &mut self.scratch);
        let nj = env.action_dim();
        for (a, e) in actions.chunks_mut(nj).zip(self.scratch.chunks(nj)) {
            a[self.arm.clone()].copy_from_slice(&e[self.arm.clone()]);
        }
    }
}

/// A controller whose arm is [`ArmDriver`]'s: the legs are the inner controller's.
pub struct ArmDriven<C>(pub C, pub ArmDriver);

impl<C: Controller> Controller for ArmDriven<C> {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        self.0.act(env, actions);
        self.1.drive(env, actions);
    }
}

/// The end effector's error over command time: at each control step since the command was
/// drawn (step 0: the pose it was drawn at, whose error is [`crate::task::CommandStart`]'s
/// reach and turn), the mean position and orientation error over the evaluation commands
/// running at that step. A command that fails drops out from its failure on, so late steps
/// average over the commands still running. Where the window's mean error is how far off a
/// controller ends, this says whether it arrives late or settles off the target.
#[derive(Clone, Debug, PartialEq)]
pub struct Course {
    /// Control period [s].
    dt: f64,
    /// Per step of the command: summed position [m] and orientation [deg] error, and how many
    /// commands were running.
    pos: Vec<f64>,
    ori_deg: Vec<f64>,
    count: Vec<usize>,
}

/// One step of a [`Course`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CoursePoint {
    /// Time since the command was drawn [s].
    pub time: f64,
    pub pos_mean_cm: f64,
    pub ori_mean_deg: f64,
    /// Commands running at that time.
    pub commands: usize,
}

impl Course {
    /// An empty course for commands of `steps` control steps of `dt` seconds.
    pub fn new(steps: usize, dt: f64) -> Self {
        Self {
            dt,
            pos: vec![0.0; steps],
            ori_deg: vec![0.0; steps],
            count: vec![0; steps],
        }
    }

    /// Adds the current error of every env running a queued evaluation command.
    pub fn observe(&mut self, env: &PoseTrackingEnv) {
        for i in 0..env.num_envs() {
            let k = env.command_step(i);
            if env.command_id(i).is_none() || k >= self.count.len() {
                continue;
            }
            let (p, o) = pose_error(&env.sim(i).state().ee_pose, &env.target(i));
            self.count[k] += 1;
            self.pos[k] += p;
            self.ori_deg[k] += o.to_degrees();
        }
    }

    fn point(&self, k: usize) -> Option<CoursePoint> {
        let n = *self.count.get(k)?;
        (n > 0).then(|| CoursePoint {
            time: k as f64 * self.dt,
            pos_mean_cm: 100.0 * self.pos[k] / n as f64,
            ori_mean_deg: self.ori_deg[k] / n as f64,
            commands: n,
        })
    }

    /// The steps at which at least one command was running, in time order.
    pub fn points(&self) -> Vec<CoursePoint> {
        (0..self.count.len())
            .filter_map(|k| self.point(k))
            .collect()
    }

    /// The step nearest `time` [s] (the last one for any later time), if a command ran then.
    pub fn at(&self, time: f64) -> Option<CoursePoint> {
        let k = (time / self.dt).round().max(0.0) as usize;
        self.point(k.min(self.count.len().saturating_sub(1)))
    }
}

/// What [`run_traced`] measured: one record per command, ordered by command index, and the
/// error over command time.
pub struct Traced {
    pub records: Vec<CommandRecord>,
    pub course: Course,
}

/// Runs `commands` through the env with `controller`; returns one record per command, ordered
/// by command index. `progress` is called with (done, total) as commands complete.
pub fn run(
    env: &mut PoseTrackingEnv,
    controller: &mut dyn Controller,
    commands: &[Isometry3<f64>],
    progress: impl FnMut(usize, usize),
) -> Vec<CommandRecord> {
    run_traced(env, controller, commands, progress).records
}

/// [`run`], also tracing the error over command time ([`Course`]).
pub fn run_traced(
    env: &mut PoseTrackingEnv,
    controller: &mut dyn Controller,
    commands: &[Isometry3<f64>],
    mut progress: impl FnMut(usize, usize),
) -> Traced {
    let n = env.num_envs();
    for i in 0..n {
        env.queue_commands(
            i,
            commands
                .iter()
                .enumerate()
                .skip(i)
                .step_by(n)
                .map(|(k, c)| (k, *c)),
        );
    }
    // Start every env on a fresh episode so the first queued command is used at once.
    env.reset_all();
    let mut records: Vec<Option<CommandRecord>> = vec![None; commands.len()];
    let mut done = 0;
    let mut actions = vec![0.0f32; n * env.action_dim()];
    // Every command ends within its period (or earlier, as a failure); the cap only guards
    // against a bookkeeping bug turning into an endless loop.
    let period = (env.shared.config.command_period / env.control_dt()).round() as usize;
    let max_steps = (commands.len().div_ceil(n) + 2) * period * 2;
    let mut course = Course::new(period, env.control_dt());
    course.observe(env);
    let mut steps = 0;
    while done < commands.len() && steps < max_steps {
        steps += 1;
        controller.act(env, &mut actions);
        env.step(&actions);
        course.observe(env);
        for r in env.drain_command_records() {
            if let Some(id) = r.id {
                if records[id].is_none() {
                    records[id] = Some(r);
                    done += 1;
                }
            }
        }
        progress(done, commands.len());
    }
    if done < commands.len() {
        tracing::warn!(
            done,
            total = commands.len(),
            steps,
            "evaluation stopped before every command was scored"
        );
    }
    Traced {
        records: records.into_iter().flatten().collect(),
        course,
    }
}

/// Error statistics of a set of command records. The statistics are NaN when every command
/// failed; JSON writes NaN as `null`, and reading takes `null` back as NaN.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub commands: usize,
    pub failed: usize,
    #[serde(deserialize_with = "nan_if_null")]
    pub pos_mean_cm: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub pos_median_cm: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub pos_p90_cm: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub ori_mean_deg: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub ori_median_deg: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub ori_p90_deg: f64,
    /// Share of all the commands, failed ones included (as misses), that ended within
    /// [`SUCCESS_POS_CM`] and [`SUCCESS_ORI_DEG`]. The means leave failures out, which flatters
    /// a controller that falls more; this one number does not. NaN in evaluations written
    /// before it existed.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub success: f64,
}

/// A command succeeds when its window's mean errors are within both bounds: the issue's
/// accuracy target (5 cm / 10° on flat ground with 0–2 kg), applied per command.
pub const SUCCESS_POS_CM: f64 = 5.0;
pub const SUCCESS_ORI_DEG: f64 = 10.0;

fn nan() -> f64 {
    f64::NAN
}

fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let at = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (at - lo as f64)
}

pub fn summarize(records: &[CommandRecord]) -> Summary {
    let ok: Vec<(f64, f64)> = records.iter().filter_map(CommandRecord::errors).collect();
    let mut pos: Vec<f64> = ok.iter().map(|e| e.0 * 100.0).collect();
    let mut ori: Vec<f64> = ok.iter().map(|e| e.1).collect();
    pos.sort_by(f64::total_cmp);
    ori.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    Summary {
        commands: records.len(),
        failed: records.len() - ok.len(),
        pos_mean_cm: mean(&pos),
        pos_median_cm: quantile(&pos, 0.5),
        pos_p90_cm: quantile(&pos, 0.9),
        ori_mean_deg: mean(&ori),
        ori_median_deg: quantile(&ori, 0.5),
        ori_p90_deg: quantile(&ori, 0.9),
        success: if records.is_empty() {
            f64::NAN
        } else {
            ok.iter()
                .filter(|e| e.0 * 100.0 <= SUCCESS_POS_CM && e.1 <= SUCCESS_ORI_DEG)
                .count() as f64
                / records.len() as f64
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(errors: Option<(f64, f64)>) -> CommandRecord {
        CommandRecord {
            id: None,
            window: errors.map(|(pos, ori_deg)| crate::task::WindowMeans {
                pos,
                ori_deg,
                ..Default::default()
            }),
            level: 0,
            col: 0,
            added_mass: 0.0,
            start: Default::default(),
        }
    }

    #[test]
    fn success_counts_failed_commands_as_misses() {
        let recs = [
            record(Some((0.04, 9.0))),  // within both
            record(Some((0.05, 10.0))), // on both bounds: within
            record(Some((0.02, 12.0))), // orientation over
            record(Some((0.06, 2.0))),  // position over
            record(None),               // failed
        ];
        let s = summarize(&recs);
        assert_eq!(s.success, 2.0 / 5.0);
        // The means cover the four completed commands only.
        assert_eq!((s.commands, s.failed), (5, 1));
        assert!((s.pos_mean_cm - 4.25).abs() < 1e-12);
        assert!(summarize(&[]).success.is_nan());
        assert_eq!(summarize(&[record(None)]).success, 0.0);
    }

    #[test]
    fn summaries_written_before_success_read_it_as_nan() {
        let old = r#"{"commands": 2, "failed": 0, "pos_mean_cm": 1.0, "pos_median_cm": 1.0,
            "pos_p90_cm": 1.0, "ori_mean_deg": 1.0, "ori_median_deg": 1.0, "ori_p90_deg": 1.0}"#;
        let s: Summary = serde_json::from_str(old).unwrap();
        assert!(s.success.is_nan());
        assert_eq!(s.pos_mean_cm, 1.0);
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert!((quantile(&v, 0.9) - 4.6).abs() < 1e-12);
    }
}
