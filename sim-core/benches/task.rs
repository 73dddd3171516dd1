//! Env steps per second (policy steps, decimation 4 included) for the full pose-tracking task
//! on the curriculum terrain mix, against the bare physics of the same robots on the same
//! tiles, so the task logic's share is measured in the same run; and what the `trunk_plan`
//! reward term's solves cost a command, against the env steps a command lasts. Prints JSON
//! lines.
//!
//! `cargo bench -p sim-core --bench task [-- --quick]`

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use sim_core::env::{standing_posture, BankConfig, EnvBatch, InitialStateBank};
use sim_core::eval::command_set;
use sim_core::physics::{PhysicsConfig, StepReport};
use sim_core::robot::Robot;
use sim_core::task::reach::ReachSolver;
use sim_core::task::{PoseTrackingEnv, TaskConfig, Workspace};
use sim_core::terrain::{Terrain, TerrainConfig};

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let steps = if quick { 100 } else { 300 };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = Arc::new(Robot::load(&root.join("../assets/robots/alma/robot.toml")).unwrap());
    let terrain = Arc::new(
        Terrain::generate(&TerrainConfig {
            num_rows: 6,
            ..Default::default()
        })
        .unwrap(),
    );
    let physics = PhysicsConfig::default();
    let tiles: Vec<usize> = (0..terrain.tiles().len()).collect();
    let t = Instant::now();
    let bank = Arc::new(InitialStateBank::build(
        &robot,
        &terrain,
        &tiles,
        &physics,
        &BankConfig {
            drops_per_tile: 1,
            ..Default::default()
        },
    ));
    let bank_s = t.elapsed().as_secs_f64();
    let task = TaskConfig::default();
    let t = Instant::now();
    let ws = Arc::new(Workspace::sample(&robot, &task.commands));
    let ws_s = t.elapsed().as_secs_f64();
    println!("{{\"bench\":\"task_setup\",\"tiles\":{},\"bank_s\":{bank_s:.2},\"workspace_samples\":{},\"workspace_s\":{ws_s:.2}}}", tiles.len(), ws.len());

    let mut one_thread_step_us = 0.0;
    for threads in [1usize, 2] {
        let envs = 8 * threads;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (task_us, phys_us) = pool.install(|| {
            let mut env = PoseTrackingEnv::new(
                robot.clone(),
                terrain.clone(),
                bank.clone(),
                ws.clone(),
                task.clone(),
                physics.clone(),
                envs,
                3,
            )
            .unwrap();
            let actions = vec![0.0f32; envs * env.action_dim()];
            for _ in 0..10 {
                env.step(&actions);
            }
            let t = Instant::now();
            for _ in 0..steps {
                env.step(&actions);
            }
            let task_us = t.elapsed().as_secs_f64() * 1e6;
            // The same robots on the same tiles, physics only.
            let env_tiles: Vec<usize> = env
                .levels()
                .iter()
                .enumerate()
                .map(|(i, &l)| terrain.tile_index(l, i % terrain.num_cols()))
                .collect();
            let mut batch = EnvBatch::new(
                robot.clone(),
                terrain.clone(),
                bank.clone(),
                &env_tiles,
                &physics,
                3,
            );
            let q0 = robot.default_positions();
            let targets: Vec<f64> = (0..envs * q0.len()).map(|k| q0[k % q0.len()]).collect();
            let mut reports = vec![StepReport::default(); envs];
            let t = Instant::now();
            for _ in 0..steps {
                batch.step(&targets, &mut reports);
            }
            (task_us, t.elapsed().as_secs_f64() * 1e6)
        });
        let env_steps = (steps * envs) as f64;
        if threads == 1 {
            one_thread_step_us = task_us / env_steps;
        }
        println!(
            "{{\"bench\":\"pose_tracking_env\",\"threads\":{threads},\"envs\":{envs},\"env_steps_per_s\":{:.0},\"per_core\":{:.0},\"physics_only_env_steps_per_s\":{:.0},\"task_overhead_fraction\":{:.3}}}",
            env_steps / (task_us * 1e-6),
            env_steps / (task_us * 1e-6) / threads as f64,
            env_steps / (phys_us * 1e-6),
            (task_us - phys_us) / phys_us
        );
    }

    // The trunk plan: one solve per command, on one thread; a command lasts
    // command_period / control_dt env steps.
    let solver = ReachSolver::with_stance(
        robot.clone(),
        &task.commands,
        standing_posture(&robot, &physics, 2.0),
    );
    let commands = command_set(&ws, &task.commands, if quick { 100 } else { 400 }, 5);
    let t = Instant::now();
    for c in &commands {
        std::hint::black_box(solver.plan(c));
    }
    let plan_us = t.elapsed().as_secs_f64() * 1e6 / commands.len() as f64;
    let command_steps = task.command_period / (physics.dt * physics.decimation as f64);
    println!(
        "{{\"bench\":\"trunk_plan\",\"commands\":{},\"us_per_command\":{plan_us:.0},\"env_step_us\":{one_thread_step_us:.0},\"env_steps_per_command\":{command_steps:.0},\"overhead_fraction\":{:.3}}}",
        commands.len(),
        plan_us / (one_thread_step_us * command_steps)
    );
}
