//! The pose-tracking environment batch: N robots, each on its terrain tile, stepped in
//! parallel. Per control step and env: action → joint targets → physics (decimation steps) →
//! rewards, termination, curriculum, auto-reset → observations, all inside one rayon task so
//! the batch is deterministic for any thread count. Buffers are allocated once.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::commands::sample_command;
use super::config::{CommandMode, TaskConfig};
use super::curriculum;
use super::keypoints::{distances, keypoints, pose_error};
use super::observation::{
    build, keypoint_error, keypoint_error_near, ObsGroup, ObsInputs, ObsLayout,
};
use super::reach::{Need, ReachSolver};
use super::rewards::{self, StepMeasures, NUM_TERMS};
use super::workspace::Workspace;
use crate::env::InitialStateBank;
use crate::physics::{PhysicsConfig, RobotSim, RobotState};
use crate::robot::Robot;
use crate::terrain::Terrain;

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeEnd {
    TimeOut,
    KneeContact,
    BaseContact,
    PhysicsFailure,
}

/// One finished episode, for logging and the curriculum.
#[derive(Clone, Debug)]
pub struct EpisodeStats {
    pub end: EpisodeEnd,
    pub steps: usize,
    pub level: usize,
    pub col: usize,
    /// Per command that reached its tracking window: mean position [m] and orientation [deg]
    /// error over the window.
    pub command_errors: Vec<(f64, f64)>,
    /// Sum of each weighted reward term over the episode.
    pub reward_terms: [f64; NUM_TERMS],
    pub added_mass: f64,
}

/// One command's outcome: mean errors over its tracking window, or a failure when the episode
/// ended (fall, contact) before the window closed.
#[derive(Clone, Debug)]
pub struct CommandRecord {
    /// Index in the queued command set (`None` for commands the env sampled itself).
    pub id: Option<usize>,
    /// What the tracking window measured; `None` if the command failed.
    pub window: Option<WindowMeans>,
    pub level: usize,
    pub col: usize,
    pub added_mass: f64,
    /// Where the command asked the end effector to go, from where it was when it was drawn.
    pub start: CommandStart,
}

impl CommandRecord {
    /// Mean position [m] and orientation [deg] error over the window; `None` if it failed.
    pub fn errors(&self) -> Option<(f64, f64)> {
        self.window.map(|w| (w.pos, w.ori_deg))
    }
}

/// Means over a command's tracking window (the last `tracking_window` seconds of it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WindowMeans {
    /// End-effector position error [m].
    pub pos: f64,
    /// End-effector orientation error [deg].
    pub ori_deg: f64,
    /// Trunk speed, linear [m/s]: how still the base held while the end effector was to hold
    /// its pose.
    pub trunk_lin: f64,
    /// Trunk speed, angular [rad/s].
    pub trunk_ang: f64,
    /// The errors [m], [deg] at the window's first and last step: a mean well above the last
    /// step's is arriving late, a last step far off is settling off the target.
    pub first_pos: f64,
    pub first_ori_deg: f64,
    pub last_pos: f64,
    pub last_ori_deg: f64,
    /// The trunk's distance from the command's planned trunk pose at the window's last step,
    /// position [m] and orientation [deg]; `None` when the env plans none
    /// (`TaskConfig::plans_commands`).
    pub trunk_plan_last: Option<(f64, f64)>,
}

/// A command's geometry when it is drawn: how far the end effector must move and turn, and
/// where the target lies from the trunk and above the ground. What an evaluation's errors are
/// broken down by (which commands the error comes from).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CommandStart {
    /// End effector to target, position [m]: the window's position error had it not moved.
    pub reach: f64,
    /// End effector to target, rotation angle [rad].
    pub turn: f64,
    /// Target to the trunk, horizontal distance [m].
    pub radius: f64,
    /// Target above the highest ground near it [m] (the command sampler's clearance measure).
    pub height: f64,
}

/// Running sums over the running command's tracking window.
#[derive(Clone, Copy, Debug, Default)]
struct WindowSums {
    pos: f64,
    ori_deg: f64,
    lin_speed: f64,
    ang_speed: f64,
    steps: usize,
    /// (pos [m], ori [deg]) at the window's first step and at its latest.
    first: (f64, f64),
    last: (f64, f64),
    plan_last: Option<(f64, f64)>,
}

impl WindowSums {
    fn add(&mut self, pos_err: f64, rot_err: f64, s: &RobotState, plan: Option<(f64, f64)>) {
        let ori_deg = rot_err.to_degrees();
        self.pos += pos_err;
        self.ori_deg += ori_deg;
        self.lin_speed += s.base_lin_vel.norm();
        self.ang_speed += s.base_ang_vel.norm();
        if self.steps == 0 {
            self.first = (pos_err, ori_deg);
        }
        self.last = (pos_err, ori_deg);
        self.plan_last = plan.map(|(p, r)| (p, r.to_degrees()));
        self.steps += 1;
    }

    /// `None` before the window's first step.
    fn means(&self) -> Option<WindowMeans> {
        let n = self.steps as f64;
        (self.steps > 0).then(|| WindowMeans {
            pos: self.pos / n,
            ori_deg: self.ori_deg / n,
            trunk_lin: self.lin_speed / n,
            trunk_ang: self.ang_speed / n,
            first_pos: self.first.0,
            first_ori_deg: self.first.1,
            last_pos: self.last.0,
            last_ori_deg: self.last.1,
            trunk_plan_last: self.plan_last,
        })
    }
}

/// Per-env task state.
struct TaskState {
    /// Fixed commands to use before sampling (evaluation), relative to the heading frame.
    queue: std::collections::VecDeque<(usize, Isometry3<f64>)>,
    current_id: Option<usize>,
    records: Vec<CommandRecord>,
    step: usize,
    level: usize,
    col: usize,
    target: Isometry3<f64>,
    target_kp: [Point3<f64>; 3],
    /// What the command needs and the trunk pose planned for it (env world), when the env
    /// plans commands (`TaskConfig::plans_commands`).
    trunk_plan: Option<(Need, Isometry3<f64>)>,
    /// The plan's joints (policy order), beside `trunk_plan`.
    plan_q: Vec<f64>,
    best: [f64; 3],
    action: Vec<f64>,
    prev_action: Vec<f64>,
    /// The applied targets in position-action units (the `prev_actions` observation; in
    /// position mode the clipped action itself).
    applied: Vec<f64>,
    targets: Vec<f64>,
    prev_qd: Vec<f64>,
    leg_q_init: Vec<f64>,
    added_mass: f64,
    next_force: usize,
    next_push: usize,
    window: WindowSums,
    start: CommandStart,
    command_errors: Vec<(f64, f64)>,
    reward_terms: [f64; NUM_TERMS],
    /// Episodes ended since the last drain: more than one when the caller drains less often
    /// than every step (an evaluation drains once at its end).
    finished: Vec<EpisodeStats>,
}

/// Fixed numbers derived once from the configs.
struct Derived {
    control_dt: f64,
    episode_steps: usize,
    command_steps: usize,
    window_steps: usize,
    side: f64,
    default_q: Vec<f64>,
    limits: Vec<(f64, f64)>,
    /// Target-velocity mode: each joint target's speed bound [rad/s].
    max_rates: Option<Vec<f64>>,
    legs: std::ops::Range<usize>,
    ee: (usize, Isometry3<f64>),
}

/// What every env reads and none writes during a step.
pub struct Shared {
    pub robot: Arc<Robot>,
    pub terrain: Arc<Terrain>,
    pub bank: Arc<InitialStateBank>,
    pub workspace: Arc<Workspace>,
    pub config: TaskConfig,
    pub policy_layout: ObsLayout,
    pub critic_layout: ObsLayout,
    d: Derived,
    /// Plans each command's whole-body pose for the `trunk_plan` reward term and the plan
    /// observations; `None` while all are off, so the solves cost nothing then.
    pub(crate) planner: Option<ReachSolver>,
}

pub struct PoseTrackingEnv {
    pub shared: Shared,
    sims: Vec<RobotSim>,
    rngs: Vec<ChaCha8Rng>,
    tasks: Vec<TaskState>,
    obs: Vec<f32>,
    critic_obs: Vec<f32>,
    bootstrap: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<u8>,
    truncated: Vec<u8>,
    /// Non-finite actions replaced by 0, and observations sanitised, since creation.
    pub bad_actions: u64,
    pub bad_observations: u64,
}

/// Outputs of one step; slices into the env's own buffers (N-major).
pub struct StepOutput<'a> {
    pub obs: &'a [f32],
    pub critic_obs: &'a [f32],
    pub rewards: &'a [f32],
    pub terminated: &'a [u8],
    pub truncated: &'a [u8],
    /// Critic observation of the final state of each truncated env (before its reset), for
    /// bootstrapping time-outs; rows of non-truncated envs are stale.
    pub bootstrap_critic_obs: &'a [f32],
}

impl PoseTrackingEnv {
    #[allow(clippy::too_many_arguments)]
    /// `num_envs` robots; env i starts on column `i mod num_cols` at a random level up to
    /// `max_init_level`, all drawn from `seed`.
    pub fn new(
        robot: Arc<Robot>,
        terrain: Arc<Terrain>,
        bank: Arc<InitialStateBank>,
        workspace: Arc<Workspace>,
        config: TaskConfig,
        physics: PhysicsConfig,
        num_envs: usize,
        seed: u64,
    ) -> Result<Self, String> {
        config.validate()?;
        let ee_link = robot
            .config
            .ee_link
            .as_ref()
            .ok_or("the pose-tracking task needs ee_link in the robot config")?;
        let ee = robot
            .model
            .frame(ee_link)
            .ok_or("ee_link not in the model")?;
        if workspace.is_empty() {
            return Err("the command workspace is empty".into());
        }
        let control_dt = physics.dt * physics.decimation as f64;
        let steps = |s: f64| (s / control_dt).round() as usize;
        let nj = robot.num_joints();
        let d = Derived {
            control_dt,
            episode_steps: steps(config.episode_length),
            command_steps: steps(config.command_period).max(1),
            window_steps: steps(config.tracking_window),
            side: match config.commands.mode {
                CommandMode::Pose => config.cube_side,
                CommandMode::PositionOnly => 0.0,
            },
            default_q: robot.default_positions(),
            limits: (0..robot.num_joints())
                .map(|i| super::ik::joint_limits(&robot, i))
                .collect(),
            max_rates: config.action_mode.joint_max_rates(&robot)?,
            legs: robot.group("legs"),
            ee: (ee.body, ee.pose),
        };
        if config.observations.arm_plan && robot.group("arm") != (nj.saturating_sub(6)..nj) {
            return Err(format!(
                "observations.arm_plan reads the arm as the last six joints, but this robot's \
                 arm group is {:?} of {nj}",
                robot.group("arm")
            ));
        }
        let policy_layout = ObsLayout::policy(&config.observations, nj);
        let critic_layout = ObsLayout::critic(&config.observations, nj, robot.feet.len());
        let num_cols = terrain.num_cols();
        let mut rngs = Vec::with_capacity(num_envs);
        let mut tasks = Vec::with_capacity(num_envs);
        for i in 0..num_envs {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            let max_init = config
                .curriculum
                .max_init_level
                .min(terrain.num_levels() - 1);
            // With the curriculum off the level drawn here is kept for the whole run; with
            // nothing to draw from the env's random stream is left as it was.
            let level = if config.curriculum.enabled || max_init > 0 {
                rng.random_range(0..=max_init)
            } else {
                0
            };
            rngs.push(rng);
            tasks.push(TaskState {
                queue: Default::default(),
                current_id: None,
                records: Vec::new(),
                step: 0,
                level,
                col: i % num_cols,
                target: Isometry3::identity(),
                target_kp: [Point3::origin(); 3],
                trunk_plan: None,
                plan_q: Vec::new(),
                best: [f64::INFINITY; 3],
                action: vec![0.0; nj],
                prev_action: vec![0.0; nj],
                applied: vec![0.0; nj],
                targets: d.default_q.clone(),
                prev_qd: vec![0.0; nj],
                leg_q_init: vec![0.0; d.legs.len()],
                added_mass: 0.0,
                next_force: usize::MAX,
                next_push: usize::MAX,
                window: WindowSums::default(),
                start: CommandStart::default(),
                command_errors: Vec::with_capacity(4),
                reward_terms: [0.0; NUM_TERMS],
                finished: Vec::with_capacity(1),
            });
        }
        let sims = tasks
            .par_iter()
            .map(|t| {
                let tile = &terrain.tiles()[terrain.tile_index(t.level, t.col)];
                RobotSim::new(
                    &robot,
                    &tile.geometry,
                    physics.clone(),
                    Isometry3::translation(0.0, 0.0, 1.0),
                )
            })
            .collect();
        let (po, co) = (policy_layout.dim(), critic_layout.dim());
        let planner = config.plans_commands().then(|| {
            let stance = crate::env::standing_posture(&robot, &physics, 2.0);
            ReachSolver::with_stance(robot.clone(), &config.commands, stance)
        });
        let mut env = Self {
            shared: Shared {
                robot,
                terrain,
                bank,
                workspace,
                config,
                policy_layout,
                critic_layout,
                d,
                planner,
            },
            sims,
            rngs,
            tasks,
            obs: vec![0.0; num_envs * po],
            critic_obs: vec![0.0; num_envs * co],
            bootstrap: vec![0.0; num_envs * co],
            rewards: vec![0.0; num_envs],
            terminated: vec![0; num_envs],
            truncated: vec![0; num_envs],
            bad_actions: 0,
            bad_observations: 0,
        };
        env.reset_all();
        Ok(env)
    }

    pub fn num_envs(&self) -> usize {
        self.tasks.len()
    }
    pub fn obs_dim(&self) -> usize {
        self.shared.policy_layout.dim()
    }
    pub fn critic_obs_dim(&self) -> usize {
        self.shared.critic_layout.dim()
    }
    pub fn action_dim(&self) -> usize {
        self.shared.robot.num_joints()
    }
    /// Env `i`'s joint position targets as last applied (policy order; the default stance
    /// after a reset).
    pub fn joint_targets(&self, i: usize) -> &[f64] {
        &self.tasks[i].targets
    }
    pub fn control_dt(&self) -> f64 {
        self.shared.d.control_dt
    }

    /// Target-velocity mode: each joint target's speed bound [rad/s], in actuated joint
    /// order; none in position mode.
    pub fn max_rates(&self) -> Option<&[f64]> {
        self.shared.d.max_rates.as_deref()
    }

    pub fn observations(&self) -> &[f32] {
        &self.obs
    }
    pub fn critic_observations(&self) -> &[f32] {
        &self.critic_obs
    }
    /// The simulated robot of env `i` (for evaluation and scripted tests).
    pub fn sim(&self, i: usize) -> &RobotSim {
        &self.sims[i]
    }

    /// Holds every robot's base fixed in the world (the evaluation's whole-body ablation).
    pub fn set_hold_base(&mut self, hold: bool) {
        self.sims.iter_mut().for_each(|s| s.set_hold_base(hold));
    }
    /// Env `i`'s current command (env-world frame).
    pub fn target(&self, i: usize) -> Isometry3<f64> {
        self.tasks[i].target
    }
    /// Replaces env `i`'s current command (env-world frame), e.g. from a fixed evaluation set.
    /// The progress reward's best distances restart from the current pose.
    pub fn set_target(&mut self, i: usize, target: Isometry3<f64>) {
        let side = self.shared.d.side;
        let t = &mut self.tasks[i];
        t.target = target;
        t.target_kp = keypoints(&target, side);
        t.best = distances(
            &keypoints(&self.sims[i].state().ee_pose, side),
            &t.target_kp,
        );
        t.window = WindowSums::default();
    }

    /// Where each group sits in the policy observation row.
    pub fn policy_layout(&self) -> &ObsLayout {
        &self.shared.policy_layout
    }

    /// Rewrites the keypoint-error groups of env `i`'s policy observation row `obs` (the raw one
    /// and, where the layout has it, the near channel) as if its command were `target`
    /// (env-world frame), for the state at hand: an expert's label for another command then
    /// pairs with the observation it belongs to (imitation's relabelling).
    pub fn observe_other_target(&self, i: usize, target: &Isometry3<f64>, obs: &mut [f32]) {
        let Some(at) = self.shared.policy_layout.offset(ObsGroup::KeypointError) else {
            return;
        };
        let s = self.sims[i].state();
        let side = self.shared.d.side;
        keypoint_error(
            &s.base_rot.inverse(),
            &keypoints(&s.ee_pose, side),
            &keypoints(target, side),
            &mut obs[at..at + 9],
        );
        // The near channel is a function of the raw error: left as the env's own command's,
        // a relabelled row would pair another command's raw error with this one's near one.
        if let Some(near) = self
            .shared
            .policy_layout
            .offset(ObsGroup::KeypointErrorNear)
        {
            obs.copy_within(at..at + 9, near);
            let scale = self.shared.config.observations.near_keypoint_error;
            keypoint_error_near(scale.unwrap_or(0.0), &mut obs[near..near + 9]);
        }
    }

    /// Control steps into the current command (1 = the first step after it was set).
    pub fn command_step(&self, i: usize) -> usize {
        self.tasks[i].step % self.shared.d.command_steps
    }

    /// The queued-set index of env `i`'s running command (`None` for one the env sampled
    /// itself).
    pub fn command_id(&self, i: usize) -> Option<usize> {
        self.tasks[i].current_id
    }

    /// Which command of its episode env `i` is on (0 = the first).
    pub fn command_index(&self, i: usize) -> usize {
        self.tasks[i].step / self.shared.d.command_steps
    }

    /// Curriculum levels per env.
    pub fn levels(&self) -> Vec<usize> {
        self.tasks.iter().map(|t| t.level).collect()
    }

    /// Restores curriculum levels (from a checkpoint); envs are reset onto their tiles.
    pub fn set_levels(&mut self, levels: &[usize]) {
        for (t, &l) in self.tasks.iter_mut().zip(levels) {
            t.level = l.min(self.shared.terrain.num_levels() - 1);
        }
        self.reset_all();
    }

    /// Resets every env (new episode on its current tile) and refreshes observations.
    pub fn reset_all(&mut self) {
        let ctx = &self.shared;
        let (po, co) = (
            self.shared.policy_layout.dim(),
            self.shared.critic_layout.dim(),
        );
        let bad: u64 = self
            .sims
            .par_iter_mut()
            .zip(self.tasks.par_iter_mut())
            .zip(self.rngs.par_iter_mut())
            .zip(
                self.obs
                    .par_chunks_mut(po)
                    .zip(self.critic_obs.par_chunks_mut(co)),
            )
            .map(|(((sim, task), rng), (obs, cobs))| {
                let tile = ctx.terrain.tile_index(task.level, task.col);
                sim.set_ground(&ctx.terrain.tiles()[tile].geometry);
                reset_episode(ctx, sim, task, rng);
                !observe(ctx, sim, task, rng, obs, cobs) as u64
            })
            .sum();
        self.bad_observations += bad;
    }

    /// One control step for every env. `actions` is N × action_dim (policy output, unscaled).
    /// Envs whose episode ended are reset; their returned observation is the new episode's.
    pub fn step(&mut self, actions: &[f32]) -> StepOutput<'_> {
        let nj = self.action_dim();
        assert_eq!(
            actions.len(),
            self.num_envs() * nj,
            "actions must be num_envs × action_dim"
        );
        let ctx = &self.shared;
        let (po, co) = (
            self.shared.policy_layout.dim(),
            self.shared.critic_layout.dim(),
        );
        let (bad_a, bad_o) = self
            .sims
            .par_iter_mut()
            .zip(self.tasks.par_iter_mut())
            .zip(self.rngs.par_iter_mut())
            .zip(actions.par_chunks(nj))
            .zip(
                self.obs
                    .par_chunks_mut(po)
                    .zip(self.critic_obs.par_chunks_mut(co)),
            )
            .zip(self.bootstrap.par_chunks_mut(co))
            .zip(
                self.rewards.par_iter_mut().zip(
                    self.terminated
                        .par_iter_mut()
                        .zip(self.truncated.par_iter_mut()),
                ),
            )
            .map(
                |((((((sim, task), rng), a), (obs, cobs)), boot), (rew, (term, trunc)))| {
                    step_env(ctx, sim, task, rng, a, obs, cobs, boot, rew, term, trunc)
                },
            )
            .reduce(|| (0, 0), |x, y| (x.0 + y.0, x.1 + y.1));
        self.bad_actions += bad_a;
        self.bad_observations += bad_o;
        StepOutput {
            obs: &self.obs,
            critic_obs: &self.critic_obs,
            rewards: &self.rewards,
            terminated: &self.terminated,
            truncated: &self.truncated,
            bootstrap_critic_obs: &self.bootstrap,
        }
    }

    /// Queues fixed commands (relative to the robot's heading frame when each starts) for env
    /// `i`; they are used before any sampled command, starting with the next episode.
    pub fn queue_commands(
        &mut self,
        i: usize,
        commands: impl IntoIterator<Item = (usize, Isometry3<f64>)>,
    ) {
        self.tasks[i].queue.extend(commands);
    }

    /// The trunk pose (env world) planned for env `i`'s command; `None` while the env plans
    /// no commands (`TaskConfig::plans_commands`).
    pub fn trunk_plan(&self, i: usize) -> Option<Isometry3<f64>> {
        self.tasks[i].trunk_plan.map(|(_, pose)| pose)
    }

    /// What env `i`'s command needs of a robot that keeps its feet where they stood when it
    /// was drawn (`None` while the env plans no commands): the plan's class.
    pub fn trunk_plan_need(&self, i: usize) -> Option<Need> {
        self.tasks[i].trunk_plan.map(|(need, _)| need)
    }

    /// The payload env `i`'s episode carries [kg], and the body it sits on (the end effector's,
    /// at its centre of mass).
    pub fn added_mass(&self, i: usize) -> (usize, f64) {
        (self.shared.d.ee.0, self.tasks[i].added_mass)
    }

    /// The joints (policy order) of env `i`'s plan; `None` while the env plans no commands.
    pub fn plan_joints(&self, i: usize) -> Option<&[f64]> {
        let t = &self.tasks[i];
        t.trunk_plan.map(|_| t.plan_q.as_slice())
    }

    /// Commands still queued for env `i`.
    pub fn queued(&self, i: usize) -> usize {
        self.tasks[i].queue.len()
    }

    /// Commands finished (or failed) since the last call.
    pub fn drain_command_records(&mut self) -> Vec<CommandRecord> {
        self.tasks
            .iter_mut()
            .flat_map(|t| t.records.drain(..))
            .collect()
    }

    /// Episodes finished since the last call.
    pub fn drain_finished(&mut self) -> Vec<EpisodeStats> {
        self.tasks
            .iter_mut()
            .flat_map(|t| t.finished.drain(..))
            .collect()
    }
}

type Ctx = Shared;

fn ee_pose(_ctx: &Ctx, sim: &RobotSim) -> Isometry3<f64> {
    sim.state().ee_pose
}

fn new_command(ctx: &Ctx, sim: &RobotSim, task: &mut TaskState, rng: &mut ChaCha8Rng) {
    let s = sim.state();
    let base = s.base_pose();
    let tile = &ctx.terrain.tiles()[ctx.terrain.tile_index(task.level, task.col)];
    let (cx, cy) = (tile.center[0] as f64, tile.center[1] as f64);
    let ground = |x: f64, y: f64| {
        ctx.terrain
            .max_height_near((x + cx) as f32, (y + cy) as f32) as f64
    };
    let target = match task.queue.pop_front() {
        Some((id, relative)) => {
            task.current_id = Some(id);
            super::commands::heading_frame(&base) * relative
        }
        None => {
            task.current_id = None;
            sample_command(&ctx.workspace, &ctx.config.commands, &base, ground, rng).0
        }
    };
    let ee = ee_pose(ctx, sim);
    let (reach, turn) = pose_error(&ee, &target);
    task.start = CommandStart {
        reach,
        turn,
        radius: (target.translation.vector - s.base_pos).xy().norm(),
        height: target.translation.z - ground(target.translation.x, target.translation.y),
    };
    // The plan is made from where the feet stand now, so it holds on any terrain and after a
    // step; it is a world pose, as the target is, and so stays valid while the feet do.
    task.trunk_plan = ctx.planner.as_ref().map(|p| {
        let stance = p.stance_frame(&base, &s.q);
        let plan = p.plan(&(stance.inverse() * target));
        task.plan_q.clear();
        task.plan_q.extend_from_slice(&plan.q);
        (plan.need, stance * plan.trunk)
    });
    task.target = target;
    task.target_kp = keypoints(&target, ctx.d.side);
    task.best = distances(&keypoints(&ee, ctx.d.side), &task.target_kp);
    task.window = WindowSums::default();
}

fn schedule(rng: &mut ChaCha8Rng, on: bool, range: [f64; 2], dt: f64, from: usize) -> usize {
    if !on {
        return usize::MAX;
    }
    from + (rng.random_range(range[0]..=range[1].max(range[0])) / dt)
        .round()
        .max(1.0) as usize
}

fn reset_episode(ctx: &Ctx, sim: &mut RobotSim, task: &mut TaskState, rng: &mut ChaCha8Rng) {
    let tile = ctx.terrain.tile_index(task.level, task.col);
    let s0 = ctx.bank.sample(tile, rng);
    let zeros = vec![0.0; s0.q.len()];
    sim.reset(&s0.base_pose, &s0.q, &zeros);
    let r = &ctx.config.randomization;
    task.added_mass = if r.ee_mass {
        rng.random_range(r.ee_mass_range[0]..=r.ee_mass_range[1])
    } else {
        0.0
    };
    sim.set_added_mass(ctx.d.ee.0, task.added_mass);
    task.step = 0;
    task.leg_q_init.copy_from_slice(&s0.q[ctx.d.legs.clone()]);
    task.action.iter_mut().for_each(|a| *a = 0.0);
    task.prev_action.iter_mut().for_each(|a| *a = 0.0);
    task.applied.iter_mut().for_each(|a| *a = 0.0);
    task.targets.copy_from_slice(&ctx.d.default_q);
    task.prev_qd.iter_mut().for_each(|v| *v = 0.0);
    task.command_errors.clear();
    task.reward_terms = [0.0; NUM_TERMS];
    task.next_force = schedule(rng, r.ee_force, r.ee_force_interval, ctx.d.control_dt, 0);
    task.next_push = schedule(rng, r.base_push, r.push_interval, ctx.d.control_dt, 0);
    new_command(ctx, sim, task, rng);
}

/// Writes policy and critic observations; false if something had to be sanitised.
fn observe(
    ctx: &Ctx,
    sim: &RobotSim,
    task: &TaskState,
    rng: &mut ChaCha8Rng,
    obs: &mut [f32],
    cobs: &mut [f32],
) -> bool {
    let ee_kp = keypoints(&ee_pose(ctx, sim), ctx.d.side);
    let inp = ObsInputs {
        state: sim.state(),
        default_q: &ctx.d.default_q,
        prev_action: &task.applied,
        ee_keypoints: &ee_kp,
        target_keypoints: &task.target_kp,
        added_mass: task.added_mass,
        terrain_level: task.level as f64 / ctx.terrain.num_levels() as f64,
        near_keypoint_scale: ctx.config.observations.near_keypoint_error.unwrap_or(0.0),
        plan: task
            .trunk_plan
            .as_ref()
            .map(|(_, trunk)| (trunk, task.plan_q.as_slice())),
    };
    let oc = &ctx.config.observations;
    let a = build(
        &ctx.critic_layout,
        &inp,
        None::<(&_, &mut ChaCha8Rng)>,
        cobs,
    );
    let b = build(&ctx.policy_layout, &inp, oc.noise.then_some((oc, rng)), obs);
    a && b
}

#[allow(clippy::too_many_arguments)]
fn step_env(
    ctx: &Ctx,
    sim: &mut RobotSim,
    task: &mut TaskState,
    rng: &mut ChaCha8Rng,
    action: &[f32],
    obs: &mut [f32],
    cobs: &mut [f32],
    boot: &mut [f32],
    reward: &mut f32,
    terminated: &mut u8,
    truncated: &mut u8,
) -> (u64, u64) {
    let d = &ctx.d;
    let c = &ctx.config;
    let mut bad_actions = 0;
    std::mem::swap(&mut task.prev_action, &mut task.action);
    for (i, &a) in action.iter().enumerate() {
        let a = if a.is_finite() {
            a as f64
        } else {
            bad_actions += 1;
            0.0
        };
        match &d.max_rates {
            None => {
                task.action[i] = a.clamp(-c.action_clip, c.action_clip);
                task.applied[i] = task.action[i];
                task.targets[i] = c.action_scale * task.action[i] + d.default_q[i];
            }
            // Within the limits, so a target pushed past one does not wind up beyond reach.
            Some(rates) => {
                task.action[i] = a.clamp(-1.0, 1.0);
                let (lo, hi) = d.limits[i];
                let m = rates[i] * d.control_dt;
                task.targets[i] = (task.targets[i] + m * task.action[i]).clamp(lo, hi);
                task.applied[i] = (task.targets[i] - d.default_q[i]) / c.action_scale;
            }
        }
    }
    task.prev_qd.copy_from_slice(&sim.state().qd);

    // Events scheduled for this step.
    let r = &c.randomization;
    if task.step == task.next_force {
        let f = r.ee_force_max;
        let force = Vector3::new(
            rng.random_range(-f..=f),
            rng.random_range(-f..=f),
            rng.random_range(-f..=f),
        );
        sim.apply_force_next_step(d.ee.0, force);
        task.next_force = schedule(
            rng,
            r.ee_force,
            r.ee_force_interval,
            d.control_dt,
            task.step,
        );
    }
    if task.step == task.next_push {
        let v = r.push_velocity;
        sim.push_base(Vector3::new(
            rng.random_range(-v..=v),
            rng.random_range(-v..=v),
            0.0,
        ));
        task.next_push = schedule(rng, r.base_push, r.push_interval, d.control_dt, task.step);
    }

    sim.set_targets(&task.targets);
    let report = sim.step();
    task.step += 1;
    let s = sim.state();

    let end = if report.failed {
        Some(EpisodeEnd::PhysicsFailure)
    } else if s.knee_contact {
        Some(EpisodeEnd::KneeContact)
    } else if s.base_contact {
        Some(EpisodeEnd::BaseContact)
    } else if task.step >= d.episode_steps {
        Some(EpisodeEnd::TimeOut)
    } else {
        None
    };
    let ee = ee_pose(ctx, sim);
    let ee_kp = keypoints(&ee, d.side);
    let dist = distances(&ee_kp, &task.target_kp);
    let (pos_err, rot_err) = pose_error(&ee, &task.target);
    let in_command = (task.step - 1) % d.command_steps + 1; // 1..=command_steps
    let active = in_command > d.command_steps.saturating_sub(d.window_steps);
    let trunk_plan_err = task
        .trunk_plan
        .map(|(_, plan)| pose_error(&s.base_pose(), &plan));
    if active {
        task.window.add(pos_err, rot_err, s, trunk_plan_err);
    }
    let mut terms = [0.0; NUM_TERMS];
    let m = StepMeasures {
        tracking_active: active,
        distances: dist,
        pos_err,
        rot_err,
        foot_forces: &s.foot_force,
        leg_q: &s.q[d.legs.clone()],
        leg_q_init: &task.leg_q_init,
        tau: &s.tau,
        qd: &s.qd,
        qd_prev: &task.prev_qd,
        action: &task.action,
        action_prev: &task.prev_action,
        targets: &task.targets,
        limits: &d.limits,
        base_lin_vel: s.base_lin_vel,
        base_ang_vel: s.base_ang_vel,
        terminated: matches!(end, Some(e) if e != EpisodeEnd::TimeOut),
        trunk_plan_err,
    };
    let total = rewards::compute(
        &c.rewards,
        &m,
        &mut task.best,
        c.tracking_window,
        d.control_dt,
        &mut terms,
    );
    let total = if total.is_finite() { total } else { 0.0 };
    for (sum, t) in task.reward_terms.iter_mut().zip(terms) {
        *sum += t;
    }
    *reward = total as f32;

    // Command boundaries: record the window's mean errors, draw the next command.
    if in_command == d.command_steps {
        let window = task.window.means();
        if let Some(w) = window {
            task.command_errors.push((w.pos, w.ori_deg));
        }
        task.records.push(CommandRecord {
            id: task.current_id,
            window,
            level: task.level,
            col: task.col,
            added_mass: task.added_mass,
            start: task.start,
        });
        // Not when the episode ends on this very step (a failure on a command boundary): the
        // command would be drawn, never run and never recorded — lost from an evaluation's
        // queue. The reset draws the next one instead.
        if task.step < d.episode_steps && end.is_none() {
            new_command(ctx, sim, task, rng);
        }
    }

    *terminated = matches!(end, Some(e) if e != EpisodeEnd::TimeOut) as u8;
    *truncated = (end == Some(EpisodeEnd::TimeOut)) as u8;

    let mut clean = true;
    if let Some(end) = end {
        if end == EpisodeEnd::TimeOut {
            // The final state's critic observation, for bootstrapping the time-out.
            clean &= observe(ctx, sim, task, rng, obs, boot);
        }
        finish_episode(ctx, sim, task, rng, end);
    }
    clean &= observe(ctx, sim, task, rng, obs, cobs);
    (bad_actions, !clean as u64)
}

fn finish_episode(
    ctx: &Ctx,
    sim: &mut RobotSim,
    task: &mut TaskState,
    rng: &mut ChaCha8Rng,
    end: EpisodeEnd,
) {
    if end != EpisodeEnd::TimeOut && !task.step.is_multiple_of(ctx.d.command_steps) {
        // The running command never reached the end of its window: it failed.
        task.records.push(CommandRecord {
            id: task.current_id,
            window: None,
            level: task.level,
            col: task.col,
            added_mass: task.added_mass,
            start: task.start,
        });
    }
    let n = task.command_errors.len();
    let mean = (n > 0).then(|| {
        let (p, o) = task
            .command_errors
            .iter()
            .fold((0.0, 0.0), |a, e| (a.0 + e.0, a.1 + e.1));
        (p / n as f64, o / n as f64)
    });
    task.finished.push(EpisodeStats {
        end,
        steps: task.step,
        level: task.level,
        col: task.col,
        command_errors: task.command_errors.clone(),
        reward_terms: task.reward_terms,
        added_mass: task.added_mass,
    });
    if ctx.config.curriculum.enabled {
        let orientation_commanded = ctx.config.commands.mode == CommandMode::Pose;
        let mv = curriculum::decide(&ctx.config.curriculum, mean, orientation_commanded);
        let level = curriculum::next_level(task.level, ctx.terrain.num_levels(), mv, rng);
        if level != task.level {
            task.level = level;
            let tile = ctx.terrain.tile_index(task.level, task.col);
            sim.set_ground(&ctx.terrain.tiles()[tile].geometry);
        }
    }
    if end == EpisodeEnd::PhysicsFailure {
        // A non-finite state can poison rapier's caches: rebuild the world.
        let tile = &ctx.terrain.tiles()[ctx.terrain.tile_index(task.level, task.col)];
        *sim = RobotSim::new(
            &ctx.robot,
            &tile.geometry,
            sim.config.clone(),
            Isometry3::translation(0.0, 0.0, 1.0),
        );
    }
    reset_episode(ctx, sim, task, rng);
}
