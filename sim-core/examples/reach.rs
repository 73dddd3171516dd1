//! How much of the evaluation command set a feet-fixed robot can reach at all
//! (`sim_core::task::reach`): for each of the first N evaluation commands (flat ground, the
//! robot standing in its default stance), the kinematic residual of the arm alone, the
//! whole-body solve with the imitation expert's trunk bounds, with trunk bounds as wide as the
//! command sampler's body perturbation (the legs checked after the solve), and with those
//! bounds and every foot kept where it stands inside the solve. Control plays no part: the
//! last is the floor under any controller that does not step.
//! With `WBC_REACH_STANDING=1` the stance is the one gravity leaves (`env::standing_posture`,
//! the trunk about 5 cm lower), the stance the `trunk_plan` reward term plans from.
//! `cargo run --release -p sim-core --example reach -- [N] [seed] [per-command.csv]`

use sim_core::eval::command_set;
use sim_core::setup::{load_robot, SimConfig};
use sim_core::task::reach::{Need, Reach, ReachSolver, Residual, FOOT_TOLERANCE};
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
    let robot = std::sync::Arc::new(robot);
    let solver = if std::env::var("WBC_REACH_STANDING").is_ok_and(|v| v == "1") {
        let physics = sim_core::physics::PhysicsConfig::default();
        let stance = sim_core::env::standing_posture(&robot, &physics, 2.0);
        ReachSolver::with_stance(robot, &config.task.commands, stance)
    } else {
        ReachSolver::new(robot, &config.task.commands)
    };
    let rows = solver.reach_all(&commands);
    if let Some(path) = args.get(3) {
        let mut csv = String::from(
            "command,arm_pos_cm,arm_ori_deg,wb_pos_cm,wb_ori_deg,wide_pos_cm,wide_ori_deg,\
             wide_foot_miss_cm,kept_pos_cm,kept_ori_deg,kept_foot_miss_cm,kept_knee_clearance_cm,needs\n",
        );
        for (i, r) in rows.iter().enumerate() {
            let cells = |x: &Residual| format!("{:.3},{:.3}", x.pos * 100.0, x.ori.to_degrees());
            csv += &format!(
                "{i},{},{},{},{:.3},{},{:.3},{:.3},{}\n",
                cells(&r.arm),
                cells(&r.expert),
                cells(&r.wide),
                r.wide.foot_miss * 100.0,
                cells(&r.kept),
                r.kept.foot_miss * 100.0,
                r.kept_knee_clearance * 100.0,
                r.need().name(),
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
    type Pick = fn(&Reach) -> &Residual;
    let variants: [(&str, Pick); 4] = [
        ("arm only", |r| &r.arm),
        ("whole body, expert bounds", |r| &r.expert),
        ("whole body, sampler bounds", |r| &r.wide),
        ("whole body, sampler bounds, feet kept", |r| &r.kept),
    ];
    for (name, pick) in variants {
        let p: Vec<f64> = rows.iter().map(|r| pick(r).pos * 100.0).collect();
        let o: Vec<f64> = rows.iter().map(|r| pick(r).ori.to_degrees()).collect();
        let ok = rows.iter().filter(|r| pick(r).meets()).count();
        let miss = rows
            .iter()
            .filter(|r| pick(r).foot_miss > FOOT_TOLERANCE)
            .count();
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
    let knees = rows
        .iter()
        .filter(|r| r.kept.meets() && r.kept_knee_clearance < 0.0)
        .count();
    println!("feet kept, met but a knee on the ground: {knees}/{n}");
    for need in Need::ALL {
        let k = rows.iter().filter(|r| r.need() == need).count();
        println!("needs {}: {k}/{n}", need.title());
    }
}
