//! `wbc`: the command line of the whole system.
//!
//!   wbc train --local            learner + 2 actor processes on this machine (the 2-core mode)
//!   wbc learner                  the learner alone (docker-compose, Kubernetes)
//!   wbc export                   export the newest checkpoint as a deployment bundle
//!   wbc config                   print the embedded default run config

use std::path::{Path, PathBuf};
use std::process::{Child, Command};

use anyhow::{anyhow, Context, Result};
use clap::{Parser, Subcommand};
use learner::checkpoint::CheckpointManager;
use learner::cluster::{robot_info, LearnerNode, Mode, RunConfig};
use wbc_net::{ServerSecurity, Token, TokenSource};

#[derive(Parser)]
#[command(
    version,
    about = "Whole-body pose-tracking RL: learner, local cluster, export"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// Run config (TOML); the embedded default when omitted (see `wbc config`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Training iterations (overrides train.runner.max_iterations).
    #[arg(long)]
    iterations: Option<u64>,
    /// Where checkpoints, TensorBoard logs and the exported policy go.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// sync (exact on-policy) or async (bounded policy lag).
    #[arg(long)]
    mode: Option<String>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Train. With --local: the learner plus actor processes on this machine.
    Train {
        #[command(flatten)]
        run: RunArgs,
        /// Start the actors too (loopback, random token).
        #[arg(long)]
        local: bool,
        /// Actor processes (--local).
        #[arg(long)]
        actors: Option<usize>,
        /// Environments per actor (--local).
        #[arg(long)]
        envs: Option<usize>,
    },
    /// The learner server alone; actors connect to it.
    Learner {
        #[command(flatten)]
        run: RunArgs,
        /// Listen address (overrides cluster.bind).
        #[arg(long, env = "WBC_BIND")]
        bind: Option<String>,
        /// Shared token: `file:PATH` or `env:VAR`. Required to bind a non-loopback address.
        #[arg(long, env = "WBC_TOKEN_SOURCE")]
        token: Option<String>,
    },
    /// Export the newest valid checkpoint of a run as a deployment bundle.
    Export {
        #[command(flatten)]
        run: RunArgs,
        /// Output directory (default: RUN_DIR/export).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print the embedded default run config.
    Config,
}

fn load_config(a: &RunArgs) -> Result<RunConfig> {
    let mut c = match &a.config {
        Some(p) => RunConfig::from_toml(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .map_err(|e| anyhow!("{}: {e}", p.display()))?,
        None => RunConfig::embedded(),
    };
    if let Some(i) = a.iterations {
        c.train.runner.max_iterations = i;
    }
    if let Some(d) = &a.run_dir {
        c.cluster.run_dir = d.clone();
    }
    if let Some(m) = &a.mode {
        c.cluster.mode = match m.as_str() {
            "sync" => Mode::Sync,
            "async" => Mode::Async,
            other => return Err(anyhow!("--mode must be sync or async, not {other:?}")),
        };
    }
    c.validate().map_err(|e| anyhow!(e))?;
    Ok(c)
}

fn export(config: &RunConfig, robot: &sim_core::robot::Robot, out: &Path) -> Result<()> {
    let mgr = CheckpointManager::new(
        config.cluster.run_dir.join("checkpoints"),
        config.train.runner.keep_last,
    )?;
    let (path, ckpt) = mgr.load_latest_valid(tch::Device::Cpu)?.ok_or_else(|| {
        anyhow!(
            "no valid checkpoint in {}",
            config.cluster.run_dir.display()
        )
    })?;
    let info = robot_info(config, robot);
    learner::export::export_checkpoint(&ckpt, &info, out)?;
    eprintln!(
        "exported {} (iteration {}) to {}",
        path.display(),
        ckpt.meta.iteration,
        out.display()
    );
    Ok(())
}

/// Starts `n` actor processes (the `wbc-actor` binary next to this one).
fn spawn_actors(
    n: usize,
    addr: std::net::SocketAddr,
    token: &str,
    envs: usize,
    threads: usize,
) -> Result<Vec<Child>> {
    let exe = std::env::current_exe()?;
    let actor = exe.with_file_name("wbc-actor");
    if !actor.exists() {
        return Err(anyhow!(
            "{} not found: build the workspace (cargo build --release)",
            actor.display()
        ));
    }
    (0..n)
        .map(|i| {
            Command::new(&actor)
                .args([
                    "--learner",
                    &format!("http://{addr}"),
                    "--envs",
                    &envs.to_string(),
                    "--threads",
                    &threads.to_string(),
                ])
                .args(["--name", &format!("local-{i}"), "--token", "env:WBC_TOKEN"])
                .args(["--exit-with-parent", &std::process::id().to_string()])
                .env("WBC_TOKEN", token)
                .spawn()
                .with_context(|| format!("starting {}", actor.display()))
        })
        .collect()
}

fn random_token() -> String {
    use rand::Rng;
    let mut rng = rand::rng();
    (0..32)
        .map(|_| format!("{:x}", rng.random_range(0..16u8)))
        .collect()
}

fn train(
    config: RunConfig,
    security: ServerSecurity,
    local: Option<(usize, usize, String)>,
) -> Result<()> {
    std::fs::create_dir_all(&config.cluster.run_dir)?;
    std::fs::write(config.cluster.run_dir.join("config.toml"), config.to_toml())?;
    let mut node = LearnerNode::start(config.clone(), security).map_err(|e| anyhow!(e))?;
    let mut children = match &local {
        Some((n, envs, token)) => {
            spawn_actors(*n, node.addr, token, *envs, config.cluster.actor_threads)?
        }
        None => Vec::new(),
    };
    eprintln!(
        "training {} iterations from iteration {} (run dir {}, learner at {})",
        config.train.runner.max_iterations,
        node.trainer.iteration,
        config.cluster.run_dir.display(),
        node.addr
    );
    let result = node.trainer.run(|_| {});
    for c in &mut children {
        let _ = c.kill();
        let _ = c.wait();
    }
    let robot = node.robot.clone();
    node.shutdown();
    result?;
    export(&config, &robot, &config.cluster.run_dir.join("export"))
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Cmd::Config => {
            print!("{}", learner::cluster::DEFAULT_CONFIG);
            Ok(())
        }
        Cmd::Train {
            run,
            local,
            actors,
            envs,
        } => {
            let config = load_config(&run)?;
            if local {
                let token = random_token();
                let security = ServerSecurity {
                    bind: "127.0.0.1:0".parse()?,
                    token: Some(Token::new(&token, "generated")?),
                    tls: None,
                };
                let n = actors.unwrap_or(config.cluster.local_actors);
                let e = envs.unwrap_or(config.cluster.envs_per_actor);
                train(config, security, Some((n, e, token)))
            } else {
                Err(anyhow!("train without --local needs actors: run `wbc learner` and `wbc-actor` processes, or add --local"))
            }
        }
        Cmd::Learner { run, bind, token } => {
            let config = load_config(&run)?;
            let token = token
                .map(|t| {
                    t.parse::<TokenSource>()
                        .map_err(|e| anyhow!("{e}"))
                        .and_then(|s| Token::load(&s).map_err(|e| anyhow!("{e}")))
                })
                .transpose()?;
            let security = ServerSecurity {
                bind: bind
                    .unwrap_or(config.cluster.bind.clone())
                    .parse()
                    .context("learner bind address")?,
                token,
                tls: None,
            };
            train(config, security, None)
        }
        Cmd::Export { run, out } => {
            let config = load_config(&run)?;
            let robot = sim_core::setup::load_robot(&config.sim.robot)?;
            let out = out.unwrap_or_else(|| config.cluster.run_dir.join("export"));
            export(&config, &robot, &out)
        }
    }
}
