//! The actor: registers with the learner, builds its envs from the run config the learner sends,
//! and streams rollout chunks collected with the newest weights. When the learner goes away it
//! reconnects with exponential backoff, re-registers and continues with the newest weights.

pub mod collect;
pub mod policy;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{anyhow, Context, Result};
use learner::cluster::RunConfig;
use sim_core::setup::SimAssets;
use tokio::sync::Notify;
use wbc_net::v1::{Capabilities, PolicyUpdate, RegisterRequest, WatchRequest};
use wbc_net::{Backoff, ClientConfig, Layout, Token};

pub use collect::Collector;

#[derive(Clone, Debug)]
pub struct ActorArgs {
    /// e.g. `http://127.0.0.1:50051`.
    pub learner: String,
    pub token: Option<Token>,
    pub name: String,
    pub num_envs: usize,
    /// Physics threads (rayon) and libtorch inference threads.
    pub threads: usize,
    /// Stop after this many chunks (tests, benchmarks); `None`: until the learner says so.
    pub max_chunks: Option<u64>,
    /// Exit when this process is gone (`wbc train --local` passes its pid, so a killed local
    /// run does not leave actors reconnecting forever).
    pub parent: Option<u32>,
}

fn parent_gone(parent: Option<u32>) -> bool {
    parent.is_some_and(|pid| !std::path::Path::new(&format!("/proc/{pid}")).exists())
}

/// How a session with the learner ended.
enum SessionEnd {
    /// The learner asked us to stop, or `max_chunks` was reached.
    Done,
    /// The learner refused the registration for what this actor sent (its env count, protocol
    /// version or token): retrying the same request cannot succeed.
    Refused(tonic::Status),
}

/// Registration refusals that name the request itself, not the learner's state: a learner
/// that is starting, busy or gone answers with other codes, and those are retried.
fn refused_for_good(status: &tonic::Status) -> bool {
    use tonic::Code::*;
    matches!(
        status.code(),
        InvalidArgument | Unauthenticated | PermissionDenied
    ) || wbc_net::refusal::refusal_reason(status) == Some("protocol_version")
}

/// Parses the run config the learner sent; its optional `[resume]` table carries the curriculum
/// levels this actor's slot had reached.
fn parse_run_config(text: &str) -> Result<(RunConfig, Option<Vec<usize>>)> {
    let mut value: toml::Table = toml::from_str(text).context("run config from the learner")?;
    let levels = value
        .remove("resume")
        .and_then(|r| r.get("levels").cloned())
        .and_then(|l| l.try_into::<Vec<usize>>().ok());
    let config: RunConfig = value.try_into().context("run config from the learner")?;
    config.validate().map_err(|e| anyhow!(e))?;
    Ok((config, levels))
}

/// Runs the actor until the learner tells it to stop (or `max_chunks`).
pub fn run(args: ActorArgs) -> Result<()> {
    tch::set_num_threads(args.threads.max(1) as i32);
    // The env batch steps on rayon's global pool: sized here, once per process.
    if let Err(e) = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.max(1))
        .build_global()
    {
        tracing::debug!(error = %e, "rayon's global pool was already built");
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let backoff = Backoff::default();
    let mut assets: Option<(String, SimAssets)> = None;
    let mut chunks_sent = 0u64;
    let mut failures = 0u32;
    loop {
        let result = runtime.block_on(session(&args, &mut assets, &mut chunks_sent, &mut failures));
        match result {
            Ok(SessionEnd::Done) => return Ok(()),
            Ok(SessionEnd::Refused(status)) => {
                return Err(anyhow!(
                    "the learner refused to register this actor ({:?}: {}); the same request \
                     would be refused again, so the actor stops",
                    status.code(),
                    status.message()
                ))
            }
            Err(_) if parent_gone(args.parent) => {
                tracing::info!("the parent process is gone; exiting");
                return Ok(());
            }
            Err(e) => {
                let delay = backoff.delay(failures);
                failures = failures.saturating_add(1);
                tracing::warn!(error = %format!("{e:#}"), retry_in = ?delay, "session with the learner ended; reconnecting");
                std::thread::sleep(delay);
            }
        }
    }
}

async fn session(
    args: &ActorArgs,
    assets: &mut Option<(String, SimAssets)>,
    chunks_sent: &mut u64,
    failures: &mut u32,
) -> Result<SessionEnd> {
    let mut cfg = ClientConfig::new(args.learner.clone()).with_token(args.token.clone());
    // A few attempts per session, so the outer loop regularly gets to check the parent process
    // (its own backoff then spaces the sessions out).
    cfg.max_attempts = Some(4);
    let mut client = wbc_net::connect(&cfg)
        .await
        .context("connecting to the learner")?;
    let reg = client
        .register(RegisterRequest {
            actor_name: args.name.clone(),
            num_envs: args.num_envs as u32,
            protocol_version: wbc_net::PROTOCOL_VERSION,
            capabilities: Some(Capabilities {
                max_part_bytes: 1 << 20,
                inference_device: "cpu".into(),
                num_threads: args.threads as u32,
                hostname: std::env::var("HOSTNAME").unwrap_or_default(),
            }),
        })
        .await;
    let reg = match reg {
        Ok(r) => r.into_inner(),
        Err(s) if refused_for_good(&s) => return Ok(SessionEnd::Refused(s)),
        Err(s) => return Err(anyhow::Error::new(s).context("registering")),
    };
    let layout = Layout::from_proto(
        reg.layout
            .as_ref()
            .ok_or_else(|| anyhow!("register reply without a layout"))?,
    )
    .map_err(|e| anyhow!("{e}"))?;
    let (config, levels) = parse_run_config(&reg.run_config)?;
    tracing::info!(
        actor = reg.actor_id,
        envs = args.num_envs,
        seed_base = reg.seed_base,
        "registered"
    );
    // A learner that answered resets the reconnection backoff.
    *failures = 0;

    // Environments: the shared assets are rebuilt only when the config changes.
    let hash = config.hash();
    if assets.as_ref().map(|a| &a.0) != Some(&hash) {
        let sim = config.sim.clone();
        let built = sim.assets().map_err(|e| anyhow!(e))?;
        *assets = Some((hash, built));
    }
    let a = &assets.as_ref().expect("just built").1;
    let mut env = config
        .sim
        .make_env(a, args.num_envs, reg.seed_base)
        .map_err(|e| anyhow!(e))?;
    // Levels saved by a curriculum mean nothing to a run without one (an ablation resumed
    // from a curriculum run keeps the levels it drew).
    let levels = levels.filter(|l| l.len() == args.num_envs && config.sim.task.curriculum.enabled);
    if let Some(levels) = levels {
        env.set_levels(&levels);
    }
    if env.obs_dim() != layout.obs_dim
        || env.critic_obs_dim() != layout.critic_obs_dim
        || env.action_dim() != layout.action_dim
    {
        return Err(anyhow!(
            "the learner's layout {layout:?} does not match the envs built from its config"
        ));
    }

    // Policy updates arrive on their own stream; the newest is kept.
    let latest: Arc<Mutex<Option<Arc<PolicyUpdate>>>> = Arc::new(Mutex::new(None));
    let notify = Arc::new(Notify::new());
    let mut stream = client
        .watch_policy(WatchRequest {
            actor_id: reg.actor_id,
            have_version: 0,
        })
        .await
        .context("watching policy updates")?
        .into_inner();
    let (l2, n2) = (latest.clone(), notify.clone());
    let watcher = tokio::spawn(async move {
        loop {
            match stream.message().await {
                Ok(Some(update)) => {
                    *l2.lock().expect("policy lock") = Some(Arc::new(update));
                    n2.notify_waiters();
                }
                Ok(None) | Err(_) => {
                    n2.notify_waiters();
                    return;
                }
            }
        }
    });

    let mut collector = Collector::new(layout, reg.actor_id, reg.seed_base);
    if config.train.arm_driver == learner::config::ArmDriverKind::ArmRate {
        collector.drive_arm_with(sim_core::eval::ArmDriver::new(&env));
    }
    let max_part = reg.max_part_bytes.max(64 << 10) as usize;
    let sync = reg.max_policy_lag == 0;
    let mut used_version = 0u64;
    let mut idle_since = std::time::Instant::now();
    let result = loop {
        // Sync: wait for weights newer than the ones the last chunk used. Async: any weights.
        let update = loop {
            let notified = notify.notified();
            if watcher.is_finished() {
                break None;
            }
            let current = latest.lock().expect("policy lock").clone();
            if let Some(u) =
                current.filter(|u| u.version > used_version || (!sync && used_version > 0))
            {
                break Some(u);
            }
            if tokio::time::timeout(Duration::from_secs(5), notified)
                .await
                .is_err()
            {
                // Still alive? A heartbeat also tells us when the learner wants us gone.
                let hb = client
                    .heartbeat(wbc_net::v1::HeartbeatRequest {
                        actor_id: reg.actor_id,
                        stats: Default::default(),
                    })
                    .await
                    .context("heartbeat")?
                    .into_inner();
                if hb.shutdown {
                    return Ok(SessionEnd::Done);
                }
            }
        };
        let Some(update) = update else {
            break Err(anyhow!("the policy stream ended"));
        };
        let policy = policy::decode(&update)
            .map_err(|e| anyhow!("policy update {}: {e}", update.version))?;
        used_version = update.version;
        let idle_s = idle_since.elapsed().as_secs_f64();
        let chunk = collector.collect(&mut env, &policy, update.version, idle_s)?;
        // Pushing counts as idle: the envs are not stepping.
        idle_since = std::time::Instant::now();
        match wbc_net::push_chunk(&mut client, chunk, max_part).await {
            Ok(_) => {}
            Err(s) if s.code() == tonic::Code::AlreadyExists => {}
            Err(s) if s.code() == tonic::Code::FailedPrecondition => {
                // Collected with a policy the learner no longer accepts: drop it, collect anew.
                tracing::debug!(status = %s, "chunk refused as stale");
                continue;
            }
            Err(s) => break Err(anyhow!("pushing a chunk: {s}")),
        }
        *chunks_sent += 1;
        if args.max_chunks.is_some_and(|m| *chunks_sent >= m) {
            break Ok(SessionEnd::Done);
        }
    };
    watcher.abort();
    result
}

#[cfg(test)]
mod tests {
    use super::refused_for_good;
    use wbc_net::refusal::Refusal;

    #[test]
    fn registration_refusals_that_retrying_cannot_fix_stop_the_actor() {
        let stops = |r: Refusal| refused_for_good(&r.to_status());
        assert!(stops(Refusal::ProtocolVersion {
            got: 0,
            supported: 1
        }));
        assert!(stops(Refusal::InvalidValue {
            what: "num_envs".into(),
            detail: "0 is not in 1..=65536".into()
        }));
        assert!(refused_for_good(&tonic::Status::unauthenticated(
            "bad token"
        )));
        // A learner that is not ready, or one that expired this actor, is worth retrying.
        assert!(!stops(Refusal::UnknownActor(3)));
        assert!(!refused_for_good(&tonic::Status::unavailable("starting")));
    }
}
