//! The owned, typed rollout chunk and its split into `ChunkPart`s.
//!
//! Shapes (row-major, T = steps, N = envs, K = number of truncated entries):
//!
//! | field | dtype | shape |
//! |---|---|---|
//! | `obs` | f32 | `[T, N, obs_dim]` |
//! | `critic_obs` | f32 | `[T, N, critic_obs_dim]` |
//! | `actions` | f32 | `[T, N, action_dim]` |
//! | `log_probs` | f32 | `[T, N]` |
//! | `action_mean` | f32 | `[T, N, action_dim]` |
//! | `action_std` | f32 | `[action_dim]` or `[T, N, action_dim]`, every value > 0 |
//! | `rewards` | f32 | `[T, N]` |
//! | `terminated`, `truncated` | u8 (0/1) | `[T, N]` |
//! | `bootstrap_critic_obs` | f32 | `[K, critic_obs_dim]`: the pre-reset critic observation of each truncated entry, in row-major `(t, n)` order |
//! | `last_critic_obs` | f32 | `[N, critic_obs_dim]` |

use std::collections::BTreeMap;

use bytes::Bytes;
use prost::Message;
use wbc_proto::v1::{self, ChunkField, ChunkHeader, ChunkPart, DType, TensorPiece, TensorSpec};

use crate::tensor::f32_to_le_bytes;
use crate::validate::{validate_episode_stats, Layout, Limits};
use crate::Refusal;

/// Behaviour-policy standard deviation: one vector for the whole chunk (a state-independent std
/// that did not change during collection) or one per transition.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionStd {
    /// `[action_dim]`
    Shared(Vec<f32>),
    /// `[T, N, action_dim]`
    PerStep(Vec<f32>),
}

impl ActionStd {
    pub fn as_slice(&self) -> &[f32] {
        match self {
            ActionStd::Shared(v) | ActionStd::PerStep(v) => v,
        }
    }

    /// The std of step `t` as the learner's `HostStep` wants it: `[A]` (shared) or `[N·A]`.
    pub fn step(&self, t: usize, layout: &Layout) -> &[f32] {
        match self {
            ActionStd::Shared(v) => v,
            ActionStd::PerStep(v) => {
                let row = layout.num_envs * layout.action_dim;
                &v[t * row..(t + 1) * row]
            }
        }
    }
}

/// A sum and a count (the learner averages `sum / count` over chunks).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StatSum {
    pub sum: f64,
    pub count: f64,
}

/// Episode statistics of a chunk: named sums/counts, and named series (such as the curriculum
/// level of every env).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeStats {
    pub sums: BTreeMap<String, StatSum>,
    pub series: BTreeMap<String, Vec<f64>>,
}

impl EpisodeStats {
    /// Adds one observation of `name`.
    pub fn add(&mut self, name: &str, value: f64) {
        self.add_sum(name, value, 1.0);
    }

    pub fn add_sum(&mut self, name: &str, sum: f64, count: f64) {
        let e = self.sums.entry(name.to_string()).or_default();
        e.sum += sum;
        e.count += count;
    }

    pub fn push_series(&mut self, name: &str, value: f64) {
        self.series.entry(name.to_string()).or_default().push(value);
    }

    /// `sum / count`, or `None` when there is no count.
    pub fn mean(&self, name: &str) -> Option<f64> {
        self.sums
            .get(name)
            .filter(|s| s.count > 0.0)
            .map(|s| s.sum / s.count)
    }

    /// Adds `other`'s sums and appends its series.
    pub fn merge(&mut self, other: &EpisodeStats) {
        for (k, v) in &other.sums {
            self.add_sum(k, v.sum, v.count);
        }
        for (k, v) in &other.series {
            self.series
                .entry(k.clone())
                .or_default()
                .extend_from_slice(v);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.sums.is_empty() && self.series.is_empty()
    }

    pub fn to_proto(&self) -> v1::EpisodeStats {
        v1::EpisodeStats {
            sums: self
                .sums
                .iter()
                .map(|(k, v)| {
                    (
                        k.clone(),
                        v1::StatSum {
                            sum: v.sum,
                            count: v.count,
                        },
                    )
                })
                .collect(),
            series: self
                .series
                .iter()
                .map(|(k, v)| (k.clone(), v1::Values { values: v.clone() }))
                .collect(),
        }
    }

    /// Converts after validating (names, finite values, sizes).
    pub fn from_proto(p: v1::EpisodeStats, limits: &Limits) -> Result<Self, Refusal> {
        validate_episode_stats(&p, limits)?;
        Ok(EpisodeStats {
            sums: p
                .sums
                .into_iter()
                .map(|(k, v)| {
                    (
                        k,
                        StatSum {
                            sum: v.sum,
                            count: v.count,
                        },
                    )
                })
                .collect(),
            series: p.series.into_iter().map(|(k, v)| (k, v.values)).collect(),
        })
    }
}

/// One rollout chunk: `T` steps of `N` environments, owned and typed. See the module docs for the
/// shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct Chunk {
    pub actor_id: u64,
    /// Strictly increasing per actor (the learner refuses repeats).
    pub chunk_seq: u64,
    /// The policy version the chunk was collected with.
    pub policy_version: u64,
    pub layout: Layout,
    pub obs: Vec<f32>,
    pub critic_obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub action_mean: Vec<f32>,
    pub action_std: ActionStd,
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// `[K, critic_obs_dim]`, one row per `truncated` entry in row-major `(t, n)` order.
    pub bootstrap_critic_obs: Vec<f32>,
    pub last_critic_obs: Vec<f32>,
    pub stats: EpisodeStats,
}

/// The slices of one step of a chunk (the fields of the learner's `HostStep`).
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    pub obs: &'a [f32],
    pub critic_obs: &'a [f32],
    pub actions: &'a [f32],
    pub log_prob: &'a [f32],
    pub action_mean: &'a [f32],
    /// `[A]` (shared) or `[N·A]`.
    pub action_std: &'a [f32],
    pub reward: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
}

/// A tensor's payload while encoding.
pub(crate) enum Payload<'a> {
    F32(&'a [f32]),
    Flags(&'a [bool]),
}

/// Worst-case protobuf overhead of one `TensorPiece` inside a `ChunkPart` besides its data:
/// the piece's key and length (1 + 5), `tensor` (1 + 5), `offset` (1 + 10), `data`'s key and
/// length (1 + 5).
pub const PIECE_OVERHEAD: usize = 29;

impl Chunk {
    /// A chunk of zeros (shared std of ones, nothing truncated) to fill in place.
    pub fn zeros(layout: Layout, actor_id: u64, chunk_seq: u64, policy_version: u64) -> Self {
        let rows = layout.rows();
        Chunk {
            actor_id,
            chunk_seq,
            policy_version,
            layout,
            obs: vec![0.0; rows * layout.obs_dim],
            critic_obs: vec![0.0; rows * layout.critic_obs_dim],
            actions: vec![0.0; rows * layout.action_dim],
            log_probs: vec![0.0; rows],
            action_mean: vec![0.0; rows * layout.action_dim],
            action_std: ActionStd::Shared(vec![1.0; layout.action_dim]),
            rewards: vec![0.0; rows],
            terminated: vec![false; rows],
            truncated: vec![false; rows],
            bootstrap_critic_obs: Vec::new(),
            last_critic_obs: vec![0.0; layout.num_envs * layout.critic_obs_dim],
            stats: EpisodeStats::default(),
        }
    }

    /// K: the number of truncated entries (= rows of `bootstrap_critic_obs`).
    pub fn num_truncated(&self) -> usize {
        self.truncated.iter().filter(|&&b| b).count()
    }

    /// Slices of step `t` (panics if `t >= layout.steps` or the chunk's shapes are wrong; both are
    /// guaranteed for a chunk from [`crate::ChunkAssembler`]).
    pub fn step(&self, t: usize) -> StepView<'_> {
        let l = &self.layout;
        let n = l.num_envs;
        fn cut<T>(v: &[T], t: usize, width: usize) -> &[T] {
            &v[t * width..(t + 1) * width]
        }
        StepView {
            obs: cut(&self.obs, t, n * l.obs_dim),
            critic_obs: cut(&self.critic_obs, t, n * l.critic_obs_dim),
            actions: cut(&self.actions, t, n * l.action_dim),
            log_prob: cut(&self.log_probs, t, n),
            action_mean: cut(&self.action_mean, t, n * l.action_dim),
            action_std: self.action_std.step(t, l),
            reward: cut(&self.rewards, t, n),
            terminated: cut(&self.terminated, t, n),
            truncated: cut(&self.truncated, t, n),
        }
    }

    /// `(flat index t·N + n, critic observation)` of every truncated entry.
    pub fn bootstrap_rows(&self) -> impl Iterator<Item = (usize, &[f32])> + '_ {
        let c = self.layout.critic_obs_dim;
        self.truncated
            .iter()
            .enumerate()
            .filter(|(_, &b)| b)
            .map(|(i, _)| i)
            .zip(self.bootstrap_critic_obs.chunks_exact(c))
    }

    /// The bootstrap observations of step `t` as a dense `[N·critic_obs_dim]` block (zeros where
    /// not truncated), or an empty vector when no env of step `t` is truncated — the learner's
    /// `HostStep::bootstrap_critic_obs` convention.
    pub fn dense_bootstrap_step(&self, t: usize) -> Vec<f32> {
        let (n, c) = (self.layout.num_envs, self.layout.critic_obs_dim);
        let range = t * n..(t + 1) * n;
        let mut out = Vec::new();
        for (flat, row) in self.bootstrap_rows() {
            if range.contains(&flat) {
                if out.is_empty() {
                    out = vec![0.0; n * c];
                }
                let e = flat - range.start;
                out[e * c..(e + 1) * c].copy_from_slice(row);
            }
        }
        out
    }

    /// The tensors in wire order. `bootstrap_critic_obs` is left out when K = 0.
    pub(crate) fn payloads(&self) -> Vec<(ChunkField, Vec<u64>, Payload<'_>)> {
        let l = &self.layout;
        let (t, n) = (l.steps as u64, l.num_envs as u64);
        let (o, c, a) = (
            l.obs_dim as u64,
            l.critic_obs_dim as u64,
            l.action_dim as u64,
        );
        let std_shape = match &self.action_std {
            ActionStd::Shared(_) => vec![a],
            ActionStd::PerStep(_) => vec![t, n, a],
        };
        let mut v = vec![
            (ChunkField::Obs, vec![t, n, o], Payload::F32(&self.obs)),
            (
                ChunkField::CriticObs,
                vec![t, n, c],
                Payload::F32(&self.critic_obs),
            ),
            (
                ChunkField::Actions,
                vec![t, n, a],
                Payload::F32(&self.actions),
            ),
            (
                ChunkField::LogProbs,
                vec![t, n],
                Payload::F32(&self.log_probs),
            ),
            (
                ChunkField::ActionMean,
                vec![t, n, a],
                Payload::F32(&self.action_mean),
            ),
            (
                ChunkField::ActionStd,
                std_shape,
                Payload::F32(self.action_std.as_slice()),
            ),
            (ChunkField::Rewards, vec![t, n], Payload::F32(&self.rewards)),
            (
                ChunkField::Terminated,
                vec![t, n],
                Payload::Flags(&self.terminated),
            ),
            (
                ChunkField::Truncated,
                vec![t, n],
                Payload::Flags(&self.truncated),
            ),
        ];
        let k = (self.bootstrap_critic_obs.len() as u64)
            .checked_div(c)
            .unwrap_or(0);
        if !self.bootstrap_critic_obs.is_empty() {
            v.push((
                ChunkField::BootstrapCriticObs,
                vec![k, c],
                Payload::F32(&self.bootstrap_critic_obs),
            ));
        }
        v.push((
            ChunkField::LastCriticObs,
            vec![n, c],
            Payload::F32(&self.last_critic_obs),
        ));
        v
    }

    /// Tensor bytes of the chunk (what the size limit counts).
    pub fn tensor_bytes(&self) -> u64 {
        self.payloads()
            .iter()
            .map(|(_, _, p)| match p {
                Payload::F32(s) => 4 * s.len() as u64,
                Payload::Flags(s) => s.len() as u64,
            })
            .sum()
    }

    /// Checks every vector's length against the layout and K against the truncated flags.
    pub fn check_shapes(&self) -> Result<(), Refusal> {
        self.layout.check()?;
        for (field, shape, payload) in self.payloads() {
            let len = match payload {
                Payload::F32(s) => s.len(),
                Payload::Flags(s) => s.len(),
            } as u64;
            let numel: u64 = shape.iter().product();
            if field != ChunkField::BootstrapCriticObs && numel != len {
                return Err(Refusal::Shape {
                    what: field_name(field).into(),
                    got: vec![len],
                    expected: format!("{shape:?} ({numel} elements)"),
                });
            }
            check_spec(field, &shape, dtype_of(field) as i32, &self.layout)?;
        }
        let c = self.layout.critic_obs_dim;
        let k = self.num_truncated();
        if self.bootstrap_critic_obs.len() != k * c {
            return Err(Refusal::Shape {
                what: field_name(ChunkField::BootstrapCriticObs).into(),
                got: vec![self.bootstrap_critic_obs.len() as u64],
                expected: format!("[{k}, {c}] (one row per truncated entry)"),
            });
        }
        Ok(())
    }

    /// Full validation, as the learner does on receipt: shapes, finite values, std > 0, the
    /// statistics, the size limit.
    pub fn validate(&self, limits: &Limits) -> Result<(), Refusal> {
        self.check_shapes()?;
        let size = self.tensor_bytes();
        if size > limits.max_chunk_bytes {
            return Err(Refusal::TooLarge {
                what: "chunk".into(),
                size,
                limit: limits.max_chunk_bytes,
            });
        }
        for (field, _, payload) in self.payloads() {
            if let Payload::F32(s) = payload {
                if let Some(i) = s.iter().position(|x| !x.is_finite()) {
                    return Err(Refusal::NonFinite {
                        what: field_name(field).into(),
                        index: i as u64,
                    });
                }
            }
        }
        check_std_positive(self.action_std.as_slice())?;
        validate_episode_stats(&self.stats.to_proto(), limits)?;
        Ok(())
    }

    /// The header (part 0): declared specs and statistics.
    pub fn header(&self) -> ChunkHeader {
        ChunkHeader {
            policy_version: self.policy_version,
            steps: self.layout.steps as u32,
            num_envs: self.layout.num_envs as u32,
            tensors: self
                .payloads()
                .into_iter()
                .map(|(field, shape, _)| TensorSpec {
                    field: field as i32,
                    shape,
                    dtype: dtype_of(field) as i32,
                })
                .collect(),
            stats: if self.stats.is_empty() {
                None
            } else {
                Some(self.stats.to_proto())
            },
        }
    }

    /// Splits the chunk into parts whose encoded size is at most `max_part_bytes` (each tensor
    /// is copied once into little-endian bytes; pieces are slices of those). Checks the shapes
    /// first; fails if `max_part_bytes` cannot hold the header plus one element.
    pub fn to_parts(&self, max_part_bytes: usize) -> Result<Vec<ChunkPart>, Refusal> {
        self.check_shapes()?;
        let header = self.header();
        let blank = |index: u32| ChunkPart {
            actor_id: self.actor_id,
            chunk_seq: self.chunk_seq,
            part_index: index,
            num_parts: u32::MAX,
            header: None,
            pieces: Vec::new(),
        };
        // Worst case over part_index (the largest varint).
        let base = blank(u32::MAX).encoded_len();
        let header_len = header.encoded_len();
        let header_field = 1 + prost::length_delimiter_len(header_len) + header_len;
        if base + header_field + PIECE_OVERHEAD + 4 > max_part_bytes {
            return Err(Refusal::TooLarge {
                what: "chunk header (max_part_bytes too small)".into(),
                size: (base + header_field + PIECE_OVERHEAD + 4) as u64,
                limit: max_part_bytes as u64,
            });
        }
        let mut parts = Vec::new();
        let mut cur = blank(0);
        cur.header = Some(header);
        let mut used = base + header_field;
        for (index, (_, _, payload)) in self.payloads().into_iter().enumerate() {
            let (bytes, elem) = match payload {
                Payload::F32(s) => (f32_to_le_bytes(s), 4),
                Payload::Flags(s) => (
                    Bytes::from(s.iter().map(|&b| b as u8).collect::<Vec<u8>>()),
                    1,
                ),
            };
            let mut off = 0;
            while off < bytes.len() {
                let room = max_part_bytes - used;
                if room < PIECE_OVERHEAD + elem {
                    let next = blank(parts.len() as u32 + 1);
                    parts.push(std::mem::replace(&mut cur, next));
                    used = base;
                    continue;
                }
                let take = ((room - PIECE_OVERHEAD) / elem * elem).min(bytes.len() - off);
                cur.pieces.push(TensorPiece {
                    tensor: index as u32,
                    offset: off as u64,
                    data: bytes.slice(off..off + take),
                });
                used += PIECE_OVERHEAD + take;
                off += take;
            }
        }
        parts.push(cur);
        let n = u32::try_from(parts.len()).map_err(|_| Refusal::TooLarge {
            what: "parts".into(),
            size: parts.len() as u64,
            limit: u32::MAX as u64,
        })?;
        for p in &mut parts {
            p.num_parts = n;
        }
        Ok(parts)
    }
}

/// The snake_case name of a field, for messages.
pub fn field_name(f: ChunkField) -> &'static str {
    match f {
        ChunkField::Unspecified => "unspecified",
        ChunkField::Obs => "obs",
        ChunkField::CriticObs => "critic_obs",
        ChunkField::Actions => "actions",
        ChunkField::LogProbs => "log_probs",
        ChunkField::ActionMean => "action_mean",
        ChunkField::ActionStd => "action_std",
        ChunkField::Rewards => "rewards",
        ChunkField::Terminated => "terminated",
        ChunkField::Truncated => "truncated",
        ChunkField::BootstrapCriticObs => "bootstrap_critic_obs",
        ChunkField::LastCriticObs => "last_critic_obs",
    }
}

/// The dtype a field must have.
pub fn dtype_of(f: ChunkField) -> DType {
    match f {
        ChunkField::Terminated | ChunkField::Truncated => DType::DtypeU8,
        _ => DType::DtypeF32,
    }
}

/// Checks a declared tensor spec against the layout (K is checked once the flags are known).
pub(crate) fn check_spec(
    field: ChunkField,
    shape: &[u64],
    dtype: i32,
    l: &Layout,
) -> Result<(), Refusal> {
    let want = dtype_of(field);
    if dtype != want as i32 {
        return Err(Refusal::DType {
            what: field_name(field).into(),
            got: dtype,
            expected: want.as_str_name(),
        });
    }
    let (t, n) = (l.steps as u64, l.num_envs as u64);
    let (o, c, a) = (
        l.obs_dim as u64,
        l.critic_obs_dim as u64,
        l.action_dim as u64,
    );
    let ok = match field {
        ChunkField::Unspecified => {
            return Err(Refusal::Malformed("tensor with field UNSPECIFIED".into()))
        }
        ChunkField::Obs => shape == [t, n, o],
        ChunkField::CriticObs => shape == [t, n, c],
        ChunkField::Actions | ChunkField::ActionMean => shape == [t, n, a],
        ChunkField::ActionStd => shape == [a] || shape == [t, n, a],
        ChunkField::LogProbs
        | ChunkField::Rewards
        | ChunkField::Terminated
        | ChunkField::Truncated => shape == [t, n],
        ChunkField::BootstrapCriticObs => shape.len() == 2 && shape[0] <= t * n && shape[1] == c,
        ChunkField::LastCriticObs => shape == [n, c],
    };
    if !ok {
        let expected = match field {
            ChunkField::Obs => format!("[{t}, {n}, {o}]"),
            ChunkField::CriticObs => format!("[{t}, {n}, {c}]"),
            ChunkField::Actions | ChunkField::ActionMean => format!("[{t}, {n}, {a}]"),
            ChunkField::ActionStd => format!("[{a}] or [{t}, {n}, {a}]"),
            ChunkField::BootstrapCriticObs => format!("[K ≤ {}, {c}]", t * n),
            ChunkField::LastCriticObs => format!("[{n}, {c}]"),
            _ => format!("[{t}, {n}]"),
        };
        return Err(Refusal::Shape {
            what: field_name(field).into(),
            got: shape.to_vec(),
            expected,
        });
    }
    Ok(())
}

pub(crate) fn check_std_positive(std: &[f32]) -> Result<(), Refusal> {
    if let Some(i) = std.iter().position(|&s| s.is_nan() || s <= 0.0) {
        return Err(Refusal::InvalidValue {
            what: "action_std".into(),
            detail: format!("element {i} is {} (must be > 0)", std[i]),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    fn layout() -> Layout {
        Layout {
            steps: 2,
            num_envs: 3,
            obs_dim: 2,
            critic_obs_dim: 2,
            action_dim: 1,
        }
    }

    fn chunk() -> Chunk {
        let mut c = Chunk::zeros(layout(), 1, 0, 0);
        for (i, x) in c.obs.iter_mut().enumerate() {
            *x = i as f32;
        }
        // Truncated: (t=0, n=2) and (t=1, n=0).
        c.truncated[2] = true;
        c.truncated[3] = true;
        c.bootstrap_critic_obs = vec![1.0, 2.0, 3.0, 4.0];
        c
    }

    #[test]
    fn step_views_and_bootstrap() {
        let c = chunk();
        c.validate(&Limits::default()).unwrap();
        let s = c.step(1);
        assert_eq!(s.obs, &[6.0, 7.0, 8.0, 9.0, 10.0, 11.0]);
        assert_eq!(s.truncated, &[true, false, false]);
        assert_eq!(s.action_std, &[1.0]);
        let rows: Vec<_> = c.bootstrap_rows().collect();
        assert_eq!(rows, vec![(2, &[1.0, 2.0][..]), (3, &[3.0, 4.0][..])]);
        assert_eq!(
            c.dense_bootstrap_step(0),
            vec![0.0, 0.0, 0.0, 0.0, 1.0, 2.0]
        );
        assert_eq!(
            c.dense_bootstrap_step(1),
            vec![3.0, 4.0, 0.0, 0.0, 0.0, 0.0]
        );
        let mut none = c.clone();
        none.truncated = vec![false; 6];
        none.bootstrap_critic_obs.clear();
        assert!(none.dense_bootstrap_step(0).is_empty());
        let per_step = Chunk {
            action_std: ActionStd::PerStep(vec![0.5; 6]),
            ..c
        };
        assert_eq!(per_step.step(1).action_std, &[0.5; 3]);
    }

    #[test]
    fn shape_errors() {
        let mut c = chunk();
        c.obs.pop();
        assert_eq!(c.check_shapes().unwrap_err().reason(), "shape");
        let mut c = chunk();
        c.bootstrap_critic_obs.truncate(2);
        assert_eq!(c.check_shapes().unwrap_err().reason(), "shape");
        assert!(c.to_parts(4096).is_err());
        let mut c = chunk();
        c.action_std = ActionStd::Shared(vec![0.0]);
        assert_eq!(
            c.validate(&Limits::default()).unwrap_err().reason(),
            "invalid_value"
        );
        let mut c = chunk();
        c.rewards[0] = f32::NAN;
        assert_eq!(
            c.validate(&Limits::default()).unwrap_err().reason(),
            "non_finite"
        );
    }

    #[test]
    fn parts_respect_the_size_limit() {
        let c = chunk();
        for max in [200usize, 256, 300, 1000, 4096] {
            let parts = c.to_parts(max).unwrap();
            assert!(parts.iter().all(|p| p.encoded_len() <= max), "max {max}");
            assert!(parts.iter().all(|p| p.num_parts as usize == parts.len()));
            assert!(parts[0].header.is_some() && parts[1..].iter().all(|p| p.header.is_none()));
        }
        assert_eq!(c.to_parts(50).unwrap_err().reason(), "too_large");
        // Big statistics must fit the first part.
        let mut c = chunk();
        for i in 0..100 {
            c.stats.add(&format!("stat_{i}"), 1.0);
        }
        assert!(c.to_parts(1024).is_err());
        assert!(c.to_parts(8192).is_ok());
    }

    #[test]
    fn stats() {
        let mut a = EpisodeStats::default();
        a.add("r", 1.0);
        a.add("r", 3.0);
        a.push_series("level", 2.0);
        assert_eq!(a.mean("r"), Some(2.0));
        assert_eq!(a.mean("missing"), None);
        let mut b = EpisodeStats::default();
        b.add_sum("r", 2.0, 2.0);
        b.push_series("level", 5.0);
        a.merge(&b);
        assert_eq!(a.mean("r"), Some(1.5));
        assert_eq!(a.series["level"], vec![2.0, 5.0]);
        let back = EpisodeStats::from_proto(a.to_proto(), &Limits::default()).unwrap();
        assert_eq!(back, a);
    }
}
