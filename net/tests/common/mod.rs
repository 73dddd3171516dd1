//! Shared by the integration tests and the benchmark: a chunk generator and a small `Learner`
//! implementation (registry, watch-channel policy broadcast, assembler/validator).
#![allow(dead_code)]

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tonic::{Request, Response, Status, Streaming};
use wbc_net::v1::{
    ChunkPart, HeartbeatReply, HeartbeatRequest, PushReply, RegisterReply, RegisterRequest,
    StatusReply, StatusRequest, WatchRequest,
};
/// The dimensions the test learner hands out (`num_envs` comes from the actor).
pub use wbc_net::Dims;
use wbc_net::{
    assemble_stream, validate, ActionStd, ActorRegistry, Chunk, Layout, Limits, PolicyBroadcast,
    PolicyStream, RefusalCounters, ServerSecurity, VersionWindow,
};

/// xorshift64*: deterministic test data without a dependency.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn f32s(&mut self, n: usize) -> Vec<f32> {
        (0..n).map(|_| (self.unit() * 4.0 - 2.0) as f32).collect()
    }
}

/// A chunk of random finite data; about `trunc_p` of the entries truncated, `term_p` terminated.
pub fn random_chunk(
    layout: Layout,
    seed: u64,
    per_step_std: bool,
    trunc_p: f64,
    term_p: f64,
) -> Chunk {
    let mut r = Rng::new(seed);
    let rows = layout.rows();
    let mut c = Chunk::zeros(layout, 1, 0, 0);
    c.obs = r.f32s(rows * layout.obs_dim);
    c.critic_obs = r.f32s(rows * layout.critic_obs_dim);
    c.actions = r.f32s(rows * layout.action_dim);
    c.log_probs = r.f32s(rows);
    c.action_mean = r.f32s(rows * layout.action_dim);
    let std_len = if per_step_std {
        rows * layout.action_dim
    } else {
        layout.action_dim
    };
    let std: Vec<f32> = (0..std_len).map(|_| (0.05 + r.unit()) as f32).collect();
    c.action_std = if per_step_std {
        ActionStd::PerStep(std)
    } else {
        ActionStd::Shared(std)
    };
    c.rewards = r.f32s(rows);
    c.terminated = (0..rows).map(|_| r.unit() < term_p).collect();
    c.truncated = (0..rows).map(|_| r.unit() < trunc_p).collect();
    let k = c.num_truncated();
    c.bootstrap_critic_obs = r.f32s(k * layout.critic_obs_dim);
    c.last_critic_obs = r.f32s(layout.num_envs * layout.critic_obs_dim);
    c.stats.add_sum("episode_reward", r.unit() * 10.0, 3.0);
    c.stats.add("episode_length", 200.0);
    for _ in 0..layout.num_envs.min(8) {
        c.stats
            .push_series("terrain_level", (r.next_u64() % 10) as f64);
    }
    c
}

/// The realistic layout of the benchmark: T=24, N=64, obs 54, critic obs 54 + 8 privileged, act 18.
pub fn realistic_layout() -> Layout {
    Layout {
        steps: 24,
        num_envs: 64,
        obs_dim: 54,
        critic_obs_dim: 62,
        action_dim: 18,
    }
}

pub const RUN_CONFIG: &str = "[task]\nname = \"pose_tracking\"\n";

pub struct State {
    pub limits: Limits,
    pub dims: Dims,
    pub max_lag: u64,
    pub registry: ActorRegistry,
    pub policy: PolicyBroadcast,
    pub refused: RefusalCounters,
    pub accepted: AtomicU64,
    pub iteration: AtomicU64,
    pub shutdown: AtomicBool,
    /// Accepted chunks (kept only when `keep_chunks`).
    pub chunks: Mutex<Vec<Chunk>>,
    pub keep_chunks: bool,
}

#[derive(Clone)]
pub struct TestLearner(pub Arc<State>);

impl TestLearner {
    pub fn new(limits: Limits, dims: Dims, max_lag: u64, keep_chunks: bool) -> Self {
        TestLearner(Arc::new(State {
            limits,
            dims,
            max_lag,
            registry: ActorRegistry::new(),
            policy: PolicyBroadcast::new(),
            refused: RefusalCounters::new(),
            accepted: AtomicU64::new(0),
            iteration: AtomicU64::new(0),
            shutdown: AtomicBool::new(false),
            chunks: Mutex::new(Vec::new()),
            keep_chunks,
        }))
    }
}

#[tonic::async_trait]
impl wbc_net::wbc_proto::Learner for TestLearner {
    async fn register(
        &self,
        req: Request<RegisterRequest>,
    ) -> Result<Response<RegisterReply>, Status> {
        let s = &self.0;
        let req = req.into_inner();
        validate::validate_register(&req, &s.limits)?;
        let layout = s.dims.layout(req.num_envs as usize);
        layout.check_fits(&s.limits)?;
        let caps = req.capabilities.unwrap_or_default();
        let max_part_bytes = s.limits.negotiate_part_bytes(caps.max_part_bytes) as u64;
        let id = s.registry.register(&req.actor_name, layout, caps);
        Ok(Response::new(RegisterReply {
            actor_id: id,
            run_config: RUN_CONFIG.into(),
            seed_base: id * 1_000_000,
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
        let s = &self.0;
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
                if s.keep_chunks {
                    s.chunks.lock().unwrap().push(chunk);
                }
                Ok(Response::new(reply))
            }
            Err(e) => {
                s.refused.count(e.reason());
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
        self.0.registry.touch(req.actor_id)?;
        Ok(Response::new(self.0.policy.subscribe(req.have_version)))
    }

    async fn heartbeat(
        &self,
        req: Request<HeartbeatRequest>,
    ) -> Result<Response<HeartbeatReply>, Status> {
        let s = &self.0;
        let req = req.into_inner();
        validate::validate_heartbeat(&req, &s.limits)?;
        s.registry.heartbeat(req.actor_id, req.stats)?;
        Ok(Response::new(HeartbeatReply {
            policy_version: s.policy.version(),
            shutdown: s.shutdown.load(Ordering::Relaxed),
        }))
    }

    async fn status(&self, _req: Request<StatusRequest>) -> Result<Response<StatusReply>, Status> {
        let s = &self.0;
        Ok(Response::new(StatusReply {
            iteration: s.iteration.load(Ordering::Relaxed),
            policy_version: s.policy.version(),
            actors: s.registry.actor_infos(),
            chunks_accepted: s.accepted.load(Ordering::Relaxed),
            chunks_refused: s.refused.snapshot(),
        }))
    }
}

/// A running test server; dropping it shuts the server down.
pub struct Running {
    pub addr: SocketAddr,
    pub learner: TestLearner,
    stop: Option<oneshot::Sender<()>>,
    pub task: tokio::task::JoinHandle<Result<(), wbc_net::ServeError>>,
}

impl Running {
    pub fn endpoint(&self) -> String {
        format!("http://{}", self.addr)
    }
    pub fn state(&self) -> &State {
        &self.learner.0
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}

/// Serves `learner` on an already bound listener.
pub async fn serve_on(
    listener: TcpListener,
    learner: TestLearner,
    security: ServerSecurity,
) -> Running {
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = oneshot::channel::<()>();
    let limits = learner.0.limits.clone();
    let svc = learner.clone();
    let task = tokio::spawn(async move {
        wbc_net::serve_with_listener(svc, listener, &security, &limits, async {
            let _ = rx.await;
        })
        .await
    });
    Running {
        addr,
        learner,
        stop: Some(tx),
        task,
    }
}

/// Starts a test learner on 127.0.0.1, port 0.
pub async fn start(learner: TestLearner, security: ServerSecurity) -> Running {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    serve_on(listener, learner, security).await
}
