//! `wbc`: the command line of the whole system.
//!
//!   wbc train --local            learner + 2 actor processes on this machine (the 2-core mode)
//!   wbc learner                  the learner alone (docker-compose, Kubernetes)
//!   wbc pretrain                 imitate an IK expert (DAgger): a warm start for train
//!   wbc widen                    a checkpoint widened to new observation groups, to train on
//!   wbc export                   export the newest checkpoint as a deployment bundle
//!   wbc config                   print the embedded default run config

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, Subcommand};
use learner::checkpoint::CheckpointManager;
use learner::cluster::{layouts_of, robot_info, LearnerNode, Mode, RunConfig};
use sim_core::task::ik::WholeBodyIkConfig;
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
    /// Run config (TOML). When omitted: the run directory's own config.toml if it has one,
    /// else the embedded default (see `wbc config`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The iteration to train up to, counted from the run's first (overrides
    /// train.runner.max_iterations): a run resumed at iteration 1400 with --iterations 2000
    /// trains 600 more.
    #[arg(long)]
    iterations: Option<u64>,
    /// Where checkpoints, TensorBoard logs and the exported policy go.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// sync (exact on-policy) or async (bounded policy lag).
    #[arg(long)]
    mode: Option<String>,
}

/// The model-based controller `wbc pretrain` imitates.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Expert {
    SmoothArm,
    WholeBody,
    Arm,
    ArmRate,
    ArmCorrection,
    TrunkCorrection,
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
    /// Start a run by imitation: DAgger of a model-based IK controller into the policy, saved
    /// as the run's iteration-0 checkpoint, from which `wbc train` continues with PPO.
    Pretrain {
        #[command(flatten)]
        run: RunArgs,
        /// The expert: `smooth-arm` (arm IK re-solved each step, rate-limited targets, trunk at
        /// its stance), `whole-body` (the same plus small trunk motions, feet fixed) or `arm`
        /// (the arm IK baseline, whose targets jump to each solution) or `arm-rate` (resolved-rate
        /// arm control: near the command a gain times the DLS step from the measured joints,
        /// zero at the command; far from it, steering toward a solved goal; it can relabel) or
        /// `arm-correction` (a residual step from --init: the label is the policy's own action
        /// plus the resolved-rate arm law near the command, see --correction-gain) or
        /// `trunk-correction` (a residual step from --init on the legs: the policy's own action
        /// plus leg targets toward each command's feet-kept trunk plan; the config must have
        /// the `trunk_plan` term on, see --trunk-gain).
        #[arg(long, value_enum, default_value_t = Expert::SmoothArm)]
        expert: Expert,
        /// Environments stepped together (on this process's rayon pool).
        #[arg(long, default_value_t = 512)]
        envs: usize,
        /// DAgger rounds; the expert drives a share 0.5^round of the envs.
        #[arg(long, default_value_t = 6)]
        rounds: usize,
        /// Control steps per round (50 Hz).
        #[arg(long, default_value_t = 250)]
        steps: usize,
        /// Passes over the data set after each round. 0: label only, leaving the --init
        /// policy as it is; with --anchor-rows this refreshes the imitation term's rows for a
        /// run that goes on from that checkpoint (copy the file into its run directory).
        #[arg(long, default_value_t = 4)]
        epochs: usize,
        /// Exploration noise std on the executed actions (action units).
        #[arg(long, default_value_t = 0.3)]
        noise: f64,
        /// Adam's learning rate for the fit (lower to adjust a trained policy: each of Adam's
        /// first steps moves every weight by about this much).
        #[arg(long, default_value_t = 1e-3)]
        learning_rate: f64,
        /// Extra samples per visited state, each labelled for another command (three quarters
        /// near the end effector, a quarter from the workspace; the `arm-rate` expert only,
        /// others ignore it).
        #[arg(long, default_value_t = 0)]
        relabels: usize,
        /// Data set capacity [samples]; the oldest are overwritten beyond it.
        #[arg(long, default_value_t = 1_000_000)]
        max_samples: usize,
        /// Start from this checkpoint's model (policy, critic, normalisers) instead of a fresh
        /// one, e.g. a PPO-trained policy to correct where it stalls; its env steps carry over.
        #[arg(long)]
        init: Option<PathBuf>,
        /// The expert's share of envs in round 0, halved every round (below 1 with --init:
        /// label the policy's own states).
        #[arg(long, default_value_t = 1.0)]
        expert_share: f64,
        /// Largest loss weight of a row near its command: clamp(D / d, 1, W) with d the row's
        /// mean keypoint distance and D --near-distance; 1 is plain MSE.
        #[arg(long, default_value_t = 1.0)]
        near_weight: f64,
        /// D of --near-weight [m].
        #[arg(long, default_value_t = 0.15)]
        near_distance: f64,
        /// Trust the arm-rate expert only on commands its own arm IK goal meets within this
        /// position [m] (and --trust-rot); on the others the policy's own action is the label,
        /// so what PPO taught it there (the trunk's part) is kept. Default: trust every command.
        #[arg(long)]
        trust_pos: Option<f64>,
        /// The orientation bound of --trust-pos [deg].
        #[arg(long, default_value_t = 180.0, requires = "trust_pos")]
        trust_rot: f64,
        /// `arm-correction`: the law's gain [1/s] (target speed per unit of joint-space step).
        #[arg(long, default_value_t = 4.0)]
        correction_gain: f64,
        /// `arm-correction`: the position error [m] beyond which the correction is zero.
        #[arg(long, default_value_t = 0.15)]
        correction_radius: f64,
        /// `trunk-correction`: leg target speed per unit of remaining joint step [1/s].
        #[arg(long, default_value_t = 1.0)]
        trunk_gain: f64,
        /// `trunk-correction`: arm target speed per unit of the arm's remaining joint step to
        /// the plan's arm [1/s]; 0: the correction leaves the arm alone.
        #[arg(long, default_value_t = 0.0)]
        trunk_arm_gain: f64,
        /// Keep this many of the newest labelled rows nearer than --near-distance in the run
        /// directory (imitation_near.safetensors, ~300 B a row): the rows of the imitation
        /// term `ppo.imitation_coef` adds beside PPO's loss. 0: write none.
        #[arg(long, default_value_t = 500_000)]
        anchor_rows: usize,
    },
    /// Start a run from a checkpoint trained on fewer observation groups (e.g. to add joint
    /// velocities to a trained policy). The new inputs get zero weights, so the widened policy
    /// acts exactly as the old one; the result is saved in RUN_DIR/checkpoints (which must be
    /// empty) at the checkpoint's iteration, and `wbc train` with the same --config resumes it.
    Widen {
        #[command(flatten)]
        run: RunArgs,
        /// The checkpoint to widen.
        #[arg(long)]
        checkpoint: PathBuf,
        /// The run config the checkpoint was trained with (its run directory's config.toml).
        #[arg(long)]
        from: PathBuf,
    },
    /// Multiply a trained policy's mean actions for one joint group by --gain (the rows of its
    /// output layer), in target-velocity mode only: the env's clip keeps each target's speed
    /// bound, so this raises the gain below the bound. The result is saved in
    /// RUN_DIR/checkpoints (which must be empty) at the checkpoint's iteration; `wbc export`
    /// bundles it, `wbc train` with the same --config continues it.
    Regear {
        #[command(flatten)]
        run: RunArgs,
        /// The checkpoint to regear.
        #[arg(long)]
        checkpoint: PathBuf,
        /// The joint group whose actions to scale (a group of the robot config, e.g. arm).
        #[arg(long)]
        group: String,
        /// The factor on those actions (> 0).
        #[arg(long)]
        gain: f64,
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
        Some(p) => RunConfig::from_file(p).map_err(|e| anyhow!(e))?,
        None => {
            // A run directory keeps the config it was trained with (`config.toml`): resuming,
            // exporting or regearing it without --config uses that, not the embedded default,
            // whose action mode or observations may differ.
            let embedded = RunConfig::embedded();
            let dir = a.run_dir.as_ref().unwrap_or(&embedded.cluster.run_dir);
            let own = dir.join("config.toml");
            if own.is_file() {
                eprintln!("config: {} (the run's own)", own.display());
                let mut c = RunConfig::from_file(&own).map_err(|e| anyhow!(e))?;
                // The file may have been copied from another run: this directory is the run.
                c.cluster.run_dir = dir.clone();
                c
            } else {
                embedded
            }
        }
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
    let info = robot_info(config, robot).map_err(|e| anyhow!("{e}"))?;
    learner::export::export_checkpoint(&ckpt, &info, out)?;
    eprintln!(
        "exported {} (iteration {}) to {}",
        path.display(),
        ckpt.meta.iteration,
        out.display()
    );
    Ok(())
}

/// Saves a checkpoint made offline (`verb`: widen, regear) as the first of the config's run
/// directory, which must hold none: `wbc train` on it then resumes from exactly this one.
fn save_as_new_run(config: &RunConfig, ckpt: &learner::Checkpoint, verb: &str) -> Result<PathBuf> {
    let dir = config.cluster.run_dir.join("checkpoints");
    let mgr = CheckpointManager::new(&dir, config.train.runner.keep_last)?;
    if !mgr.list()?.is_empty() {
        bail!(
            "{} already holds checkpoints: {verb} into a new run directory",
            dir.display()
        );
    }
    let path = mgr.save(ckpt)?;
    // The new run's config, as `wbc train` writes it: `wbc export` and `wbc-eval` read it.
    let own = config.cluster.run_dir.join("config.toml");
    std::fs::write(&own, config.to_toml()).with_context(|| format!("writing {}", own.display()))?;
    Ok(path)
}

fn widen(config: &RunConfig, from: &RunConfig, checkpoint: &Path) -> Result<()> {
    use learner::widen::{added_groups, widen_checkpoint};
    let (old_actor, old_critic, _) = layouts_of(from).map_err(|e| anyhow!(e))?;
    let (new_actor, new_critic, _) = layouts_of(config).map_err(|e| anyhow!(e))?;
    let added = added_groups(&old_actor, &new_actor);
    let added_critic = added_groups(&old_critic, &new_critic);
    if added.is_empty() && added_critic.is_empty() {
        bail!(
            "the two configs give the same observations: no widening needed; to continue the \
             checkpoint, copy it into RUN_DIR/checkpoints and run `wbc train`"
        );
    }
    let ckpt = learner::Checkpoint::load(checkpoint, tch::Device::Cpu)?;
    let widened = widen_checkpoint(
        &ckpt,
        (&old_actor, &new_actor),
        (&old_critic, &new_critic),
        config.train.clone(),
    )?;
    let path = save_as_new_run(config, &widened, "widen")?;
    eprintln!(
        "widened {} (iteration {}): actor {} -> {} inputs (added {added:?}), critic {} -> {} \
         (added {added_critic:?}); saved {}",
        checkpoint.display(),
        ckpt.meta.iteration,
        old_actor.dim(),
        new_actor.dim(),
        old_critic.dim(),
        new_critic.dim(),
        path.display()
    );
    Ok(())
}

fn regear(config: &RunConfig, checkpoint: &Path, group: &str, gain: f64) -> Result<()> {
    if config.sim.task.action_mode.is_position() {
        bail!(
            "regear needs task.action_mode = target_velocity: in position mode an action is a \
             joint target, not a speed, and scaling it moves the targets instead of the gain"
        );
    }
    let robot = sim_core::setup::load_robot(&config.sim.robot)?;
    let columns = robot.group(group);
    if columns.is_empty() {
        bail!(
            "the robot has no joint group {group:?} (its groups: {})",
            robot
                .config
                .groups
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let ckpt = learner::Checkpoint::load(checkpoint, tch::Device::Cpu)?;
    let mut regeared = learner::regear::regear_checkpoint(&ckpt, columns.clone(), gain)?;
    regeared.meta.config = config.train.clone();
    let path = save_as_new_run(config, &regeared, "regear")?;
    eprintln!(
        "regeared {} (iteration {}): actions {columns:?} ({group}) x {gain}; saved {}",
        checkpoint.display(),
        ckpt.meta.iteration,
        path.display()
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

fn train(config: RunConfig, security: ServerSecurity, local_token: Option<String>) -> Result<()> {
    std::fs::create_dir_all(&config.cluster.run_dir)?;
    let mut node = LearnerNode::start(config.clone(), security).map_err(|e| anyhow!(e))?;
    let (at, to) = (node.trainer.iteration, config.train.runner.max_iterations);
    if let Err(e) = keep_config(&config, at) {
        node.shutdown();
        return Err(e);
    }
    let c = &config.cluster;
    let children = match &local_token {
        Some(token) => spawn_actors(
            c.local_actors,
            node.addr,
            token,
            c.envs_per_actor,
            c.actor_threads,
        )?,
        None => Vec::new(),
    };
    let watch = LocalActors::watch(children, node.shared.clone());
    eprintln!(
        "training from iteration {at} to {to} (run dir {}, learner at {})",
        config.cluster.run_dir.display(),
        node.addr
    );
    let result = node.trainer.run(|_| {});
    let ended = watch.stop();
    let (robot, reached) = (node.robot.clone(), node.trainer.iteration);
    node.shutdown();
    if let Some(statuses) = ended {
        bail!(
            "every local actor exited ({statuses}) and no other actor can join a --local run: \
             stopped at iteration {reached}; their output above says why, and the run resumes \
             from its newest checkpoint"
        );
    }
    result?;
    export(&config, &robot, &config.cluster.run_dir.join("export"))
}

/// The actors `train --local` started. A thread polls them: when all have exited (a crash, a
/// refused registration), nobody can bring data any more, so it stops the trainer instead of
/// letting it wait forever; a cluster learner keeps waiting, since actors may join later.
struct LocalActors {
    done: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<(Vec<Child>, Option<String>)>,
}

impl LocalActors {
    fn watch(mut children: Vec<Child>, shared: Arc<learner::cluster::Shared>) -> Self {
        let done = Arc::new(AtomicBool::new(false));
        let stop = done.clone();
        let thread = std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) && !children.is_empty() {
                let exited: Vec<_> = children
                    .iter_mut()
                    .filter_map(|c| c.try_wait().ok().flatten())
                    .collect();
                if exited.len() == children.len() {
                    let said: Vec<String> = exited.iter().map(|s| s.to_string()).collect();
                    shared.shutdown.store(true, Ordering::Relaxed);
                    return (children, Some(said.join(", ")));
                }
                std::thread::sleep(Duration::from_millis(500));
            }
            (children, None)
        });
        Self { done, thread }
    }

    /// Stops watching and ends the actors; `Some(their exit statuses)` when they had all
    /// exited by themselves.
    fn stop(self) -> Option<String> {
        self.done.store(true, Ordering::Relaxed);
        let (mut children, ended) = self.thread.join().expect("the actor watcher panicked");
        for c in &mut children {
            let _ = c.kill();
            let _ = c.wait();
        }
        ended
    }
}

/// Writes the run's `config.toml`. A resumed run whose config changed keeps the one it ran
/// under so far as `config.until-<iteration>.toml`, so no record of a run's settings is lost.
/// Only a change in what the run trains counts: the iteration to stop at and where the
/// directory is are not settings of the run.
fn keep_config(config: &RunConfig, at: u64) -> Result<()> {
    let dir = &config.cluster.run_dir;
    let own = dir.join("config.toml");
    let text = config.to_toml();
    let settings = |c: &RunConfig| {
        let mut c = c.clone();
        c.train.runner.max_iterations = 0;
        c.cluster.run_dir = PathBuf::new();
        c.to_toml()
    };
    let changed = match std::fs::read_to_string(&own) {
        Ok(old) => match RunConfig::from_toml(&old) {
            Ok(prev) => settings(&prev) != settings(config),
            // Unreadable as a config: still the only record of what ran, so keep it.
            Err(_) => old != text,
        },
        Err(_) => false,
    };
    if changed {
        // Never over an earlier kept file (two changed resumes before a new checkpoint).
        let kept = (1..)
            .map(|k| match k {
                1 => dir.join(format!("config.until-{at}.toml")),
                k => dir.join(format!("config.until-{at}.{k}.toml")),
            })
            .find(|p| !p.exists())
            .expect("some name is free");
        std::fs::rename(&own, &kept)
            .with_context(|| format!("keeping {} as {}", own.display(), kept.display()))?;
        tracing::warn!(kept = %kept.display(), "the run config changed; the previous one is kept");
    }
    std::fs::write(&own, text).with_context(|| format!("writing {}", own.display()))
}

/// The expert's settings beyond its kind.
struct ExpertOptions {
    /// `--trust-pos` [m] and `--trust-rot` [deg] (arm-rate).
    trust: Option<(f64, f64)>,
    /// arm-correction.
    correction: sim_core::eval::ArmCorrectionConfig,
    /// trunk-correction.
    trunk: sim_core::eval::TrunkCorrectionConfig,
}

/// `wbc pretrain`: DAgger from the IK expert, then the run's first checkpoint (iteration 0,
/// its env steps counted as samples) and `pretrain.json` with the per-round figures.
fn pretrain(
    config: &RunConfig,
    expert: Expert,
    envs: usize,
    imitation: &learner::imitation::ImitationConfig,
    init: Option<&Path>,
    options: &ExpertOptions,
) -> Result<()> {
    let trust = options.trust;
    if let Some((p, r)) = trust {
        if !(p.is_finite() && p > 0.0 && r.is_finite() && r > 0.0) {
            bail!("--trust-pos and --trust-rot must be finite and > 0, got {p} m and {r} deg");
        }
        if !matches!(expert, Expert::ArmRate) {
            bail!("--trust-pos needs --expert arm-rate (the only expert that reports its reach)");
        }
    }
    let corrects = matches!(expert, Expert::ArmCorrection | Expert::TrunkCorrection);
    if corrects && init.is_none() {
        bail!("a correcting --expert corrects a trained policy, so it needs --init");
    }
    if corrects && imitation.relabels > 0 {
        bail!("a correcting --expert adds to the policy's own action, so --relabels must be 0");
    }
    if imitation.epochs == 0 && init.is_none() {
        bail!("--epochs 0 labels without fitting, so it needs --init (the policy to label for)");
    }
    let run_dir = &config.cluster.run_dir;
    let mgr = CheckpointManager::new(run_dir.join("checkpoints"), config.train.runner.keep_last)?;
    if !mgr.list()?.is_empty() {
        return Err(anyhow!(
            "{} already holds checkpoints; pretraining starts a run, so give it a new --run-dir",
            run_dir.display()
        ));
    }
    imitation.validate()?;
    config.train.apply_process_settings();
    // Env steps (rayon) and the regression (torch) take turns here rather than running side by
    // side as actors and learner do, so torch may use every core.
    if let Ok(n) = std::thread::available_parallelism() {
        tch::set_num_threads(n.get() as i32);
    }
    let (dims, _) = learner::cluster::dims_of(config).map_err(|e| anyhow!(e))?;
    let assets = config.sim.assets().map_err(|e| anyhow!(e))?;
    let mut env = config
        .sim
        .make_env(&assets, envs, config.train.seed)
        .map_err(|e| anyhow!(e))?;
    let dims = learner::ModelDims {
        obs_dim: dims.obs_dim,
        critic_obs_dim: dims.critic_obs_dim,
        action_dim: dims.action_dim,
    };
    let mut ppo = learner::Ppo::new(&config.train, dims)?;
    let init_env_steps = match init {
        Some(path) => {
            let ckpt = learner::checkpoint::Checkpoint::load(path, ppo.model.device())
                .with_context(|| format!("--init {}", path.display()))?;
            ppo.restore(&ckpt)
                .with_context(|| format!("--init {}", path.display()))?;
            eprintln!(
                "starting from {} (iteration {}, {} env steps)",
                path.display(),
                ckpt.meta.iteration,
                ckpt.meta.total_env_steps
            );
            ckpt.meta.total_env_steps
        }
        None => 0,
    };
    // In a target-velocity env the experts' position targets become goals to steer toward.
    use sim_core::eval::{
        ArmCorrection, ArmIk, ArmRate, ArmRateConfig, TowardGoal, TrunkCorrection, WholeBodyIk,
    };
    let (mut expert, name): (Box<dyn sim_core::eval::Relabel>, &str) = match expert {
        Expert::SmoothArm => (
            Box::new(TowardGoal(WholeBodyIk::new(
                envs,
                WholeBodyIkConfig::arm_only(),
            ))),
            "rate-limited arm IK",
        ),
        Expert::WholeBody => (
            Box::new(TowardGoal(WholeBodyIk::new(
                envs,
                WholeBodyIkConfig::default(),
            ))),
            "whole-body IK",
        ),
        Expert::Arm => (Box::new(TowardGoal(ArmIk::new(envs))), "arm IK"),
        Expert::ArmRate => (
            Box::new(ArmRate::new(
                envs,
                ArmRateConfig {
                    trust_within: trust.map(|(p, r)| (p, r.to_radians())),
                    ..ArmRateConfig::default()
                },
            )),
            "resolved-rate arm",
        ),
        Expert::ArmCorrection => (
            Box::new(ArmCorrection::new(&env, options.correction.clone()).map_err(|e| anyhow!(e))?),
            "policy plus the arm correction",
        ),
        Expert::TrunkCorrection => (
            Box::new(TrunkCorrection::new(&env, options.trunk.clone()).map_err(|e| anyhow!(e))?),
            "policy plus the trunk correction",
        ),
    };
    eprintln!(
        "pretraining: {} rounds x {} steps x {envs} envs, DAgger of the {name} expert",
        imitation.rounds, imitation.steps_per_round
    );
    let imitated = learner::imitation::imitate(
        &mut env,
        expert.as_mut(),
        &ppo.model.policy,
        imitation,
        |r| {
            eprintln!(
                "round {} (expert share {:.2}): {} samples, MSE on new states {:.4} \
                 ({:.0}% near: {:.4}; {:.0}% self-labelled) -> {:.4} on all; \
                 {} commands {:.1} cm / {:.1} deg, {}/{} episodes failed, {:.0} s",
                r.round,
                r.expert_fraction,
                r.samples,
                r.mse_new_states,
                100.0 * r.near_fraction,
                r.mse_near_new_states,
                100.0 * r.self_labelled_fraction,
                r.mse_after,
                r.commands,
                r.pos_error_cm,
                r.ori_error_deg,
                r.failed_episodes,
                r.episodes,
                r.seconds
            )
        },
    )?;
    let rounds = imitated.rounds;
    ppo.num_updates = 0;
    let mut ckpt = ppo.checkpoint(&config.train, 0)?;
    ckpt.meta.total_env_steps = init_env_steps + rounds.last().map_or(0, |r| r.env_steps);
    ckpt.meta.runner_state = serde_json::json!({ "run_config_hash": config.hash() });
    ckpt.env_state = b"{}".to_vec();
    std::fs::create_dir_all(run_dir)?;
    std::fs::write(run_dir.join("config.toml"), config.to_toml())?;
    std::fs::write(
        run_dir.join("pretrain.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "config": imitation,
            "expert": name,
            "envs": envs,
            "init": init.map(|p| p.display().to_string()),
            "rounds": rounds,
        }))?,
    )?;
    if let Some(anchor) = &imitated.anchor {
        let path = run_dir.join(learner::anchor::ImitationAnchor::FILE);
        anchor.save(&path)?;
        eprintln!(
            "wrote {} ({} near-command rows for ppo.imitation_coef)",
            path.display(),
            anchor.len()
        );
    }
    let path = mgr.save(&ckpt)?;
    eprintln!(
        "wrote {} (iteration 0); continue with `wbc train --local --run-dir {}`",
        path.display(),
        run_dir.display()
    );
    Ok(())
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
            let mut config = load_config(&run)?;
            if local {
                // The overrides go through the config's own checks (>= 1 actor and env).
                config.cluster.local_actors = actors.unwrap_or(config.cluster.local_actors);
                config.cluster.envs_per_actor = envs.unwrap_or(config.cluster.envs_per_actor);
                config
                    .validate()
                    .map_err(|e| anyhow!("--actors / --envs: {e}"))?;
                let token = random_token();
                let security = ServerSecurity {
                    bind: "127.0.0.1:0".parse()?,
                    token: Some(Token::new(&token, "generated")?),
                    tls: None,
                };
                train(config, security, Some(token))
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
        Cmd::Pretrain {
            run,
            expert,
            envs,
            rounds,
            steps,
            epochs,
            noise,
            learning_rate,
            relabels,
            max_samples,
            init,
            expert_share,
            near_weight,
            near_distance,
            trust_pos,
            trust_rot,
            correction_gain,
            correction_radius,
            trunk_gain,
            trunk_arm_gain,
            anchor_rows,
        } => {
            let config = load_config(&run)?;
            let imitation = learner::imitation::ImitationConfig {
                rounds,
                steps_per_round: steps,
                epochs,
                noise_std: noise,
                learning_rate,
                relabels,
                max_samples,
                expert_share,
                near_weight,
                near_distance,
                anchor_rows,
                seed: config.train.seed,
                ..Default::default()
            };
            let options = ExpertOptions {
                trust: trust_pos.map(|p| (p, trust_rot)),
                correction: sim_core::eval::ArmCorrectionConfig {
                    gain: correction_gain,
                    radius: correction_radius,
                    ..Default::default()
                },
                trunk: sim_core::eval::TrunkCorrectionConfig {
                    gain: trunk_gain,
                    arm_gain: trunk_arm_gain,
                    ..Default::default()
                },
            };
            pretrain(&config, expert, envs, &imitation, init.as_deref(), &options)
        }
        Cmd::Widen {
            run,
            checkpoint,
            from,
        } => {
            let config = load_config(&run)?;
            let from = RunConfig::from_file(&from).map_err(|e| anyhow!(e))?;
            widen(&config, &from, &checkpoint)
        }
        Cmd::Regear {
            run,
            checkpoint,
            group,
            gain,
        } => {
            let config = load_config(&run)?;
            regear(&config, &checkpoint, &group, gain)
        }
        Cmd::Export { run, out } => {
            let config = load_config(&run)?;
            let robot = sim_core::setup::load_robot(&config.sim.robot)?;
            let out = out.unwrap_or_else(|| config.cluster.run_dir.join("export"));
            export(&config, &robot, &out)
        }
    }
}
