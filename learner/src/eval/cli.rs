//! The `wbc-eval` command line.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use clap::Parser;
use sim_core::task::ObsLayout;
use tch::Device;

use super::protocol::{self, parse_terrains, ControllerKind, MassSpec, Plan, Setup};
use super::report::{self, PolicyInfo, ProtocolInfo};
use super::{compare, curves, plots, record};
use crate::checkpoint::{Checkpoint, CheckpointManager};
use crate::cluster::RunConfig;
use crate::export::Manifest;
use crate::model::{ActorCritic, Policy};

const AFTER_HELP: &str = "\
Protocol (Portela et al., ICRA 2025, Table I): the commands are drawn once from --seed and run by
every controller; each command is scored by its mean position and orientation error over the last
2 s of its 4 s (three commands per 12 s episode). Domain randomization, observation noise and the
terrain curriculum are off, except the added end-effector mass: \"0-2\" draws it per episode from
U(0, 2) kg (the training range), a single number fixes it. A command fails when its episode ends
(knee or base contact) before its window closes; failures are counted and excluded from the error
statistics.

Outputs in --out: results.json (every summary: controller x mass x terrain [x level]),
results.md (a Table-I-like table with the paper's 0-2 kg figure, and on flat ground the error by
the target's height above the ground and radius from the trunk), commands.csv (every command),
course.csv (the mean error at every step of a command),
error_distribution.png, error_vs_mass.png, error_vs_time.png, training_curves.png (with --run-dir, or --checkpoint
RUN_DIR) and episodes.html (with --record N: open it in any browser).

Physics runs on all cores (rayon; set RAYON_NUM_THREADS to limit). Text in the figures needs a
TrueType font: DejaVu Sans (Debian package fonts-dejavu-core) is found by itself, otherwise pass
--font or set WBC_FONT.

Examples:
  wbc-eval --policy runs/default/export --baselines
  wbc-eval --checkpoint runs/default --commands 1000 --terrains all --levels 5 --record 4
  wbc-eval --baselines --commands 200 --masses 0-2,4.5        (baselines only, no policy)
  wbc-eval --compare full=runs/eval-a --compare pos-only=runs/eval-b \
           --compare arm-ik=runs/eval-a:arm_ik --out runs/compare";

#[derive(Parser, Debug, Clone)]
#[command(
    name = "wbc-eval",
    version,
    about = "Evaluate a pose-tracking policy (and the IK / zero-action baselines) on a fixed command set",
    after_help = AFTER_HELP
)]
pub struct Args {
    /// Exported policy bundle directory (policy.safetensors, manifest.json), e.g. RUN_DIR/export.
    #[arg(long, value_name = "DIR", conflicts_with = "checkpoint")]
    pub policy: Option<PathBuf>,
    /// A checkpoint file, or a run directory (its newest valid checkpoint under checkpoints/).
    #[arg(long, value_name = "FILE|RUN_DIR")]
    pub checkpoint: Option<PathBuf>,
    /// Run config (TOML) the environments are built from. Default: the run's own config.toml
    /// next to the checkpoint or bundle when there is one, else the embedded default.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Commands per controller, payload and terrain set-up (the paper uses 10000).
    #[arg(long, default_value_t = 10_000, value_name = "N")]
    pub commands: usize,
    /// Seed of the command set and of the environments.
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Environments simulated in parallel (a terrain grid rounds up to a multiple of its cells).
    #[arg(long, default_value_t = 32, value_name = "E")]
    pub envs: usize,
    /// Output directory.
    #[arg(long, default_value = "runs/eval", value_name = "DIR")]
    pub out: PathBuf,
    /// Also run the baselines on the same commands: the IK baseline (damped-least-squares arm
    /// IK, legs at their default targets), the same re-solved each step with rate-limited
    /// targets, resolved-rate arm control (targets move along the DLS step from the measured
    /// joints, no goal solved near the command), the whole-body IK (small trunk motions, feet
    /// fixed), the zero action and, with a policy, the policy with its base held fixed (the
    /// whole-body ablation).
    #[arg(long)]
    pub baselines: bool,
    /// Payloads [kg], comma separated: "LO-HI" is uniform per episode, a number is fixed.
    #[arg(long, default_value = "0-2,2.5,3,3.5,4,4.5", value_name = "LIST")]
    pub masses: String,
    /// "flat" (Table I), "all" (flat, plus every other kind on a grid of --levels rows,
    /// reported per kind and per level), or a comma list of kinds (flat, random_rough, boxes,
    /// stairs_up, stairs_down, slope_up, slope_down).
    #[arg(long, default_value = "flat", value_name = "LIST")]
    pub terrains: String,
    /// Difficulty levels (grid rows) for terrains other than flat. Default: the run config's
    /// terrain.num_rows.
    #[arg(long, value_name = "L")]
    pub levels: Option<usize>,
    /// Record N episodes (three commands each) per controller on flat ground at the first
    /// payload, into episodes.html.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub record: usize,
    /// Training run directory for training_curves.png (its metrics.csv, else tb/ event files).
    /// Default: the --checkpoint run directory.
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// TrueType font for the figures' text.
    #[arg(long, value_name = "FILE")]
    pub font: Option<PathBuf>,
    /// No progress line on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Evaluate nothing: compare earlier evaluations of the same command set (LABEL=DIR, an
    /// earlier --out, for its policy; LABEL=DIR:arm_ik for one of its baselines; at least two)
    /// in one table, with paired means over the commands all of them completed, into
    /// --out/comparison.md and comparison.json.
    #[arg(long, value_name = "LABEL=DIR[:CONTROLLER]", conflicts_with_all = ["policy", "checkpoint", "baselines"])]
    pub compare: Vec<String>,
}

/// The policy and what the report says about it; `config` is a run config found next to it.
struct Loaded {
    policy: Option<Policy>,
    info: PolicyInfo,
    config: Option<PathBuf>,
    run_dir: Option<PathBuf>,
    /// The action mode the policy was trained with, where a bundle's manifest says it:
    /// `Some(Some(rates))` (one per joint) for target-velocity actions, `Some(None)` for
    /// position actions.
    trained_max_rate: Option<Option<Vec<f64>>>,
    /// The run config hash a checkpoint was trained under (`runner_state.run_config_hash`).
    trained_config_hash: Option<String>,
}

fn load_bundle(dir: &Path) -> Result<Loaded> {
    let weights = dir.join("policy.safetensors");
    let bytes =
        std::fs::read(&weights).with_context(|| format!("reading {}", weights.display()))?;
    let policy = Policy::from_safetensors_bytes(&bytes, Device::Cpu)
        .with_context(|| format!("loading {}", weights.display()))?;
    let manifest_path = dir.join("manifest.json");
    let manifest: Option<Manifest> = match std::fs::read_to_string(&manifest_path) {
        Ok(t) => Some(
            serde_json::from_str(&t)
                .with_context(|| format!("parsing {}", manifest_path.display()))?,
        ),
        Err(_) => {
            tracing::warn!(path = %manifest_path.display(), "no manifest.json in the bundle");
            None
        }
    };
    if let Some(m) = &manifest {
        if m.network.obs_dim != policy.obs_dim() || m.network.action_dim != policy.action_dim() {
            bail!(
                "{}: the manifest says {} observations / {} actions, the weights {} / {}",
                dir.display(),
                m.network.obs_dim,
                m.network.action_dim,
                policy.obs_dim(),
                policy.action_dim()
            );
        }
    }
    let spec = policy.spec();
    let config = [dir.join("config.toml"), dir.join("../config.toml")]
        .into_iter()
        .find(|p| p.is_file());
    Ok(Loaded {
        info: PolicyInfo {
            kind: "bundle".into(),
            path: dir.display().to_string(),
            iteration: manifest.as_ref().map(|m| m.iteration),
            training_config_hash: manifest.as_ref().map(|m| m.training_config_hash.clone()),
            obs_dim: Some(spec.obs_dim),
            hidden_dims: Some(spec.hidden_dims),
            action_dim: Some(spec.action_dim),
        },
        trained_max_rate: match &manifest {
            Some(m) => Some(
                m.robot
                    .target_max_rates()
                    .with_context(|| format!("{}", manifest_path.display()))?,
            ),
            None => None,
        },
        policy: Some(policy),
        config,
        run_dir: None,
        // The manifest's action mode is checked instead (its hash is the TrainConfig's).
        trained_config_hash: None,
    })
}

fn load_checkpoint(path: &Path) -> Result<Loaded> {
    let (file, ckpt, run_dir) = if path.is_dir() {
        let ckpt_dir = if path.join("checkpoints").is_dir() {
            path.join("checkpoints")
        } else {
            path.to_path_buf()
        };
        let mgr = CheckpointManager::new(&ckpt_dir, 1)?;
        let (file, ckpt) = mgr
            .load_latest_valid(Device::Cpu)?
            .ok_or_else(|| anyhow!("no checkpoint in {}", ckpt_dir.display()))?;
        let run_dir = (ckpt_dir != path).then(|| path.to_path_buf());
        (file, ckpt, run_dir)
    } else {
        let ckpt = Checkpoint::load(path, Device::Cpu)?;
        let run_dir = path
            .parent()
            .and_then(|p| (p.file_name()? == "checkpoints").then(|| p.parent()))
            .flatten()
            .map(Path::to_path_buf);
        (path.to_path_buf(), ckpt, run_dir)
    };
    let ac = ActorCritic::from_checkpoint(&ckpt, Device::Cpu)?;
    let spec = ac.policy.spec();
    // The run's config.toml, else one beside the checkpoint (a bundle's `checkpoint/` folder
    // keeps the run's config there).
    let beside = if path.is_dir() {
        path.to_path_buf()
    } else {
        path.parent().map(Path::to_path_buf).unwrap_or_default()
    };
    let config = [
        run_dir.as_ref().map(|d| d.join("config.toml")),
        Some(beside.join("config.toml")),
    ]
    .into_iter()
    .flatten()
    .find(|p| p.is_file());
    tracing::info!(checkpoint = %file.display(), iteration = ckpt.meta.iteration, "loaded");
    Ok(Loaded {
        policy: Some(ac.policy.detached_copy()),
        info: PolicyInfo {
            kind: "checkpoint".into(),
            path: file.display().to_string(),
            iteration: Some(ckpt.meta.iteration),
            training_config_hash: Some(ckpt.meta.config.hash()),
            obs_dim: Some(spec.obs_dim),
            hidden_dims: Some(spec.hidden_dims),
            action_dim: Some(spec.action_dim),
        },
        // Its sim config is the run's config.toml, found above unless --config overrides it.
        trained_max_rate: None,
        trained_config_hash: ckpt.meta.runner_state["run_config_hash"]
            .as_str()
            .map(str::to_string),
        config,
        run_dir,
    })
}

fn load_config(explicit: Option<&Path>, found: Option<&Path>) -> Result<(RunConfig, String)> {
    let path = explicit.or(found);
    match path {
        Some(p) => {
            let c = RunConfig::from_file(p).map_err(|e| anyhow!(e))?;
            Ok((c, p.display().to_string()))
        }
        None => Ok((RunConfig::embedded(), "the embedded default".into())),
    }
}

/// `--compare`: the table of earlier evaluations, written and printed.
fn run_compare(args: &Args) -> Result<()> {
    let inputs = args
        .compare
        .iter()
        .map(|s| compare::Input::parse(s))
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| anyhow!(e))?;
    let cells = compare::compare(&inputs).map_err(|e| anyhow!(e))?;
    let md = compare::markdown(&inputs, &cells);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    std::fs::write(args.out.join("comparison.md"), &md)?;
    std::fs::write(
        args.out.join("comparison.json"),
        serde_json::to_string_pretty(&cells)?,
    )?;
    print!("{md}");
    Ok(())
}

/// Parses `--masses`.
pub fn parse_masses(s: &str) -> Result<Vec<MassSpec>> {
    let v: Vec<MassSpec> = s
        .split(',')
        .filter(|t| !t.trim().is_empty())
        .map(MassSpec::parse)
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| anyhow!("--masses: {e}"))?;
    if v.is_empty() {
        bail!("--masses is empty");
    }
    Ok(v)
}

/// Everything `wbc-eval` does.
pub fn run(args: Args) -> Result<()> {
    if !args.compare.is_empty() {
        return run_compare(&args);
    }
    if args.commands == 0 {
        bail!("--commands must be >= 1");
    }
    // Read now, so a mistyped --run-dir is named before an evaluation that can take hours.
    let given_curves = args
        .run_dir
        .as_deref()
        .map(curves::read_run_dir)
        .transpose()
        .map_err(|e| anyhow!("--run-dir: {e}"))?;
    let loaded = match (&args.policy, &args.checkpoint) {
        (Some(d), _) => load_bundle(d)?,
        (None, Some(c)) => load_checkpoint(c)?,
        (None, None) => {
            if !args.baselines {
                bail!("nothing to evaluate: give --policy DIR or --checkpoint FILE|RUN_DIR, and/or --baselines");
            }
            Loaded {
                policy: None,
                info: PolicyInfo {
                    kind: "none".into(),
                    ..Default::default()
                },
                config: None,
                run_dir: None,
                trained_max_rate: None,
                trained_config_hash: None,
            }
        }
    };
    let (config, config_from) = load_config(args.config.as_deref(), loaded.config.as_deref())?;
    eprintln!("wbc-eval: run config from {config_from}");
    if let Some(h) = &loaded.trained_config_hash {
        if *h != config.hash() {
            eprintln!(
                "wbc-eval: note: the checkpoint was trained under run config {h}, the evaluation \
                 runs under {} ({config_from})",
                config.hash()
            );
        }
    }
    let masses = parse_masses(&args.masses)?;
    let kinds = parse_terrains(&args.terrains).map_err(|e| anyhow!("--terrains: {e}"))?;
    let levels = args.levels.unwrap_or(config.sim.terrain.num_rows).max(1);
    let setups = Setup::for_kinds(&kinds, levels);
    let mut controllers = Vec::new();
    if loaded.policy.is_some() {
        controllers.push(ControllerKind::Policy);
    }
    if args.baselines {
        if loaded.policy.is_some() {
            controllers.push(ControllerKind::PolicyBaseHeld);
        }
        // Every model-based controller, in the report's column order.
        controllers.extend(ControllerKind::ALL.into_iter().filter(|c| !c.is_policy()));
    }
    let robot = sim_core::setup::load_robot(&config.sim.robot).map_err(|e| anyhow!("{e}"))?;
    if let Some(trained) = loaded.trained_max_rate {
        // Outputs read in the wrong action mode are nonsense: every command would fail.
        let config_rate = config
            .sim
            .task
            .action_mode
            .joint_max_rates(&robot)
            .map_err(|e| anyhow!("{e}"))?;
        if trained != config_rate {
            let say = |r: Option<Vec<f64>>| match r {
                None => "position actions".to_string(),
                Some(r) if r.iter().all(|&x| x == r[0]) => {
                    format!("target-velocity actions at {} rad/s", r[0])
                }
                Some(r) => format!("target-velocity actions at {r:?} rad/s (per joint)"),
            };
            bail!(
                "the policy was trained with {}, the run config ({config_from}) {}: pass the \
                 config it was trained with (--config)",
                say(trained),
                say(config_rate)
            );
        }
    }
    if let Some(p) = &loaded.policy {
        let nj = robot.num_joints();
        let od = ObsLayout::policy(&config.sim.task.observations, nj).dim();
        if p.obs_dim() != od || p.action_dim() != nj {
            bail!(
                "the policy takes {} observations and gives {} actions, the run config ({config_from}) \
                 makes {od} and {nj}: pass the config it was trained with (--config)",
                p.obs_dim(),
                p.action_dim()
            );
        }
    }
    // Inference of a small MLP: one libtorch thread, the cores go to the physics.
    tch::set_num_threads(1);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let font = plots::init_font(args.font.as_deref());
    if let Some(f) = &font {
        tracing::debug!(font = %f.display(), "figure font");
    }

    let plan = Plan {
        base: &config.sim,
        policy: loaded.policy.as_ref(),
        arm_driver: config.train.arm_driver,
        controllers: controllers.clone(),
        masses: masses.clone(),
        setups: setups.clone(),
        commands: args.commands,
        envs: args.envs,
        seed: args.seed,
        show_progress: !args.quiet,
    };
    let t0 = std::time::Instant::now();
    let (runs, prepared) = protocol::run_all(&plan).map_err(|e| anyhow!(e))?;
    let elapsed = t0.elapsed().as_secs_f64();

    let protocol_info = ProtocolInfo {
        commands: args.commands,
        seed: args.seed,
        envs: setups
            .iter()
            .map(|s| (s.name(), s.num_envs(args.envs, args.commands)))
            .collect(),
        masses: masses.iter().map(|m| m.to_string()).collect(),
        terrains: kinds.iter().map(|k| k.name().to_string()).collect(),
        levels,
        controllers: controllers.iter().map(|c| c.name().to_string()).collect(),
        command_period_s: config.sim.task.command_period,
        tracking_window_s: config.sim.task.tracking_window,
        randomization: "off except the added end-effector mass".into(),
        observation_noise: false,
        curriculum: false,
        run_config_hash: config.hash(),
    };
    let results = report::results(protocol_info, loaded.info.clone(), &runs);
    let out = &args.out;
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf> {
        let p = out.join(name);
        std::fs::write(&p, bytes).with_context(|| format!("writing {}", p.display()))?;
        Ok(p)
    };
    let mut written = vec![
        write(
            "results.json",
            (serde_json::to_string_pretty(&results)? + "\n").as_bytes(),
        )?,
        write("results.md", report::markdown(&results).as_bytes())?,
        write("commands.csv", report::commands_csv(&runs).as_bytes())?,
        write("course.csv", report::course_csv(&runs).as_bytes())?,
    ];
    for (name, f) in [
        (
            "error_distribution.png",
            plots::error_distribution as fn(&_, &_) -> _,
        ),
        ("error_vs_mass.png", plots::error_vs_mass),
    ] {
        let p = out.join(name);
        f(&runs, &p).map_err(|e| anyhow!("{}: {e}", p.display()))?;
        written.push(p);
    }
    {
        let p = out.join("error_vs_time.png");
        let t = &config.sim.task;
        plots::error_vs_time(&runs, t.command_period - t.tracking_window, &p)
            .map_err(|e| anyhow!("{}: {e}", p.display()))?;
        written.push(p);
    }
    // --run-dir's curves, else the curves of the checkpoint's run, if it has any.
    let curves = match (given_curves, &loaded.run_dir) {
        (Some(c), _) => Some(Ok(c)),
        (None, Some(dir)) => Some(curves::read_run_dir(dir)),
        (None, None) => None,
    };
    if let Some(curves) = curves {
        match curves {
            Ok((scalars, from)) => {
                let p = out.join("training_curves.png");
                let found = plots::training_curves(&scalars, &p)
                    .map_err(|e| anyhow!("{}: {e}", p.display()))?;
                eprintln!(
                    "wbc-eval: training curves from {from} ({} of 4 tags)",
                    found.len()
                );
                written.push(p);
            }
            Err(e) => tracing::warn!("no training curves: {e}"),
        }
    }
    if args.record > 0 {
        let owned;
        let flat = match prepared.iter().find(|p| p.setup == Setup::Flat) {
            Some(p) => p,
            None => {
                owned = protocol::prepare(&plan, &Setup::Flat).map_err(|e| anyhow!(e))?;
                &owned
            }
        };
        let p = out.join("episodes.html");
        let n = record::record(&plan, flat, args.record, &p).map_err(|e| anyhow!(e))?;
        eprintln!(
            "wbc-eval: recorded {n} episode(s) per controller into {}",
            p.display()
        );
        written.push(p);
    }
    eprintln!(
        "wbc-eval: {} runs of {} commands in {:.1} s",
        runs.len(),
        args.commands,
        elapsed
    );
    for p in &written {
        println!("{}", p.display());
    }
    Ok(())
}
