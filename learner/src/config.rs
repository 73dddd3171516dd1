//! Configuration: network shapes ([`ModelConfig`]), the PPO update ([`PpoConfig`]), the local
//! runner loop ([`RunnerConfig`]) and the lot together ([`TrainConfig`]).
//!
//! Defaults are the Isaac Lab `AnymalDRoughPPORunnerCfg` numbers (rsl_rl), which the pose-tracking
//! paper inherits from legged_gym except for the entropy coefficient (0.005 in Isaac Lab, 0.01 in
//! legged_gym). Every struct is `serde(default)`, so a TOML/JSON file only has to name what it
//! changes, and `deny_unknown_fields`, so a typo is an error instead of a silently ignored key.
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// Hidden-layer nonlinearity. The names match rsl_rl's `resolve_nn_activation`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    #[default]
    Elu,
    Selu,
    Relu,
    /// Leaky ReLU with PyTorch's default negative slope 0.01.
    #[serde(alias = "lrelu")]
    LeakyRelu,
    Tanh,
    Sigmoid,
}

impl Activation {
    /// Name as written into manifests and logs.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Elu => "elu",
            Activation::Selu => "selu",
            Activation::Relu => "relu",
            Activation::LeakyRelu => "leaky_relu",
            Activation::Tanh => "tanh",
            Activation::Sigmoid => "sigmoid",
        }
    }

    pub(crate) fn apply(self, x: &tch::Tensor) -> tch::Tensor {
        match self {
            Activation::Elu => x.elu(),
            Activation::Selu => x.selu(),
            Activation::Relu => x.relu(),
            Activation::LeakyRelu => x.leaky_relu(),
            Activation::Tanh => x.tanh(),
            Activation::Sigmoid => x.sigmoid(),
        }
    }
}

/// Actor-critic network shapes.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    pub actor_hidden_dims: Vec<usize>,
    pub critic_hidden_dims: Vec<usize>,
    pub activation: Activation,
    /// Initial standard deviation of the Gaussian policy (stored as a learnable log-std).
    pub init_noise_std: f64,
    /// Empirical mean/std normalisation of the actor's observations (off in Isaac Lab ANYmal-D).
    pub actor_obs_normalization: bool,
    /// Same for the critic's observations.
    pub critic_obs_normalization: bool,
    /// Sets the action noise std to this value (a number: every action dimension; a list:
    /// one per action dimension, e.g. more on the legs than on the arm) when training starts
    /// or resumes (not saved as config state; the std stays learnable). For resuming a run
    /// whose noise stalled: under Adam a log-std moves at most about one learning rate per
    /// step, so at the small rates the adaptive rule settles on for a large policy it barely
    /// moves (docs/RESULTS.md, training runs 2 and 3).
    pub noise_std_override: Option<NoiseStd>,
}

/// An action noise std: one for every action dimension, or one per dimension.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(untagged)]
pub enum NoiseStd {
    All(f64),
    PerAction(Vec<f64>),
}

impl NoiseStd {
    /// The std of each of `action_dim` dimensions; an error names a list of the wrong length.
    pub fn per_action(&self, action_dim: usize) -> Result<Vec<f64>> {
        match self {
            NoiseStd::All(s) => Ok(vec![*s; action_dim]),
            NoiseStd::PerAction(v) if v.len() == action_dim => Ok(v.clone()),
            NoiseStd::PerAction(v) => Err(Error::Config(format!(
                "model.noise_std_override lists {} stds, but the policy has {action_dim} action \
                 dimensions",
                v.len()
            ))),
        }
    }

    fn values(&self) -> &[f64] {
        match self {
            NoiseStd::All(s) => std::slice::from_ref(s),
            NoiseStd::PerAction(v) => v,
        }
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            actor_hidden_dims: vec![512, 256, 128],
            critic_hidden_dims: vec![512, 256, 128],
            activation: Activation::Elu,
            init_noise_std: 1.0,
            actor_obs_normalization: false,
            critic_obs_normalization: false,
            noise_std_override: None,
        }
    }
}

impl ModelConfig {
    pub fn validate(&self) -> Result<()> {
        for (name, dims) in [
            ("actor_hidden_dims", &self.actor_hidden_dims),
            ("critic_hidden_dims", &self.critic_hidden_dims),
        ] {
            if dims.is_empty() {
                return Err(Error::Config(format!(
                    "model.{name} must list at least one hidden layer"
                )));
            }
            if let Some(i) = dims.iter().position(|&d| d == 0) {
                return Err(Error::Config(format!(
                    "model.{name}[{i}] is 0; layer sizes must be positive"
                )));
            }
        }
        if let Some(n) = &self.noise_std_override {
            if n.values().is_empty() {
                return Err(Error::Config(
                    "model.noise_std_override is an empty list".into(),
                ));
            }
            if let Some(s) = n.values().iter().find(|s| !(s.is_finite() && **s > 0.0)) {
                return Err(Error::Config(format!(
                    "model.noise_std_override must be positive numbers, got {s}"
                )));
            }
        }
        if !(self.init_noise_std.is_finite() && self.init_noise_std > 0.0) {
            return Err(Error::Config(format!(
                "model.init_noise_std must be a positive number, got {}",
                self.init_noise_std
            )));
        }
        Ok(())
    }
}

/// Learning-rate schedule.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// rsl_rl's KL-adaptive rule (see [`crate::ppo::adaptive_learning_rate`]).
    #[default]
    Adaptive,
    /// Constant learning rate.
    Fixed,
}

/// PPO hyperparameters.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Transitions collected per environment per iteration.
    pub num_steps_per_env: usize,
    pub num_learning_epochs: usize,
    pub num_mini_batches: usize,
    /// PPO ratio clip ε, also used for the clipped value loss.
    pub clip_param: f64,
    pub value_loss_coef: f64,
    pub use_clipped_value_loss: bool,
    pub entropy_coef: f64,
    /// Initial learning rate (the adaptive schedule changes it; the current value is checkpointed).
    pub learning_rate: f64,
    /// A fixed learning rate for the critic alone; unset, the critic steps with the actor's
    /// (adaptive) rate as in rsl_rl. The adaptive rule sizes steps by the *policy's* KL, and
    /// when that holds the rate near 1e-5 the value function cannot follow its targets.
    pub critic_learning_rate: Option<f64>,
    /// Updates (counted from the policy's first, `num_updates` 0) in which only the critic
    /// steps: the actor's rate is 0 and the adaptive rule holds still. For a policy warm-started
    /// by imitation (`wbc pretrain`), whose fresh critic would otherwise turn noise into
    /// advantages and erase what was imitated before the values mean anything.
    pub actor_warmup_updates: u64,
    pub schedule: LrSchedule,
    pub desired_kl: f64,
    /// Bounds and factor of the adaptive rule (rsl_rl hard-codes 1e-5, 1e-2, 1.5).
    pub lr_min: f64,
    pub lr_max: f64,
    pub lr_factor: f64,
    pub gamma: f64,
    pub lam: f64,
    pub max_grad_norm: f64,
    /// Clip the actor's and the critic's gradients separately (rsl_rl >= 3, including the
    /// 5.5.1 used for the benchmark) instead of one global norm over both (rsl_rl <= 2).
    pub clip_grad_per_network: bool,
    /// Normalise advantages per mini-batch instead of once over the whole batch (rsl_rl default: off).
    pub normalize_advantage_per_mini_batch: bool,
    /// Draw a new mini-batch permutation every epoch. rsl_rl draws one permutation per update and
    /// reuses it for all epochs; CleanRL reshuffles. Default: rsl_rl.
    pub reshuffle_each_epoch: bool,
    pub adam_beta1: f64,
    pub adam_beta2: f64,
    pub adam_eps: f64,
    /// λ of an imitation term beside the PPO loss, on the expert-labelled near-command states
    /// `wbc pretrain` saved in the run directory ([`crate::anchor`]); 0 (the default): off.
    /// Left out of the serialised config while 0, so configs without it keep their hash.
    #[serde(skip_serializing_if = "is_zero")]
    pub imitation_coef: f64,
    /// Actor updates after the warm-up over which λ falls linearly to 0; 0: λ stays constant.
    #[serde(skip_serializing_if = "is_zero_u64")]
    pub imitation_decay_updates: u64,
    /// The robot joint group (`[groups]` in its robot.toml, e.g. `"arm"`) whose actions the
    /// imitation term fits; the others are left to PPO alone. Unset: every action. Unused
    /// while `imitation_coef` is 0, so a config that `extends` one with the term on turns it
    /// off by the coefficient alone (a TOML merge cannot remove the key).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub imitation_joints: Option<String>,
    /// Train only the actor's first-layer weights that read these observation groups (e.g.
    /// `["trunk_plan", "arm_plan"]` after `wbc widen` added them), the rest of the actor held
    /// as it is: an adapter. The adaptive rule then spends its KL budget on the new inputs
    /// alone, where on every weight its steps are too small to move them. The critic trains
    /// as usual. Empty (the default, and then absent): the whole actor trains.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actor_adapter_groups: Vec<sim_core::task::ObsGroup>,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_zero_u64(x: &u64) -> bool {
    *x == 0
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            num_steps_per_env: 24,
            num_learning_epochs: 5,
            num_mini_batches: 4,
            clip_param: 0.2,
            value_loss_coef: 1.0,
            use_clipped_value_loss: true,
            entropy_coef: 0.005,
            learning_rate: 1e-3,
            critic_learning_rate: None,
            actor_warmup_updates: 0,
            schedule: LrSchedule::Adaptive,
            desired_kl: 0.01,
            lr_min: 1e-5,
            lr_max: 1e-2,
            lr_factor: 1.5,
            gamma: 0.99,
            lam: 0.95,
            max_grad_norm: 1.0,
            clip_grad_per_network: true,
            normalize_advantage_per_mini_batch: false,
            reshuffle_each_epoch: false,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            imitation_coef: 0.0,
            imitation_decay_updates: 0,
            imitation_joints: None,
            actor_adapter_groups: Vec::new(),
        }
    }
}

fn check(cond: bool, msg: impl FnOnce() -> String) -> Result<()> {
    if cond {
        Ok(())
    } else {
        Err(Error::Config(msg()))
    }
}

impl PpoConfig {
    pub fn validate(&self) -> Result<()> {
        check(self.num_steps_per_env >= 1, || {
            "ppo.num_steps_per_env must be >= 1".into()
        })?;
        check(self.num_learning_epochs >= 1, || {
            "ppo.num_learning_epochs must be >= 1".into()
        })?;
        check(self.num_mini_batches >= 1, || {
            "ppo.num_mini_batches must be >= 1".into()
        })?;
        check(self.clip_param > 0.0 && self.clip_param < 1.0, || {
            format!("ppo.clip_param must be in (0, 1), got {}", self.clip_param)
        })?;
        check(self.value_loss_coef >= 0.0, || {
            format!(
                "ppo.value_loss_coef must be >= 0, got {}",
                self.value_loss_coef
            )
        })?;
        check(self.entropy_coef.is_finite(), || {
            "ppo.entropy_coef must be finite".into()
        })?;
        check((0.0..=1.0).contains(&self.gamma), || {
            format!("ppo.gamma must be in [0, 1], got {}", self.gamma)
        })?;
        check((0.0..=1.0).contains(&self.lam), || {
            format!("ppo.lam must be in [0, 1], got {}", self.lam)
        })?;
        check(self.max_grad_norm > 0.0, || {
            format!("ppo.max_grad_norm must be > 0, got {}", self.max_grad_norm)
        })?;
        check(
            self.learning_rate > 0.0 && self.learning_rate.is_finite(),
            || format!("ppo.learning_rate must be > 0, got {}", self.learning_rate),
        )?;
        if let Some(lr) = self.critic_learning_rate {
            check(lr > 0.0 && lr.is_finite(), || {
                format!("ppo.critic_learning_rate must be > 0, got {lr}")
            })?;
        }
        if self.schedule == LrSchedule::Adaptive {
            check(self.desired_kl > 0.0, || {
                format!(
                    "ppo.desired_kl must be > 0 with the adaptive schedule, got {}",
                    self.desired_kl
                )
            })?;
            check(self.lr_min > 0.0 && self.lr_min <= self.lr_max, || {
                format!(
                    "ppo.lr_min ({}) must be > 0 and <= ppo.lr_max ({})",
                    self.lr_min, self.lr_max
                )
            })?;
            check(self.lr_factor > 1.0, || {
                format!("ppo.lr_factor must be > 1, got {}", self.lr_factor)
            })?;
        }
        check(
            (0.0..1.0).contains(&self.adam_beta1) && (0.0..1.0).contains(&self.adam_beta2),
            || "ppo.adam_beta1 and ppo.adam_beta2 must be in [0, 1)".into(),
        )?;
        check(self.adam_eps > 0.0, || "ppo.adam_eps must be > 0".into())?;
        check(
            self.imitation_coef >= 0.0 && self.imitation_coef.is_finite(),
            || {
                format!(
                    "ppo.imitation_coef must be finite and >= 0, got {}",
                    self.imitation_coef
                )
            },
        )?;
        Ok(())
    }

    /// λ of the imitation term in the update that follows `num_updates` completed ones: 0
    /// during the actor's warm-up (only the critic learns then), then `imitation_coef`,
    /// falling linearly to 0 over `imitation_decay_updates` if that is set.
    pub fn imitation_weight(&self, num_updates: u64) -> f64 {
        if num_updates < self.actor_warmup_updates {
            return 0.0;
        }
        if self.imitation_decay_updates == 0 {
            return self.imitation_coef;
        }
        let done = (num_updates - self.actor_warmup_updates) as f64;
        self.imitation_coef * (1.0 - done / self.imitation_decay_updates as f64).max(0.0)
    }

    /// Samples per mini-batch for a rollout of `num_envs` environments. Like rsl_rl, the
    /// remainder of `batch / num_mini_batches` is dropped from each epoch.
    pub fn mini_batch_size(&self, num_envs: usize) -> usize {
        num_envs * self.num_steps_per_env / self.num_mini_batches
    }
}

/// The local on-policy runner loop.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RunnerConfig {
    pub max_iterations: u64,
    /// Write a checkpoint every this many iterations (and always at the end of `learn`).
    pub save_interval: u64,
    /// Keep this many newest checkpoints; older ones are deleted.
    pub keep_last: usize,
}

impl Default for RunnerConfig {
    fn default() -> Self {
        RunnerConfig {
            max_iterations: 1500,
            save_interval: 50,
            keep_last: 5,
        }
    }
}

/// Everything that defines a training run; serialised into every checkpoint and hashed into the
/// export manifest.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Seeds network initialisation, action noise and mini-batch permutations.
    pub seed: u64,
    /// `"cpu"`, `"cuda"` or `"cuda:N"`.
    pub device: String,
    /// libtorch intra-op threads; 0 leaves libtorch's default (all cores).
    pub num_threads: usize,
    /// Keep freed tensor memory in the heap ([`crate::perf::tune_malloc`]); about 25% faster
    /// updates on CPU.
    pub tune_allocator: bool,
    pub model: ModelConfig,
    pub ppo: PpoConfig,
    pub runner: RunnerConfig,
    /// Who moves the arm while actors collect: the policy (the default, and then absent from
    /// the serialised config), or the resolved-rate arm expert (`"arm-rate"`,
    /// `sim_core::eval::ArmDriver`). With the expert, the policy's arm actions are still
    /// sampled and stored, but not executed, and the learner leaves them out of the update
    /// (`Ppo::set_executed_actions`): PPO trains the legs against an arm that closes the
    /// hand's error itself.
    #[serde(skip_serializing_if = "ArmDriverKind::is_policy")]
    pub arm_driver: ArmDriverKind,
}

/// [`TrainConfig::arm_driver`].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ArmDriverKind {
    #[default]
    Policy,
    ArmRate,
}

impl ArmDriverKind {
    pub fn is_policy(&self) -> bool {
        *self == ArmDriverKind::Policy
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 1,
            device: "cpu".into(),
            num_threads: 0,
            tune_allocator: true,
            model: ModelConfig::default(),
            ppo: PpoConfig::default(),
            runner: RunnerConfig::default(),
            arm_driver: ArmDriverKind::Policy,
        }
    }
}

impl TrainConfig {
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.ppo.validate()?;
        parse_device(&self.device)?;
        check(self.runner.keep_last >= 1, || {
            "runner.keep_last must be >= 1".into()
        })?;
        Ok(())
    }

    /// Parses TOML (the format the CLI will read); unknown keys are errors.
    pub fn from_toml_str(s: &str) -> Result<Self> {
        let cfg: TrainConfig = toml::from_str(s).map_err(|e| Error::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("config serialises")
    }

    pub fn from_json(s: &str) -> Result<Self> {
        Ok(serde_json::from_str(s)?)
    }

    /// SHA-256 (hex) of the canonical JSON of the config. Field order is the struct order, so
    /// the hash is stable across runs; it identifies "the config this policy was trained with".
    pub fn hash(&self) -> String {
        hex(&Sha256::digest(self.to_json().as_bytes()))
    }

    /// Applies the process-global settings: libtorch's thread count and the allocator tuning.
    pub fn apply_process_settings(&self) {
        if self.num_threads > 0 {
            tch::set_num_threads(self.num_threads as i32);
        }
        if self.tune_allocator {
            crate::perf::tune_malloc();
        }
    }

    pub fn tch_device(&self) -> Result<tch::Device> {
        parse_device(&self.device)
    }
}

/// `"cpu"` | `"cuda"` | `"cuda:N"`. CUDA is refused with a clear error when libtorch sees no GPU.
pub fn parse_device(s: &str) -> Result<tch::Device> {
    let s = s.trim().to_ascii_lowercase();
    if s == "cpu" {
        return Ok(tch::Device::Cpu);
    }
    let index = if s == "cuda" {
        0
    } else if let Some(i) = s.strip_prefix("cuda:") {
        i.parse::<usize>()
            .map_err(|_| Error::Config(format!("bad device {s:?}; use cpu, cuda or cuda:N")))?
    } else {
        return Err(Error::Config(format!(
            "bad device {s:?}; use cpu, cuda or cuda:N"
        )));
    };
    if !tch::Cuda::is_available() {
        return Err(Error::Config(format!(
            "device {s:?} requested but libtorch sees no CUDA device"
        )));
    }
    let n = tch::Cuda::device_count() as usize;
    if index >= n {
        return Err(Error::Config(format!(
            "device {s:?} requested but only {n} CUDA device(s) are visible"
        )));
    }
    Ok(tch::Device::Cuda(index))
}

pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_isaac_lab_anymal_d_numbers() {
        let c = TrainConfig::default();
        c.validate().unwrap();
        assert_eq!(c.model.actor_hidden_dims, vec![512, 256, 128]);
        assert_eq!(c.ppo.entropy_coef, 0.005);
        assert_eq!(c.ppo.num_steps_per_env, 24);
        assert_eq!((c.ppo.num_learning_epochs, c.ppo.num_mini_batches), (5, 4));
        assert_eq!(c.ppo.mini_batch_size(4096), 4096 * 24 / 4);
    }

    #[test]
    fn toml_overrides_and_rejects_typos() {
        let c = TrainConfig::from_toml_str("seed = 7\n[ppo]\nentropy_coef = 0.01\n").unwrap();
        assert_eq!(c.seed, 7);
        assert_eq!(c.ppo.entropy_coef, 0.01);
        assert_eq!(c.ppo.clip_param, 0.2);
        let e = TrainConfig::from_toml_str("[ppo]\nentropy_cof = 0.01\n").unwrap_err();
        assert!(e.to_string().contains("entropy_cof"), "{e}");
    }

    #[test]
    fn validation_messages_name_the_field() {
        let mut c = TrainConfig::default();
        c.ppo.gamma = 1.5;
        assert!(c.validate().unwrap_err().to_string().contains("ppo.gamma"));
        let mut c = TrainConfig::default();
        c.model.actor_hidden_dims = vec![64, 0];
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("actor_hidden_dims[1]"));
        let c = TrainConfig {
            device: "tpu".into(),
            ..Default::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("bad device"));
    }

    #[test]
    fn cuda_is_refused_clearly_without_a_gpu() {
        if tch::Cuda::is_available() {
            assert!(parse_device("cuda").is_ok());
        } else {
            let e = parse_device("cuda").unwrap_err().to_string();
            assert!(e.contains("no CUDA device"), "{e}");
        }
        assert!(parse_device("cuda:x").is_err());
        assert_eq!(parse_device(" CPU ").unwrap(), tch::Device::Cpu);
    }

    #[test]
    fn hash_is_stable_and_sensitive() {
        let a = TrainConfig::default();
        let mut b = a.clone();
        assert_eq!(a.hash(), b.hash());
        b.ppo.lam = 0.9;
        assert_ne!(a.hash(), b.hash());
        assert_eq!(TrainConfig::from_json(&a.to_json()).unwrap(), a);
    }

    /// `arm_driver` stays out of a config that leaves the arm to the policy (hashes do not
    /// move), and reads and round-trips by its kebab-case name.
    #[test]
    fn arm_driver_serialises_only_when_the_expert_drives() {
        let a = TrainConfig::default();
        assert!(!a.to_json().contains("arm_driver"));
        let b =
            TrainConfig::from_json(&a.to_json().replacen('{', r#"{"arm_driver":"arm-rate","#, 1))
                .unwrap();
        assert_eq!(b.arm_driver, ArmDriverKind::ArmRate);
        assert_ne!(a.hash(), b.hash());
        assert_eq!(TrainConfig::from_json(&b.to_json()).unwrap(), b);
        assert!(
            TrainConfig::from_json(&a.to_json().replacen('{', r#"{"arm_driver":"legs","#, 1))
                .is_err()
        );
    }

    /// λ is 0 in the warm-up, then the coefficient, falling linearly to 0 over the decay; the
    /// term's fields stay out of configs that do not use it (their hashes do not move).
    #[test]
    fn imitation_weight_schedule_and_serialisation() {
        let mut p = PpoConfig {
            imitation_coef: 0.8,
            actor_warmup_updates: 10,
            ..PpoConfig::default()
        };
        let w = |p: &PpoConfig, u| p.imitation_weight(u);
        assert_eq!(
            (w(&p, 0), w(&p, 9), w(&p, 10), w(&p, 500)),
            (0.0, 0.0, 0.8, 0.8)
        );
        p.imitation_decay_updates = 100;
        assert_eq!(w(&p, 10), 0.8);
        assert!((w(&p, 60) - 0.4).abs() < 1e-12);
        assert_eq!((w(&p, 110), w(&p, 200)), (0.0, 0.0));
        let off = TrainConfig::default().to_json();
        assert!(!off.contains("imitation"), "{off}");
        let mut on = TrainConfig::default();
        on.ppo.imitation_coef = 0.5;
        assert!(on.to_json().contains("imitation_coef"));
        assert_eq!(TrainConfig::from_json(&on.to_json()).unwrap(), on);
        on.ppo.imitation_joints = Some("arm".into());
        assert!(on.to_json().contains("imitation_joints"));
        assert_eq!(TrainConfig::from_json(&on.to_json()).unwrap(), on);
        on.ppo.imitation_coef = -1.0;
        assert!(format!("{}", on.validate().unwrap_err()).contains("ppo.imitation_coef"));
        // Off by the coefficient alone, whatever the (inherited) joint group says.
        on.ppo.imitation_coef = 0.0;
        on.validate().unwrap();
        assert_eq!(on.ppo.imitation_weight(100), 0.0);
    }
}
