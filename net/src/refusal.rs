//! Why a message was refused, as a value: a stable reason string for counters and a gRPC status.

use std::collections::BTreeMap;
use std::sync::Mutex;

use tonic::metadata::MetadataValue;
use tonic::{Code, Status};

/// Response metadata key carrying [`Refusal::reason`] on every refusal status.
pub const REFUSAL_METADATA_KEY: &str = "wbc-refusal";

/// A refused message. Every variant maps to one gRPC code ([`Refusal::code`]) and one stable
/// reason string ([`Refusal::reason`]).
///
/// - `INVALID_ARGUMENT`: the message itself is wrong (shape, size, dtype, NaN/inf, structure).
/// - `FAILED_PRECONDITION`: the message is well formed but does not fit the server's state
///   (protocol version, unknown actor, policy version outside the window).
/// - `ALREADY_EXISTS`: a chunk sequence number that was already accepted (a retry whose first
///   attempt went through; the actor can treat it as success).
/// - `DEADLINE_EXCEEDED`: the chunk did not arrive in time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Refusal {
    /// Structural problem: a missing header, an unknown enum value, an index out of range, a
    /// duplicated field, an empty name.
    #[error("malformed message: {0}")]
    Malformed(String),
    #[error("{what}: shape {got:?}, expected {expected}")]
    Shape {
        what: String,
        got: Vec<u64>,
        expected: String,
    },
    #[error("{what}: dtype {got}, expected {expected}")]
    DType {
        what: String,
        got: i32,
        expected: &'static str,
    },
    /// Data length that does not match the declared shape, or a piece that is misaligned or
    /// runs past the end of its tensor.
    #[error("{what}: {got} bytes, expected {expected}")]
    DataLength {
        what: String,
        got: u64,
        expected: u64,
    },
    #[error("{what}: non-finite value at element {index}")]
    NonFinite { what: String, index: u64 },
    /// A finite value outside its domain (a flag that is not 0/1, a std ≤ 0, a negative count).
    #[error("{what}: {detail}")]
    InvalidValue { what: String, detail: String },
    #[error("{what}: {size} exceeds the limit {limit}")]
    TooLarge { what: String, size: u64, limit: u64 },
    /// Parts out of order, of another chunk, with a changing part count, or after the last part.
    #[error("part sequence: {0}")]
    PartSequence(String),
    /// The stream ended before the chunk was complete.
    #[error("incomplete chunk: {0}")]
    Incomplete(String),
    #[error("chunk not complete after {secs:.1} s")]
    Timeout { secs: f64 },
    #[error("protocol version {got} is not supported (this learner speaks {supported})")]
    ProtocolVersion { got: u32, supported: u32 },
    #[error("unknown actor id {0} (not registered, or expired: register again)")]
    UnknownActor(u64),
    #[error("policy version {got} is newer than the learner's {current}")]
    PolicyTooNew { got: u64, current: u64 },
    #[error("policy version {got} is older than {current} - {max_lag} (the allowed lag)")]
    PolicyTooOld {
        got: u64,
        current: u64,
        max_lag: u64,
    },
    #[error("chunk {chunk_seq} of actor {actor_id} was already accepted (last accepted: {last})")]
    DuplicateChunk {
        actor_id: u64,
        chunk_seq: u64,
        last: u64,
    },
}

impl Refusal {
    /// All reasons [`Refusal::reason`] can return, for pre-registering counters.
    pub const REASONS: &'static [&'static str] = &[
        "malformed",
        "shape",
        "dtype",
        "data_length",
        "non_finite",
        "invalid_value",
        "too_large",
        "part_sequence",
        "incomplete",
        "timeout",
        "protocol_version",
        "unknown_actor",
        "policy_too_new",
        "policy_too_old",
        "duplicate_chunk",
    ];

    /// A stable, short, snake_case reason for counters and logs.
    pub fn reason(&self) -> &'static str {
        match self {
            Refusal::Malformed(_) => "malformed",
            Refusal::Shape { .. } => "shape",
            Refusal::DType { .. } => "dtype",
            Refusal::DataLength { .. } => "data_length",
            Refusal::NonFinite { .. } => "non_finite",
            Refusal::InvalidValue { .. } => "invalid_value",
            Refusal::TooLarge { .. } => "too_large",
            Refusal::PartSequence(_) => "part_sequence",
            Refusal::Incomplete(_) => "incomplete",
            Refusal::Timeout { .. } => "timeout",
            Refusal::ProtocolVersion { .. } => "protocol_version",
            Refusal::UnknownActor(_) => "unknown_actor",
            Refusal::PolicyTooNew { .. } => "policy_too_new",
            Refusal::PolicyTooOld { .. } => "policy_too_old",
            Refusal::DuplicateChunk { .. } => "duplicate_chunk",
        }
    }

    /// The gRPC code this refusal is reported with.
    pub fn code(&self) -> Code {
        match self {
            Refusal::Malformed(_)
            | Refusal::Shape { .. }
            | Refusal::DType { .. }
            | Refusal::DataLength { .. }
            | Refusal::NonFinite { .. }
            | Refusal::InvalidValue { .. }
            | Refusal::TooLarge { .. }
            | Refusal::PartSequence(_)
            | Refusal::Incomplete(_) => Code::InvalidArgument,
            Refusal::Timeout { .. } => Code::DeadlineExceeded,
            Refusal::ProtocolVersion { .. }
            | Refusal::UnknownActor(_)
            | Refusal::PolicyTooNew { .. }
            | Refusal::PolicyTooOld { .. } => Code::FailedPrecondition,
            Refusal::DuplicateChunk { .. } => Code::AlreadyExists,
        }
    }

    /// The refusal as a gRPC status: [`Refusal::code`], the message, and the reason in the
    /// [`REFUSAL_METADATA_KEY`] metadata.
    pub fn to_status(&self) -> Status {
        let mut status = Status::new(self.code(), self.to_string());
        // Reasons are static ASCII identifiers, always valid metadata values.
        status.metadata_mut().insert(
            REFUSAL_METADATA_KEY,
            MetadataValue::from_static(self.reason()),
        );
        status
    }
}

impl From<Refusal> for Status {
    fn from(r: Refusal) -> Status {
        r.to_status()
    }
}

/// The refusal reason a status carries (set by [`Refusal::to_status`]), if any.
pub fn refusal_reason(status: &Status) -> Option<&str> {
    status.metadata().get(REFUSAL_METADATA_KEY)?.to_str().ok()
}

/// Counts of refusals by reason (for `StatusReply.chunks_refused`). Cheap to share behind an `Arc`.
#[derive(Debug, Default)]
pub struct RefusalCounters {
    counts: Mutex<BTreeMap<&'static str, u64>>,
}

impl RefusalCounters {
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts one refusal for `reason` (a [`Refusal::reason`] or another static string such as
    /// `"transport"`).
    pub fn count(&self, reason: &'static str) {
        let mut m = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        *m.entry(reason).or_insert(0) += 1;
    }

    pub fn get(&self, reason: &str) -> u64 {
        let m = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        m.get(reason).copied().unwrap_or(0)
    }

    pub fn total(&self) -> u64 {
        let m = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        m.values().sum()
    }

    /// The non-zero counts, for `StatusReply.chunks_refused`.
    pub fn snapshot(&self) -> BTreeMap<String, u64> {
        let m = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        m.iter().map(|(k, v)| (k.to_string(), *v)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_reasons() {
        let r = Refusal::NonFinite {
            what: "obs".into(),
            index: 3,
        };
        let s = r.to_status();
        assert_eq!(s.code(), Code::InvalidArgument);
        assert_eq!(refusal_reason(&s), Some("non_finite"));
        let r = Refusal::UnknownActor(7);
        assert_eq!(r.to_status().code(), Code::FailedPrecondition);
        assert_eq!(refusal_reason(&r.to_status()), Some("unknown_actor"));
        assert!(Refusal::REASONS.contains(&r.reason()));
        let r = Refusal::DuplicateChunk {
            actor_id: 1,
            chunk_seq: 2,
            last: 2,
        };
        assert_eq!(r.code(), Code::AlreadyExists);
    }

    #[test]
    fn counters() {
        let c = RefusalCounters::new();
        c.count("shape");
        c.count("shape");
        c.count("non_finite");
        assert_eq!(c.get("shape"), 2);
        assert_eq!(c.total(), 3);
        assert_eq!(c.snapshot().get("non_finite"), Some(&1));
    }
}
