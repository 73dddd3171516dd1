//! Training metrics for the learner, self-contained (tokio and tracing only).
//!
//! - [`EventWriter`]: TensorBoard event files (`events.out.tfevents.<secs>.<host>`), scalars only,
//!   hand-encoded protobuf records framed with masked CRC-32C ([`crc32c`]).
//! - [`CsvWriter`]: the same scalars as a CSV with a fixed column list, for plots.
//! - [`Registry`] + [`serve`]: counters and gauges rendered in the Prometheus text exposition
//!   format 0.0.4 and served at `GET /metrics` by a small, bounded HTTP/1.1 responder.
//! - [`Progress`]: one terminal progress line with a moving-average ETA.
//!
//! Metrics never take the training loop down: writers do not panic on I/O errors (they log
//! them and report them from `flush`), and the HTTP responder never panics on network input.
#![forbid(unsafe_code)]

pub mod crc32c;
pub mod csv;
pub mod http;
pub mod progress;
pub mod prometheus;
pub mod tfevents;

pub use csv::CsvWriter;
pub use http::{serve, serve_with, ServeConfig};
pub use progress::{format_eta, format_rate, Progress};
pub use prometheus::{MetricKind, Registry};
pub use tfevents::EventWriter;
