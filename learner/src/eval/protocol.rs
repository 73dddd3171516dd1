//! The evaluation protocol of the paper's Table I: a fixed set of commands (each scored by its
//! mean errors over the last 2 s of its 4 s, which the env measures: `CommandRecord`), run on
//! flat ground with domain randomization, observation noise and the curriculum off, except
//! for the added end-effector mass, which is either drawn uniformly per episode (0–2 kg, the
//! training range) or fixed (2.5 … 4.5 kg, beyond it). Other terrain kinds are evaluated on one
//! grid with one column per kind and several rows (difficulty levels).

use std::fmt;

use nalgebra::Isometry3;
use serde::Serialize;
use sim_core::eval::{
    self, ArmDriven, ArmDriver, ArmIk, ArmRate, ArmRateConfig, Controller, Course, WholeBodyIk,
    ZeroAction,
};
use sim_core::setup::{SimAssets, SimConfig};
use sim_core::task::config::{ActionMode, RandomizationConfig};
use sim_core::task::ik::WholeBodyIkConfig;
use sim_core::task::reach::{Need, ReachSolver};
use sim_core::task::{CommandRecord, PoseTrackingEnv};
use sim_core::terrain::{TerrainConfig, TerrainKind};

use super::controller::PolicyController;
use super::progress::ProgressBar;
use crate::config::ArmDriverKind;
use crate::model::Policy;

/// Added end-effector mass of an evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MassSpec {
    /// Drawn per episode from U(lo, hi) [kg].
    Uniform(f64, f64),
    /// Fixed [kg].
    Fixed(f64),
}

impl MassSpec {
    /// `"0-2"` (uniform) or `"2.5"` (fixed), in kg.
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let num = |t: &str| -> Result<f64, String> {
            let v: f64 = t
                .trim()
                .parse()
                .map_err(|_| format!("mass {s:?}: {t:?} is not a number"))?;
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(format!("mass {s:?}: must be finite and >= 0"))
            }
        };
        // A '-' after the first character separates a range ("0-2"); masses are never negative.
        match s.char_indices().skip(1).find(|&(_, c)| c == '-') {
            Some((i, _)) => {
                let (lo, hi) = (num(&s[..i])?, num(&s[i + 1..])?);
                if lo > hi {
                    return Err(format!("mass range {s:?}: low > high"));
                }
                Ok(MassSpec::Uniform(lo, hi))
            }
            None => Ok(MassSpec::Fixed(num(s)?)),
        }
    }

    /// The paper's payload set: uniform 0–2 kg (the training range), then 2.5 … 4.5 kg.
    pub fn paper_set() -> Vec<MassSpec> {
        let mut v = vec![MassSpec::Uniform(0.0, 2.0)];
        v.extend([2.5, 3.0, 3.5, 4.0, 4.5].map(MassSpec::Fixed));
        v
    }

    /// `[lo, hi]` of `task.randomization.ee_mass_range`.
    pub fn range(&self) -> [f64; 2] {
        match *self {
            MassSpec::Uniform(lo, hi) => [lo, hi],
            MassSpec::Fixed(m) => [m, m],
        }
    }

    /// Where it goes on a mass axis (the range's middle).
    pub fn x(&self) -> f64 {
        let [lo, hi] = self.range();
        0.5 * (lo + hi)
    }

    pub fn is_uniform(&self) -> bool {
        matches!(self, MassSpec::Uniform(..))
    }
}

impl fmt::Display for MassSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MassSpec::Uniform(lo, hi) => write!(f, "{lo}-{hi}"),
            MassSpec::Fixed(m) => write!(f, "{m}"),
        }
    }
}

/// `--terrains`: `flat`, `all`, or a comma list of kind names (`flat,stairs_up`).
pub fn parse_terrains(s: &str) -> Result<Vec<TerrainKind>, String> {
    if s.trim() == "all" {
        return Ok(TerrainKind::ALL.to_vec());
    }
    let mut kinds = Vec::new();
    for name in s.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let k = TerrainKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                format!(
                    "unknown terrain {name:?}; use all or a comma list of: {}",
                    TerrainKind::ALL.map(|k| k.name()).join(", ")
                )
            })?;
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    if kinds.is_empty() {
        return Err("--terrains is empty".into());
    }
    Ok(kinds)
}

/// Where commands are run.
#[derive(Clone, Debug, PartialEq)]
pub enum Setup {
    /// One flat tile (Table I).
    Flat,
    /// One column per kind × `levels` rows; env i sits on column i mod kinds, row
    /// (i div kinds) mod levels, so commands spread evenly over the cells.
    Grid {
        kinds: Vec<TerrainKind>,
        levels: usize,
    },
}

impl Setup {
    /// The set-ups for a terrain selection: flat alone (Table I) when flat is selected, and one
    /// grid of the other kinds.
    pub fn for_kinds(kinds: &[TerrainKind], levels: usize) -> Vec<Setup> {
        let mut v = Vec::new();
        if kinds.contains(&TerrainKind::Flat) {
            v.push(Setup::Flat);
        }
        let rest: Vec<TerrainKind> = kinds
            .iter()
            .copied()
            .filter(|&k| k != TerrainKind::Flat)
            .collect();
        if !rest.is_empty() {
            v.push(Setup::Grid {
                kinds: rest,
                levels: levels.max(1),
            });
        }
        v
    }

    pub fn name(&self) -> String {
        match self {
            Setup::Flat => "flat".into(),
            Setup::Grid { kinds, levels } => format!(
                "grid({}; {levels} levels)",
                kinds.iter().map(|k| k.name()).collect::<Vec<_>>().join(",")
            ),
        }
    }

    fn cells(&self) -> usize {
        match self {
            Setup::Flat => 1,
            Setup::Grid { kinds, levels } => kinds.len() * levels,
        }
    }

    /// Envs actually used: a multiple of the grid's cells, so every cell gets commands.
    pub fn num_envs(&self, requested: usize, commands: usize) -> usize {
        let c = self.cells();
        let n = requested.max(1).min(commands.max(1));
        n.div_ceil(c) * c
    }

    /// The run's terrain settings (tile size, parameter ranges, seed) with this set-up's
    /// columns and rows.
    pub fn terrain(&self, base: &TerrainConfig) -> TerrainConfig {
        let layout = match self {
            Setup::Flat => TerrainConfig::one_column_per_kind(&[TerrainKind::Flat], 1),
            Setup::Grid { kinds, levels } => TerrainConfig::one_column_per_kind(kinds, *levels),
        };
        TerrainConfig {
            num_rows: layout.num_rows,
            num_cols: layout.num_cols,
            sub_terrains: layout.sub_terrains,
            ..base.clone()
        }
    }

    /// Curriculum levels per env (the grid's rows), `None` for flat.
    fn levels(&self, num_envs: usize) -> Option<Vec<usize>> {
        match self {
            Setup::Flat => None,
            Setup::Grid { kinds, levels } => {
                Some((0..num_envs).map(|i| (i / kinds.len()) % levels).collect())
            }
        }
    }

    /// The kind of grid column `col`.
    pub fn kind_of(&self, col: usize) -> TerrainKind {
        match self {
            Setup::Flat => TerrainKind::Flat,
            Setup::Grid { kinds, .. } => kinds[col % kinds.len()],
        }
    }
}

/// The sim config of one evaluation: the run's robot, physics, workspace and terrain settings,
/// with randomization off except the added end-effector mass, no observation noise and no
/// curriculum.
pub fn eval_sim_config(base: &SimConfig, setup: &Setup, mass: MassSpec) -> SimConfig {
    let mut c = base.clone();
    c.terrain = setup.terrain(&base.terrain);
    c.task.randomization = RandomizationConfig {
        ee_mass: true,
        ee_mass_range: mass.range(),
        ..RandomizationConfig::none()
    };
    c.task.observations.noise = false;
    c.task.curriculum.enabled = false;
    // Every env starts on level 0; a grid set-up then places them (`Setup::levels`).
    c.task.curriculum.max_init_level = 0;
    c
}

/// Which controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    Policy,
    /// The trained policy with the robot's base held fixed in the world: what the policy
    /// reaches with its arm alone (an ablation of whole-body motion).
    PolicyBaseHeld,
    ArmIk,
    /// The arm IK re-solved each step from the measured trunk, its targets rate-limited, the
    /// trunk held at its stance (the default imitation expert).
    SmoothArmIk,
    /// Resolved-rate arm control: near the command targets move at a gain times the DLS step
    /// from the measured joints, far from it toward a solved goal; legs at the stance.
    ArmRate,
    /// The same with small trunk motions planned by whole-body IK, feet fixed.
    WholeBodyIk,
    Zero,
}

impl ControllerKind {
    /// Every controller, the policy first (the report's column order).
    pub const ALL: [ControllerKind; 7] = [
        ControllerKind::Policy,
        ControllerKind::PolicyBaseHeld,
        ControllerKind::ArmIk,
        ControllerKind::SmoothArmIk,
        ControllerKind::ArmRate,
        ControllerKind::WholeBodyIk,
        ControllerKind::Zero,
    ];

    /// The controller [`Self::name`] names.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Policy => "policy",
            ControllerKind::PolicyBaseHeld => "policy_base_held",
            ControllerKind::ArmIk => "arm_ik",
            ControllerKind::SmoothArmIk => "smooth_arm_ik",
            ControllerKind::ArmRate => "arm_rate",
            ControllerKind::WholeBodyIk => "whole_body_ik",
            ControllerKind::Zero => "zero",
        }
    }

    /// Whether this is the trained policy (in either set-up), not a model-based controller.
    pub fn is_policy(self) -> bool {
        matches!(
            self,
            ControllerKind::Policy | ControllerKind::PolicyBaseHeld
        )
    }

    /// Whether this controller runs with the robot's base held fixed in the world.
    pub fn holds_base(self) -> bool {
        self == ControllerKind::PolicyBaseHeld
    }

    /// A label for tables and plots.
    pub fn title(self) -> &'static str {
        match self {
            ControllerKind::Policy => "policy",
            ControllerKind::PolicyBaseHeld => "policy, base held",
            ControllerKind::ArmIk => "IK baseline (arm only)",
            ControllerKind::SmoothArmIk => "arm IK, rate-limited",
            ControllerKind::ArmRate => "arm resolved-rate",
            ControllerKind::WholeBodyIk => "whole-body IK (feet fixed)",
            ControllerKind::Zero => "zero action",
        }
    }
}

/// One controller × mass × set-up: the records of every command, by command index.
#[derive(Clone, Debug)]
pub struct EvalRun {
    pub controller: ControllerKind,
    pub mass: MassSpec,
    pub setup: Setup,
    pub records: Vec<CommandRecord>,
    /// Commands the run did not score (the env's safety cap stopped it).
    pub missing: usize,
    /// The end effector's mean error over command time.
    pub course: Course,
    /// What each command of the set needs of a robot that keeps its feet (by command index;
    /// flat set-ups only, else empty): [`sim_core::task::reach`].
    pub needs: Vec<Need>,
}

/// Builds the evaluation env `kind` runs in and, on a grid, spreads its envs over the rows.
/// The model-based controllers write position targets (and bound their rates themselves or
/// not, as each is defined), so they run in position mode whatever the run config's
/// `action_mode`: the arm IK baseline stays the one that jumps to its solution.
pub fn make_env(
    config: &SimConfig,
    assets: &SimAssets,
    setup: &Setup,
    kind: ControllerKind,
    num_envs: usize,
    seed: u64,
) -> Result<PoseTrackingEnv, String> {
    let mut env = if kind.is_policy() || config.task.action_mode.is_position() {
        config.make_env(assets, num_envs, seed)?
    } else {
        let mut own = config.clone();
        own.task.action_mode = ActionMode::Position;
        own.make_env(assets, num_envs, seed)?
    };
    if let Some(levels) = setup.levels(num_envs) {
        env.set_levels(&levels);
    }
    env.set_hold_base(kind.holds_base());
    Ok(env)
}

/// One of the evaluated controllers.
pub enum AnyController {
    Policy(PolicyController),
    /// The policy's legs, the arm expert's arm (`train.arm_driver = "arm-rate"`).
    PolicyArmDriven(ArmDriven<PolicyController>),
    ArmIk(ArmIk),
    WholeBodyIk(WholeBodyIk),
    ArmRate(ArmRate),
    Zero(ZeroAction),
}

impl AnyController {
    /// The controller `kind` for `env` (the policy is checked against the env's dimensions).
    pub fn new(
        kind: ControllerKind,
        policy: Option<&Policy>,
        arm_driver: ArmDriverKind,
        env: &PoseTrackingEnv,
    ) -> Result<Self, String> {
        Ok(match kind {
            ControllerKind::Policy | ControllerKind::PolicyBaseHeld => {
                let p = policy.ok_or("the policy controller needs a policy")?;
                check_dims(p, env)?;
                let c = PolicyController::new(p)?;
                match arm_driver {
                    ArmDriverKind::Policy => AnyController::Policy(c),
                    ArmDriverKind::ArmRate => {
                        AnyController::PolicyArmDriven(ArmDriven(c, ArmDriver::new(env)))
                    }
                }
            }
            ControllerKind::ArmIk => AnyController::ArmIk(ArmIk::new(env.num_envs())),
            ControllerKind::SmoothArmIk => AnyController::WholeBodyIk(WholeBodyIk::new(
                env.num_envs(),
                WholeBodyIkConfig::arm_only(),
            )),
            ControllerKind::ArmRate => {
                AnyController::ArmRate(ArmRate::new(env.num_envs(), ArmRateConfig::default()))
            }
            ControllerKind::WholeBodyIk => AnyController::WholeBodyIk(WholeBodyIk::new(
                env.num_envs(),
                WholeBodyIkConfig::default(),
            )),
            ControllerKind::Zero => AnyController::Zero(ZeroAction),
        })
    }
}

impl Controller for AnyController {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        match self {
            AnyController::Policy(c) => c.act(env, actions),
            AnyController::PolicyArmDriven(c) => c.act(env, actions),
            AnyController::ArmIk(c) => c.act(env, actions),
            AnyController::WholeBodyIk(c) => c.act(env, actions),
            AnyController::ArmRate(c) => c.act(env, actions),
            AnyController::Zero(c) => c.act(env, actions),
        }
    }
}

/// Runs one controller on `commands`; `progress` gets the number scored so far.
#[allow(clippy::too_many_arguments)]
pub fn run_one(
    kind: ControllerKind,
    policy: Option<&Policy>,
    arm_driver: ArmDriverKind,
    config: &SimConfig,
    assets: &SimAssets,
    setup: &Setup,
    mass: MassSpec,
    commands: &[Isometry3<f64>],
    num_envs: usize,
    seed: u64,
    progress: &mut ProgressBar,
) -> Result<EvalRun, String> {
    let mut env = make_env(config, assets, setup, kind, num_envs, seed)?;
    let mut c = AnyController::new(kind, policy, arm_driver, &env)?;
    let traced = eval::run_traced(&mut env, &mut c, commands, |done, _| progress.update(done));
    Ok(EvalRun {
        controller: kind,
        mass,
        setup: setup.clone(),
        missing: commands.len() - traced.records.len(),
        records: traced.records,
        course: traced.course,
        needs: Vec::new(),
    })
}

/// The policy must take this env's observations and produce its actions.
pub fn check_dims(p: &Policy, env: &PoseTrackingEnv) -> Result<(), String> {
    if p.obs_dim() != env.obs_dim() || p.action_dim() != env.action_dim() {
        return Err(format!(
            "the policy takes {} observations and gives {} actions; the evaluation env has {} and {} \
             (evaluate with the run config the policy was trained with: --config)",
            p.obs_dim(),
            p.action_dim(),
            env.obs_dim(),
            env.action_dim()
        ));
    }
    Ok(())
}

/// What to evaluate.
pub struct Plan<'a> {
    pub base: &'a SimConfig,
    pub policy: Option<&'a Policy>,
    /// Who moves the policy's arm (the run's `train.arm_driver`).
    pub arm_driver: ArmDriverKind,
    pub controllers: Vec<ControllerKind>,
    pub masses: Vec<MassSpec>,
    pub setups: Vec<Setup>,
    pub commands: usize,
    pub envs: usize,
    pub seed: u64,
    pub show_progress: bool,
}

/// A set-up's shared pieces and its command set.
pub struct Prepared {
    pub setup: Setup,
    pub assets: SimAssets,
    pub commands: Vec<Isometry3<f64>>,
    /// What each command needs of a robot that keeps its feet; flat set-ups only (the solves
    /// assume flat ground under the default stance), else empty.
    pub needs: Vec<Need>,
}

/// Builds the terrain, initial states and workspace of a set-up and draws its command set.
pub fn prepare(plan: &Plan, setup: &Setup) -> Result<Prepared, String> {
    let config = eval_sim_config(plan.base, setup, plan.masses[0]);
    tracing::info!(setup = %setup.name(), "building terrain, initial states and workspace");
    let assets = config.assets()?;
    let commands = eval::command_set(
        &assets.workspace,
        &config.task.commands,
        plan.commands,
        plan.seed,
    );
    let needs = match setup {
        Setup::Flat => {
            ReachSolver::new(assets.robot.clone(), &config.task.commands).need_all(&commands)
        }
        Setup::Grid { .. } => Vec::new(),
    };
    Ok(Prepared {
        setup: setup.clone(),
        assets,
        commands,
        needs,
    })
}

/// Every controller × mass × set-up on one command set per set-up (drawn from `seed`); each
/// run's env is seeded with `seed` too, so controllers see the same initial states and mass
/// draws up to the first fall.
pub fn run_all(plan: &Plan) -> Result<(Vec<EvalRun>, Vec<Prepared>), String> {
    if plan.masses.is_empty() || plan.controllers.is_empty() || plan.setups.is_empty() {
        return Err("nothing to evaluate (no mass, controller or terrain)".into());
    }
    let total = plan.controllers.len() * plan.masses.len() * plan.setups.len() * plan.commands;
    let mut bar = ProgressBar::new(total, plan.show_progress);
    let mut out = Vec::new();
    let mut prepared = Vec::new();
    for setup in &plan.setups {
        let p = prepare(plan, setup)?;
        let n = setup.num_envs(plan.envs, plan.commands);
        for &mass in &plan.masses {
            let config = eval_sim_config(plan.base, setup, mass);
            for &kind in &plan.controllers {
                bar.begin(&format!("{} {mass} kg {}", kind.name(), setup.name()));
                let r = run_one(
                    kind,
                    plan.policy,
                    plan.arm_driver,
                    &config,
                    &p.assets,
                    setup,
                    mass,
                    &p.commands,
                    n,
                    plan.seed,
                    &mut bar,
                )?;
                bar.finish(plan.commands);
                let r = EvalRun {
                    needs: p.needs.clone(),
                    ..r
                };
                if r.missing > 0 {
                    tracing::warn!(
                        missing = r.missing,
                        controller = kind.name(),
                        %mass,
                        "some commands were not scored"
                    );
                }
                out.push(r);
            }
        }
        prepared.push(p);
    }
    Ok((out, prepared))
}

/// A labelled group of records inside a run.
#[derive(Clone, Debug)]
pub struct Group {
    pub terrain: String,
    /// `None`: every level of the terrain.
    pub level: Option<usize>,
    pub records: Vec<CommandRecord>,
}

/// Flat: one group. Grid: one per kind (all levels), then one per kind and level.
pub fn groups(run: &EvalRun) -> Vec<Group> {
    match &run.setup {
        Setup::Flat => vec![Group {
            terrain: "flat".into(),
            level: None,
            records: run.records.clone(),
        }],
        Setup::Grid { kinds, levels } => {
            let mut v = Vec::new();
            for (col, k) in kinds.iter().enumerate() {
                let of_kind: Vec<CommandRecord> = run
                    .records
                    .iter()
                    .filter(|r| r.col == col)
                    .cloned()
                    .collect();
                v.push(Group {
                    terrain: k.name().into(),
                    level: None,
                    records: of_kind.clone(),
                });
                for l in 0..*levels {
                    v.push(Group {
                        terrain: k.name().into(),
                        level: Some(l),
                        records: of_kind.iter().filter(|r| r.level == l).cloned().collect(),
                    });
                }
            }
            v
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masses_parse() {
        assert_eq!(MassSpec::parse("0-2").unwrap(), MassSpec::Uniform(0.0, 2.0));
        assert_eq!(MassSpec::parse(" 2.5 ").unwrap(), MassSpec::Fixed(2.5));
        assert_eq!(MassSpec::parse("0.5-1.5").unwrap().x(), 1.0);
        assert!(MassSpec::parse("2-1").is_err());
        assert!(MassSpec::parse("-1").is_err());
        assert!(MassSpec::parse("x").is_err());
        assert_eq!(MassSpec::paper_set().len(), 6);
        assert_eq!(MassSpec::Uniform(0.0, 2.0).to_string(), "0-2");
        assert_eq!(MassSpec::Fixed(2.5).to_string(), "2.5");
    }

    #[test]
    fn terrains_and_setups() {
        assert_eq!(parse_terrains("flat").unwrap(), vec![TerrainKind::Flat]);
        assert_eq!(parse_terrains("all").unwrap().len(), 7);
        assert!(parse_terrains("lava").is_err());
        let s = Setup::for_kinds(&parse_terrains("all").unwrap(), 3);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0], Setup::Flat);
        // 6 kinds × 3 levels: envs round up to a multiple of 18.
        assert_eq!(s[1].num_envs(4, 1000), 18);
        assert_eq!(s[1].num_envs(20, 1000), 36);
        assert_eq!(Setup::Flat.num_envs(8, 3), 3);
        let t = s[1].terrain(&TerrainConfig::default());
        assert_eq!((t.num_rows, t.num_cols), (3, 6));
        assert_eq!(t.column_kinds().unwrap()[2], TerrainKind::StairsUp);
        let levels = s[1].levels(18).unwrap();
        assert_eq!(&levels[..7], &[0, 0, 0, 0, 0, 0, 1]);
    }

    #[test]
    fn eval_config_turns_randomization_off_but_mass() {
        let c = eval_sim_config(&SimConfig::default(), &Setup::Flat, MassSpec::Fixed(3.0));
        let r = &c.task.randomization;
        assert!(r.ee_mass && !r.ee_force && !r.base_push);
        assert_eq!(r.ee_mass_range, [3.0, 3.0]);
        assert!(!c.task.observations.noise && !c.task.curriculum.enabled);
        assert_eq!((c.terrain.num_rows, c.terrain.num_cols), (1, 1));
        c.task.validate().unwrap();
    }
}
