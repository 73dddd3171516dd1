//! How much of the evaluation command set a feet-fixed robot can reach at all: for each of the
//! first N evaluation commands (flat ground, the robot standing in its default stance), the
//! kinematic residual of (a) the arm alone, (b) the whole-body solve with the imitation
//! expert's trunk bounds, (c) the whole-body solve with trunk bounds as wide as the command
//! sampler's body perturbation, each with its legs' reach checked. Control plays no part:
//! this is the floor under any controller that keeps its feet where they stand.
//! `cargo run --release -p sim-core --example reach -- [N] [seed] [per-command.csv]`

use nalgebra::{Isometry3, Point3};
use sim_core::eval::command_set;
use sim_core::setup::{load_robot, SimConfig};
use sim_core::task::ik::{self, IkConfig, WholeBodyIkConfig};
use sim_core::task::Workspace;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(256);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let config = SimConfig::default();
    let robot = load_robot(&config.robot).expect("robot");
    let workspace = Workspace::load_or_sample(
        &robot,
        &config.task.commands,
        config.workspace_cache.as_deref(),
    );
    let commands = command_set(&workspace, &config.task.commands, n, seed);
    let q0 = robot.default_positions();
    let feet = ik::foot_frames(&robot);
    let chains: Vec<_> = feet.iter().map(|f| ik::chain_to(&robot, f.body)).collect();
    let stance = ik::feet_in_base(&robot, &feet, &q0);
    let arm_config = IkConfig {
        iterations: 300,
        ..IkConfig::default()
    };
    let expert = WholeBodyIkConfig::default();
    let c = &config.task.commands;
    let wide = WholeBodyIkConfig {
        base_x: c.body_x,
        base_y: c.body_y,
        base_z: c.body_z,
        base_tilt: c.body_rpy[1],
        base_yaw: c.body_rpy[1],
        ..WholeBodyIkConfig::default()
    };
    // (pos, ori, worst foot miss) per command and variant.
    let mut rows: Vec<[(f64, f64, f64); 3]> = Vec::with_capacity(n);
    for target in &commands {
        let mut q = q0.clone();
        let (pa, ra) = ik::solve(&robot, target, &mut q, &arm_config);
        let mut out = [(pa, ra, 0.0); 3];
        for (k, wb) in [&expert, &wide].into_iter().enumerate() {
            let mut q = q0.clone();
            let delta = ik::solve_whole_body(&robot, target, &mut q, wb);
            let to_trunk = delta.inverse();
            let mut miss: f64 = 0.0;
            for ((f, chain), p) in feet.iter().zip(&chains).zip(&stance) {
                miss = miss.max(ik::solve_foot(
                    &robot,
                    chain,
                    f,
                    &(to_trunk * Point3::from(*p)).coords,
                    &mut q,
                ));
            }
            let at: Isometry3<f64> = delta * ik::ee_in_base(&robot, &q);
            let dp = (target.translation.vector - at.translation.vector).norm();
            let dr = (target.rotation * at.rotation.inverse()).angle();
            out[k + 1] = (dp, dr, miss);
        }
        rows.push(out);
    }
    if let Some(path) = args.get(3) {
        let mut csv = String::from("command,arm_pos_cm,arm_ori_deg,wb_pos_cm,wb_ori_deg,wide_pos_cm,wide_ori_deg,wide_foot_miss_cm\n");
        for (i, r) in rows.iter().enumerate() {
            csv += &format!(
                "{i},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}\n",
                r[0].0 * 100.0,
                r[0].1.to_degrees(),
                r[1].0 * 100.0,
                r[1].1.to_degrees(),
                r[2].0 * 100.0,
                r[2].1.to_degrees(),
                r[2].2 * 100.0
            );
        }
        std::fs::write(path, csv).expect("write csv");
    }
    let pct = |mut v: Vec<f64>, p: f64| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v[((v.len() - 1) as f64 * p).round() as usize]
    };
    println!("{n} evaluation commands (seed {seed}), kinematic residual with the feet fixed:");
    println!("variant | pos mean / median / p90 [cm] | ori mean / median / p90 [deg] | pos<1cm & ori<5deg | worst foot miss > 1 cm");
    for (k, name) in [
        "arm only",
        "whole body, expert bounds",
        "whole body, sampler bounds",
    ]
    .iter()
    .enumerate()
    {
        let p: Vec<f64> = rows.iter().map(|r| r[k].0 * 100.0).collect();
        let o: Vec<f64> = rows.iter().map(|r| r[k].1.to_degrees()).collect();
        let ok = rows
            .iter()
            .filter(|r| r[k].0 < 0.01 && r[k].1.to_degrees() < 5.0)
            .count();
        let miss = rows.iter().filter(|r| r[k].2 > 0.01).count();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        println!(
            "{name} | {:.2} / {:.2} / {:.2} | {:.2} / {:.2} / {:.2} | {ok}/{n} | {miss}/{n}",
            mean(&p),
            pct(p.clone(), 0.5),
            pct(p.clone(), 0.9),
            mean(&o),
            pct(o.clone(), 0.5),
            pct(o.clone(), 0.9),
        );
    }
}
