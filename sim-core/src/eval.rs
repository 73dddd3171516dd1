//! Evaluation on a fixed, seedable command set, so different controllers (a trained policy,
//! the IK baseline, ablations) are measured on the same commands. Commands are spread over the
//! env batch, three per 12 s episode as in training, and each is scored over its last 2 s.

use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::task::commands::body_transform;
use crate::task::config::CommandConfig;
use crate::task::ik::{self, IkConfig};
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
                    let e = q[j] - s.q[j];
                    if e.abs() < 0.05 {
                        offset[j] = (offset[j] + 0.1 * e).clamp(-0.2, 0.2);
                    }
                    a[j] = ((q[j] + offset[j] - q0[j]) / scale) as f32;
                }
            });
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
