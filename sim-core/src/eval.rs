//! Evaluation on a fixed, seedable command set, so different controllers (a trained policy,
//! the IK baseline, ablations) are measured on the same commands. Commands are spread over the
//! env batch, three per 12 s episode as in training, and each is scored over its last 2 s.

use nalgebra::{Isometry3, Point3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::task::commands::body_transform;
use crate::task::config::CommandConfig;
use crate::task::ik::{self, IkConfig, WholeBodyIkConfig};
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
        .map(|_| body_transform(config, &mut rng) * workspace.draw(&mut rng))
        .collect()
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
                let base =
                    Isometry3::from_parts(nalgebra::Translation3::from(s.base_pos), s.base_rot);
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
    let base = Isometry3::from_parts(nalgebra::Translation3::from(s.base_pos), s.base_rot);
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
        let max_step = match env.shared.config.action_mode.max_rate() {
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
                let base =
                    Isometry3::from_parts(nalgebra::Translation3::from(s.base_pos), s.base_rot);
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

/// A controller that writes position actions, in any env: in a target-velocity env its
/// actions are read as goals, and each joint target steers toward its goal at the env's full
/// rate, `a = clip((goal - q_target) / (max_rate · dt), ±1)` (so the arm IK becomes a
/// rate-limited arm IK); in a position env, the inner controller unchanged.
pub struct TowardGoal<C>(pub C);

impl<C: Controller> Controller for TowardGoal<C> {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        self.0.act(env, actions);
        let c = &env.shared.config;
        let Some(max_rate) = c.action_mode.max_rate() else {
            return;
        };
        let m = max_rate * env.control_dt();
        let q0 = env.shared.robot.default_positions();
        for (i, a) in actions.chunks_mut(q0.len()).enumerate() {
            for ((a, &t), &q0) in a.iter_mut().zip(env.joint_targets(i)).zip(&q0) {
                let goal = q0 + c.action_scale * (*a as f64).clamp(-c.action_clip, c.action_clip);
                *a = ((goal - t) / m).clamp(-1.0, 1.0) as f32;
            }
        }
    }
}

/// Runs `commands` through the env with `controller`; returns one record per command, ordered
/// by command index. `progress` is called with (done, total) as commands complete.
pub fn run(
    env: &mut PoseTrackingEnv,
    controller: &mut dyn Controller,
    commands: &[Isometry3<f64>],
    mut progress: impl FnMut(usize, usize),
) -> Vec<CommandRecord> {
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
    let mut steps = 0;
    while done < commands.len() && steps < max_steps {
        steps += 1;
        controller.act(env, &mut actions);
        env.step(&actions);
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
    records.into_iter().flatten().collect()
}

/// Error statistics of a set of command records.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub commands: usize,
    pub failed: usize,
    pub pos_mean_cm: f64,
    pub pos_median_cm: f64,
    pub pos_p90_cm: f64,
    pub ori_mean_deg: f64,
    pub ori_median_deg: f64,
    pub ori_p90_deg: f64,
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
    let ok: Vec<(f64, f64)> = records.iter().filter_map(|r| r.errors).collect();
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert!((quantile(&v, 0.9) - 4.6).abs() < 1e-12);
    }
}
