//! Client side: connect with exponential backoff, attach the token, push chunks, retry helper.

use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Channel, Endpoint};
use tonic::{Code, Status};
use wbc_proto::v1::PushReply;
use wbc_proto::LearnerClient;

use crate::auth::{ClientAuth, Token};
use crate::chunk::Chunk;
use crate::server::{CONNECTION_WINDOW, MAX_FRAME, STREAM_WINDOW};
use crate::validate::Limits;

/// Exponential backoff: attempt `k` (from 0) waits `min(max, base · multiplier^k)`, reduced by a
/// random fraction of up to `jitter` (0 = none, 1 = "full jitter").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    pub base: Duration,
    pub max: Duration,
    pub multiplier: f64,
    pub jitter: f64,
}

impl Default for Backoff {
    fn default() -> Self {
        Backoff {
            base: Duration::from_millis(100),
            max: Duration::from_secs(10),
            multiplier: 2.0,
            jitter: 0.5,
        }
    }
}

impl Backoff {
    /// The delay before retry `attempt` with the jitter draw `u` in [0, 1).
    pub fn delay_with(&self, attempt: u32, u: f64) -> Duration {
        let nominal =
            self.base.as_secs_f64() * self.multiplier.max(1.0).powi(attempt.min(1024) as i32);
        let capped = nominal.min(self.max.as_secs_f64()).max(0.0);
        let factor = 1.0 - self.jitter.clamp(0.0, 1.0) * u.clamp(0.0, 1.0);
        Duration::from_secs_f64(capped * factor)
    }

    /// The delay before retry `attempt`, with a random jitter draw.
    pub fn delay(&self, attempt: u32) -> Duration {
        self.delay_with(attempt, rand::random::<f64>())
    }
}

/// TLS settings of a client (use an `https://` endpoint).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ClientTls {
    /// CA certificate (PEM) that signed the server's certificate.
    pub ca_cert: Option<PathBuf>,
    /// Name to verify the server certificate against (default: the endpoint's host).
    pub domain: Option<String>,
    /// Client certificate and key (PEM) for mutual TLS.
    pub identity: Option<(PathBuf, PathBuf)>,
}

/// How an actor connects to the learner.
#[derive(Debug, Clone)]
pub struct ClientConfig {
    /// `http://127.0.0.1:50051`, or `https://learner:50051` with [`ClientConfig::tls`].
    pub endpoint: String,
    pub token: Option<Token>,
    pub tls: Option<ClientTls>,
    pub backoff: Backoff,
    /// Connection attempts before [`connect`] gives up; `None`: forever.
    pub max_attempts: Option<u32>,
    pub connect_timeout: Duration,
    /// Largest message the client accepts (policy updates).
    pub max_response_bytes: usize,
    /// Largest message the client sends (chunk parts).
    pub max_request_bytes: usize,
}

impl ClientConfig {
    pub fn new(endpoint: impl Into<String>) -> Self {
        let limits = Limits::default();
        ClientConfig {
            endpoint: endpoint.into(),
            token: None,
            tls: None,
            backoff: Backoff::default(),
            max_attempts: None,
            connect_timeout: Duration::from_secs(5),
            max_response_bytes: crate::server::policy_message_limit(&limits),
            max_request_bytes: crate::server::request_message_limit(&limits),
        }
    }

    pub fn with_token(mut self, token: Option<Token>) -> Self {
        self.token = token;
        self
    }
}

/// Why a connection could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error("invalid endpoint {0:?}")]
    BadEndpoint(String),
    #[error("reading TLS file {path}: {source}")]
    TlsFile {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("TLS was configured but wbc-net was built without its `tls` feature")]
    TlsUnavailable,
    #[error("connecting to {endpoint} (after {attempts} attempt(s)): {source}")]
    Transport {
        endpoint: String,
        attempts: u32,
        source: tonic::transport::Error,
    },
}

/// The authenticated channel type.
pub type LearnerChannel = InterceptedService<Channel, ClientAuth>;
/// The learner client with the token attached to every call.
pub type Client = LearnerClient<LearnerChannel>;

/// The endpoint for `cfg` (TLS, timeouts, keepalive, flow-control windows), not yet connected.
pub fn endpoint(cfg: &ClientConfig) -> Result<Endpoint, ConnectError> {
    let mut ep = Endpoint::from_shared(cfg.endpoint.clone())
        .map_err(|_| ConnectError::BadEndpoint(cfg.endpoint.clone()))?
        .connect_timeout(cfg.connect_timeout)
        .tcp_nodelay(true)
        .http2_keep_alive_interval(Duration::from_secs(30))
        .keep_alive_timeout(Duration::from_secs(20))
        .keep_alive_while_idle(true)
        .initial_stream_window_size(STREAM_WINDOW)
        .initial_connection_window_size(CONNECTION_WINDOW)
        .max_frame_size(MAX_FRAME);
    if let Some(tls) = &cfg.tls {
        ep = apply_tls(ep, tls)?;
    } else if cfg.token.is_some() && !is_loopback_uri(ep.uri()) {
        tracing::warn!(endpoint = %cfg.endpoint, "sending the token without TLS");
    }
    Ok(ep)
}

fn is_loopback_uri(uri: &tonic::codegen::http::Uri) -> bool {
    match uri.host() {
        Some("localhost") => true,
        Some(h) => h
            .trim_start_matches('[')
            .trim_end_matches(']')
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback()),
        None => false,
    }
}

#[cfg(feature = "tls")]
fn apply_tls(ep: Endpoint, tls: &ClientTls) -> Result<Endpoint, ConnectError> {
    use tonic::transport::{Certificate, ClientTlsConfig, Identity};
    let read = |p: &PathBuf| {
        std::fs::read(p).map_err(|source| ConnectError::TlsFile {
            path: p.clone(),
            source,
        })
    };
    let mut cfg = ClientTlsConfig::new();
    if let Some(ca) = &tls.ca_cert {
        cfg = cfg.ca_certificate(Certificate::from_pem(read(ca)?));
    }
    if let Some(d) = &tls.domain {
        cfg = cfg.domain_name(d.clone());
    }
    if let Some((cert, key)) = &tls.identity {
        cfg = cfg.identity(Identity::from_pem(read(cert)?, read(key)?));
    }
    ep.tls_config(cfg)
        .map_err(|source| ConnectError::Transport {
            endpoint: String::new(),
            attempts: 0,
            source,
        })
}

#[cfg(not(feature = "tls"))]
fn apply_tls(_ep: Endpoint, _tls: &ClientTls) -> Result<Endpoint, ConnectError> {
    Err(ConnectError::TlsUnavailable)
}

/// A client over an existing channel (e.g. `endpoint(cfg)?.connect_lazy()`), with the token
/// and message-size limits of `cfg`.
pub fn client_from_channel(channel: Channel, cfg: &ClientConfig) -> Client {
    LearnerClient::with_interceptor(channel, ClientAuth::new(cfg.token.as_ref()))
        .max_decoding_message_size(cfg.max_response_bytes)
        .max_encoding_message_size(cfg.max_request_bytes)
}

/// One connection attempt.
pub async fn connect_once(cfg: &ClientConfig) -> Result<Client, ConnectError> {
    let channel = endpoint(cfg)?
        .connect()
        .await
        .map_err(|source| ConnectError::Transport {
            endpoint: cfg.endpoint.clone(),
            attempts: 1,
            source,
        })?;
    Ok(client_from_channel(channel, cfg))
}

/// Connects, retrying transport failures with `cfg.backoff` up to `cfg.max_attempts`.
/// Configuration errors (bad endpoint, unreadable TLS files) fail at once.
pub async fn connect(cfg: &ClientConfig) -> Result<Client, ConnectError> {
    let ep = endpoint(cfg)?;
    let mut attempt = 0u32;
    loop {
        match ep.connect().await {
            Ok(channel) => return Ok(client_from_channel(channel, cfg)),
            Err(source) => {
                attempt += 1;
                if cfg.max_attempts.is_some_and(|m| attempt >= m) {
                    return Err(ConnectError::Transport {
                        endpoint: cfg.endpoint.clone(),
                        attempts: attempt,
                        source,
                    });
                }
                let delay = cfg.backoff.delay(attempt - 1);
                tracing::warn!(endpoint = %cfg.endpoint, attempt, ?delay, error = %source, "learner not reachable, retrying");
                tokio::time::sleep(delay).await;
            }
        }
    }
}

/// Statuses worth retrying after a backoff: the learner is unreachable, overloaded or
/// restarting. Refusals (INVALID_ARGUMENT, FAILED_PRECONDITION, ...) and UNAUTHENTICATED are not.
pub fn is_transient(status: &Status) -> bool {
    matches!(
        status.code(),
        Code::Unavailable
            | Code::DeadlineExceeded
            | Code::ResourceExhausted
            | Code::Aborted
            | Code::Unknown
    ) && crate::refusal_reason(status).is_none()
}

/// Runs `op(attempt)` until it succeeds, fails with an error `retryable` rejects, or
/// `max_attempts` (None: unbounded) attempts have failed; waits `backoff.delay(k)` between.
pub async fn retry<T, E, Fut, Op, R>(
    backoff: &Backoff,
    max_attempts: Option<u32>,
    mut op: Op,
    retryable: R,
) -> Result<T, E>
where
    Op: FnMut(u32) -> Fut,
    Fut: Future<Output = Result<T, E>>,
    R: Fn(&E) -> bool,
{
    let mut attempt = 0u32;
    loop {
        match op(attempt).await {
            Ok(v) => return Ok(v),
            Err(e) => {
                attempt += 1;
                if !retryable(&e) || max_attempts.is_some_and(|m| attempt >= m) {
                    return Err(e);
                }
                tokio::time::sleep(backoff.delay(attempt - 1)).await;
            }
        }
    }
}

/// Splits `chunk` into parts of at most `max_part_bytes` and streams them in one `PushChunk`
/// call. Encoding errors (shapes that do not match the layout) are reported as INVALID_ARGUMENT
/// without contacting the server.
pub async fn push_chunk(
    client: &mut Client,
    chunk: &Chunk,
    max_part_bytes: usize,
) -> Result<PushReply, Status> {
    let parts = chunk.to_parts(max_part_bytes).map_err(|r| r.to_status())?;
    Ok(client
        .push_chunk(tokio_stream::iter(parts))
        .await?
        .into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_delays() {
        let b = Backoff {
            base: Duration::from_millis(100),
            max: Duration::from_secs(2),
            multiplier: 2.0,
            jitter: 0.5,
        };
        assert_eq!(b.delay_with(0, 0.0), Duration::from_millis(100));
        assert_eq!(b.delay_with(3, 0.0), Duration::from_millis(800));
        assert_eq!(b.delay_with(10, 0.0), Duration::from_secs(2));
        assert_eq!(b.delay_with(u32::MAX, 0.0), Duration::from_secs(2));
        assert_eq!(b.delay_with(3, 1.0), Duration::from_millis(400));
        for k in 0..20 {
            let d = b.delay(k);
            assert!(
                d <= Duration::from_secs(2) && d >= b.delay_with(k, 1.0) - Duration::from_micros(1)
            );
        }
    }

    #[test]
    fn loopback_detection() {
        let uri = |s: &str| s.parse::<tonic::codegen::http::Uri>().unwrap();
        assert!(is_loopback_uri(&uri("http://127.0.0.1:50051")));
        assert!(is_loopback_uri(&uri("http://localhost:1")));
        assert!(is_loopback_uri(&uri("http://[::1]:1")));
        assert!(!is_loopback_uri(&uri("http://10.1.2.3:1")));
        assert!(!is_loopback_uri(&uri("http://learner:1")));
    }

    #[tokio::test(start_paused = true)]
    async fn retry_stops_on_permanent_errors() {
        let b = Backoff::default();
        let mut calls = 0;
        let r: Result<(), Status> = retry(
            &b,
            Some(5),
            |_| {
                calls += 1;
                async { Err(Status::unavailable("down")) }
            },
            is_transient,
        )
        .await;
        assert_eq!(r.unwrap_err().code(), Code::Unavailable);
        assert_eq!(calls, 5);
        let mut calls = 0;
        let r: Result<(), Status> = retry(
            &b,
            None,
            |_| {
                calls += 1;
                async { Err(Status::invalid_argument("bad")) }
            },
            is_transient,
        )
        .await;
        assert!(r.is_err());
        assert_eq!(calls, 1);
        let r: Result<u32, Status> = retry(
            &b,
            None,
            |k| async move {
                if k < 3 {
                    Err(Status::unavailable("down"))
                } else {
                    Ok(k)
                }
            },
            is_transient,
        )
        .await;
        assert_eq!(r.unwrap(), 3);
    }

    #[tokio::test]
    async fn connect_gives_up_after_max_attempts() {
        // Port 1 on loopback: refused immediately.
        let mut cfg = ClientConfig::new("http://127.0.0.1:1");
        cfg.max_attempts = Some(3);
        cfg.backoff.base = Duration::from_millis(1);
        let Err(e) = connect(&cfg).await else {
            panic!("nothing listens on port 1")
        };
        assert!(matches!(e, ConnectError::Transport { attempts: 3, .. }));
        let cfg = ClientConfig::new("not a uri");
        assert!(matches!(
            connect(&cfg).await.err(),
            Some(ConnectError::BadEndpoint(_))
        ));
    }
}
