//! The distributed learner: the gRPC service actors talk to and the training loop behind it.
//! The PPO core (`crate::ppo`, `crate::storage`, ...) knows nothing of this module.

pub mod config;
pub mod service;
pub mod trainer;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::{Arc, Mutex};

use sim_core::task::{ObsGroup, ObsLayout};
use wbc_net::{ActorRegistry, Limits, PolicyBroadcast, RefusalCounters, ServerSecurity};

pub use config::{ClusterConfig, Mode, RunConfig, DEFAULT_CONFIG};
pub use service::{Dims, LearnerService, Shared};
pub use trainer::{IterationReport, Trainer};

use crate::export::{ObsGroup as ManifestGroup, RobotInfo};

/// The actor's and the critic's observation layouts of a run, from its sim config (no
/// environment is built), and the robot they were laid out for.
pub fn layouts_of(
    config: &RunConfig,
) -> Result<(ObsLayout, ObsLayout, sim_core::robot::Robot), String> {
    let robot = sim_core::setup::load_robot(&config.sim.robot).map_err(|e| e.to_string())?;
    let o = &config.sim.task.observations;
    let nj = robot.num_joints();
    let policy = ObsLayout::policy(o, nj);
    let critic = ObsLayout::critic(o, nj, robot.feet.len());
    Ok((policy, critic, robot))
}

/// Observation sizes of a run, from its sim config (no environment is built).
pub fn dims_of(config: &RunConfig) -> Result<(Dims, sim_core::robot::Robot), String> {
    let (policy, critic, robot) = layouts_of(config)?;
    Ok((
        Dims {
            steps: config.train.ppo.num_steps_per_env,
            obs_dim: policy.dim(),
            critic_obs_dim: critic.dim(),
            action_dim: robot.num_joints(),
        },
        robot,
    ))
}

/// The action indices of the robot's joint group `name` (its robot.toml `[groups]`).
pub fn joint_group(config: &RunConfig, name: &str) -> Result<std::ops::Range<usize>, String> {
    let robot = sim_core::setup::load_robot(&config.sim.robot).map_err(|e| e.to_string())?;
    robot.group_ranges.get(name).cloned().ok_or_else(|| {
        let known: Vec<&String> = robot.group_ranges.keys().collect();
        format!("{name:?} is not a joint group of the robot (it has {known:?})")
    })
}

/// The robot half of an exported policy's manifest: what a deployment must reproduce.
pub fn robot_info(config: &RunConfig, robot: &sim_core::robot::Robot) -> Result<RobotInfo, String> {
    let layout = ObsLayout::policy(&config.sim.task.observations, robot.num_joints());
    let name = |g: ObsGroup| {
        serde_json::to_value(g)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default()
    };
    let control_dt = config.sim.physics.dt * config.sim.physics.decimation as f64;
    let mut extra = std::collections::BTreeMap::new();
    extra.insert(
        "keypoint_cube_side".into(),
        serde_json::json!(config.sim.task.cube_side),
    );
    if let Some(scale) = config.sim.task.observations.near_keypoint_error {
        extra.insert("near_keypoint_scale".into(), serde_json::json!(scale));
    }
    extra.insert(
        "action_clip".into(),
        serde_json::json!(config.sim.task.action_clip),
    );
    if let Some(rates) = config.sim.task.action_mode.joint_max_rates(robot)? {
        // The runtime integrates its targets: it needs the rates and the joint limits it
        // clamps to. One number where every joint has the same bound (like action_scale).
        let rate = match rates.iter().all(|&r| r == rates[0]) {
            true => serde_json::json!(rates[0]),
            false => serde_json::json!(rates),
        };
        extra.insert("target_max_rate".into(), rate);
        let limits: Vec<_> = (0..robot.num_joints())
            .map(|i| {
                let (lo, hi) = sim_core::task::ik::joint_limits(robot, i);
                let f = |v: f64| v.is_finite().then_some(v);
                serde_json::json!([f(lo), f(hi)])
            })
            .collect();
        extra.insert("joint_position_limits".into(), serde_json::json!(limits));
    }
    extra.insert(
        "effort_limit".into(),
        serde_json::json!(robot
            .joints
            .iter()
            .map(|j| j.motor.effort_limit)
            .collect::<Vec<_>>()),
    );
    Ok(RobotInfo {
        robot: robot.config.name.clone(),
        observation_layout: layout
            .groups
            .iter()
            .map(|&(g, n)| ManifestGroup {
                name: name(g),
                size: n,
            })
            .collect(),
        joint_names: robot.joints.iter().map(|j| j.name.clone()).collect(),
        default_joint_positions: robot.default_positions(),
        action_scale: vec![config.sim.task.action_scale],
        stiffness: robot.joints.iter().map(|j| j.motor.kp).collect(),
        damping: robot.joints.iter().map(|j| j.motor.kd).collect(),
        policy_rate_hz: 1.0 / control_dt,
        extra,
    })
}

/// A running learner: the gRPC server on its own tokio runtime and the trainer on this thread.
pub struct LearnerNode {
    pub addr: SocketAddr,
    pub shared: Arc<Shared>,
    pub trainer: Trainer,
    pub robot: sim_core::robot::Robot,
    runtime: tokio::runtime::Runtime,
    stop: tokio::sync::oneshot::Sender<()>,
}

impl LearnerNode {
    /// Binds the server (`security.bind`; port 0 picks one) and builds (or resumes) the trainer.
    pub fn start(config: RunConfig, security: ServerSecurity) -> Result<Self, String> {
        security.check().map_err(|e| e.to_string())?;
        let (dims, robot) = dims_of(&config)?;
        let limits = Limits {
            max_part_bytes: config.cluster.max_part_bytes,
            ..Default::default()
        };
        // The check registration makes, made before anything is bound or spawned: an actor
        // with the config's env count would be refused for its chunk size.
        let layout = dims.layout(config.cluster.envs_per_actor);
        layout.check_fits(&limits).map_err(|e| {
            format!(
                "cluster.envs_per_actor {} with ppo.num_steps_per_env {}: {e} (split the envs \
                 over more actors or collect fewer steps per chunk)",
                layout.num_envs, layout.steps
            )
        })?;
        let shared = Arc::new(Shared {
            limits: limits.clone(),
            dims,
            max_lag: match config.cluster.mode {
                Mode::Sync => 0,
                Mode::Async => config.cluster.max_policy_lag,
            },
            run_config: config.to_toml(),
            registry: ActorRegistry::new(),
            policy: PolicyBroadcast::new(),
            refused: RefusalCounters::new(),
            accepted: AtomicU64::new(0),
            iteration: AtomicU64::new(0),
            shutdown: AtomicBool::new(false),
            slots: Mutex::new(Default::default()),
        });
        let (tx, rx) = std::sync::mpsc::channel();
        let trainer =
            Trainer::new(shared.clone(), rx, config.clone()).map_err(|e| e.to_string())?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .map_err(|e| e.to_string())?;
        let service = LearnerService {
            shared: shared.clone(),
            chunks: tx,
        };
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let addr = runtime.block_on(async {
            let listener = tokio::net::TcpListener::bind(security.bind)
                .await
                .map_err(|e| format!("binding {}: {e}", security.bind))?;
            let addr = listener.local_addr().map_err(|e| e.to_string())?;
            let (sec, lim) = (security.clone(), limits.clone());
            tokio::spawn(async move {
                let stop = async {
                    let _ = stop_rx.await;
                };
                if let Err(e) =
                    wbc_net::serve_with_listener(service, listener, &sec, &lim, stop).await
                {
                    tracing::error!(error = %e, "gRPC server stopped");
                }
            });
            Ok::<_, String>(addr)
        })?;
        if let Some(m) = &config.cluster.metrics_bind {
            let registry = trainer.metrics.clone();
            let maddr: SocketAddr = m
                .parse()
                .map_err(|e| format!("cluster.metrics_bind {m:?}: {e}"))?;
            let bound = runtime
                .block_on(wbc_metrics::serve(registry, maddr))
                .map_err(|e| e.to_string())?;
            tracing::info!(addr = %bound.0, "Prometheus metrics at /metrics");
        }
        tracing::info!(%addr, "learner listening");
        Ok(Self {
            addr,
            shared,
            trainer,
            robot,
            runtime,
            stop: stop_tx,
        })
    }

    pub fn shutdown(self) {
        self.shared
            .shutdown
            .store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = self.stop.send(());
        self.runtime
            .shutdown_timeout(std::time::Duration::from_secs(2));
    }
}
