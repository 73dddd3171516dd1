//! Diagnostic: the resolved-rate arm expert's settings against the evaluation's flat command
//! set. Prints, per setting, mean / median position [cm] and orientation [deg] error over the
//! scored windows, and the failures, for a fixed payload range.
//! `cargo run --release -p learner --example expert_sweep -- CONFIG [COMMANDS] [MASS_LO MASS_HI]`
use learner::cluster::RunConfig;
use learner::eval::protocol::{eval_sim_config, MassSpec, Setup};
use nalgebra::Isometry3;
use sim_core::eval::{self, ArmRate, ArmRateConfig, Controller};
use sim_core::setup::{SimAssets, SimConfig};
use sim_core::task::ik;

/// One command, one env: every 0.2 s the scored error, the model-FK end effector's distance
/// from the simulator's, the trunk's height and tilt, and the fastest arm joint.
fn trace(sim: &SimConfig, assets: &SimAssets, command: &Isometry3<f64>) -> anyhow::Result<()> {
    let mut env = sim.make_env(assets, 1, 0).map_err(anyhow::Error::msg)?;
    env.queue_commands(0, [(0, *command)]);
    env.reset_all();
    let mut expert = ArmRate::new(1, ArmRateConfig::default());
    let mut a = vec![0.0f32; env.action_dim()];
    let robot = env.shared.robot.clone();
    let arm = robot.group("arm");
    for step in 0..(4.0 / env.control_dt()) as usize {
        expert.act(&env, &mut a);
        env.step(&a);
        if step % 10 == 9 {
            let s = env.sim(0).state();
            let t = env.target(0);
            let base = s.base_pose();
            let fk = base * ik::ee_in_base(&robot, &s.q);
            let err = (t.translation.vector - s.ee_pose.translation.vector).norm();
            let ori = (t.rotation * s.ee_pose.rotation.inverse())
                .angle()
                .to_degrees();
            let mism = (fk.translation.vector - s.ee_pose.translation.vector).norm();
            let (ro, pi, _) = s.base_rot.euler_angles();
            let qd = arm.clone().map(|j| s.qd[j].abs()).fold(0.0, f64::max);
            let lead: Vec<String> = arm
                .clone()
                .map(|j| format!("{:+.2}", env.joint_targets(0)[j] - s.q[j]))
                .collect();
            let tau: Vec<String> = arm.clone().map(|j| format!("{:+.0}", s.tau[j])).collect();
            println!(
                "t {:.1} err {:.1} cm {:.1} deg fk-sim {:.2} cm z {:.3} tilt {:.1} {:.1} max|qd| {:.2} lead {} tau {}",
                (step + 1) as f64 * env.control_dt(),
                err * 100.0,
                ori,
                mism * 100.0,
                s.base_pos.z,
                ro.to_degrees(),
                pi.to_degrees(),
                qd,
                lead.join(" "),
                tau.join(" "),
            );
        }
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let config =
        RunConfig::from_file(std::path::Path::new(&args[1])).map_err(anyhow::Error::msg)?;
    let n_cmd: usize = args.get(2).map_or(64, |s| s.parse().unwrap());
    let lo: f64 = args.get(3).map_or(0.0, |s| s.parse().unwrap());
    let hi: f64 = args.get(4).map_or(2.0, |s| s.parse().unwrap());
    let sim = eval_sim_config(&config.sim, &Setup::Flat, MassSpec::Uniform(lo, hi));
    let assets = sim.assets().map_err(anyhow::Error::msg)?;
    let envs = 32;
    let commands = eval::command_set(&assets.workspace, &sim.task.commands, n_cmd, 0);
    if let Ok(k) = std::env::var("TRACE") {
        return trace(&sim, &assets, &commands[k.parse::<usize>()?]);
    }
    let base = ArmRateConfig::default();
    let variants: Vec<(String, ArmRateConfig)> = std::env::var("SWEEP")
        .unwrap_or_else(|_| "lead=0.15;lead=0.3;lead=0.5".into())
        .split(';')
        .map(|spec| {
            let mut c = base.clone();
            for kv in spec.split(',') {
                let (k, v) = kv.split_once('=').expect("key=value");
                let v: f64 = v.parse().expect("number");
                match k {
                    "lead" => c.lead = v,
                    "gain" => c.gain = v,
                    "rate" => c.max_rate = v,
                    "near_pos" => c.near_pos = v,
                    "near_rot" => c.near_rot = v,
                    "damping" => c.arm.damping = v,
                    "rot_weight" => c.arm.rot_weight = v,
                    _ => panic!("unknown key {k}"),
                }
            }
            (spec.to_string(), c)
        })
        .collect();
    for (name, c) in variants {
        let mut env = sim.make_env(&assets, envs, 0).map_err(anyhow::Error::msg)?;
        let mut expert = ArmRate::new(envs, c);
        let records = eval::run(&mut env, &mut expert, &commands, |_, _| {});
        let s = eval::summarize(&records);
        // How often the default `CoriolisMode::Adaptive` took the explicit step in this task.
        let (steps, explicit) = (0..envs).fold((0, 0), |(t, e), i| {
            let (ti, ei) = env.sim(i).coriolis_steps();
            (t + ti, e + ei)
        });
        println!(
            "{name:40} pos {:.2} / {:.2} cm  ori {:.2} / {:.2} deg  failed {}/{}  explicit Coriolis steps {:.1}%",
            s.pos_mean_cm,
            s.pos_median_cm,
            s.ori_mean_deg,
            s.ori_median_deg,
            s.failed,
            s.commands,
            100.0 * explicit as f64 / steps.max(1) as f64
        );
    }
    Ok(())
}
