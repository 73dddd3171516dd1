//! Trains the pendulum swing-up (or the point mass) with the local runner and prints one
//! progress line per iteration, so a person can watch PPO learn.
//!
//! ```text
//! cargo run -p learner --release --example ppo-demo -- --iterations 150
//! cargo run -p learner --example ppo-demo -- --task point-mass --iterations 60
//! ```
use clap::{Parser, ValueEnum};
use learner::runner::evaluate;
use learner::tasks::{Pendulum, PointMass};
use learner::{OnPolicyRunner, TrainConfig, VecEnv};

#[derive(Clone, Copy, ValueEnum)]
enum Task {
    Pendulum,
    PointMass,
}

#[derive(Parser)]
#[command(about = "Train a small task with the learner's PPO and print progress")]
struct Args {
    #[arg(long, value_enum, default_value = "pendulum")]
    task: Task,
    #[arg(long, default_value_t = 150)]
    iterations: u64,
    #[arg(long, default_value_t = 256)]
    envs: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// cpu | cuda | cuda:N
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Hidden layer sizes of actor and critic, comma separated.
    #[arg(long, default_value = "64,64", value_delimiter = ',')]
    hidden: Vec<usize>,
    /// Optional checkpoint directory (resumes from it if it holds checkpoints).
    #[arg(long)]
    checkpoints: Option<std::path::PathBuf>,
}

fn run<E: VecEnv>(env: E, eval_env: &mut E, args: &Args) -> learner::Result<()> {
    let mut cfg = TrainConfig {
        seed: args.seed,
        device: args.device.clone(),
        num_threads: args.threads,
        ..Default::default()
    };
    cfg.model.actor_hidden_dims = args.hidden.clone();
    cfg.model.critic_hidden_dims = args.hidden.clone();
    cfg.runner.save_interval = 50;
    let random = evaluate(eval_env, None, 2, 7)?;
    println!("random policy: mean episode return {random:.1}");
    let mut runner = OnPolicyRunner::new(env, cfg, args.checkpoints.as_deref())?;
    if let Some(p) = runner.resume_latest()? {
        println!(
            "resumed from {} at iteration {}",
            p.display(),
            runner.iteration
        );
    }
    runner.learn(args.iterations, |log| {
        let ret = log.mean_episode_return.map(|r| format!("{r:9.2}")).unwrap_or_else(|| "        -".into());
        println!(
            "it {:4}  steps {:8}  return {}  ({:3} eps)  v_loss {:8.4}  surr {:7.4}  ent {:6.3}  kl {:.4}  lr {:.2e}  std {:.3}  {:6.0} steps/s  (collect {:.2}s, update {:.2}s)",
            log.iteration,
            log.total_env_steps,
            ret,
            log.episodes,
            log.update.value_loss,
            log.update.surrogate_loss,
            log.update.entropy,
            log.update.kl,
            log.update.learning_rate,
            log.update.mean_action_std,
            log.steps_per_s,
            log.collect_s,
            log.update.timings.total_s,
        );
    })?;
    let trained = evaluate(eval_env, Some(&runner.ppo.model.policy), 2, 7)?;
    println!(
        "trained policy (mean actions): mean episode return {trained:.1}  (random {random:.1})"
    );
    Ok(())
}

fn main() -> learner::Result<()> {
    let args = Args::parse();
    match args.task {
        Task::Pendulum => run(
            Pendulum::new(args.envs, args.seed),
            &mut Pendulum::new(64, 12345),
            &args,
        ),
        Task::PointMass => run(
            PointMass::new(args.envs, args.seed),
            &mut PointMass::new(64, 12345),
            &args,
        ),
    }
}
