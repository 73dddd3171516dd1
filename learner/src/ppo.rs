//! The PPO update (Schulman et al. 2017), with rsl_rl's choices: clipped value loss, an entropy
//! bonus, global advantage normalisation, KL-adaptive learning rate, gradient-norm clipping.
//!
//! [`Ppo::update`] reads top to bottom like the algorithm:
//! 1. evaluate the critic on the rollout → V(s_t), V(s_T), V(s_final) for time-outs;
//! 2. GAE → advantages and returns; normalise advantages;
//! 3. for each epoch, for each mini-batch (a slice of one random permutation of the flat batch):
//!    new log π(a|s), V(s), entropy; KL(behaviour ‖ new) → adapt the learning rate; clipped
//!    surrogate + c_v · clipped value loss − c_e · entropy; backward; clip; Adam step;
//! 4. merge the rollout into the observation normalisers (after the update, as rsl_rl does).
//!
//! With `ppo.imitation_coef` > 0 each mini-batch's loss also carries λ · L_im on as many rows
//! drawn from the expert's near-command states ([`crate::anchor`]).
use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use crate::anchor::ImitationAnchor;
use crate::checkpoint::{Checkpoint, CheckpointMeta, CHECKPOINT_FORMAT_VERSION};
use crate::config::{LrSchedule, PpoConfig, TrainConfig};
use crate::error::{Error, Result};
use crate::model::{
    gaussian_entropy_dims, gaussian_kl_dims, gaussian_log_prob_dims, sum_actions, ActorCritic,
    ModelDims,
};
use crate::optim::{clip_grad_norm, Adam};
use crate::rng::{self, RngState};
use crate::storage::{compute_gae, Rollout};

/// PPO's clipped surrogate objective as a loss (to minimise):
/// mean_i max(−A_i·ρ_i, −A_i·clip(ρ_i, 1−ε, 1+ε)), ρ_i = exp(log π_new − log π_behaviour).
pub fn clipped_surrogate_loss(
    log_prob: &Tensor,
    old_log_prob: &Tensor,
    advantages: &Tensor,
    clip: f64,
) -> Tensor {
    let ratio = (log_prob - old_log_prob).exp();
    let surrogate = -advantages * &ratio;
    let surrogate_clipped = -advantages * ratio.clamp(1.0 - clip, 1.0 + clip);
    surrogate.maximum(&surrogate_clipped).mean(Kind::Float)
}

/// Value loss. Clipped (PPO2 / rsl_rl): the new value may move at most ε from the value it had
/// before the update, and the worse of the two squared errors is taken:
/// mean max((V − R)², (V_old + clip(V − V_old, −ε, ε) − R)²). Unclipped: mean (V − R)².
pub fn value_loss(
    values: &Tensor,
    old_values: &Tensor,
    returns: &Tensor,
    clip: f64,
    clipped: bool,
) -> Tensor {
    if clipped {
        let value_clipped = old_values + (values - old_values).clamp(-clip, clip);
        let losses = (values - returns).square();
        let losses_clipped = (value_clipped - returns).square();
        losses.maximum(&losses_clipped).mean(Kind::Float)
    } else {
        (values - returns).square().mean(Kind::Float)
    }
}

/// rsl_rl's adaptive learning rate: shrink by `factor` when the policy moved too far
/// (KL > 2·target), grow when it barely moved (0 < KL < target/2), within [lr_min, lr_max].
pub fn adaptive_learning_rate(lr: f64, kl: f64, cfg: &PpoConfig) -> f64 {
    if kl > cfg.desired_kl * 2.0 {
        (lr / cfg.lr_factor).max(cfg.lr_min)
    } else if kl < cfg.desired_kl / 2.0 && kl > 0.0 {
        (lr * cfg.lr_factor).min(cfg.lr_max)
    } else {
        lr
    }
}

/// Wall-clock split of an update (CPU ops are synchronous, so these are real; on CUDA they
/// only measure launch time unless the device is synchronised).
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct UpdateTimings {
    /// Critic pass over the rollout, GAE, flattening, advantage normalisation.
    pub prepare_s: f64,
    /// Gathering mini-batches with the permutation index.
    pub gather_s: f64,
    /// Forward passes and losses (incl. the KL for the schedule).
    pub forward_s: f64,
    pub backward_s: f64,
    /// Gradient clipping and the Adam step.
    pub optimizer_s: f64,
    /// Normaliser update and statistics.
    pub finish_s: f64,
    pub total_s: f64,
}

/// Mean losses and diagnostics of one update.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub surrogate_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    /// Mean KL(policy at the start of this update ‖ current) over mini-batches: what the
    /// adaptive learning rate reads.
    pub kl: f64,
    /// KL(behaviour ‖ policy at the start of this update) over the whole batch, before any
    /// step: ≈ 0 for on-policy data, the policy lag's size for asynchronous data.
    pub behaviour_kl: f64,
    /// Fraction of samples whose ratio was clipped.
    pub clip_fraction: f64,
    /// Mean pre-clipping gradient norms.
    pub actor_grad_norm: f64,
    pub critic_grad_norm: f64,
    /// Learning rate after the update.
    pub learning_rate: f64,
    /// Mean and largest learning rate of the mini-batch steps taken in this update. The
    /// adaptive rule changes the rate before every step, so within one update it climbs from
    /// where the last one ended while the KL is small and falls once it is large: the rate after
    /// the update (above) is the low end of that ramp, not the size of the steps taken.
    pub step_learning_rate_mean: f64,
    pub step_learning_rate_max: f64,
    pub mean_action_std: f64,
    /// Mean imitation loss L_im over mini-batches (before λ); 0 when the term is off.
    #[serde(default)]
    pub imitation_loss: f64,
    /// λ of this update (0 when off or during the actor's warm-up).
    #[serde(default)]
    pub imitation_coef: f64,
    pub num_mini_batches: usize,
    pub timings: UpdateTimings,
}

/// The learner: model, optimizer, schedule state, RNG for mini-batch permutations.
#[derive(Debug)]
pub struct Ppo {
    pub cfg: PpoConfig,
    pub model: ActorCritic,
    pub optimizer: Adam,
    /// Current learning rate (changed by the adaptive schedule; checkpointed).
    pub learning_rate: f64,
    /// Number of completed updates (= policy version).
    pub num_updates: u64,
    rng: ChaCha8Rng,
    actor_params: Vec<(String, Tensor)>,
    critic_params: Vec<(String, Tensor)>,
    /// Rows of the imitation term (`ppo.imitation_coef`).
    anchor: Option<ImitationAnchor>,
    /// `ppo.actor_adapter_groups`: the index in `actor_params` of the actor's first-layer
    /// weight and the 0/1 mask of its trainable input columns ([`Ppo::set_actor_adapter`]).
    adapter: Option<(usize, Tensor)>,
    /// `[A]` 0/1 mask of the action dimensions the environment executes, when some are not
    /// ([`Ppo::set_executed_actions`]); `None`: all are.
    executed: Option<Tensor>,
}

/// The actor's first layer, the one whose input columns an adapter trains.
const ACTOR_INPUT_WEIGHT: &str = "actor.0.weight";

impl Ppo {
    /// Builds model and optimizer on `config.device` with `config.seed`.
    pub fn new(config: &TrainConfig, dims: ModelDims) -> Result<Self> {
        config.validate()?;
        let device = config.tch_device()?;
        let model = ActorCritic::new(&config.model, dims, device, config.seed)?;
        let actor_params = model.actor_parameters();
        let critic_params = model.critic_parameters();
        let all: Vec<(String, Tensor)> = actor_params
            .iter()
            .chain(critic_params.iter())
            .map(|(n, t)| (n.clone(), t.shallow_clone()))
            .collect();
        let cfg = config.ppo.clone();
        let optimizer = Adam::new(all, cfg.adam_beta1, cfg.adam_beta2, cfg.adam_eps);
        Ok(Ppo {
            learning_rate: cfg.learning_rate,
            cfg,
            model,
            optimizer,
            num_updates: 0,
            rng: rng::stream(config.seed, rng::Stream::Minibatch),
            actor_params,
            critic_params,
            anchor: None,
            adapter: None,
            executed: None,
        })
    }

    /// Trains only the actor's first-layer weights of the input `columns` from now on
    /// (`ppo.actor_adapter_groups`, resolved against the run's observation layout by the
    /// caller); every other actor parameter keeps its value. That layer's Adam moments are
    /// cleared, so the frozen columns carry no momentum into their first steps.
    pub fn set_actor_adapter(&mut self, columns: &[usize]) -> Result<()> {
        let obs_dim = self.model.dims.obs_dim;
        if columns.is_empty() || columns.iter().any(|&c| c >= obs_dim) {
            return Err(Error::Config(format!(
                "ppo.actor_adapter_groups: columns {columns:?} are empty or outside the \
                 policy's {obs_dim} inputs"
            )));
        }
        let Some(at) = self
            .actor_params
            .iter()
            .position(|(n, _)| n == ACTOR_INPUT_WEIGHT)
        else {
            return Err(Error::Config(format!(
                "ppo.actor_adapter_groups: the actor has no {ACTOR_INPUT_WEIGHT}"
            )));
        };
        let weight = &self.actor_params[at].1;
        let mut mask = vec![0f32; obs_dim];
        columns.iter().for_each(|&c| mask[c] = 1.0);
        let mask = Tensor::from_slice(&mask)
            .to_device(weight.device())
            .view([1, obs_dim as i64]);
        self.optimizer.reset_moments_of(weight);
        self.adapter = Some((at, mask));
        Ok(())
    }

    /// Counts only the action dimensions `executed` in the policy's likelihood, entropy and KL
    /// from now on: the others were sampled and stored but something else moved those joints
    /// (`train.arm_driver = "arm-rate"`), so their advantage says nothing about them and
    /// their share of the ratio would only add noise to its clipping and to the adaptive
    /// learning rate. They get no gradient, so their mean and noise stay where they are.
    pub fn set_executed_actions(&mut self, executed: &[usize]) -> Result<()> {
        let a = self.model.dims.action_dim;
        if executed.is_empty() || executed.iter().any(|&j| j >= a) {
            return Err(Error::Config(format!(
                "executed actions {executed:?} are empty or outside the policy's {a} actions"
            )));
        }
        let mut mask = vec![0f32; a];
        executed.iter().for_each(|&j| mask[j] = 1.0);
        self.executed = Some(Tensor::from_slice(&mask).to_device(self.model.device()));
        Ok(())
    }

    /// The sum over the executed action dimensions of a per-dimension term.
    fn over_executed(&self, per_dim: Tensor) -> Tensor {
        match &self.executed {
            Some(mask) => sum_actions(per_dim * mask),
            None => sum_actions(per_dim),
        }
    }

    /// Gives the imitation term its rows (on the model's device); it must fit the policy.
    pub fn set_imitation_anchor(&mut self, anchor: ImitationAnchor) -> Result<()> {
        let d = self.model.dims;
        if (anchor.obs_dim(), anchor.action_dim()) != (d.obs_dim, d.action_dim) {
            return Err(Error::Data(format!(
                "imitation anchor rows are {}→{}, the policy {}→{}",
                anchor.obs_dim(),
                anchor.action_dim(),
                d.obs_dim,
                d.action_dim
            )));
        }
        self.anchor = Some(anchor);
        Ok(())
    }

    /// Applies `model.noise_std_override` if set: each action dimension's std becomes its
    /// value and the log-std's Adam moments are cleared. Called when training starts or resumes.
    pub fn apply_noise_std_override(&mut self) -> Result<()> {
        let Some(noise) = &self.model.config.noise_std_override else {
            return Ok(());
        };
        let std = noise.per_action(self.model.policy.action_dim())?;
        let log_std: Vec<f32> = std.iter().map(|s| s.ln() as f32).collect();
        tch::no_grad(|| {
            let v = Tensor::from_slice(&log_std)
                .to_device(self.model.policy.log_std.device())
                .view(self.model.policy.log_std.size().as_slice());
            self.model.policy.log_std.copy_(&v);
        });
        if !self.optimizer.reset_moments_of(&self.model.policy.log_std) {
            return Err(Error::Config(
                "the policy's log-std is not an optimized parameter".into(),
            ));
        }
        tracing::info!(?std, "action noise std set by model.noise_std_override");
        Ok(())
    }

    pub fn rng_state(&self) -> RngState {
        RngState::capture(&self.rng)
    }

    pub fn set_rng_state(&mut self, s: &RngState) -> Result<()> {
        self.rng = s
            .restore()
            .ok_or_else(|| Error::Data("bad minibatch RNG state".into()))?;
        Ok(())
    }

    /// The learner's part of a checkpoint: model and normalisers, Adam moments and step, learning
    /// rate, update count, the mini-batch RNG, and `config`. The caller adds its own RNG streams,
    /// `env_state`, `total_env_steps` and `runner_state` before saving.
    pub fn checkpoint(&self, config: &TrainConfig, iteration: u64) -> Result<Checkpoint> {
        let mut rng = BTreeMap::new();
        rng.insert("minibatch".to_string(), self.rng_state());
        Ok(Checkpoint {
            meta: CheckpointMeta {
                format_version: CHECKPOINT_FORMAT_VERSION,
                iteration,
                num_updates: self.num_updates,
                learning_rate_bits: self.learning_rate.to_bits(),
                adam_step: self.optimizer.step,
                total_env_steps: 0,
                model_dims: self.model.dims,
                config: config.clone(),
                rng,
                runner_state: serde_json::Value::Null,
            },
            model: self.model.named_state(),
            adam: self
                .optimizer
                .moments()
                .map(|(n, m, v)| (n.to_string(), m.shallow_clone(), v.shallow_clone()))
                .collect(),
            env_state: Vec::new(),
        })
    }

    /// Restores what [`Ppo::checkpoint`] saved. The model dimensions and [`ModelConfig`] must
    /// match; PPO hyperparameters are taken from the current config (so a resumed run may change
    /// them), while the adaptive learning rate continues from the checkpoint.
    ///
    /// [`ModelConfig`]: crate::config::ModelConfig
    pub fn restore(&mut self, ckpt: &Checkpoint) -> Result<()> {
        let m = &ckpt.meta;
        if m.model_dims != self.model.dims {
            return Err(Error::Data(format!(
                "checkpoint model dims {:?} differ from the current {:?}",
                m.model_dims, self.model.dims
            )));
        }
        // The architecture must match; the noise override is an action taken at start, not
        // part of what the checkpoint's weights mean.
        let architecture = |c: &crate::config::ModelConfig| crate::config::ModelConfig {
            noise_std_override: None,
            ..c.clone()
        };
        if architecture(&m.config.model) != architecture(&self.model.config) {
            return Err(Error::Config(format!(
                "checkpoint model config {:?} differs from the current {:?}",
                m.config.model, self.model.config
            )));
        }
        self.model.load_named_state(&ckpt.model_map())?;
        let mut moments: HashMap<&str, (Tensor, Tensor)> = ckpt
            .adam
            .iter()
            .map(|(n, a, b)| (n.as_str(), (a.shallow_clone(), b.shallow_clone())))
            .collect();
        self.optimizer
            .load_moments(m.adam_step, |n| moments.remove(n))?;
        self.learning_rate = ckpt.learning_rate();
        self.num_updates = m.num_updates;
        let rng = m
            .rng
            .get("minibatch")
            .ok_or_else(|| Error::Data("checkpoint lacks the minibatch RNG stream".into()))?;
        self.set_rng_state(rng)
    }

    /// Runs one PPO update on a complete rollout.
    pub fn update(&mut self, rollout: &Rollout) -> Result<UpdateStats> {
        rollout.check_complete()?;
        let spec = rollout.spec();
        let d = self.model.dims;
        if (spec.obs_dim, spec.critic_obs_dim, spec.action_dim)
            != (d.obs_dim, d.critic_obs_dim, d.action_dim)
        {
            return Err(Error::Data(format!(
                "rollout dims {spec:?} do not match the model {d:?}"
            )));
        }
        let cfg = self.cfg.clone();
        let mut tm = UpdateTimings::default();
        let t_start = Instant::now();

        // 1–2. Values, GAE targets, flat batch.
        let (t_len, n_envs) = (spec.num_steps as i64, spec.num_envs as i64);
        let batch = t_len * n_envs;
        let obs = rollout.obs.view([batch, d.obs_dim as i64]);
        let critic_obs = rollout.critic_obs.view([batch, d.critic_obs_dim as i64]);
        let (values, advantages, returns) = tch::no_grad(|| {
            let values = self
                .model
                .value_inference(&critic_obs)
                .view([t_len, n_envs]);
            let last_values = self.model.value_inference(&rollout.last_critic_obs);
            let (boot_idx, boot_obs) = rollout.bootstrap();
            let bootstrap_values = Tensor::zeros([batch], (Kind::Float, rollout.device()));
            if boot_idx.numel() > 0 {
                let mut bv = bootstrap_values.shallow_clone();
                let _ = bv.index_copy_(0, &boot_idx, &self.model.value_inference(&boot_obs));
            }
            let (adv, ret) = compute_gae(
                &rollout.rewards,
                &values,
                &last_values,
                &rollout.terminated,
                &rollout.truncated,
                &bootstrap_values.view([t_len, n_envs]),
                cfg.gamma,
                cfg.lam,
            );
            let mut adv = adv.view([batch]);
            if !cfg.normalize_advantage_per_mini_batch {
                adv = normalize(&adv);
            }
            (values.view([batch]), adv, ret.view([batch]))
        });
        let actions = rollout.actions.view([batch, d.action_dim as i64]);
        let old_mean = rollout.action_mean.view([batch, d.action_dim as i64]);
        let old_std = rollout.action_std.view([batch, d.action_dim as i64]);
        // The actor's log-probability counts every dimension; over the executed ones only,
        // it is recomputed from the behaviour policy's stored mean and noise.
        let old_log_prob = match self.executed {
            None => rollout.log_probs.view([batch]),
            Some(_) => tch::no_grad(|| {
                self.over_executed(gaussian_log_prob_dims(&actions, &old_mean, &old_std.log()))
            }),
        };
        // The adaptive learning rate measures how far this update moves the policy, so its KL
        // is taken against the policy as it is now (the anchor), not against the behaviour
        // policy: with asynchronous (lagged) data the two differ before the first step, and
        // reading that gap as "too large a step" would drive the learning rate to its floor.
        let (anchor_mean, anchor_std, behaviour_kl) = tch::no_grad(|| {
            let mean = self.model.policy.action_mean(&obs);
            let std = self.model.policy.log_std().exp().expand_as(&mean);
            let kl = self
                .over_executed(gaussian_kl_dims(&old_mean, &old_std, &mean, &std))
                .mean(Kind::Float)
                .double_value(&[]);
            (mean, std, kl)
        });
        tm.prepare_s = t_start.elapsed().as_secs_f64();

        // 3. Epochs × mini-batches.
        let mb_size = (batch as usize / cfg.num_mini_batches) as i64;
        if mb_size == 0 {
            return Err(Error::Config(format!(
                "batch of {batch} samples is smaller than {} mini-batches",
                cfg.num_mini_batches
            )));
        }
        let mut perm = self.permutation(batch as usize, rollout.device());
        let mut sums = [0f64; 7]; // surrogate, value, entropy, kl, clipfrac, actor gn, critic gn
        let mut n_mb = 0usize;
        let (mut lr_sum, mut lr_max) = (0f64, 0f64);
        let actor_frozen = self.num_updates < cfg.actor_warmup_updates;
        if !cfg.actor_adapter_groups.is_empty() && self.adapter.is_none() {
            return Err(Error::Config(
                "ppo.actor_adapter_groups is set but no adapter was resolved against the \
                 observation layout (only `wbc train` and the cluster learner do that)"
                    .into(),
            ));
        }
        let lambda = cfg.imitation_weight(self.num_updates);
        let anchor_rows = match (&self.anchor, lambda > 0.0) {
            (Some(a), true) => a.len(),
            (None, true) => {
                return Err(Error::Config(
                    "ppo.imitation_coef > 0 but no imitation anchor is loaded".into(),
                ))
            }
            (_, false) => 0,
        };
        let mut imitation_sum = 0f64;
        for epoch in 0..cfg.num_learning_epochs {
            if epoch > 0 && cfg.reshuffle_each_epoch {
                perm = self.permutation(batch as usize, rollout.device());
            }
            for i in 0..cfg.num_mini_batches as i64 {
                let t0 = Instant::now();
                let idx = perm.narrow(0, i * mb_size, mb_size);
                let obs_b = obs.index_select(0, &idx);
                let critic_obs_b = critic_obs.index_select(0, &idx);
                let actions_b = actions.index_select(0, &idx);
                let old_log_prob_b = old_log_prob.index_select(0, &idx);
                let anchor_mean_b = anchor_mean.index_select(0, &idx);
                let anchor_std_b = anchor_std.index_select(0, &idx);
                let old_values_b = values.index_select(0, &idx);
                let returns_b = returns.index_select(0, &idx);
                let mut advantages_b = advantages.index_select(0, &idx);
                if cfg.normalize_advantage_per_mini_batch {
                    advantages_b = normalize(&advantages_b);
                }
                let t1 = Instant::now();

                // New policy and value on the mini-batch.
                let mean = self.model.policy.action_mean(&obs_b);
                let log_std = self.model.policy.log_std();
                let log_prob =
                    self.over_executed(gaussian_log_prob_dims(&actions_b, &mean, &log_std));
                let entropy = self.over_executed(gaussian_entropy_dims(&log_std));
                let value = self.model.value(&critic_obs_b);

                // KL(anchor ‖ new) → learning rate, applied to this mini-batch's step (as
                // rsl_rl does; for on-policy data the anchor is the behaviour policy).
                let kl = tch::no_grad(|| {
                    let std = log_std.exp().expand_as(&mean);
                    self.over_executed(gaussian_kl_dims(&anchor_mean_b, &anchor_std_b, &mean, &std))
                        .mean(Kind::Float)
                        .double_value(&[])
                });
                if cfg.schedule == LrSchedule::Adaptive && !actor_frozen {
                    self.learning_rate = adaptive_learning_rate(self.learning_rate, kl, &cfg);
                }

                let surrogate = clipped_surrogate_loss(
                    &log_prob,
                    &old_log_prob_b,
                    &advantages_b,
                    cfg.clip_param,
                );
                let v_loss = value_loss(
                    &value,
                    &old_values_b,
                    &returns_b,
                    cfg.clip_param,
                    cfg.use_clipped_value_loss,
                );
                let mut loss =
                    &surrogate + &v_loss * cfg.value_loss_coef - &entropy * cfg.entropy_coef;
                if let (Some(anchor), true) = (&self.anchor, anchor_rows > 0) {
                    let rows: Vec<i64> = (0..mb_size)
                        .map(|_| self.rng.random_range(0..anchor_rows) as i64)
                        .collect();
                    let rows = Tensor::from_slice(&rows).to_device(rollout.device());
                    let im = anchor.loss(&self.model.policy, &rows);
                    imitation_sum += im.double_value(&[]);
                    loss += im * lambda;
                }
                let t2 = Instant::now();

                self.optimizer.zero_grad();
                loss.backward();
                if let Some((at, mask)) = &self.adapter {
                    // Before the clip, so the norm is the adapter's own.
                    tch::no_grad(|| {
                        for (i, (_, p)) in self.actor_params.iter().enumerate() {
                            let mut g = p.grad();
                            if !g.defined() {
                                continue;
                            }
                            if i == *at {
                                let _ = g.g_mul_(mask);
                            } else {
                                let _ = g.zero_();
                            }
                        }
                    });
                }
                let t3 = Instant::now();

                let (gn_a, gn_c) = if cfg.clip_grad_per_network {
                    (
                        clip_grad_norm(&self.actor_params, cfg.max_grad_norm),
                        clip_grad_norm(&self.critic_params, cfg.max_grad_norm),
                    )
                } else {
                    let gn = clip_grad_norm(self.optimizer.parameters(), cfg.max_grad_norm);
                    (gn, gn)
                };
                // The optimizer holds the actor's parameters first, then the critic's.
                let n_actor = self.actor_params.len();
                let (lr_actor, lr_critic) = (
                    if actor_frozen {
                        0.0
                    } else {
                        self.learning_rate
                    },
                    cfg.critic_learning_rate.unwrap_or(self.learning_rate),
                );
                let adapter = self.adapter.as_ref().map(|(at, _)| *at);
                self.optimizer.step_each(|i| match (i < n_actor, adapter) {
                    // Zero gradients still move a parameter by its Adam momentum.
                    (true, Some(at)) if i != at => 0.0,
                    (true, _) => lr_actor,
                    (false, _) => lr_critic,
                });
                lr_sum += lr_actor;
                lr_max = lr_max.max(lr_actor);
                let t4 = Instant::now();

                let clip_frac = tch::no_grad(|| {
                    (&log_prob - &old_log_prob_b)
                        .exp()
                        .g_sub_scalar(1.0)
                        .abs()
                        .gt(cfg.clip_param)
                        .to_kind(Kind::Float)
                        .mean(Kind::Float)
                        .double_value(&[])
                });
                for (s, x) in sums.iter_mut().zip([
                    surrogate.double_value(&[]),
                    v_loss.double_value(&[]),
                    entropy.double_value(&[]),
                    kl,
                    clip_frac,
                    gn_a,
                    gn_c,
                ]) {
                    *s += x;
                }
                n_mb += 1;
                tm.gather_s += (t1 - t0).as_secs_f64();
                tm.forward_s += (t2 - t1).as_secs_f64();
                tm.backward_s += (t3 - t2).as_secs_f64();
                tm.optimizer_s += (t4 - t3).as_secs_f64();
            }
        }

        // 4. Normalisers learn from this rollout's observations.
        let t5 = Instant::now();
        self.model.update_normalizers(&obs, &critic_obs);
        self.num_updates += 1;
        let k = n_mb as f64;
        let stats = UpdateStats {
            surrogate_loss: sums[0] / k,
            value_loss: sums[1] / k,
            entropy: sums[2] / k,
            kl: sums[3] / k,
            behaviour_kl,
            clip_fraction: sums[4] / k,
            actor_grad_norm: sums[5] / k,
            critic_grad_norm: sums[6] / k,
            learning_rate: self.learning_rate,
            step_learning_rate_mean: lr_sum / k,
            step_learning_rate_max: lr_max,
            mean_action_std: self.model.policy.std().mean(Kind::Float).double_value(&[]),
            imitation_loss: imitation_sum / k,
            imitation_coef: lambda,
            num_mini_batches: n_mb,
            timings: UpdateTimings {
                finish_s: t5.elapsed().as_secs_f64(),
                total_s: t_start.elapsed().as_secs_f64(),
                ..tm
            },
        };
        Ok(stats)
    }

    fn permutation(&mut self, n: usize, device: tch::Device) -> Tensor {
        Tensor::from_slice(&rng::permutation(&mut self.rng, n)).to_device(device)
    }
}

fn normalize(x: &Tensor) -> Tensor {
    // torch's Tensor.std() is the unbiased estimator; rsl_rl uses it.
    (x - x.mean(Kind::Float)) / (x.std(true) + 1e-8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::NoiseStd;

    fn t(v: &[f32]) -> Tensor {
        Tensor::from_slice(v)
    }

    #[test]
    fn noise_std_override_sets_the_std_and_clears_its_moments() {
        let mut cfg = TrainConfig::default();
        cfg.model.actor_hidden_dims = vec![8];
        cfg.model.critic_hidden_dims = vec![8];
        let dims = ModelDims {
            obs_dim: 3,
            critic_obs_dim: 3,
            action_dim: 2,
        };
        let mut ppo = Ppo::new(&cfg, dims).unwrap();
        ppo.apply_noise_std_override().unwrap();
        let std = |p: &Ppo| Vec::<f32>::try_from(p.model.policy.std()).unwrap();
        assert_eq!(
            std(&ppo),
            vec![1.0, 1.0],
            "no override: the initial std stays"
        );
        cfg.model.noise_std_override = Some(NoiseStd::All(0.3));
        let mut ppo = Ppo::new(&cfg, dims).unwrap();
        ppo.apply_noise_std_override().unwrap();
        for s in std(&ppo) {
            assert!((s - 0.3).abs() < 1e-6, "{s}");
        }
        // One per action dimension.
        cfg.model.noise_std_override = Some(NoiseStd::PerAction(vec![0.3, 0.1]));
        let mut ppo = Ppo::new(&cfg, dims).unwrap();
        ppo.apply_noise_std_override().unwrap();
        let s = std(&ppo);
        assert!(
            (s[0] - 0.3).abs() < 1e-6 && (s[1] - 0.1).abs() < 1e-6,
            "{s:?}"
        );
        // A list of the wrong length is refused when applied, naming both lengths.
        cfg.model.noise_std_override = Some(NoiseStd::PerAction(vec![0.3, 0.1, 0.2]));
        let mut ppo = Ppo::new(&cfg, dims).unwrap();
        let err = ppo.apply_noise_std_override().unwrap_err().to_string();
        assert!(err.contains("3 stds") && err.contains("2 action"), "{err}");
        cfg.model.noise_std_override = Some(NoiseStd::All(-1.0));
        assert!(Ppo::new(&cfg, dims).is_err(), "a negative std is refused");
        cfg.model.noise_std_override = Some(NoiseStd::PerAction(vec![0.3, 0.0]));
        assert!(
            Ppo::new(&cfg, dims).is_err(),
            "a zero std in a list is refused"
        );
    }

    /// A two-layer model of 5 inputs and 2 actions, and a 4 × 16 rollout for it.
    fn tiny() -> (TrainConfig, ModelDims, crate::storage::RolloutSpec) {
        let mut cfg = TrainConfig::default();
        cfg.model.actor_hidden_dims = vec![8];
        cfg.model.critic_hidden_dims = vec![8];
        cfg.ppo.num_steps_per_env = 4;
        cfg.ppo.actor_warmup_updates = 0;
        let dims = ModelDims {
            obs_dim: 5,
            critic_obs_dim: 5,
            action_dim: 2,
        };
        let spec = crate::storage::RolloutSpec {
            num_steps: 4,
            num_envs: 16,
            obs_dim: 5,
            critic_obs_dim: 5,
            action_dim: 2,
        };
        (cfg, dims, spec)
    }

    /// Copies of every actor and critic parameter, by name.
    fn snapshot(p: &Ppo) -> Vec<(String, Tensor)> {
        p.model
            .actor_parameters()
            .into_iter()
            .chain(p.model.critic_parameters())
            .map(|(n, t)| (n, t.detach().copy()))
            .collect()
    }

    #[test]
    fn an_actor_adapter_trains_only_its_input_columns() {
        use crate::storage::{Rollout, StepData};
        use tch::Device;
        let (mut cfg, dims, spec) = tiny();
        cfg.ppo.actor_adapter_groups = vec![sim_core::task::ObsGroup::TrunkPlan];
        let mut ppo = Ppo::new(&cfg, dims).unwrap();
        let mut rng = crate::rng::stream(7, crate::rng::Stream::ActionNoise);
        let mut rollout = Rollout::new(spec, Device::Cpu).unwrap();
        tch::manual_seed(3);
        for t in 0..spec.num_steps {
            let obs = Tensor::randn([16, 5], (Kind::Float, Device::Cpu));
            let out = ppo.model.policy.act_with_rng(&obs, &mut rng);
            let step = StepData {
                critic_obs: obs.shallow_clone(),
                obs,
                actions: out.actions,
                log_prob: out.log_prob,
                action_mean: out.mean,
                action_std: out.std,
                reward: Tensor::randn([16], (Kind::Float, Device::Cpu)),
                terminated: Tensor::zeros([16], (Kind::Float, Device::Cpu)),
                truncated: Tensor::zeros([16], (Kind::Float, Device::Cpu)),
                bootstrap_critic_obs: None,
            };
            rollout.write_step(t, 0, &step).unwrap();
        }
        rollout
            .set_last_critic_obs(0, &Tensor::zeros([16, 5], (Kind::Float, Device::Cpu)))
            .unwrap();
        // Set in the config but not resolved against a layout: refused, not silently ignored.
        let err = ppo.update(&rollout).unwrap_err().to_string();
        assert!(err.contains("actor_adapter_groups"), "{err}");
        assert!(ppo.set_actor_adapter(&[]).is_err());
        assert!(ppo.set_actor_adapter(&[5]).is_err(), "past the 5 inputs");
        ppo.set_actor_adapter(&[3, 4]).unwrap();
        let before = snapshot(&ppo);
        for _ in 0..3 {
            ppo.update(&rollout).unwrap();
        }
        let after = snapshot(&ppo);
        let moved = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]) > 0.0;
        for ((name, b), (_, a)) in before.iter().zip(&after) {
            if name == ACTOR_INPUT_WEIGHT {
                // Columns 0..3 are frozen, 3 and 4 train.
                assert!(!moved(&b.narrow(1, 0, 3), &a.narrow(1, 0, 3)), "{name}");
                assert!(moved(&b.narrow(1, 3, 2), &a.narrow(1, 3, 2)), "{name}");
            } else if name.starts_with("critic") {
                assert!(moved(b, a), "the critic trains as usual: {name}");
            } else {
                assert!(!moved(b, a), "{name} is frozen");
            }
        }
    }

    /// With `set_executed_actions`, what was sampled for a dimension the env did not execute
    /// changes nothing in the update (to the bit), and that dimension's noise stays put while
    /// the executed one's moves; without it, the same two rollouts train differently.
    #[test]
    fn unexecuted_actions_do_not_enter_the_update() {
        use crate::storage::{Rollout, StepData};
        use tch::Device;
        let (mut cfg, dims, spec) = tiny();
        cfg.ppo.entropy_coef = 0.01;
        let sampler = Ppo::new(&cfg, dims).unwrap();
        let mut rng = crate::rng::stream(7, crate::rng::Stream::ActionNoise);
        tch::manual_seed(3);
        // Two rollouts that differ only in the second action's samples.
        let (mut a, mut b) = (
            Rollout::new(spec, Device::Cpu).unwrap(),
            Rollout::new(spec, Device::Cpu).unwrap(),
        );
        for t in 0..spec.num_steps {
            let obs = Tensor::randn([16, 5], (Kind::Float, Device::Cpu));
            let out = sampler.model.policy.act_with_rng(&obs, &mut rng);
            let other = Tensor::randn([16, 1], (Kind::Float, Device::Cpu)) * 3.0;
            let other_actions = Tensor::cat(&[out.actions.narrow(1, 0, 1), other], 1);
            let reward = Tensor::randn([16], (Kind::Float, Device::Cpu));
            for (rollout, actions) in [(&mut a, &out.actions), (&mut b, &other_actions)] {
                let step = StepData {
                    critic_obs: obs.shallow_clone(),
                    obs: obs.shallow_clone(),
                    actions: actions.shallow_clone(),
                    log_prob: out.log_prob.shallow_clone(),
                    action_mean: out.mean.shallow_clone(),
                    action_std: out.std.shallow_clone(),
                    reward: reward.shallow_clone(),
                    terminated: Tensor::zeros([16], (Kind::Float, Device::Cpu)),
                    truncated: Tensor::zeros([16], (Kind::Float, Device::Cpu)),
                    bootstrap_critic_obs: None,
                };
                rollout.write_step(t, 0, &step).unwrap();
            }
        }
        for r in [&mut a, &mut b] {
            r.set_last_critic_obs(0, &Tensor::zeros([16, 5], (Kind::Float, Device::Cpu)))
                .unwrap();
        }
        let trained = |rollout: &Rollout, executed: Option<&[usize]>| -> Vec<Tensor> {
            let mut ppo = Ppo::new(&cfg, dims).unwrap();
            if let Some(e) = executed {
                ppo.set_executed_actions(e).unwrap();
            }
            for _ in 0..3 {
                ppo.update(rollout).unwrap();
            }
            snapshot(&ppo).into_iter().map(|(_, t)| t).collect()
        };
        let same = |x: &[Tensor], y: &[Tensor]| x.iter().zip(y).all(|(p, q)| p.equal(q));
        let masked = trained(&a, Some(&[0]));
        assert!(same(&masked, &trained(&b, Some(&[0]))));
        assert!(!same(&trained(&a, None), &trained(&b, None)));
        let mut ppo = Ppo::new(&cfg, dims).unwrap();
        let before = Vec::<f32>::try_from(ppo.model.policy.log_std()).unwrap();
        ppo.set_executed_actions(&[0]).unwrap();
        ppo.update(&a).unwrap();
        let after = Vec::<f32>::try_from(ppo.model.policy.log_std()).unwrap();
        assert_ne!(before[0], after[0], "the executed action's noise trains");
        assert_eq!(before[1], after[1], "the unexecuted one's stays");
        assert!(ppo.set_executed_actions(&[]).is_err());
        assert!(
            ppo.set_executed_actions(&[2]).is_err(),
            "past the 2 actions"
        );
    }

    #[test]
    fn surrogate_loss_on_hand_inputs() {
        // ratios: e^0 = 1, e^0.5 ≈ 1.6487 (clipped to 1.2 for A > 0), e^-0.5 ≈ 0.6065 (clipped to 0.8)
        let old = t(&[0.0, 0.0, 0.0, 0.0]);
        let new = t(&[0.0, 0.5, -0.5, 0.5]);
        let adv = t(&[1.0, 2.0, -1.0, -1.0]);
        let l = clipped_surrogate_loss(&new, &old, &adv, 0.2).double_value(&[]);
        let r1 = 0.5f64.exp();
        let r2 = (-0.5f64).exp();
        // per sample max(−A·ρ, −A·clip(ρ)):
        let s = [
            -1.0,                        // A=1, ρ=1
            (-2.0 * r1).max(-2.0 * 1.2), // A=2: −2.4 (clipped is the pessimistic one)
            (1.0 * r2).max(1.0 * 0.8),   // A=−1, ρ=0.61: 0.8
            (1.0 * r1).max(1.0 * 1.2),   // A=−1, ρ=1.65: 1.6487 (unclipped)
        ];
        let hand = s.iter().sum::<f64>() / 4.0;
        assert!((l - hand).abs() < 1e-6, "{l} vs {hand}");
    }

    #[test]
    fn value_loss_on_hand_inputs() {
        let v = t(&[1.0, 0.0, 2.0]);
        let old = t(&[0.5, 0.5, 0.0]);
        let ret = t(&[2.0, 0.0, 0.1]);
        let clipped = value_loss(&v, &old, &ret, 0.2, true).double_value(&[]);
        // v_clip = old + clip(v − old, ±0.2) = [0.7, 0.3, 0.2]
        let hand = [
            (1.0f64 - 2.0).powi(2).max((0.7f64 - 2.0).powi(2)),
            0f64.max(0.3f64.powi(2)),
            1.9f64.powi(2).max(0.1f64.powi(2)),
        ];
        let hand = hand.iter().sum::<f64>() / 3.0;
        assert!((clipped - hand).abs() < 1e-6, "{clipped} vs {hand}");
        let plain = value_loss(&v, &old, &ret, 0.2, false).double_value(&[]);
        assert!((plain - (1.0 + 0.0 + 3.61) / 3.0).abs() < 1e-6);
    }

    #[test]
    fn adaptive_lr_rule() {
        let c = PpoConfig::default();
        assert_eq!(adaptive_learning_rate(1e-3, 0.03, &c), 1e-3 / 1.5);
        assert_eq!(adaptive_learning_rate(1e-3, 0.004, &c), 1e-3 * 1.5);
        assert_eq!(adaptive_learning_rate(1e-3, 0.01, &c), 1e-3);
        assert_eq!(
            adaptive_learning_rate(1e-3, 0.0, &c),
            1e-3,
            "kl = 0 leaves lr unchanged"
        );
        assert_eq!(adaptive_learning_rate(1.2e-5, 1.0, &c), 1e-5, "floor");
        assert_eq!(adaptive_learning_rate(9e-3, 1e-4, &c), 1e-2, "ceiling");
        assert_eq!(
            adaptive_learning_rate(1e-3, 0.02, &c),
            1e-3,
            "exactly 2·target is not 'too far'"
        );
    }
}
