//! `wbc-eval`: evaluates a pose-tracking policy (an exported bundle or a checkpoint) and the
//! model-based baselines on the paper's protocol (Portela et al., ICRA 2025, Table I) and writes
//! results.json, results.md, figures and an episode viewer. `wbc-eval --help` has the details;
//! the implementation is `learner::eval`.

use clap::Parser;

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    learner::eval::cli::run(learner::eval::cli::Args::parse())
}
