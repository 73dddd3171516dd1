//! Rollout collection: `T` policy steps of the env batch into one chunk, with the behaviour
//! distribution the learner needs for importance ratios and the KL. Buffers are reused from
//! chunk to chunk.

use anyhow::Result;
use learner::model::Policy;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim_core::eval::ArmDriver;
use sim_core::task::rewards::TERM_NAMES;
use sim_core::task::{EpisodeEnd, PoseTrackingEnv};
use tch::{Device, Tensor};
use wbc_net::{ActionStd, Chunk, EpisodeStats, Layout};

pub struct Collector {
    layout: Layout,
    actor_id: u64,
    seq: u64,
    rng: ChaCha8Rng,
    chunk: Chunk,
    /// One step's actions for the env (`[num_envs × action_dim]`), reused across steps.
    actions: Vec<f32>,
    /// `train.arm_driver = "arm-rate"`: the arm's executed actions are the expert's, while
    /// the chunk keeps the policy's samples (their log-probabilities are what PPO reweights).
    arm_driver: Option<ArmDriver>,
}

impl Collector {
    pub fn new(layout: Layout, actor_id: u64, seed: u64) -> Self {
        Self {
            layout,
            actor_id,
            seq: 0,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_AC70),
            chunk: Chunk::zeros(layout, actor_id, 0, 0),
            actions: vec![0f32; layout.num_envs * layout.action_dim],
            arm_driver: None,
        }
    }

    /// From now on the arm is moved by `driver`, not by the policy ([`ArmDriver`]).
    pub fn drive_arm_with(&mut self, driver: ArmDriver) {
        self.arm_driver = Some(driver);
    }

    /// Collects one chunk with `policy` (version `version`) into the reused buffer and lends it
    /// out for sending (no copy of the ~1 MB chunk).
    pub fn collect(
        &mut self,
        env: &mut PoseTrackingEnv,
        policy: &Policy,
        version: u64,
        idle_s: f64,
    ) -> Result<&Chunk> {
        let started = std::time::Instant::now();
        let l = self.layout;
        let (n, od, cd, ad) = (l.num_envs, l.obs_dim, l.critic_obs_dim, l.action_dim);
        let c = &mut self.chunk;
        let actions = &mut self.actions;
        c.actor_id = self.actor_id;
        c.chunk_seq = self.seq;
        c.policy_version = version;
        c.bootstrap_critic_obs.clear();
        c.stats = EpisodeStats::default();
        c.action_std =
            ActionStd::Shared(Vec::<f32>::try_from(policy.std().to_device(Device::Cpu))?);
        for t in 0..l.steps {
            c.obs[t * n * od..(t + 1) * n * od].copy_from_slice(env.observations());
            c.critic_obs[t * n * cd..(t + 1) * n * cd].copy_from_slice(env.critic_observations());
            let obs = Tensor::from_slice(env.observations()).view([n as i64, od as i64]);
            let out = policy.act_with_rng(&obs, &mut self.rng);
            out.actions.copy_data(actions, n * ad);
            c.actions[t * n * ad..(t + 1) * n * ad].copy_from_slice(actions);
            if let Some(driver) = &mut self.arm_driver {
                driver.drive(env, actions);
            }
            out.log_prob
                .copy_data(&mut c.log_probs[t * n..(t + 1) * n], n);
            out.mean
                .copy_data(&mut c.action_mean[t * n * ad..(t + 1) * n * ad], n * ad);
            let step = env.step(actions);
            c.rewards[t * n..(t + 1) * n].copy_from_slice(step.rewards);
            for i in 0..n {
                c.terminated[t * n + i] = step.terminated[i] != 0;
                let trunc = step.truncated[i] != 0;
                c.truncated[t * n + i] = trunc;
                if trunc {
                    c.bootstrap_critic_obs
                        .extend_from_slice(&step.bootstrap_critic_obs[i * cd..(i + 1) * cd]);
                }
            }
        }
        c.last_critic_obs.copy_from_slice(env.critic_observations());
        record_stats(env, &mut c.stats);
        // Busy fraction: collection time over collection plus the idle time before it
        // (waiting for weights, pushing the last chunk); the learner averages it over actors.
        let busy_s = started.elapsed().as_secs_f64();
        c.stats
            .add_sum("perf/actor_busy", busy_s, busy_s + idle_s.max(0.0));
        self.seq += 1;
        Ok(c)
    }
}

/// Episode and command statistics for the learner's logs, and every env's curriculum level
/// (the `terrain_level` series the learner keeps per actor slot for checkpoints).
fn record_stats(env: &mut PoseTrackingEnv, stats: &mut EpisodeStats) {
    for e in env.drain_finished() {
        let ret: f64 = e.reward_terms.iter().sum();
        stats.add("episode/return", ret);
        stats.add("episode/length_s", e.steps as f64 * env.control_dt());
        for (name, v) in TERM_NAMES.iter().zip(e.reward_terms) {
            stats.add(&format!("reward/{name}"), v);
        }
        let end = match e.end {
            EpisodeEnd::TimeOut => "time_out",
            EpisodeEnd::KneeContact => "knee_contact",
            EpisodeEnd::BaseContact => "base_contact",
            EpisodeEnd::PhysicsFailure => "physics_failure",
        };
        for cause in [
            "time_out",
            "knee_contact",
            "base_contact",
            "physics_failure",
        ] {
            stats.add(&format!("end/{cause}"), (cause == end) as u8 as f64);
        }
        stats.add("curriculum/level", e.level as f64);
    }
    for r in env.drain_command_records() {
        match r.errors() {
            Some((p, o)) => {
                stats.add("command/pos_error_m", p);
                stats.add("command/ori_error_deg", o);
                stats.add("command/failed", 0.0);
            }
            None => stats.add("command/failed", 1.0),
        }
    }
    for l in env.levels() {
        stats.push_series("terrain_level", l as f64);
    }
}
