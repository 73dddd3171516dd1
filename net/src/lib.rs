//! Transport helpers for the `wbc.v1` protocol (see `proto/wbc/v1/wbc.proto`).
//!
//! - [`tensor`]: `Tensor` ⇄ `(shape, values)` as little-endian bytes, one copy each way.
//! - [`Chunk`]: an owned, typed rollout chunk; [`Chunk::to_parts`] splits it under a size limit,
//!   [`ChunkAssembler`] / [`assemble_stream`] reassemble and validate it.
//! - Validation ([`validate`], the assembler, [`policy`]): shapes against the registered
//!   [`Layout`], dtypes, data lengths, finite values, sizes checked before allocation, protocol
//!   and policy versions. Failures are [`Refusal`] values with a gRPC code and a stable reason;
//!   bad input never panics.
//! - [`auth`]: a shared token (from a file or an environment variable) checked in constant time
//!   by an interceptor on every call.
//! - [`server`]: [`ServerSecurity`] (bind address, token, TLS; a public address without a token
//!   is refused), the authenticated service with size limits, `serve` helpers.
//! - [`client`]: connect with exponential backoff and jitter, token attached, chunk push.
//! - [`policy`]: weights on the wire and [`PolicyBroadcast`] (a `watch` channel: newest version,
//!   no backlog).
//! - [`registry`]: the learner's actor table.
#![forbid(unsafe_code)]

pub mod assemble;
pub mod auth;
pub mod chunk;
pub mod client;
pub mod policy;
pub mod refusal;
pub mod registry;
pub mod server;
pub mod tensor;
pub mod validate;

pub use assemble::{assemble_stream, ChunkAssembler, ChunkMeta, ReceiveError};
pub use auth::{AuthError, AuthInterceptor, ClientAuth, Token, TokenSource};
pub use chunk::{ActionStd, Chunk, EpisodeStats, StatSum, StepView};
pub use client::{
    connect, connect_once, push_chunk, Backoff, Client, ClientConfig, ClientTls, ConnectError,
};
pub use policy::{decode_policy, encode_policy, NamedTensor, PolicyBroadcast, PolicyStream};
pub use refusal::{refusal_reason, Refusal, RefusalCounters, REFUSAL_METADATA_KEY};
pub use registry::{ActorRecord, ActorRegistry};
pub use server::{
    learner_service, serve, serve_with_listener, SecurityError, ServeError, ServerSecurity,
    TlsFiles,
};
pub use validate::{Dims, Layout, Limits, VersionWindow};
pub use wbc_proto::{self, v1, PROTOCOL_VERSION};
