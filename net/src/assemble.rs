//! Reassembly of a chunk from its parts, validating as the bytes arrive.
//!
//! Order of checks (nothing is allocated for a tensor before its declared size is checked):
//! 1. part 0: index 0, a header, `1 ..= max_parts` parts, encoded size ≤ `max_part_bytes`;
//! 2. the caller admits the chunk by its [`ChunkMeta`] (known actor, policy version window,
//!    sequence number) and gives the actor's [`Layout`];
//! 3. the header: T and N, every tensor spec (known field, once each, dtype, shape against the
//!    layout), total declared bytes ≤ `max_chunk_bytes`, the statistics;
//! 4. every part: the next index, same actor/chunk/part count, no header after part 0, encoded
//!    size; every piece: a valid tensor index, `offset` = bytes received so far, aligned length,
//!    not past the end; values decoded on the fly (floats must be finite, flags 0 or 1);
//! 5. the end: all parts and all bytes received, K = number of truncated flags, std > 0.

use futures::{Stream, StreamExt};
use prost::Message;
use tonic::{Code, Status};
use wbc_proto::v1::{ChunkField, ChunkPart};

use crate::chunk::{
    check_spec, check_std_positive, dtype_of, field_name, ActionStd, Chunk, EpisodeStats,
};
use crate::tensor::{checked_numel, extend_f32_finite, FiniteError};
use crate::validate::{Layout, Limits};
use crate::Refusal;

/// Identity of a chunk, from its first part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkMeta {
    pub actor_id: u64,
    pub chunk_seq: u64,
    pub policy_version: u64,
    pub num_parts: u32,
}

impl ChunkMeta {
    /// Reads the identity from a chunk's first part (index 0, with a header).
    pub fn of(first: &ChunkPart) -> Result<Self, Refusal> {
        if first.part_index != 0 {
            return Err(Refusal::PartSequence(format!(
                "first part has index {}, expected 0",
                first.part_index
            )));
        }
        let header = first
            .header
            .as_ref()
            .ok_or_else(|| Refusal::Malformed("part 0 has no header".into()))?;
        Ok(ChunkMeta {
            actor_id: first.actor_id,
            chunk_seq: first.chunk_seq,
            policy_version: header.policy_version,
            num_parts: first.num_parts,
        })
    }
}

enum Buf {
    F32(Vec<f32>),
    Flags(Vec<bool>),
}

struct Slot {
    field: ChunkField,
    shape: Vec<u64>,
    /// Declared bytes.
    total: u64,
    received: u64,
    buf: Buf,
}

/// Reassembles one chunk. Create it from part 0 with [`ChunkAssembler::start`], feed the
/// remaining parts in order with [`ChunkAssembler::push`], then [`ChunkAssembler::finish`].
/// Any error leaves the assembler unusable (drop it); nothing panics on bad input.
pub struct ChunkAssembler {
    meta: ChunkMeta,
    layout: Layout,
    max_part_bytes: usize,
    next_part: u32,
    slots: Vec<Slot>,
    stats: EpisodeStats,
    bytes: u64,
}

impl std::fmt::Debug for ChunkAssembler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChunkAssembler")
            .field("meta", &self.meta)
            .field("next_part", &self.next_part)
            .field("bytes", &self.bytes)
            .finish_non_exhaustive()
    }
}

impl ChunkAssembler {
    /// Validates part 0 and its header against `layout` and `limits`, allocates the tensors, and
    /// consumes the part's pieces. The caller is expected to have admitted
    /// [`ChunkMeta::of`]`(&first)` (actor, versions) and looked up `layout` for its actor.
    pub fn start(mut first: ChunkPart, layout: &Layout, limits: &Limits) -> Result<Self, Refusal> {
        let meta = ChunkMeta::of(&first)?;
        if meta.num_parts == 0 || meta.num_parts > limits.max_parts {
            return Err(Refusal::TooLarge {
                what: "num_parts".into(),
                size: meta.num_parts as u64,
                limit: limits.max_parts as u64,
            });
        }
        check_part_size(&first, limits.max_part_bytes)?;
        layout.check()?;
        let header = first
            .header
            .take()
            .ok_or_else(|| Refusal::Malformed("part 0 has no header".into()))?;
        if header.steps as usize != layout.steps || header.num_envs as usize != layout.num_envs {
            return Err(Refusal::Shape {
                what: "chunk [steps, num_envs]".into(),
                got: vec![header.steps as u64, header.num_envs as u64],
                expected: format!(
                    "[{}, {}] (the registered layout)",
                    layout.steps, layout.num_envs
                ),
            });
        }
        // Declared specs: known fields, once each, right dtype and shape, bounded total.
        let mut seen = [false; 12];
        let mut total: u64 = 0;
        for spec in &header.tensors {
            let field = ChunkField::try_from(spec.field)
                .map_err(|_| Refusal::Malformed(format!("unknown chunk field {}", spec.field)))?;
            check_spec(field, &spec.shape, spec.dtype, layout)?;
            let slot = &mut seen[field as usize];
            if *slot {
                return Err(Refusal::Malformed(format!(
                    "tensor {} declared twice",
                    field_name(field)
                )));
            }
            *slot = true;
            let elem = if dtype_of(field) == wbc_proto::v1::DType::DtypeF32 {
                4
            } else {
                1
            };
            let bytes = checked_numel(&spec.shape).and_then(|n| n.checked_mul(elem));
            total = bytes.and_then(|b| total.checked_add(b)).unwrap_or(u64::MAX);
        }
        if total > limits.max_chunk_bytes {
            return Err(Refusal::TooLarge {
                what: "chunk".into(),
                size: total,
                limit: limits.max_chunk_bytes,
            });
        }
        for field in [
            ChunkField::Obs,
            ChunkField::CriticObs,
            ChunkField::Actions,
            ChunkField::LogProbs,
            ChunkField::ActionMean,
            ChunkField::ActionStd,
            ChunkField::Rewards,
            ChunkField::Terminated,
            ChunkField::Truncated,
            ChunkField::LastCriticObs,
        ] {
            if !seen[field as usize] {
                return Err(Refusal::Malformed(format!(
                    "tensor {} missing",
                    field_name(field)
                )));
            }
        }
        let stats = EpisodeStats::from_proto(header.stats.unwrap_or_default(), limits)?;
        // All declared sizes are now known to be within limits: allocate.
        let slots = header
            .tensors
            .into_iter()
            .map(|spec| {
                let field = ChunkField::try_from(spec.field).unwrap_or(ChunkField::Unspecified);
                let numel = checked_numel(&spec.shape).unwrap_or(0) as usize;
                let (buf, total) = match dtype_of(field) {
                    wbc_proto::v1::DType::DtypeU8 => {
                        (Buf::Flags(Vec::with_capacity(numel)), numel as u64)
                    }
                    _ => (Buf::F32(Vec::with_capacity(numel)), 4 * numel as u64),
                };
                Slot {
                    field,
                    shape: spec.shape,
                    total,
                    received: 0,
                    buf,
                }
            })
            .collect();
        let mut asm = ChunkAssembler {
            meta,
            layout: *layout,
            max_part_bytes: limits.max_part_bytes,
            next_part: 0,
            slots,
            stats,
            bytes: 0,
        };
        asm.consume(first)?;
        Ok(asm)
    }

    pub fn meta(&self) -> &ChunkMeta {
        &self.meta
    }

    /// All parts received.
    pub fn is_complete(&self) -> bool {
        self.next_part == self.meta.num_parts
    }

    /// Tensor bytes received so far.
    pub fn bytes_received(&self) -> u64 {
        self.bytes
    }

    /// Validates and consumes the next part.
    pub fn push(&mut self, part: ChunkPart) -> Result<(), Refusal> {
        if self.is_complete() {
            return Err(Refusal::PartSequence(format!(
                "part {} after the last part ({} parts)",
                part.part_index, self.meta.num_parts
            )));
        }
        if part.actor_id != self.meta.actor_id || part.chunk_seq != self.meta.chunk_seq {
            return Err(Refusal::PartSequence(format!(
                "part of actor {} chunk {} inside actor {} chunk {}",
                part.actor_id, part.chunk_seq, self.meta.actor_id, self.meta.chunk_seq
            )));
        }
        if part.part_index != self.next_part {
            return Err(Refusal::PartSequence(format!(
                "part index {}, expected {}",
                part.part_index, self.next_part
            )));
        }
        if part.num_parts != self.meta.num_parts {
            return Err(Refusal::PartSequence(format!(
                "num_parts changed from {} to {}",
                self.meta.num_parts, part.num_parts
            )));
        }
        if part.header.is_some() {
            return Err(Refusal::Malformed(format!(
                "header in part {}",
                part.part_index
            )));
        }
        check_part_size(&part, self.max_part_bytes)?;
        self.consume(part)
    }

    fn consume(&mut self, part: ChunkPart) -> Result<(), Refusal> {
        for piece in part.pieces {
            let slot = self.slots.get_mut(piece.tensor as usize).ok_or_else(|| {
                Refusal::Malformed(format!(
                    "piece for tensor index {} out of range",
                    piece.tensor
                ))
            })?;
            let name = field_name(slot.field);
            let len = piece.data.len() as u64;
            if piece.offset != slot.received {
                return Err(Refusal::PartSequence(format!(
                    "{name}: piece at byte {}, expected {}",
                    piece.offset, slot.received
                )));
            }
            if len > slot.total - slot.received {
                return Err(Refusal::DataLength {
                    what: name.into(),
                    got: slot.received.saturating_add(len),
                    expected: slot.total,
                });
            }
            match &mut slot.buf {
                Buf::F32(v) => {
                    let start = v.len() as u64;
                    match extend_f32_finite(v, &piece.data) {
                        Ok(()) => {}
                        Err(FiniteError::Misaligned) => {
                            return Err(Refusal::DataLength {
                                what: format!("{name} (piece not a multiple of 4 bytes)"),
                                got: len,
                                expected: len / 4 * 4,
                            })
                        }
                        Err(FiniteError::NonFinite(i)) => {
                            return Err(Refusal::NonFinite {
                                what: name.into(),
                                index: start + i as u64,
                            })
                        }
                    }
                }
                Buf::Flags(v) => {
                    if let Some(i) = piece.data.iter().position(|&b| b > 1) {
                        return Err(Refusal::InvalidValue {
                            what: name.into(),
                            detail: format!(
                                "element {} is {} (must be 0 or 1)",
                                v.len() + i,
                                piece.data[i]
                            ),
                        });
                    }
                    v.extend(piece.data.iter().map(|&b| b == 1));
                }
            }
            slot.received += len;
            self.bytes += len;
        }
        self.next_part += 1;
        Ok(())
    }

    /// Checks completeness and the cross-tensor rules, and returns the chunk.
    pub fn finish(self) -> Result<Chunk, Refusal> {
        if !self.is_complete() {
            return Err(Refusal::Incomplete(format!(
                "{} of {} parts received",
                self.next_part, self.meta.num_parts
            )));
        }
        let layout = self.layout;
        let mut f32s: [Option<(Vec<u64>, Vec<f32>)>; 12] = Default::default();
        let mut flags: [Option<Vec<bool>>; 12] = Default::default();
        for slot in self.slots {
            if slot.received != slot.total {
                return Err(Refusal::Incomplete(format!(
                    "{}: {} of {} bytes received",
                    field_name(slot.field),
                    slot.received,
                    slot.total
                )));
            }
            match slot.buf {
                Buf::F32(v) => f32s[slot.field as usize] = Some((slot.shape, v)),
                Buf::Flags(v) => flags[slot.field as usize] = Some(v),
            }
        }
        // Presence was checked at start; `take` the vectors out.
        let mut take = |f: ChunkField| f32s[f as usize].take().map(|(_, v)| v).unwrap_or_default();
        let obs = take(ChunkField::Obs);
        let critic_obs = take(ChunkField::CriticObs);
        let actions = take(ChunkField::Actions);
        let log_probs = take(ChunkField::LogProbs);
        let action_mean = take(ChunkField::ActionMean);
        let rewards = take(ChunkField::Rewards);
        let bootstrap_critic_obs = take(ChunkField::BootstrapCriticObs);
        let last_critic_obs = take(ChunkField::LastCriticObs);
        let std = f32s[ChunkField::ActionStd as usize]
            .take()
            .unwrap_or_default();
        let action_std = if std.0.len() == 1 {
            ActionStd::Shared(std.1)
        } else {
            ActionStd::PerStep(std.1)
        };
        check_std_positive(action_std.as_slice())?;
        let terminated = flags[ChunkField::Terminated as usize]
            .take()
            .unwrap_or_default();
        let truncated = flags[ChunkField::Truncated as usize]
            .take()
            .unwrap_or_default();
        let k = truncated.iter().filter(|&&b| b).count();
        if bootstrap_critic_obs.len() != k * layout.critic_obs_dim {
            return Err(Refusal::Shape {
                what: field_name(ChunkField::BootstrapCriticObs).into(),
                got: vec![
                    (bootstrap_critic_obs.len() / layout.critic_obs_dim) as u64,
                    layout.critic_obs_dim as u64,
                ],
                expected: format!(
                    "[{k}, {}] (one row per truncated entry)",
                    layout.critic_obs_dim
                ),
            });
        }
        Ok(Chunk {
            actor_id: self.meta.actor_id,
            chunk_seq: self.meta.chunk_seq,
            policy_version: self.meta.policy_version,
            layout,
            obs,
            critic_obs,
            actions,
            log_probs,
            action_mean,
            action_std,
            rewards,
            terminated,
            truncated,
            bootstrap_critic_obs,
            last_critic_obs,
            stats: self.stats,
        })
    }
}

fn check_part_size(part: &ChunkPart, max: usize) -> Result<(), Refusal> {
    let size = part.encoded_len();
    if size > max {
        return Err(Refusal::TooLarge {
            what: "chunk part".into(),
            size: size as u64,
            limit: max as u64,
        });
    }
    Ok(())
}

/// Reassembles a whole parts stream ([`ChunkAssembler`] plus end-of-stream and timeout
/// handling): refuses an empty stream, a stream that ends early, parts after the last one, and a
/// chunk that takes longer than `limits.chunk_timeout`.
pub async fn assemble_stream<S, F>(
    mut parts: S,
    limits: &Limits,
    admit: F,
) -> Result<Chunk, ReceiveError>
where
    S: Stream<Item = Result<ChunkPart, Status>> + Unpin,
    F: FnOnce(&ChunkMeta) -> Result<Layout, Refusal>,
{
    let deadline = tokio::time::Instant::now() + limits.chunk_timeout;
    let (timeout, max_part) = (limits.chunk_timeout, limits.max_part_bytes);
    let first = next_part(&mut parts, deadline, timeout, max_part)
        .await?
        .ok_or_else(|| Refusal::Incomplete("empty stream".into()))?;
    let meta = ChunkMeta::of(&first)?;
    let layout = admit(&meta)?;
    let mut asm = ChunkAssembler::start(first, &layout, limits)?;
    while !asm.is_complete() {
        match next_part(&mut parts, deadline, timeout, max_part).await? {
            Some(p) => asm.push(p)?,
            None => {
                return Err(Refusal::Incomplete(format!(
                    "stream ended after {} of {} parts",
                    asm.next_part, asm.meta.num_parts
                ))
                .into())
            }
        }
    }
    if let Some(p) = next_part(&mut parts, deadline, timeout, max_part).await? {
        return Err(Refusal::PartSequence(format!(
            "part {} after the last part ({} parts)",
            p.part_index, asm.meta.num_parts
        ))
        .into());
    }
    Ok(asm.finish()?)
}

async fn next_part<S>(
    parts: &mut S,
    deadline: tokio::time::Instant,
    timeout: std::time::Duration,
    max_part_bytes: usize,
) -> Result<Option<ChunkPart>, ReceiveError>
where
    S: Stream<Item = Result<ChunkPart, Status>> + Unpin,
{
    match tokio::time::timeout_at(deadline, parts.next()).await {
        Err(_) => Err(ReceiveError::Refused(Refusal::Timeout {
            secs: timeout.as_secs_f64(),
        })),
        Ok(None) => Ok(None),
        Ok(Some(Ok(p))) => Ok(Some(p)),
        Ok(Some(Err(status))) => Err(ReceiveError::from_stream_status(status, max_part_bytes)),
    }
}

/// Why [`assemble_stream`] did not produce a chunk.
#[derive(Debug, thiserror::Error)]
pub enum ReceiveError {
    #[error(transparent)]
    Refused(#[from] Refusal),
    /// The stream itself failed (transport error, client cancelled).
    #[error("stream failed: {0}")]
    Stream(Status),
}

impl ReceiveError {
    /// A stream status from the gRPC decoder: a part over the transport's size limit is reported
    /// as [`Refusal::TooLarge`] (INVALID_ARGUMENT) like any other oversized part.
    fn from_stream_status(status: Status, max_part_bytes: usize) -> Self {
        if status.code() == Code::OutOfRange && status.message().contains("too large") {
            let size = status
                .message()
                .split("found ")
                .nth(1)
                .and_then(|s| s.split(' ').next())
                .and_then(|s| s.parse().ok())
                .unwrap_or(0);
            return ReceiveError::Refused(Refusal::TooLarge {
                what: "chunk part (transport limit)".into(),
                size,
                limit: max_part_bytes as u64,
            });
        }
        ReceiveError::Stream(status)
    }

    /// [`Refusal::reason`], or `"stream"` for a failed stream.
    pub fn reason(&self) -> &'static str {
        match self {
            ReceiveError::Refused(r) => r.reason(),
            ReceiveError::Stream(_) => "stream",
        }
    }

    pub fn refusal(&self) -> Option<&Refusal> {
        match self {
            ReceiveError::Refused(r) => Some(r),
            ReceiveError::Stream(_) => None,
        }
    }
}

impl From<ReceiveError> for Status {
    fn from(e: ReceiveError) -> Status {
        match e {
            ReceiveError::Refused(r) => r.to_status(),
            ReceiveError::Stream(s) => s,
        }
    }
}
