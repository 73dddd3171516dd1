//! The learner's gRPC face (wbc.v1 `Learner`): registration, chunk intake with validation,
//! policy broadcast, heartbeats and status. Accepted chunks go to the trainer through a
//! channel; nothing here touches libtorch, so a slow update never blocks the network.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use tonic::{Request, Response, Status, Streaming};
use wbc_net::v1::{
    ChunkPart, HeartbeatReply, HeartbeatRequest, PushReply, RegisterReply, RegisterRequest,
    StatusReply, StatusRequest, WatchRequest,
};
use wbc_net::{
    assemble_stream, validate, ActorRegistry, Chunk, Limits, PolicyBroadcast, PolicyStream,
    RefusalCounters, VersionWindow,
};

/// Sizes every actor's chunks must have (`num_envs` is the actor's own).
pub use wbc_net::Dims;

/// Env-side state the learner keeps per actor slot, so a restarted actor (or a restarted
/// learner, from its checkpoint) continues the curriculum where it was.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct SlotState {
    pub levels: Vec<u32>,
}

pub struct Shared {
    pub limits: Limits,
    pub dims: Dims,
    pub max_lag: u64,
    /// The run config TOML sent to actors at registration.
    pub run_config: String,
    pub registry: ActorRegistry,
    pub policy: PolicyBroadcast,
    pub refused: RefusalCounters,
    pub accepted: AtomicU64,
    pub iteration: AtomicU64,
    pub shutdown: AtomicBool,
    /// Actor id → slot (seed range) and the slots' saved curriculum state.
    pub slots: Mutex<Slots>,
}

#[derive(Default)]
pub struct Slots {
    pub by_actor: BTreeMap<u64, usize>,
    pub state: BTreeMap<usize, SlotState>,
}

impl Slots {
    /// The lowest slot no live actor holds.
    fn free_slot(&self) -> usize {
        (0..)
            .find(|s| !self.by_actor.values().any(|v| v == s))
            .expect("slots are unbounded")
    }
}

/// Seeds of slot `s` start here; env `i` of an actor uses `seed_base + i`.
pub const SEEDS_PER_SLOT: u64 = 1 << 20;

#[derive(Clone)]
pub struct LearnerService {
    pub shared: Arc<Shared>,
    /// To the trainer thread (unbounded: sync actors send one chunk per iteration).
    pub chunks: std::sync::mpsc::Sender<Chunk>,
}

#[tonic::async_trait]
impl wbc_net::wbc_proto::Learner for LearnerService {
    async fn register(
        &self,
        req: Request<RegisterRequest>,
    ) -> Result<Response<RegisterReply>, Status> {
        let s = &self.shared;
        let req = req.into_inner();
        validate::validate_register(&req, &s.limits)?;
        let layout = s.dims.layout(req.num_envs as usize);
        layout.check_fits(&s.limits)?;
        let caps = req.capabilities.unwrap_or_default();
        let max_part_bytes = s.limits.negotiate_part_bytes(caps.max_part_bytes) as u64;
        let id = s.registry.register(&req.actor_name, layout, caps);
        let (slot, resume) = {
            let mut slots = s.slots.lock().expect("slots lock");
            let slot = slots.free_slot();
            slots.by_actor.insert(id, slot);
            (slot, slots.state.get(&slot).cloned())
        };
        // Curriculum levels saved for this slot ride along as a `[resume]` table the actor reads.
        let mut run_config = s.run_config.clone();
        if let Some(r) = resume.filter(|r| !r.levels.is_empty()) {
            run_config.push_str(&format!("\n[resume]\nlevels = {:?}\n", r.levels));
        }
        tracing::info!(actor = id, name = %req.actor_name, envs = req.num_envs, slot, "actor registered");
        Ok(Response::new(RegisterReply {
            actor_id: id,
            run_config,
            seed_base: slot as u64 * SEEDS_PER_SLOT,
            seed_count: req.num_envs,
            policy_version: s.policy.version(),
            layout: Some(layout.to_proto()),
            max_part_bytes,
            max_policy_lag: s.max_lag,
        }))
    }

    async fn push_chunk(
        &self,
        req: Request<Streaming<ChunkPart>>,
    ) -> Result<Response<PushReply>, Status> {
        let s = &self.shared;
        let window = VersionWindow {
            current: s.policy.version(),
            max_lag: s.max_lag,
        };
        let mut actor = None;
        let result = assemble_stream(req.into_inner(), &s.limits, |meta| {
            actor = Some(meta.actor_id);
            s.registry.admit_chunk(meta, window)
        })
        .await
        .and_then(|chunk| {
            s.registry.accept_chunk(chunk.actor_id, chunk.chunk_seq)?;
            Ok(chunk)
        });
        match result {
            Ok(chunk) => {
                s.accepted.fetch_add(1, Ordering::Relaxed);
                let reply = PushReply {
                    accepted: true,
                    reason: String::new(),
                    chunk_seq: chunk.chunk_seq,
                    policy_version: s.policy.version(),
                    bytes_received: chunk.tensor_bytes(),
                };
                if self.chunks.send(chunk).is_err() {
                    return Err(Status::unavailable("the learner is shutting down"));
                }
                Ok(Response::new(reply))
            }
            Err(e) => {
                s.refused.count(e.reason());
                tracing::warn!(actor = ?actor, reason = e.reason(), error = %e, "chunk refused");
                if let Some(id) = actor {
                    s.registry.refuse_chunk(id);
                }
                Err(e.into())
            }
        }
    }

    type WatchPolicyStream = PolicyStream;

    async fn watch_policy(
        &self,
        req: Request<WatchRequest>,
    ) -> Result<Response<PolicyStream>, Status> {
        let req = req.into_inner();
        self.shared.registry.touch(req.actor_id)?;
        Ok(Response::new(
            self.shared.policy.subscribe(req.have_version),
        ))
    }

    async fn heartbeat(
        &self,
        req: Request<HeartbeatRequest>,
    ) -> Result<Response<HeartbeatReply>, Status> {
        let s = &self.shared;
        let req = req.into_inner();
        validate::validate_heartbeat(&req, &s.limits)?;
        s.registry.heartbeat(req.actor_id, req.stats)?;
        Ok(Response::new(HeartbeatReply {
            policy_version: s.policy.version(),
            shutdown: s.shutdown.load(Ordering::Relaxed),
        }))
    }

    async fn status(&self, _req: Request<StatusRequest>) -> Result<Response<StatusReply>, Status> {
        let s = &self.shared;
        Ok(Response::new(StatusReply {
            iteration: s.iteration.load(Ordering::Relaxed),
            policy_version: s.policy.version(),
            actors: s.registry.actor_infos(),
            chunks_accepted: s.accepted.load(Ordering::Relaxed),
            chunks_refused: s.refused.snapshot(),
        }))
    }
}
