//! Imitation warm start: DAgger (Ross et al., 2011) of a model-based expert into the policy
//! before PPO.
//!
//! On this project's 2-core budget (≈ 2.6 k samples/s, tens of millions of samples per session)
//! PPO from a random policy plateaued far from the target (docs/RESULTS.md, runs 1–4). The
//! arm-only IK baseline already reaches the commands it can reach; regressing the policy's mean
//! onto its actions gives PPO a start that moves the arm, and PPO then has to learn only what
//! IK cannot do (the legs, the base, not falling). Each round runs the env with a mix of the
//! expert (probability β = 0.5^round per env) and the current policy, both with Gaussian
//! exploration noise, labels every visited state with the expert's action, adds it to the data
//! set, and fits the policy's mean to the whole set by mean squared error. The log-std, the
//! critic and the normalisers are left alone: PPO sets the std (`model.noise_std_override`) and
//! warms the critic up (`ppo.actor_warmup_updates`).
//!
//! Near the command the expert's labels are small corrections (≈ 0.05 in action units, where
//! the far law's are ±1), so a plain MSE lets the policy ignore them and stall short of the
//! command (docs/RESULTS.md, session 12). `near_weight` > 1 weights each row by
//! `clamp(near_distance / d, 1, near_weight)`, `d` its mean keypoint distance as the
//! observation holds it, so a state 1 cm off counts as much as it should.
//! `expert_share` < 1 starts the β schedule lower, for a policy already trained (`wbc pretrain
//! --init`) whose own states are the ones to label.
//! `anchor_rows` > 0 keeps that many of the newest rows nearer than `near_distance` as an
//! [`ImitationAnchor`], the rows of the imitation term PPO may keep beside its loss.
//! An expert that corrects ([`Relabel::corrects`], e.g. `sim_core::eval::ArmCorrection`)
//! makes it a residual step: every label is the policy's own action plus the expert's, so the
//! policy is taught only where the correction is non-zero and keeps the rest of what it knew.
//! "Own" is the policy as `imitate` was given it, in every round: labels built on the policy
//! being fitted would teach the correction again on top of the last round's, so that N rounds
//! taught N times the correction.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use sim_core::eval::Relabel;
use sim_core::task::{EpisodeEnd, ObsGroup, PoseTrackingEnv};
use tch::{Device, Kind, Tensor};

use crate::anchor::ImitationAnchor;
use crate::error::{Error, Result};
use crate::model::Policy;
use crate::optim::Adam;

#[derive(Clone, Debug, Serialize)]
pub struct ImitationConfig {
    pub rounds: usize,
    /// Control steps per round, every env (50 Hz: 250 = 5 s).
    pub steps_per_round: usize,
    /// Passes over the whole data set after each round. 0 labels without fitting: the
    /// policy stays as it came and only the rows are kept (`anchor_rows` must then be > 0),
    /// to refresh a continuing run's imitation term without moving its policy.
    pub epochs: usize,
    pub mini_batch: usize,
    pub learning_rate: f64,
    /// Oldest samples are overwritten beyond this many.
    pub max_samples: usize,
    /// Std of the Gaussian noise added to the executed action (policy action units), so the
    /// data covers the states PPO's exploration will visit.
    pub noise_std: f64,
    /// Extra samples per visited state, each the expert's label for another command (experts
    /// that can relabel: [`Relabel`]); 0 for none.
    pub relabels: usize,
    /// β of round 0 (halved every round): the share of envs the expert drives.
    pub expert_share: f64,
    /// Largest per-row loss weight (1: plain MSE); see the module docs.
    pub near_weight: f64,
    /// Mean keypoint distance [m] below which rows weigh more than 1.
    pub near_distance: f64,
    /// The newest rows nearer than `near_distance` to keep as an [`ImitationAnchor`] (0: none).
    pub anchor_rows: usize,
    pub seed: u64,
}

impl Default for ImitationConfig {
    fn default() -> Self {
        Self {
            rounds: 6,
            steps_per_round: 250,
            epochs: 4,
            mini_batch: 4096,
            learning_rate: 1e-3,
            max_samples: 1_000_000,
            noise_std: 0.3,
            relabels: 0,
            expert_share: 1.0,
            near_weight: 1.0,
            near_distance: 0.15,
            anchor_rows: 0,
            seed: 0,
        }
    }
}

impl ImitationConfig {
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str| Err(Error::Config(format!("imitation: {what}")));
        if self.rounds == 0 || self.steps_per_round == 0 {
            return bad("rounds and steps per round must be >= 1");
        }
        if self.epochs == 0 && self.anchor_rows == 0 {
            return bad("epochs = 0 fits nothing, so it needs anchor_rows > 0 (rows to keep)");
        }
        if self.mini_batch == 0 || self.max_samples < self.mini_batch {
            return bad("mini_batch must be >= 1 and <= max_samples");
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return bad("learning_rate must be finite and > 0");
        }
        if !(self.noise_std >= 0.0 && self.noise_std.is_finite()) {
            return bad("noise_std must be finite and >= 0");
        }
        if self.relabels > 64 {
            return bad("relabels must be <= 64 per visited state");
        }
        if !(self.expert_share >= 0.0 && self.expert_share <= 1.0) {
            return bad("expert_share must be in [0, 1]");
        }
        if !(self.near_weight >= 1.0 && self.near_weight.is_finite()) {
            return bad("near_weight must be finite and >= 1");
        }
        if !(self.near_distance > 0.0 && self.near_distance.is_finite()) {
            return bad("near_distance must be finite and > 0");
        }
        Ok(())
    }
}

/// What one round measured. Command errors are those of the commands that ended during the
/// round, whoever was driving (see `expert_fraction`).
#[derive(Clone, Debug, Serialize)]
pub struct RoundStats {
    pub round: usize,
    /// β: the share of envs the expert drove this round.
    pub expert_fraction: f64,
    /// Env steps so far, all rounds.
    pub env_steps: u64,
    /// Samples in the data set after this round.
    pub samples: usize,
    /// MSE of the policy against the expert on this round's new states, before training on
    /// them: DAgger's measure of how well the policy imitates on its own distribution.
    pub mse_new_states: f64,
    /// MSE over the whole data set after the round's epochs.
    pub mse_after: f64,
    /// MSE on this round's new states nearer the command than `near_distance`, before
    /// training (NaN if none): the imitation that decides the last centimetres.
    pub mse_near_new_states: f64,
    /// Share of this round's new states nearer than `near_distance`.
    pub near_fraction: f64,
    /// Share of this round's new states labelled with the policy's own action because the
    /// expert is not trusted on their command ([`Relabel::trusted`]).
    pub self_labelled_fraction: f64,
    pub commands: usize,
    pub pos_error_cm: f64,
    pub ori_error_deg: f64,
    pub episodes: usize,
    pub failed_episodes: usize,
    pub seconds: f64,
}

/// The loss weight of an observation row: `clamp(near_distance / d, 1, near_weight)`, `d` the
/// mean norm of the three keypoint errors at `kp_at..kp_at + 9`.
#[derive(Clone, Copy, Debug)]
struct NearWeight {
    kp_at: usize,
    near_distance: f64,
    near_weight: f64,
}

impl NearWeight {
    fn distance(&self, obs: &[f32]) -> f64 {
        let e = &obs[self.kp_at..self.kp_at + 9];
        (0..3)
            .map(|k| {
                let v = &e[3 * k..3 * k + 3];
                ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) as f64).sqrt()
            })
            .sum::<f64>()
            / 3.0
    }

    /// The weight of a row at mean keypoint distance `d`.
    fn at(&self, d: f64) -> f32 {
        (self.near_distance / d.max(1e-9)).clamp(1.0, self.near_weight) as f32
    }
}

/// A fixed-capacity ring of (observation, expert action, loss weight, keypoint distance) rows.
struct Dataset {
    obs: Vec<f32>,
    act: Vec<f32>,
    weight: Vec<f32>,
    distance: Vec<f32>,
    obs_dim: usize,
    act_dim: usize,
    capacity: usize,
    len: usize,
    next: usize,
}

impl Dataset {
    fn new(obs_dim: usize, act_dim: usize, capacity: usize) -> Self {
        Self {
            obs: Vec::new(),
            act: Vec::new(),
            weight: Vec::new(),
            distance: Vec::new(),
            obs_dim,
            act_dim,
            capacity,
            len: 0,
            next: 0,
        }
    }

    /// Adds a row at mean keypoint distance `distance`; returns its ring position.
    fn push(&mut self, obs: &[f32], act: &[f32], weight: f32, distance: f64) -> i64 {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let at = self.next as i64;
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.act.extend_from_slice(act);
            self.weight.push(weight);
            self.distance.push(distance as f32);
            self.len += 1;
        } else {
            self.obs[self.next * od..(self.next + 1) * od].copy_from_slice(obs);
            self.act[self.next * ad..(self.next + 1) * ad].copy_from_slice(act);
            self.weight[self.next] = weight;
            self.distance[self.next] = distance as f32;
        }
        self.next = (self.next + 1) % self.capacity;
        at
    }

    /// Observations `[n, obs_dim]`, actions `[n, act_dim]`, weights `[n]`.
    fn tensors(&self, device: Device) -> (Tensor, Tensor, Tensor) {
        let n = self.len as i64;
        (
            Tensor::from_slice(&self.obs)
                .view([n, self.obs_dim as i64])
                .to_device(device),
            Tensor::from_slice(&self.act)
                .view([n, self.act_dim as i64])
                .to_device(device),
            Tensor::from_slice(&self.weight).to_device(device),
        )
    }

    /// The newest `max_rows` rows nearer than `near_distance`, with their weights; None if
    /// there are none. Gathered row by row, so the ring is not copied whole.
    fn near_anchor(&self, near_distance: f64, max_rows: usize) -> Result<Option<ImitationAnchor>> {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let newest_first = (1..=self.len).map(|k| (self.next + self.capacity - k) % self.capacity);
        let rows: Vec<usize> = newest_first
            .filter(|&i| (self.distance[i] as f64) < near_distance)
            .take(max_rows)
            .collect();
        if rows.is_empty() {
            return Ok(None);
        }
        let (mut obs, mut act) = (
            Vec::with_capacity(rows.len() * od),
            Vec::with_capacity(rows.len() * ad),
        );
        for &i in &rows {
            obs.extend_from_slice(&self.obs[i * od..(i + 1) * od]);
            act.extend_from_slice(&self.act[i * ad..(i + 1) * ad]);
        }
        let weight: Vec<f32> = rows.iter().map(|&i| self.weight[i]).collect();
        let n = rows.len() as i64;
        ImitationAnchor::new(
            Tensor::from_slice(&obs).view([n, od as i64]),
            Tensor::from_slice(&act).view([n, ad as i64]),
            Tensor::from_slice(&weight),
        )
        .map(Some)
    }
}

/// What [`imitate`] leaves: each round's figures and, with `anchor_rows` > 0, the anchor.
#[derive(Debug)]
pub struct Imitated {
    pub rounds: Vec<RoundStats>,
    pub anchor: Option<ImitationAnchor>,
}

fn mse(policy: &Policy, obs: &Tensor, act: &Tensor) -> f64 {
    tch::no_grad(|| {
        (policy.action_mean(obs) - act)
            .square()
            .mean(Kind::Float)
            .double_value(&[])
    })
}

/// Σ wᵢ·mean_j (μ(oᵢ) − aᵢ)ⱼ² / Σ wᵢ: the plain MSE when every weight is 1.
fn weighted_mse(policy: &Policy, obs: &Tensor, act: &Tensor, weight: &Tensor) -> Tensor {
    let per_row = (policy.action_mean(obs) - act)
        .square()
        .mean_dim(-1, false, Kind::Float);
    (per_row * weight).sum(Kind::Float) / weight.sum(Kind::Float)
}

/// Runs DAgger on `env` with `expert` as the teacher, training `policy`'s mean in place.
/// `on_round` sees each round's figures as it ends.
pub fn imitate(
    env: &mut PoseTrackingEnv,
    expert: &mut dyn Relabel,
    policy: &Policy,
    config: &ImitationConfig,
    mut on_round: impl FnMut(&RoundStats),
) -> Result<Imitated> {
    config.validate()?;
    let (n, od, ad) = (env.num_envs(), env.obs_dim(), env.action_dim());
    if config.relabels > 0
        && config.max_samples < config.steps_per_round * n * (1 + config.relabels)
    {
        // Else relabelled rows would overwrite the round's visited ones before they are scored.
        return Err(Error::Config(format!(
            "imitation: max_samples {} cannot hold one round of {} visited and relabelled rows",
            config.max_samples,
            config.steps_per_round * n * (1 + config.relabels)
        )));
    }
    let corrects = expert.corrects();
    if corrects && config.relabels > 0 {
        return Err(Error::Config(
            "imitation: a correcting expert adds to the policy's own action, which relabelled \
             rows do not have; use relabels = 0"
                .into(),
        ));
    }
    let layout = env.policy_layout();
    if config.relabels > 0
        && [ObsGroup::TrunkPlan, ObsGroup::ArmPlan]
            .iter()
            .any(|g| layout.offset(*g).is_some())
    {
        return Err(Error::Config(
            "imitation: a relabelled row keeps its own command's plan observation; use \
             relabels = 0 with observations.trunk_plan or arm_plan"
                .into(),
        ));
    }
    if (policy.obs_dim(), policy.action_dim()) != (od, ad) {
        return Err(Error::Data(format!(
            "policy is {}→{}, the env {od}→{ad}",
            policy.obs_dim(),
            policy.action_dim()
        )));
    }
    let device = policy.device();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let params = policy.mlp.named("actor");
    let mut adam = Adam::new(params, 0.9, 0.999, 1e-8);
    let mut data = Dataset::new(od, ad, config.max_samples);
    let kp_at = env
        .policy_layout()
        .offset(ObsGroup::KeypointError)
        .ok_or_else(|| Error::Data("the policy observation has no keypoint error".into()))?;
    let near = NearWeight {
        kp_at,
        near_distance: config.near_distance,
        near_weight: config.near_weight,
    };
    let mut labels = vec![0f32; n * ad];
    let mut executed = vec![0f32; n * ad];
    let mut own = vec![0f32; n * ad];
    // A residual teacher's base after round 0: the policy as given, frozen (see the module
    // doc). In round 0 the policy is still that one, so its own action serves.
    let base = (corrects && config.rounds > 1).then(|| policy.detached_copy());
    let mut base_own = vec![0f32; if base.is_some() { n * ad } else { 0 }];
    let mut noise = vec![0f32; n * ad];
    let (mut other_obs, mut other_label) = (vec![0f32; od], vec![0f32; ad]);
    let mut env_steps = 0u64;
    // Mini-batch permutations and the exploration noise come from torch's generator.
    tch::manual_seed(config.seed as i64);
    let mut history = Vec::new();
    env.reset_all();
    for round in 0..config.rounds {
        let t0 = Instant::now();
        let beta = config.expert_share * 0.5f64.powi(round as i32);
        let expert_drives: Vec<bool> = (0..n).map(|_| rng.random::<f64>() < beta).collect();
        let (mut pos, mut ori, mut commands) = (0.0, 0.0, 0usize);
        let (mut episodes, mut failed) = (0usize, 0usize);
        // Ring positions of the visited states (not the relabelled copies) of this round.
        let mut visited = Vec::with_capacity(config.steps_per_round * n);
        // Those of them nearer the command than `near_distance`.
        let mut visited_near = Vec::new();
        let mut self_labelled = 0usize;
        for _ in 0..config.steps_per_round {
            let obs = env.observations();
            expert.act(env, &mut labels);
            let obs_t = Tensor::from_slice(obs)
                .view([n as i64, od as i64])
                .to_device(device);
            policy
                .act_inference(&obs_t)
                .to_device(Device::Cpu)
                .to_kind(Kind::Float)
                .contiguous()
                .copy_data(&mut own, n * ad);
            if corrects {
                // A residual step: the teacher is the starting policy plus the correction. Not
                // clipped here: the env clips what it executes, and a regeared policy's mean
                // lies beyond the clip by design, which a clipped label would pull back in.
                let from = match &base {
                    Some(base) if round > 0 => {
                        base.act_inference(&obs_t)
                            .to_device(Device::Cpu)
                            .to_kind(Kind::Float)
                            .contiguous()
                            .copy_data(&mut base_own, n * ad);
                        &base_own
                    }
                    _ => &own,
                };
                for (l, &o) in labels.iter_mut().zip(from) {
                    *l += o;
                }
            }
            (Tensor::randn([(n * ad) as i64], (Kind::Float, Device::Cpu)) * config.noise_std)
                .copy_data(&mut noise, n * ad);
            for i in 0..n {
                let rows = i * ad..(i + 1) * ad;
                let src = if expert_drives[i] {
                    &labels[rows.clone()]
                } else {
                    &own[rows.clone()]
                };
                for ((e, &a), &z) in executed[rows.clone()]
                    .iter_mut()
                    .zip(src)
                    .zip(&noise[rows.clone()])
                {
                    *e = a + z;
                }
                let row = &obs[i * od..(i + 1) * od];
                let d = near.distance(row);
                // Where the expert cannot meet the command, the policy is its own teacher:
                // its current action anchors what it learned there (by PPO) instead of being
                // pulled toward a label that fails.
                let label = if expert.trusted(i) {
                    &labels[rows]
                } else {
                    self_labelled += 1;
                    &own[rows]
                };
                let at = data.push(row, label, near.at(d), d);
                visited.push(at);
                if d < config.near_distance {
                    visited_near.push(at);
                }
                for _ in 0..config.relabels {
                    other_obs.copy_from_slice(row);
                    if expert
                        .relabel(env, i, &mut rng, &mut other_obs, &mut other_label)
                        .is_some()
                    {
                        let d = near.distance(&other_obs);
                        data.push(&other_obs, &other_label, near.at(d), d);
                    }
                }
            }
            env.step(&executed);
            env_steps += n as u64;
            for r in env.drain_command_records() {
                if let Some((p, o)) = r.errors() {
                    pos += p;
                    ori += o;
                    commands += 1;
                }
            }
            for e in env.drain_finished() {
                episodes += 1;
                failed += (e.end != EpisodeEnd::TimeOut) as usize;
            }
        }
        let (obs_all, act_all, w_all) = data.tensors(device);
        // The round's own states, before fitting: how far the policy is from the expert where
        // it (and the expert) now drive.
        // (Without relabels, a position the ring overwrote later in the round holds a newer
        // visited row: still a new state; with them the ring must hold the round, see above.)
        let new = Tensor::from_slice(&visited).to_device(device);
        let mse_new_states = mse(
            policy,
            &obs_all.index_select(0, &new),
            &act_all.index_select(0, &new),
        );
        let mse_near_new_states = if visited_near.is_empty() {
            f64::NAN
        } else {
            let near_idx = Tensor::from_slice(&visited_near).to_device(device);
            mse(
                policy,
                &obs_all.index_select(0, &near_idx),
                &act_all.index_select(0, &near_idx),
            )
        };

        let len = data.len as i64;
        let mb = config.mini_batch as i64;
        for _ in 0..config.epochs {
            let perm = Tensor::randperm(len, (Kind::Int64, device));
            for b in 0..(len / mb).max(1) {
                let idx = perm.narrow(0, b * mb, mb.min(len));
                let loss = weighted_mse(
                    policy,
                    &obs_all.index_select(0, &idx),
                    &act_all.index_select(0, &idx),
                    &w_all.index_select(0, &idx),
                );
                adam.zero_grad();
                loss.backward();
                adam.step(config.learning_rate);
            }
        }
        let stats = RoundStats {
            round,
            expert_fraction: beta,
            env_steps,
            samples: data.len,
            mse_new_states,
            mse_after: mse(policy, &obs_all, &act_all),
            mse_near_new_states,
            near_fraction: visited_near.len() as f64 / visited.len().max(1) as f64,
            self_labelled_fraction: self_labelled as f64 / visited.len().max(1) as f64,
            commands,
            pos_error_cm: 100.0 * pos / commands.max(1) as f64,
            ori_error_deg: ori / commands.max(1) as f64,
            episodes,
            failed_episodes: failed,
            seconds: t0.elapsed().as_secs_f64(),
        };
        on_round(&stats);
        history.push(stats);
    }
    let anchor = match config.anchor_rows {
        0 => None,
        max => data.near_anchor(config.near_distance, max)?,
    };
    Ok(Imitated {
        rounds: history,
        anchor,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// After wrapping, the ring keeps the newest `capacity` rows, at the positions `push`
    /// returned.
    #[test]
    fn ring_keeps_the_newest_rows_where_push_says() {
        let mut d = Dataset::new(1, 1, 3);
        let at: Vec<i64> = (0..5)
            .map(|v| d.push(&[v as f32], &[-(v as f32)], 1.0 + v as f32, v as f64))
            .collect();
        assert_eq!(at, vec![0, 1, 2, 0, 1]);
        let (obs, act, w) = d.tensors(Device::Cpu);
        let values = |t: &Tensor, idx: &[i64]| -> Vec<f32> {
            Vec::<f32>::try_from(&t.index_select(0, &Tensor::from_slice(idx)).view([-1])).unwrap()
        };
        assert_eq!(values(&obs, &at[3..]), vec![3.0, 4.0]);
        assert_eq!(values(&obs, &[2]), vec![2.0]);
        assert_eq!(values(&act, &at[4..]), vec![-4.0]);
        let w = Vec::<f32>::try_from(&w).unwrap();
        assert_eq!(w, vec![4.0, 5.0, 3.0]);
    }

    /// The anchor takes the newest rows nearer than the bound, newest first, up to the cap.
    #[test]
    fn near_anchor_keeps_the_newest_near_rows() {
        let mut d = Dataset::new(1, 1, 4);
        // Distances 0.1, 0.5, 0.2, 0.05, 0.3, 0.15: the ring ends holding rows 2..6.
        for (v, dist) in [0.1, 0.5, 0.2, 0.05, 0.3, 0.15].into_iter().enumerate() {
            d.push(&[v as f32], &[10.0 + v as f32], 1.0 + v as f32, dist);
        }
        let obs_of = |a: &ImitationAnchor| Vec::<f32>::try_from(a.tensors().0.view([-1])).unwrap();
        let two = d.near_anchor(0.25, 2).unwrap().unwrap();
        assert_eq!(obs_of(&two), vec![5.0, 3.0], "the newest two under 0.25");
        let all = d.near_anchor(0.25, 10).unwrap().unwrap();
        // Rows 0 and 1 were overwritten; row 4 is too far.
        assert_eq!(obs_of(&all), vec![5.0, 3.0, 2.0]);
        let (_, act, w) = all.tensors();
        assert_eq!(
            Vec::<f32>::try_from(act.view([-1])).unwrap(),
            vec![15.0, 13.0, 12.0]
        );
        assert_eq!(Vec::<f32>::try_from(w).unwrap(), vec![6.0, 4.0, 3.0]);
        assert!(d.near_anchor(0.01, 10).unwrap().is_none());
    }

    /// The weight is near_distance / d between 1 and near_weight, `d` the mean of the three
    /// keypoint error norms wherever the group sits in the row.
    #[test]
    fn near_weight_grows_as_the_keypoint_error_shrinks() {
        let w = NearWeight {
            kp_at: 2,
            near_distance: 0.15,
            near_weight: 10.0,
        };
        let row = |d: [f32; 3]| {
            let mut r = vec![7.0f32; 11];
            for k in 0..3 {
                // Each keypoint's error of norm d[k], spread over two axes.
                let c = d[k] / 2f32.sqrt();
                r[2 + 3 * k..5 + 3 * k].copy_from_slice(&[c, 0.0, -c]);
            }
            r
        };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-5;
        assert!(close(w.distance(&row([0.01, 0.02, 0.03])), 0.02));
        assert!(close(
            w.at(w.distance(&row([0.03, 0.03, 0.03]))) as f64,
            5.0
        ));
        assert_eq!(w.at(w.distance(&row([0.3, 0.4, 0.5]))), 1.0);
        assert_eq!(w.at(w.distance(&row([0.0, 0.001, 0.0]))), 10.0);
    }

    /// With unit weights the weighted loss is the plain MSE; a row weighted k times counts as
    /// k copies of it.
    #[test]
    fn weighted_mse_counts_a_weight_as_copies() {
        let cfg = crate::config::ModelConfig::default();
        let dims = crate::model::ModelDims {
            obs_dim: 3,
            critic_obs_dim: 3,
            action_dim: 2,
        };
        let policy = crate::model::ActorCritic::new(&cfg, dims, Device::Cpu, 1)
            .unwrap()
            .policy;
        let obs = Tensor::from_slice(&[0.1f32, -0.2, 0.3, 1.0, 0.5, -0.7]).view([2, 3]);
        let act = Tensor::from_slice(&[0.4f32, -0.4, 1.0, 2.0]).view([2, 2]);
        let ones = Tensor::from_slice(&[1f32, 1.0]);
        let plain = mse(&policy, &obs, &act);
        let unit = tch::no_grad(|| weighted_mse(&policy, &obs, &act, &ones).double_value(&[]));
        assert!((plain - unit).abs() < 1e-6, "{plain} vs {unit}");
        let tripled = tch::no_grad(|| {
            weighted_mse(&policy, &obs, &act, &Tensor::from_slice(&[3f32, 1.0])).double_value(&[])
        });
        let copies = Tensor::from_slice(&[0i64, 0, 0, 1]);
        let expanded = mse(
            &policy,
            &obs.index_select(0, &copies),
            &act.index_select(0, &copies),
        );
        assert!((tripled - expanded).abs() < 1e-6, "{tripled} vs {expanded}");
    }
}
