//! The run config: everything a training run is, in one TOML file. `[sim]` is what actors build
//! their environments from (sent to them verbatim at registration), `[train]` the PPO learner,
//! `[cluster]` how learner and actors cooperate.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use sim_core::setup::SimConfig;

use crate::config::TrainConfig;

/// The embedded default: the paper's task on the full terrain mix, sized for a 2-core machine.
pub const DEFAULT_CONFIG: &str = include_str!("../../../configs/default.toml");

/// Synchronous (exact on-policy) or asynchronous (bounded policy lag) iterations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Sync,
    Async,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClusterConfig {
    pub mode: Mode,
    /// Async mode: chunks collected with a policy up to this many versions old are used.
    pub max_policy_lag: u64,
    /// An iteration waits this long after its first chunk for the other actors' chunks;
    /// stragglers are dropped from it (DD-PPO-style preemption).
    pub straggler_timeout_s: f64,
    /// Actors silent for this long are dropped from the registry.
    pub actor_timeout_s: f64,
    /// gRPC listen address of the learner.
    pub bind: String,
    /// Prometheus `/metrics` address (none: off).
    pub metrics_bind: Option<String>,
    /// Where checkpoints, logs and the exported policy go.
    pub run_dir: PathBuf,
    /// `train --local`: actor processes and envs per actor.
    pub local_actors: usize,
    pub envs_per_actor: usize,
    /// Physics threads per actor process (rayon) and libtorch threads for its inference.
    pub actor_threads: usize,
    /// Largest message part on the wire [bytes].
    pub max_part_bytes: usize,
}

impl Default for ClusterConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Sync,
            max_policy_lag: 1,
            straggler_timeout_s: 60.0,
            actor_timeout_s: 120.0,
            bind: "127.0.0.1:50051".into(),
            metrics_bind: None,
            run_dir: PathBuf::from("runs/default"),
            local_actors: 2,
            envs_per_actor: 32,
            actor_threads: 1,
            max_part_bytes: 1 << 20,
        }
    }
}

/// Omitted sections and keys take the code defaults (the same numbers the embedded file states).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    pub sim: SimConfig,
    pub train: TrainConfig,
    pub cluster: ClusterConfig,
}

impl RunConfig {
    /// The embedded default run (`configs/default.toml`).
    pub fn embedded() -> Self {
        Self::from_toml(DEFAULT_CONFIG).expect("the embedded default config parses")
    }

    pub fn from_toml(text: &str) -> Result<Self, String> {
        let c: RunConfig = toml::from_str(text).map_err(|e| format!("run config: {e}"))?;
        c.validate()?;
        Ok(c)
    }

    /// Reads a run config file. A top-level `extends = "base.toml"` (relative to the file) takes
    /// every key of that file and overrides what this one states, table by table, so a variant
    /// (an ablation, say) says only what it changes. Chains are followed; a cycle is an error.
    pub fn from_file(path: &Path) -> Result<Self, String> {
        let table = read_extended(path, &mut Vec::new())?;
        let c: RunConfig = table
            .try_into()
            .map_err(|e| format!("{}: run config: {e}", path.display()))?;
        c.validate()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(c)
    }

    pub fn validate(&self) -> Result<(), String> {
        self.sim.task.validate()?;
        self.sim.terrain.validate().map_err(|e| e.to_string())?;
        self.train.validate().map_err(|e| e.to_string())?;
        let c = &self.cluster;
        for (name, s) in [
            ("straggler_timeout_s", c.straggler_timeout_s),
            ("actor_timeout_s", c.actor_timeout_s),
        ] {
            // A duration the learner can wait for: > 0 and representable (1e20 s is not).
            if !(s > 0.0 && std::time::Duration::try_from_secs_f64(s).is_ok()) {
                return Err(format!(
                    "cluster.{name} must be a finite number of seconds > 0, got {s}"
                ));
            }
        }
        if c.envs_per_actor == 0 || c.local_actors == 0 {
            return Err("cluster.envs_per_actor and cluster.local_actors must be >= 1".into());
        }
        let max_envs = wbc_net::validate::Limits::default().max_envs as usize;
        if c.envs_per_actor > max_envs {
            return Err(format!(
                "cluster.envs_per_actor must be at most {max_envs}, got {}",
                c.envs_per_actor
            ));
        }
        Ok(())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a run config always serialises")
    }

    /// Short hash of the whole config (what a checkpoint and an exported policy record).
    pub fn hash(&self) -> String {
        let d = Sha256::digest(self.to_toml().as_bytes());
        d[..8].iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// The TOML table of `path` with its `extends` chain merged under it; `seen` holds the files
/// already on the chain (cycle detection).
fn read_extended(path: &Path, seen: &mut Vec<PathBuf>) -> Result<toml::Table, String> {
    let canonical = path
        .canonicalize()
        .map_err(|e| format!("reading {}: {e}", path.display()))?;
    if seen.contains(&canonical) {
        return Err(format!(
            "{}: `extends` chain loops back to this file",
            path.display()
        ));
    }
    seen.push(canonical);
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| format!("{}: run config: {e}", path.display()))?;
    let Some(base) = table.remove("extends") else {
        return Ok(table);
    };
    let base = base
        .as_str()
        .ok_or_else(|| format!("{}: `extends` must be a file path string", path.display()))?;
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let mut merged = read_extended(&base_path, seen)?;
    merge_into(&mut merged, table);
    Ok(merged)
}

/// Overrides `base` with `over`: tables merge key by key, anything else (arrays included) is
/// replaced whole.
fn merge_into(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_into(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh scratch directory per test.
    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("wbc-config-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn extends_overrides_key_by_key() {
        let dir = scratch("override");
        write(
            &dir,
            "base.toml",
            "[train]\nseed = 7\n[sim.task.rewards]\ntracking = { weight = 13.0, sigma = 0.2 }\n\
             termination = { weight = -50.0 }\n",
        );
        std::fs::create_dir(dir.join("sub")).unwrap();
        let child = write(
            &dir.join("sub"),
            "child.toml",
            "extends = \"../base.toml\"\n[sim.task.rewards]\ntracking = { weight = 2.0, sigma = 0.15 }\n",
        );
        let c = RunConfig::from_file(&child).unwrap();
        assert_eq!(c.train.seed, 7);
        assert_eq!(c.sim.task.rewards.tracking.weight, 2.0);
        assert_eq!(c.sim.task.rewards.tracking.sigma, 0.15);
        assert_eq!(c.sim.task.rewards.termination.weight, -50.0);
        // Without `extends` the file is read as it is.
        let base = RunConfig::from_file(&dir.join("base.toml")).unwrap();
        assert_eq!(base.sim.task.rewards.tracking.weight, 13.0);
    }

    #[test]
    fn cluster_bounds_are_checked_before_anything_waits_on_them() {
        let refused = |edit: fn(&mut ClusterConfig), says: &str| {
            let mut c = RunConfig::embedded();
            edit(&mut c.cluster);
            let e = c.validate().unwrap_err();
            assert!(e.contains(says), "{e}");
        };
        refused(|c| c.actor_timeout_s = -1.0, "cluster.actor_timeout_s");
        refused(|c| c.actor_timeout_s = f64::NAN, "cluster.actor_timeout_s");
        // Finite but past what a Duration holds: would panic where the learner waits.
        refused(
            |c| c.straggler_timeout_s = 1e20,
            "cluster.straggler_timeout_s",
        );
        refused(|c| c.local_actors = 0, "local_actors must be >= 1");
        refused(|c| c.envs_per_actor = 70_000, "at most 65536");
        let mut c = RunConfig::embedded();
        c.cluster.envs_per_actor = 65_536;
        c.validate().unwrap();
    }

    #[test]
    fn extends_errors_name_the_problem() {
        let dir = scratch("errors");
        let a = write(&dir, "a.toml", "extends = \"b.toml\"\n");
        write(&dir, "b.toml", "extends = \"a.toml\"\n");
        let e = RunConfig::from_file(&a).unwrap_err();
        assert!(e.contains("loops back"), "{e}");
        let m = write(&dir, "m.toml", "extends = \"missing.toml\"\n");
        let e = RunConfig::from_file(&m).unwrap_err();
        assert!(e.contains("missing.toml"), "{e}");
        let n = write(&dir, "n.toml", "extends = 3\n");
        assert!(RunConfig::from_file(&n).unwrap_err().contains("file path"));
        let u = write(&dir, "u.toml", "extends = \"c.toml\"\n[train]\nsead = 1\n");
        write(&dir, "c.toml", "");
        let e = RunConfig::from_file(&u).unwrap_err();
        assert!(e.contains("u.toml") && e.contains("sead"), "{e}");
        let r = write(
            &dir,
            "r.toml",
            "[sim.task.action_mode]\nmode = \"target_velocity\"\nmax_rate = 1.8\n\
             group_max_rate = { arm = 0.0 }\n",
        );
        let e = RunConfig::from_file(&r).unwrap_err();
        assert!(e.contains("group_max_rate.arm"), "{e}");
    }

    /// Every shipped config loads, and each ablation (and fine-tune) differs from the training
    /// config in what it says it changes and in nothing else.
    #[test]
    fn shipped_configs_load_and_ablations_change_one_thing() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        let train = RunConfig::from_file(&root.join("train.toml")).unwrap();
        for name in ["default.toml", "smoke.toml"] {
            RunConfig::from_file(&root.join(name)).unwrap();
        }
        let ablation = |name: &str| {
            RunConfig::from_file(&root.join("ablations").join(name))
                .unwrap_or_else(|e| panic!("{e}"))
        };
        use sim_core::task::config::{ActionMode, CommandMode, TrackingKernel};
        use sim_core::task::ObsGroup;
        let mut expect = train.clone();
        expect.sim.task.rewards.tracking_kernel = TrackingKernel::PositionOrientation;
        expect.sim.task.rewards.tracking.sigma = 0.15;
        assert_eq!(ablation("position_orientation.toml"), expect);
        let mut expect = train.clone();
        expect.sim.task.commands.mode = CommandMode::PositionOnly;
        assert_eq!(ablation("position_only.toml"), expect);
        let mut expect = train.clone();
        expect.sim.task.curriculum.enabled = false;
        expect.sim.task.curriculum.max_init_level = expect.sim.terrain.num_rows - 1;
        assert_eq!(ablation("no_curriculum.toml"), expect);
        assert_eq!(
            std::fs::read_dir(root.join("ablations")).unwrap().count(),
            3,
            "a new ablation config needs its line here"
        );
        // The fine-tunes follow the same rule.
        let mut expect = train.clone();
        expect.sim.task.rewards.tracking.sigma = 0.1;
        expect.sim.task.rewards.tracking.weight = 20.0;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/sharp_tracking.toml")).unwrap(),
            expect
        );
        let mut expect = train.clone();
        expect.train.model.noise_std_override = Some(crate::config::NoiseStd::All(0.1));
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/low_noise.toml")).unwrap(),
            expect
        );
        let mut expect = train.clone();
        expect.sim.task.observations.near_keypoint_error = Some(0.02);
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/near_error.toml")).unwrap(),
            expect
        );
        let mut expect = train.clone();
        expect.train.ppo.imitation_coef = 0.5;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/imitation_anchor.toml")).unwrap(),
            expect
        );
        expect.train.ppo.imitation_joints = Some("arm".into());
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/imitation_arm.toml")).unwrap(),
            expect
        );
        expect.sim.task.rewards.base_motion.weight = -50.0;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/imitation_arm_still.toml")).unwrap(),
            expect
        );
        // The shipped policy was trained with this one (its run directory and length aside).
        let shipped =
            RunConfig::from_file(&root.join("../assets/policies/default/checkpoint/config.toml"))
                .unwrap();
        let (s, e) = (&shipped.train, &expect.train);
        assert_eq!(
            (&shipped.sim, &s.model, &s.ppo),
            (&expect.sim, &e.model, &e.ppo)
        );
        // Session 34: the shipped run continued by PPO alone under implicit drive damping (the
        // default since then, so the file's `implicit_damping = true` changes nothing).
        let mut implicit = expect.clone();
        assert!(implicit.sim.physics.implicit_damping);
        implicit.train.ppo.imitation_coef = 0.0;
        implicit.train.ppo.lr_min = 1e-8;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/implicit_damping.toml")).unwrap(),
            implicit
        );
        // Session 31: the whole-body plan in the policy's observation, from the shipped run.
        let mut plan = expect.clone();
        let task = &mut plan.sim.task;
        (task.observations.trunk_plan, task.observations.arm_plan) = (true, true);
        task.rewards.tracking.sigma = 0.05;
        task.rewards.initial_leg_joints.weight = 0.0;
        task.rewards.base_motion.weight = 0.0;
        (
            task.rewards.trunk_plan.weight,
            task.rewards.trunk_plan.sigma,
        ) = (4.0, 0.2);
        plan.train.model.noise_std_override = Some(crate::config::NoiseStd::PerAction(
            [vec![0.3; 12], vec![0.1; 6]].concat(),
        ));
        plan.train.ppo.lr_min = 1e-8;
        plan.train.ppo.imitation_coef = 0.0;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/plan_obs.toml")).unwrap(),
            plan
        );
        // Session 32: the legs trained against the arm expert's arm, its samples' noise wide.
        let mut legs = plan.clone();
        legs.train.arm_driver = crate::config::ArmDriverKind::ArmRate;
        legs.train.model.noise_std_override = Some(crate::config::NoiseStd::PerAction(
            [vec![0.3; 12], vec![1.0; 6]].concat(),
        ));
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/legs_arm_rate.toml")).unwrap(),
            legs
        );
        plan.train.ppo.actor_adapter_groups = vec![ObsGroup::TrunkPlan, ObsGroup::ArmPlan];
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/plan_obs_adapter.toml")).unwrap(),
            plan
        );
        plan.train.ppo.desired_kl = 0.03;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/plan_obs_adapter_kl.toml")).unwrap(),
            plan
        );
        let mut expect = train.clone();
        let ActionMode::TargetVelocity { max_rate, .. } = train.sim.task.action_mode else {
            panic!("train.toml uses target-velocity actions");
        };
        expect.sim.task.action_mode = ActionMode::target_velocity(3.0);
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/fast_targets.toml")).unwrap(),
            expect
        );
        expect.sim.task.action_mode = ActionMode::TargetVelocity {
            max_rate,
            group_max_rate: [("arm".to_string(), 3.0)].into(),
        };
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/fast_arm.toml")).unwrap(),
            expect
        );
        expect.train.model.noise_std_override = Some(crate::config::NoiseStd::All(0.1));
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/fast_arm_low_noise.toml")).unwrap(),
            expect
        );
        expect.sim.task.rewards.termination.weight = -200.0;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/fast_arm_safe.toml")).unwrap(),
            expect
        );
        // The observation variants of fast_arm_safe.toml (session 18).
        type Edit = fn(&mut sim_core::task::config::ObservationConfig);
        let observation_variants: [(&str, Edit); 3] = [
            ("fast_arm_joint_vel.toml", |o| o.joint_velocities = true),
            ("fast_arm_near_error.toml", |o| {
                o.near_keypoint_error = Some(0.02)
            }),
            ("fast_arm_privileged_critic.toml", |o| {
                o.privileged_critic = true
            }),
        ];
        for (file, edit) in observation_variants {
            let mut variant = expect.clone();
            edit(&mut variant.sim.task.observations);
            assert_eq!(
                RunConfig::from_file(&root.join("finetune").join(file)).unwrap(),
                variant,
                "{file}"
            );
        }
        expect.sim.task.rewards.tracking.sigma = 0.1;
        expect.sim.task.rewards.tracking.weight = 20.0;
        assert_eq!(
            RunConfig::from_file(&root.join("finetune/fast_arm_sharp.toml")).unwrap(),
            expect
        );
        assert_eq!(
            std::fs::read_dir(root.join("finetune")).unwrap().count(),
            19,
            "a new fine-tune config needs its line here"
        );
    }
}
