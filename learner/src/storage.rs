//! Rollout storage and generalized advantage estimation.
//!
//! A [`Rollout`] is the learner's unit of input: `T` steps × `N` environments of transitions. The
//! local runner fills it step by step; the distributed layer fills it from network chunks (any
//! order, any split of the environments into contiguous ranges) with [`Rollout::write_step`] or
//! [`Rollout::write_host_step`], then hands it to [`crate::ppo::Ppo::update`].
//!
//! What a transition carries, and why:
//! - `obs`, `critic_obs` (asymmetric actor-critic: the critic may see privileged state);
//! - `actions` and the behaviour policy's `log_prob`, `action_mean`, `action_std`. The importance
//!   ratio and the KL for the adaptive learning rate are taken against the policy that actually
//!   acted, so data produced by an older policy version (a lagging actor) is handled correctly;
//! - `reward`, `terminated` (a true terminal state: no bootstrap) and `truncated` (a time-out:
//!   the episode was cut, the state was not terminal) with, for truncated environments, the
//!   critic observation of the state the episode was cut in (`bootstrap_critic_obs`, taken before
//!   the environment reset), so the return can be bootstrapped with V(s_T);
//! - after the last step, `last_critic_obs` (the critic observation after step T−1) to
//!   bootstrap the tail of every trajectory.
//!
//! Values are not stored: the learner evaluates the current critic on all critic observations
//! at the start of the update (one batched pass). For the local runner that equals rsl_rl's
//! collection-time values (the critic does not change while collecting); for lagged data it is
//! the better baseline, and it is also the reference for the clipped value loss.
use tch::{Device, Kind, Tensor};

use crate::error::{Error, Result};

/// Dimensions of a rollout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RolloutSpec {
    pub num_steps: usize,
    pub num_envs: usize,
    pub obs_dim: usize,
    pub critic_obs_dim: usize,
    pub action_dim: usize,
}

impl RolloutSpec {
    pub fn batch_size(&self) -> usize {
        self.num_steps * self.num_envs
    }
}

/// One step of data for `n` consecutive environments (device tensors, float32 unless noted).
#[derive(Debug)]
pub struct StepData {
    /// `[n, obs_dim]` observations the actions were taken in.
    pub obs: Tensor,
    /// `[n, critic_obs_dim]`.
    pub critic_obs: Tensor,
    /// `[n, A]` actions as sampled (before any clipping/scaling by the environment).
    pub actions: Tensor,
    /// `[n]` behaviour log-probabilities of `actions`.
    pub log_prob: Tensor,
    /// `[n, A]` behaviour mean.
    pub action_mean: Tensor,
    /// `[n, A]` (or `[A]`) behaviour std.
    pub action_std: Tensor,
    /// `[n]` reward received for the step.
    pub reward: Tensor,
    /// `[n]` bool or 0/1: the step ended in a terminal state.
    pub terminated: Tensor,
    /// `[n]` bool or 0/1: the episode was cut by a time limit after this step.
    pub truncated: Tensor,
    /// `[n, critic_obs_dim]` critic observation of the final (pre-reset) state; rows are read
    /// only where `truncated`. Required when any env is truncated.
    pub bootstrap_critic_obs: Option<Tensor>,
}

/// [`StepData`] as host slices (row-major), for data that arrives from the network.
#[derive(Debug, Clone, Copy)]
pub struct HostStep<'a> {
    pub obs: &'a [f32],
    pub critic_obs: &'a [f32],
    pub actions: &'a [f32],
    pub log_prob: &'a [f32],
    pub action_mean: &'a [f32],
    pub action_std: &'a [f32],
    pub reward: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    /// `[n * critic_obs_dim]`, or empty when no env is truncated.
    pub bootstrap_critic_obs: &'a [f32],
}

/// Fixed-size on-device storage for `T × N` transitions.
#[derive(Debug)]
pub struct Rollout {
    spec: RolloutSpec,
    device: Device,
    /// `[T, N, obs_dim]`
    pub obs: Tensor,
    /// `[T, N, critic_obs_dim]`
    pub critic_obs: Tensor,
    /// `[T, N, A]`
    pub actions: Tensor,
    /// `[T, N]`
    pub log_probs: Tensor,
    /// `[T, N, A]`
    pub action_mean: Tensor,
    /// `[T, N, A]`
    pub action_std: Tensor,
    /// `[T, N]`
    pub rewards: Tensor,
    /// `[T, N]` 0/1
    pub terminated: Tensor,
    /// `[T, N]` 0/1
    pub truncated: Tensor,
    /// `[N, critic_obs_dim]` critic observation after the last step.
    pub last_critic_obs: Tensor,
    /// Flat indices `t·N + n` of truncated transitions and their bootstrap observations.
    bootstrap_index: Vec<Tensor>,
    bootstrap_obs: Vec<Tensor>,
    /// Environments written per step and for `last_critic_obs` (completeness check).
    written: Vec<usize>,
    last_written: usize,
}

impl Rollout {
    pub fn new(spec: RolloutSpec, device: Device) -> Result<Self> {
        if spec.num_steps == 0
            || spec.num_envs == 0
            || spec.obs_dim == 0
            || spec.critic_obs_dim == 0
            || spec.action_dim == 0
        {
            return Err(Error::Config(format!(
                "rollout dimensions must be positive, got {spec:?}"
            )));
        }
        let (t, n) = (spec.num_steps as i64, spec.num_envs as i64);
        let f = (Kind::Float, device);
        Ok(Rollout {
            obs: Tensor::zeros([t, n, spec.obs_dim as i64], f),
            critic_obs: Tensor::zeros([t, n, spec.critic_obs_dim as i64], f),
            actions: Tensor::zeros([t, n, spec.action_dim as i64], f),
            log_probs: Tensor::zeros([t, n], f),
            action_mean: Tensor::zeros([t, n, spec.action_dim as i64], f),
            action_std: Tensor::ones([t, n, spec.action_dim as i64], f),
            rewards: Tensor::zeros([t, n], f),
            terminated: Tensor::zeros([t, n], f),
            truncated: Tensor::zeros([t, n], f),
            last_critic_obs: Tensor::zeros([n, spec.critic_obs_dim as i64], f),
            bootstrap_index: Vec::new(),
            bootstrap_obs: Vec::new(),
            written: vec![0; spec.num_steps],
            last_written: 0,
            spec,
            device,
        })
    }

    pub fn spec(&self) -> RolloutSpec {
        self.spec
    }

    pub fn device(&self) -> Device {
        self.device
    }

    /// Forgets what was written (the buffers are reused; contents are overwritten by the next fill).
    pub fn clear(&mut self) {
        self.written.iter_mut().for_each(|w| *w = 0);
        self.last_written = 0;
        self.bootstrap_index.clear();
        self.bootstrap_obs.clear();
    }

    fn check_range(&self, what: &str, env_offset: usize, n: usize) -> Result<()> {
        if n == 0 || env_offset + n > self.spec.num_envs {
            return Err(Error::Data(format!(
                "{what}: envs {env_offset}..{} outside 0..{}",
                env_offset + n,
                self.spec.num_envs
            )));
        }
        Ok(())
    }

    /// Writes step `t` for environments `env_offset .. env_offset + n` (n from `data.obs`).
    /// Each (step, env) cell must be written once per fill.
    pub fn write_step(&mut self, t: usize, env_offset: usize, data: &StepData) -> Result<()> {
        let s = self.spec;
        if t >= s.num_steps {
            return Err(Error::Data(format!("step {t} outside 0..{}", s.num_steps)));
        }
        let n = data.obs.size().first().copied().unwrap_or(0) as usize;
        self.check_range("write_step", env_offset, n)?;
        let (ni, a) = (n as i64, s.action_dim as i64);
        let expect = |name: &str, x: &Tensor, shape: &[i64]| -> Result<()> {
            if x.size() != shape {
                return Err(Error::Data(format!(
                    "step data {name}: shape {:?}, expected {shape:?}",
                    x.size()
                )));
            }
            Ok(())
        };
        expect("obs", &data.obs, &[ni, s.obs_dim as i64])?;
        expect(
            "critic_obs",
            &data.critic_obs,
            &[ni, s.critic_obs_dim as i64],
        )?;
        expect("actions", &data.actions, &[ni, a])?;
        expect("log_prob", &data.log_prob, &[ni])?;
        expect("action_mean", &data.action_mean, &[ni, a])?;
        if data.action_std.size() != [a] {
            expect("action_std", &data.action_std, &[ni, a])?;
        }
        expect("reward", &data.reward, &[ni])?;
        expect("terminated", &data.terminated, &[ni])?;
        expect("truncated", &data.truncated, &[ni])?;

        let (ti, off) = (t as i64, env_offset as i64);
        let cell = |dst: &Tensor| dst.get(ti).narrow(0, off, ni);
        tch::no_grad(|| -> Result<()> {
            cell(&self.obs).copy_(&data.obs);
            cell(&self.critic_obs).copy_(&data.critic_obs);
            cell(&self.actions).copy_(&data.actions);
            cell(&self.log_probs).copy_(&data.log_prob);
            cell(&self.action_mean).copy_(&data.action_mean);
            cell(&self.action_std).copy_(&data.action_std);
            cell(&self.rewards).copy_(&data.reward);
            cell(&self.terminated).copy_(&data.terminated.to_kind(Kind::Float));
            let truncated = data.truncated.to_kind(Kind::Float).to_device(self.device);
            cell(&self.truncated).copy_(&truncated);
            let rows = truncated.gt(0.5).nonzero().squeeze_dim(1);
            if rows.numel() > 0 {
                let boot = data.bootstrap_critic_obs.as_ref().ok_or_else(|| {
                    Error::Data(format!(
                        "step {t}: {} env(s) truncated but no bootstrap_critic_obs given",
                        rows.numel()
                    ))
                })?;
                expect("bootstrap_critic_obs", boot, &[ni, s.critic_obs_dim as i64])?;
                let boot = boot.to_device(self.device);
                self.bootstrap_obs
                    .push(boot.index_select(0, &rows).to_kind(Kind::Float));
                self.bootstrap_index
                    .push(rows + (ti * s.num_envs as i64 + off));
            }
            Ok(())
        })?;
        self.written[t] += n;
        Ok(())
    }

    /// [`Rollout::write_step`] from host slices; `n` is inferred from `reward.len()`.
    pub fn write_host_step(&mut self, t: usize, env_offset: usize, h: &HostStep<'_>) -> Result<()> {
        let s = self.spec;
        let n = h.reward.len();
        let dev = self.device;
        let mat = |name: &str, v: &[f32], cols: usize| -> Result<Tensor> {
            if v.len() != n * cols {
                return Err(Error::Data(format!(
                    "host step {name}: {} values, expected {n}×{cols}",
                    v.len()
                )));
            }
            Ok(Tensor::from_slice(v)
                .view([n as i64, cols as i64])
                .to_device(dev))
        };
        let flags = |name: &str, v: &[bool]| -> Result<Tensor> {
            if v.len() != n {
                return Err(Error::Data(format!(
                    "host step {name}: {} values, expected {n}",
                    v.len()
                )));
            }
            let f: Vec<f32> = v.iter().map(|&b| b as u8 as f32).collect();
            Ok(Tensor::from_slice(&f).to_device(dev))
        };
        let any_trunc = h.truncated.iter().any(|&b| b);
        let data = StepData {
            obs: mat("obs", h.obs, s.obs_dim)?,
            critic_obs: mat("critic_obs", h.critic_obs, s.critic_obs_dim)?,
            actions: mat("actions", h.actions, s.action_dim)?,
            log_prob: mat("log_prob", h.log_prob, 1)?.view([n as i64]),
            action_mean: mat("action_mean", h.action_mean, s.action_dim)?,
            action_std: if h.action_std.len() == s.action_dim && n != 1 {
                Tensor::from_slice(h.action_std).to_device(dev)
            } else {
                mat("action_std", h.action_std, s.action_dim)?
            },
            reward: mat("reward", h.reward, 1)?.view([n as i64]),
            terminated: flags("terminated", h.terminated)?,
            truncated: flags("truncated", h.truncated)?,
            bootstrap_critic_obs: if any_trunc {
                Some(mat(
                    "bootstrap_critic_obs",
                    h.bootstrap_critic_obs,
                    s.critic_obs_dim,
                )?)
            } else {
                None
            },
        };
        self.write_step(t, env_offset, &data)
    }

    /// Sets the critic observation after the last step for environments `env_offset ..`.
    pub fn set_last_critic_obs(&mut self, env_offset: usize, critic_obs: &Tensor) -> Result<()> {
        let n = critic_obs.size().first().copied().unwrap_or(0) as usize;
        self.check_range("set_last_critic_obs", env_offset, n)?;
        if critic_obs.size() != [n as i64, self.spec.critic_obs_dim as i64] {
            return Err(Error::Data(format!(
                "last_critic_obs: shape {:?}",
                critic_obs.size()
            )));
        }
        tch::no_grad(|| {
            self.last_critic_obs
                .narrow(0, env_offset as i64, n as i64)
                .copy_(critic_obs)
        });
        self.last_written += n;
        Ok(())
    }

    pub fn is_complete(&self) -> bool {
        self.written.iter().all(|&w| w == self.spec.num_envs)
            && self.last_written == self.spec.num_envs
    }

    /// Errors unless every step and the final critic observation were written for all envs.
    pub fn check_complete(&self) -> Result<()> {
        if let Some(t) = self.written.iter().position(|&w| w != self.spec.num_envs) {
            return Err(Error::Data(format!(
                "rollout incomplete: step {t} has {} of {} envs written",
                self.written[t], self.spec.num_envs
            )));
        }
        if self.last_written != self.spec.num_envs {
            return Err(Error::Data(format!(
                "rollout incomplete: last_critic_obs has {} of {} envs",
                self.last_written, self.spec.num_envs
            )));
        }
        Ok(())
    }

    /// `(flat indices [K] int64, critic observations [K, critic_obs_dim])` of truncated transitions.
    pub fn bootstrap(&self) -> (Tensor, Tensor) {
        if self.bootstrap_index.is_empty() {
            return (
                Tensor::zeros([0], (Kind::Int64, self.device)),
                Tensor::zeros(
                    [0, self.spec.critic_obs_dim as i64],
                    (Kind::Float, self.device),
                ),
            );
        }
        (
            Tensor::cat(&self.bootstrap_index, 0),
            Tensor::cat(&self.bootstrap_obs, 0),
        )
    }
}

/// Generalized advantage estimation (Schulman et al. 2016) with terminations and time-outs.
///
/// All inputs are `[T, N]` except `last_values` `[N]`; `bootstrap_values[t, n]` is V(s_final) of
/// the state an episode was cut in and is read only where `truncated[t, n]`.
///
/// ```text
/// next_V_t = bootstrap_values_t           if truncated_t
///          = V_{t+1}  (last_values at t = T−1)   otherwise
/// δ_t      = r_t + γ · (1 − terminated_t) · next_V_t − V_t
/// A_t      = δ_t + γλ · (1 − done_t) · A_{t+1},      done = terminated ∨ truncated
/// R_t      = A_t + V_t
/// ```
///
/// A time-out therefore bootstraps from the value of the state the episode was actually cut in
/// and stops the trace (the next row of the buffer belongs to a new episode). This equals
/// rsl_rl's `r += γ·V·time_out` trick, except that rsl_rl uses V(s_t) of the pre-step state as a
/// stand-in for V(s_{t+1}); we have the real final observation, so we use it. A step that is both
/// terminated and truncated counts as terminated.
#[allow(clippy::too_many_arguments)]
pub fn compute_gae(
    rewards: &Tensor,
    values: &Tensor,
    last_values: &Tensor,
    terminated: &Tensor,
    truncated: &Tensor,
    bootstrap_values: &Tensor,
    gamma: f64,
    lam: f64,
) -> (Tensor, Tensor) {
    tch::no_grad(|| {
        let t_len = rewards.size()[0];
        let advantages = rewards.zeros_like();
        let mut next_adv = last_values.zeros_like();
        for t in (0..t_len).rev() {
            let next_v = if t == t_len - 1 {
                last_values.shallow_clone()
            } else {
                values.get(t + 1)
            };
            let trunc = truncated.get(t);
            let term = terminated.get(t);
            let next_v = &next_v + (bootstrap_values.get(t) - &next_v) * &trunc;
            let not_term = 1.0 - &term;
            let not_done = &not_term * (1.0 - &trunc);
            let delta = rewards.get(t) + &not_term * &next_v * gamma - values.get(t);
            next_adv = delta + not_done * &next_adv * (gamma * lam);
            advantages.get(t).copy_(&next_adv);
        }
        let returns = &advantages + values;
        (advantages, returns)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t2(v: &[f32], t: i64, n: i64) -> Tensor {
        Tensor::from_slice(v).view([t, n])
    }

    /// One env, four steps: step 1 is a time-out (bootstrap V=10), step 3 terminates.
    /// Second env: plain continuation into last_values.
    #[test]
    fn gae_hand_computation_with_terminations_and_truncations() {
        let (g, l) = (0.9f64, 0.5f64);
        // rows = time, cols = env
        let r = t2(&[1.0, 1.0, 2.0, 0.0, 3.0, 0.0, 4.0, 1.0], 4, 2);
        let v = t2(&[0.5, 0.1, 1.0, 0.2, 2.0, 0.3, 3.0, 0.4], 4, 2);
        let term = t2(&[0., 0., 0., 0., 0., 0., 1., 0.], 4, 2);
        let trunc = t2(&[0., 0., 1., 0., 0., 0., 0., 0.], 4, 2);
        let boot = t2(&[0., 0., 10., 0., 0., 0., 0., 0.], 4, 2);
        let last = Tensor::from_slice(&[7.0f32, 5.0]);
        let (adv, ret) = compute_gae(&r, &v, &last, &term, &trunc, &boot, g, l);

        // env 0, by hand (backwards):
        // t=3 terminated: δ3 = 4 − 3 = 1; A3 = 1
        // t=2: δ2 = 3 + 0.9·3 − 2 = 3.7; A2 = 3.7 + 0.45·1 = 4.15
        // t=1 truncated: δ1 = 2 + 0.9·10 − 1 = 10; A1 = 10 (trace cut)
        // t=0: δ0 = 1 + 0.9·1 − 0.5 = 1.4; A0 = 1.4 + 0.45·10 = 5.9
        let e0 = [5.9, 10.0, 4.15, 1.0];
        // env 1: δ = r + 0.9·V' − V with V' the next value (last = 5)
        // t=3: 1 + 4.5 − 0.4 = 5.1;            A3 = 5.1
        // t=2: 0 + 0.36 − 0.3 = 0.06;          A2 = 0.06 + 0.45·5.1 = 2.355
        // t=1: 0 + 0.27 − 0.2 = 0.07;          A1 = 0.07 + 0.45·2.355 = 1.12975
        // t=0: 1 + 0.18 − 0.1 = 1.08;          A0 = 1.08 + 0.45·1.12975 = 1.5883875
        let e1 = [1.5883875, 1.12975, 2.355, 5.1];
        for t in 0..4 {
            let a0 = adv.double_value(&[t, 0]);
            let a1 = adv.double_value(&[t, 1]);
            assert!(
                (a0 - e0[t as usize]).abs() < 1e-5,
                "env0 t{t}: {a0} vs {}",
                e0[t as usize]
            );
            assert!(
                (a1 - e1[t as usize]).abs() < 1e-5,
                "env1 t{t}: {a1} vs {}",
                e1[t as usize]
            );
            let r0 = ret.double_value(&[t, 0]);
            assert!((r0 - (e0[t as usize] + v.double_value(&[t, 0]))).abs() < 1e-5);
        }
    }

    #[test]
    fn terminated_and_truncated_counts_as_terminated() {
        let r = t2(&[1.0], 1, 1);
        let v = t2(&[0.0], 1, 1);
        let one = t2(&[1.0], 1, 1);
        let (adv, _) = compute_gae(
            &r,
            &v,
            &Tensor::from_slice(&[5.0f32]),
            &one,
            &one,
            &t2(&[9.0], 1, 1),
            0.99,
            0.95,
        );
        assert!((adv.double_value(&[0, 0]) - 1.0).abs() < 1e-6);
    }

    fn spec() -> RolloutSpec {
        RolloutSpec {
            num_steps: 2,
            num_envs: 3,
            obs_dim: 2,
            critic_obs_dim: 1,
            action_dim: 1,
        }
    }

    #[test]
    fn rollout_fill_in_chunks_and_bootstrap_rows() {
        let mut ro = Rollout::new(spec(), Device::Cpu).unwrap();
        for t in 0..2 {
            // envs 0..2 then 2..3
            for (off, n) in [(0usize, 2usize), (2, 1)] {
                let trunc: Vec<bool> = (0..n).map(|i| t == 1 && off + i == 1).collect();
                let boot: Vec<f32> = (0..n).map(|i| 100.0 + (off + i) as f32).collect();
                let obs: Vec<f32> = vec![t as f32; 2 * n];
                let ones = vec![1.0f32; n];
                ro.write_host_step(
                    t,
                    off,
                    &HostStep {
                        obs: &obs,
                        critic_obs: &ones,
                        actions: &ones,
                        log_prob: &ones,
                        action_mean: &ones,
                        action_std: &ones,
                        reward: &ones,
                        terminated: &vec![false; n],
                        truncated: &trunc,
                        bootstrap_critic_obs: &boot,
                    },
                )
                .unwrap();
            }
        }
        assert!(!ro.is_complete());
        assert!(ro
            .check_complete()
            .unwrap_err()
            .to_string()
            .contains("last_critic_obs"));
        ro.set_last_critic_obs(0, &Tensor::zeros([3, 1], (Kind::Float, Device::Cpu)))
            .unwrap();
        ro.check_complete().unwrap();
        let (idx, obs) = ro.bootstrap();
        assert_eq!(Vec::<i64>::try_from(&idx).unwrap(), vec![3 + 1]);
        assert_eq!(obs.double_value(&[0, 0]), 101.0);
        assert_eq!(ro.truncated.double_value(&[1, 1]), 1.0);
        assert_eq!(ro.obs.double_value(&[1, 2, 0]), 1.0);
        // Missing bootstrap data for a truncated env is an error.
        let bad = ro.write_host_step(
            0,
            0,
            &HostStep {
                obs: &[0.0; 2],
                critic_obs: &[0.0],
                actions: &[0.0],
                log_prob: &[0.0],
                action_mean: &[0.0],
                action_std: &[1.0],
                reward: &[0.0],
                terminated: &[false],
                truncated: &[true],
                bootstrap_critic_obs: &[],
            },
        );
        assert!(bad.is_err());
    }
}
