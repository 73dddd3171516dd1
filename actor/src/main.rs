//! `wbc-actor`: one actor process (what docker-compose and Kubernetes scale).

use anyhow::Result;
use clap::Parser;
use wbc_net::{Token, TokenSource};

/// Simulates a batch of pose-tracking environments and streams rollouts to a learner.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// Learner address.
    #[arg(long, env = "WBC_LEARNER", default_value = "http://127.0.0.1:50051")]
    learner: String,
    /// Where the shared token is: `file:PATH` or `env:VAR` (never the token itself).
    #[arg(long, env = "WBC_TOKEN_SOURCE")]
    token: Option<String>,
    /// Environments simulated by this actor.
    #[arg(long, env = "WBC_ENVS", default_value_t = 32)]
    envs: usize,
    /// Physics and inference threads.
    #[arg(long, env = "WBC_THREADS", default_value_t = 1)]
    threads: usize,
    /// Name shown in the learner's status (default: host name and pid).
    #[arg(long, env = "WBC_ACTOR_NAME")]
    name: Option<String>,
    /// Stop after this many chunks (at least 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    max_chunks: Option<u64>,
    /// Exit once the process with this pid is gone (used by `wbc train --local`).
    #[arg(long)]
    exit_with_parent: Option<u32>,
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let a = Args::parse();
    let token = match &a.token {
        Some(src) => Some(Token::load(&src.parse::<TokenSource>()?)?),
        None => None,
    };
    let name = a.name.unwrap_or_else(|| {
        format!(
            "{}-{}",
            std::env::var("HOSTNAME").unwrap_or_else(|_| "actor".into()),
            std::process::id()
        )
    });
    actor::run(actor::ActorArgs {
        learner: a.learner,
        token,
        name,
        num_envs: a.envs,
        threads: a.threads,
        max_chunks: a.max_chunks,
        parent: a.exit_with_parent,
    })
}
