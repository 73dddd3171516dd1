//! Limits, the registered layout, and validation of the small messages (Register, Heartbeat,
//! policy versions, statistics). Chunk validation is in [`crate::chunk`] and
//! [`crate::assemble`].

use std::collections::BTreeMap;

use wbc_proto::v1;
use wbc_proto::PROTOCOL_VERSION;

use crate::Refusal;

/// Size limits. Everything a peer declares is checked against these before anything is
/// allocated for it.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Largest encoded `ChunkPart`; also the server's gRPC decoding limit for requests.
    pub max_part_bytes: usize,
    /// Largest chunk (sum of its tensors' bytes).
    pub max_chunk_bytes: u64,
    /// Most parts per chunk.
    pub max_parts: u32,
    /// Most entries in one statistics map (chunk stats, heartbeat stats).
    pub max_stat_entries: usize,
    /// Most values over all series of a chunk's statistics.
    pub max_series_values: usize,
    /// Longest name (actor name, statistic name, tensor name) in bytes.
    pub max_name_len: usize,
    /// Most environments per actor.
    pub max_envs: u32,
    /// Largest policy update (sum of its tensors' bytes); also the gRPC limit for responses.
    pub max_policy_bytes: u64,
    /// Most tensors in a policy update.
    pub max_policy_tensors: usize,
    /// Highest rank of a policy tensor.
    pub max_rank: usize,
    /// Time a chunk may take from its first to its last part.
    pub chunk_timeout: std::time::Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_part_bytes: 1 << 20,
            max_chunk_bytes: 256 << 20,
            max_parts: 4096,
            max_stat_entries: 256,
            max_series_values: 1 << 16,
            max_name_len: 128,
            max_envs: 1 << 16,
            max_policy_bytes: 256 << 20,
            max_policy_tensors: 1024,
            max_rank: 8,
            chunk_timeout: std::time::Duration::from_secs(60),
        }
    }
}

impl Limits {
    /// The smallest `max_part_bytes` that [`crate::Chunk::to_parts`] can work with (a part must
    /// hold the header and at least one element).
    pub const MIN_PART_BYTES: usize = 1024;

    /// Part size both sides use: the smaller of ours and the peer's (0 = no preference).
    pub fn negotiate_part_bytes(&self, peer: u64) -> usize {
        let ours = self.max_part_bytes.max(Self::MIN_PART_BYTES);
        if peer == 0 {
            ours
        } else {
            ours.min(peer.max(Self::MIN_PART_BYTES as u64).min(usize::MAX as u64) as usize)
        }
    }
}

/// The dimensions a learner hands out at registration: everything of a [`Layout`] but the
/// env count, which comes from the actor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    pub steps: usize,
    pub obs_dim: usize,
    pub critic_obs_dim: usize,
    pub action_dim: usize,
}

impl Dims {
    /// The chunk layout of an actor with `num_envs` envs.
    pub fn layout(&self, num_envs: usize) -> Layout {
        Layout {
            steps: self.steps,
            num_envs,
            obs_dim: self.obs_dim,
            critic_obs_dim: self.critic_obs_dim,
            action_dim: self.action_dim,
        }
    }
}

/// Tensor dimensions of an actor's chunks (`wbc.v1.Layout` with `usize` fields).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Layout {
    /// T
    pub steps: usize,
    /// N
    pub num_envs: usize,
    pub obs_dim: usize,
    pub critic_obs_dim: usize,
    pub action_dim: usize,
}

impl Layout {
    /// Checks the message (every dimension ≥ 1) and converts it.
    pub fn from_proto(l: &v1::Layout) -> Result<Self, Refusal> {
        let layout = Layout {
            steps: l.steps_per_chunk as usize,
            num_envs: l.num_envs as usize,
            obs_dim: l.obs_dim as usize,
            critic_obs_dim: l.critic_obs_dim as usize,
            action_dim: l.action_dim as usize,
        };
        layout.check()?;
        Ok(layout)
    }

    pub fn to_proto(&self) -> v1::Layout {
        v1::Layout {
            obs_dim: self.obs_dim as u32,
            critic_obs_dim: self.critic_obs_dim as u32,
            action_dim: self.action_dim as u32,
            steps_per_chunk: self.steps as u32,
            num_envs: self.num_envs as u32,
        }
    }

    /// Every dimension ≥ 1 and ≤ u32::MAX.
    pub fn check(&self) -> Result<(), Refusal> {
        let dims = [
            ("steps_per_chunk", self.steps),
            ("num_envs", self.num_envs),
            ("obs_dim", self.obs_dim),
            ("critic_obs_dim", self.critic_obs_dim),
            ("action_dim", self.action_dim),
        ];
        for (name, d) in dims {
            if d == 0 || d > u32::MAX as usize {
                return Err(Refusal::InvalidValue {
                    what: format!("layout.{name}"),
                    detail: format!("{d} is not in 1..=u32::MAX"),
                });
            }
        }
        Ok(())
    }

    /// T·N
    pub fn rows(&self) -> usize {
        self.steps * self.num_envs
    }

    /// Upper bound on a chunk's tensor bytes (per-step std, every entry truncated), saturating.
    pub fn max_chunk_bytes(&self) -> u64 {
        let rows = (self.steps as u64).saturating_mul(self.num_envs as u64);
        let (o, c, a) = (
            self.obs_dim as u64,
            self.critic_obs_dim as u64,
            self.action_dim as u64,
        );
        // obs, critic_obs, bootstrap (≤ rows), actions, mean, std, log_prob, reward, 2 flags.
        let per_row = o + 2 * c + 3 * a;
        let f32s = rows
            .saturating_mul(per_row)
            .saturating_add(rows.saturating_mul(2))
            .saturating_add((self.num_envs as u64).saturating_mul(c));
        f32s.saturating_mul(4)
            .saturating_add(rows.saturating_mul(2))
    }

    /// Refuses a layout whose largest chunk would not fit `limits.max_chunk_bytes` (checked once
    /// at registration, so that no valid chunk of the actor is later refused for its size).
    pub fn check_fits(&self, limits: &Limits) -> Result<(), Refusal> {
        self.check()?;
        let size = self.max_chunk_bytes();
        if size > limits.max_chunk_bytes {
            return Err(Refusal::TooLarge {
                what: "chunk layout".into(),
                size,
                limit: limits.max_chunk_bytes,
            });
        }
        Ok(())
    }
}

/// The policy versions a chunk may have been collected with: `current - max_lag ..= current`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VersionWindow {
    pub current: u64,
    pub max_lag: u64,
}

impl VersionWindow {
    pub fn check(&self, got: u64) -> Result<(), Refusal> {
        if got > self.current {
            return Err(Refusal::PolicyTooNew {
                got,
                current: self.current,
            });
        }
        if self.current - got > self.max_lag {
            return Err(Refusal::PolicyTooOld {
                got,
                current: self.current,
                max_lag: self.max_lag,
            });
        }
        Ok(())
    }
}

/// Checks the protocol version.
pub fn check_protocol_version(got: u32) -> Result<(), Refusal> {
    if got != PROTOCOL_VERSION {
        return Err(Refusal::ProtocolVersion {
            got,
            supported: PROTOCOL_VERSION,
        });
    }
    Ok(())
}

/// Checks a name: non-empty, at most `max_len` bytes, no control characters.
pub fn check_name(what: &str, name: &str, max_len: usize) -> Result<(), Refusal> {
    if name.is_empty() {
        return Err(Refusal::Malformed(format!("{what} is empty")));
    }
    if name.len() > max_len {
        return Err(Refusal::TooLarge {
            what: what.to_string(),
            size: name.len() as u64,
            limit: max_len as u64,
        });
    }
    if name.chars().any(char::is_control) {
        return Err(Refusal::Malformed(format!(
            "{what} contains control characters"
        )));
    }
    Ok(())
}

/// Validates a `RegisterRequest`: protocol version, actor name, `1 ..= max_envs` envs, the
/// capability strings.
pub fn validate_register(req: &v1::RegisterRequest, limits: &Limits) -> Result<(), Refusal> {
    check_protocol_version(req.protocol_version)?;
    check_name("actor_name", &req.actor_name, limits.max_name_len)?;
    if req.num_envs == 0 || req.num_envs > limits.max_envs {
        return Err(Refusal::InvalidValue {
            what: "num_envs".into(),
            detail: format!("{} is not in 1..={}", req.num_envs, limits.max_envs),
        });
    }
    if let Some(c) = &req.capabilities {
        for (what, s) in [
            ("capabilities.inference_device", &c.inference_device),
            ("capabilities.hostname", &c.hostname),
        ] {
            if !s.is_empty() {
                check_name(what, s, limits.max_name_len)?;
            }
        }
    }
    Ok(())
}

/// Validates a `name → f64` map (heartbeat stats): entry count, names, finite values.
pub fn validate_scalar_map(
    what: &str,
    map: &BTreeMap<String, f64>,
    limits: &Limits,
) -> Result<(), Refusal> {
    if map.len() > limits.max_stat_entries {
        return Err(Refusal::TooLarge {
            what: what.to_string(),
            size: map.len() as u64,
            limit: limits.max_stat_entries as u64,
        });
    }
    for (name, v) in map {
        check_name(&format!("{what} name"), name, limits.max_name_len)?;
        if !v.is_finite() {
            return Err(Refusal::NonFinite {
                what: format!("{what}[{}]", crate::tensor::tensor_label(name)),
                index: 0,
            });
        }
    }
    Ok(())
}

/// Validates a `HeartbeatRequest`'s statistics (the actor id is the server's to check).
pub fn validate_heartbeat(req: &v1::HeartbeatRequest, limits: &Limits) -> Result<(), Refusal> {
    validate_scalar_map("heartbeat stats", &req.stats, limits)
}

/// Validates chunk statistics: entry counts, names, finite sums, finite non-negative counts,
/// finite series values, at most `max_series_values` values in all.
pub fn validate_episode_stats(s: &v1::EpisodeStats, limits: &Limits) -> Result<(), Refusal> {
    if s.sums.len() > limits.max_stat_entries || s.series.len() > limits.max_stat_entries {
        return Err(Refusal::TooLarge {
            what: "episode stats entries".into(),
            size: s.sums.len().max(s.series.len()) as u64,
            limit: limits.max_stat_entries as u64,
        });
    }
    for (name, v) in &s.sums {
        check_name("stat name", name, limits.max_name_len)?;
        if !v.sum.is_finite() || !v.count.is_finite() {
            return Err(Refusal::NonFinite {
                what: format!("stats.sums[{name}]"),
                index: 0,
            });
        }
        if v.count < 0.0 {
            return Err(Refusal::InvalidValue {
                what: format!("stats.sums[{name}].count"),
                detail: format!("{} < 0", v.count),
            });
        }
    }
    let mut total = 0usize;
    for (name, v) in &s.series {
        check_name("series name", name, limits.max_name_len)?;
        total = total.saturating_add(v.values.len());
        if total > limits.max_series_values {
            return Err(Refusal::TooLarge {
                what: "episode stats series values".into(),
                size: total as u64,
                limit: limits.max_series_values as u64,
            });
        }
        if let Some(i) = v.values.iter().position(|x| !x.is_finite()) {
            return Err(Refusal::NonFinite {
                what: format!("stats.series[{name}]"),
                index: i as u64,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn register(name: &str, envs: u32, version: u32) -> v1::RegisterRequest {
        v1::RegisterRequest {
            actor_name: name.into(),
            num_envs: envs,
            protocol_version: version,
            capabilities: None,
        }
    }

    #[test]
    fn register_checks() {
        let l = Limits::default();
        validate_register(&register("actor-0", 64, PROTOCOL_VERSION), &l).unwrap();
        let e = validate_register(&register("actor-0", 64, 99), &l).unwrap_err();
        assert_eq!(e.reason(), "protocol_version");
        assert_eq!(e.code(), tonic::Code::FailedPrecondition);
        assert_eq!(
            validate_register(&register("", 64, 1), &l)
                .unwrap_err()
                .reason(),
            "malformed"
        );
        assert_eq!(
            validate_register(&register("a\nb", 64, 1), &l)
                .unwrap_err()
                .reason(),
            "malformed"
        );
        assert_eq!(
            validate_register(&register(&"x".repeat(500), 64, 1), &l)
                .unwrap_err()
                .reason(),
            "too_large"
        );
        assert_eq!(
            validate_register(&register("a", 0, 1), &l)
                .unwrap_err()
                .reason(),
            "invalid_value"
        );
        assert_eq!(
            validate_register(&register("a", u32::MAX, 1), &l)
                .unwrap_err()
                .reason(),
            "invalid_value"
        );
    }

    #[test]
    fn version_window() {
        let w = VersionWindow {
            current: 10,
            max_lag: 2,
        };
        w.check(10).unwrap();
        w.check(8).unwrap();
        assert_eq!(w.check(11).unwrap_err().reason(), "policy_too_new");
        assert_eq!(w.check(7).unwrap_err().reason(), "policy_too_old");
        let w = VersionWindow {
            current: 0,
            max_lag: 0,
        };
        w.check(0).unwrap();
    }

    #[test]
    fn layout_limits() {
        let layout = Layout {
            steps: 24,
            num_envs: 64,
            obs_dim: 54,
            critic_obs_dim: 60,
            action_dim: 18,
        };
        layout.check_fits(&Limits::default()).unwrap();
        let small = Limits {
            max_chunk_bytes: 1000,
            ..Limits::default()
        };
        assert_eq!(layout.check_fits(&small).unwrap_err().reason(), "too_large");
        let huge = Layout {
            steps: u32::MAX as usize,
            num_envs: u32::MAX as usize,
            ..layout
        };
        assert_eq!(
            huge.check_fits(&Limits::default()).unwrap_err().reason(),
            "too_large"
        );
        let bad = v1::Layout {
            obs_dim: 0,
            ..layout.to_proto()
        };
        assert!(Layout::from_proto(&bad).is_err());
        assert_eq!(Layout::from_proto(&layout.to_proto()).unwrap(), layout);
    }

    #[test]
    fn stats() {
        let l = Limits::default();
        let mut s = v1::EpisodeStats::default();
        s.sums.insert(
            "reward".into(),
            v1::StatSum {
                sum: 1.0,
                count: 2.0,
            },
        );
        s.series.insert(
            "terrain_level".into(),
            v1::Values {
                values: vec![0.0, 3.0],
            },
        );
        validate_episode_stats(&s, &l).unwrap();
        s.series.insert(
            "bad".into(),
            v1::Values {
                values: vec![f64::NAN],
            },
        );
        assert_eq!(
            validate_episode_stats(&s, &l).unwrap_err().reason(),
            "non_finite"
        );
        s.series.remove("bad");
        s.sums.insert(
            "neg".into(),
            v1::StatSum {
                sum: 1.0,
                count: -1.0,
            },
        );
        assert_eq!(
            validate_episode_stats(&s, &l).unwrap_err().reason(),
            "invalid_value"
        );
        let mut m = BTreeMap::new();
        m.insert("steps_per_s".to_string(), f64::INFINITY);
        assert_eq!(
            validate_scalar_map("hb", &m, &l).unwrap_err().reason(),
            "non_finite"
        );
    }

    #[test]
    fn negotiate() {
        let l = Limits::default();
        assert_eq!(l.negotiate_part_bytes(0), 1 << 20);
        assert_eq!(l.negotiate_part_bytes(4096), 4096);
        assert_eq!(l.negotiate_part_bytes(1), Limits::MIN_PART_BYTES);
        assert_eq!(l.negotiate_part_bytes(u64::MAX), 1 << 20);
    }
}
