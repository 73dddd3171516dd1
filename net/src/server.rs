//! Server side: security configuration (bind address, token, TLS), the authenticated `Learner`
//! service with the message-size limits applied, and thin `serve` helpers.

use std::future::Future;
use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio_stream::wrappers::TcpListenerStream;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Server;
use wbc_proto::{Learner, LearnerServer};

use crate::auth::{AuthInterceptor, Token};
use crate::validate::Limits;

/// Default learner port.
pub const DEFAULT_PORT: u16 = 50051;

/// HTTP/2 flow-control windows. The defaults (64 KiB) throttle megabyte chunks on fast links.
pub const STREAM_WINDOW: u32 = 4 << 20;
pub const CONNECTION_WINDOW: u32 = 16 << 20;
/// Largest HTTP/2 frame either side accepts (the default is 16 KiB).
pub const MAX_FRAME: u32 = 1 << 20;

/// PEM files for TLS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// Certificate chain (PEM).
    pub cert: PathBuf,
    /// Private key (PEM).
    pub key: PathBuf,
    /// When set, clients must present a certificate signed by this CA (mutual TLS).
    pub client_ca: Option<PathBuf>,
}

/// How the learner listens: address, token, TLS.
#[derive(Debug, Clone)]
pub struct ServerSecurity {
    /// Default `127.0.0.1:50051`.
    pub bind: SocketAddr,
    /// Required unless `bind` is a loopback address.
    pub token: Option<Token>,
    pub tls: Option<TlsFiles>,
}

impl Default for ServerSecurity {
    fn default() -> Self {
        ServerSecurity {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, DEFAULT_PORT)),
            token: None,
            tls: None,
        }
    }
}

/// A configuration the server refuses to start with.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    #[error(
        "refusing to listen on {0} without a token: anyone who can reach it could push data and \
         read the policy. Bind 127.0.0.1, or give a token (file or environment variable)"
    )]
    NoTokenOnPublicAddress(SocketAddr),
    #[error("reading TLS file {path}: {source}")]
    TlsFile {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("TLS configuration: {0}")]
    Tls(tonic::transport::Error),
    #[error("TLS was configured but wbc-net was built without its `tls` feature")]
    TlsUnavailable,
}

/// Why [`serve`] stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Security(#[from] SecurityError),
    #[error("binding {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("server: {0}")]
    Transport(#[from] tonic::transport::Error),
}

impl ServerSecurity {
    /// Loopback only, no token, no TLS, on `addr` (tests, single-machine runs).
    pub fn loopback(port: u16) -> Self {
        ServerSecurity {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, port)),
            ..Default::default()
        }
    }

    /// Refuses a non-loopback address without a token; warns about one without TLS (the token
    /// and the data then travel in clear, acceptable only on a private network).
    pub fn check_addr(&self, addr: SocketAddr) -> Result<(), SecurityError> {
        if addr.ip().is_loopback() {
            return Ok(());
        }
        if self.token.is_none() {
            return Err(SecurityError::NoTokenOnPublicAddress(addr));
        }
        if self.tls.is_none() {
            tracing::warn!(%addr, "listening without TLS: the token and the data travel in clear");
        }
        Ok(())
    }

    pub fn check(&self) -> Result<(), SecurityError> {
        self.check_addr(self.bind)
    }

    pub fn interceptor(&self) -> AuthInterceptor {
        AuthInterceptor::new(self.token.as_ref())
    }

    /// A tonic server builder with TLS (if configured), large flow-control windows, TCP_NODELAY
    /// and HTTP/2 keepalive.
    pub fn server_builder(&self) -> Result<Server, SecurityError> {
        let builder = Server::builder()
            .tcp_nodelay(true)
            .initial_stream_window_size(STREAM_WINDOW)
            .initial_connection_window_size(CONNECTION_WINDOW)
            .max_frame_size(MAX_FRAME)
            .http2_keepalive_interval(Some(Duration::from_secs(30)))
            .http2_keepalive_timeout(Some(Duration::from_secs(20)));
        match &self.tls {
            None => Ok(builder),
            Some(files) => apply_tls(builder, files),
        }
    }
}

#[cfg(feature = "tls")]
fn apply_tls(builder: Server, files: &TlsFiles) -> Result<Server, SecurityError> {
    use tonic::transport::{Certificate, Identity, ServerTlsConfig};
    let read = |p: &PathBuf| {
        std::fs::read(p).map_err(|source| SecurityError::TlsFile {
            path: p.clone(),
            source,
        })
    };
    let identity = Identity::from_pem(read(&files.cert)?, read(&files.key)?);
    let mut cfg = ServerTlsConfig::new().identity(identity);
    if let Some(ca) = &files.client_ca {
        cfg = cfg.client_ca_root(Certificate::from_pem(read(ca)?));
    }
    builder.tls_config(cfg).map_err(SecurityError::Tls)
}

#[cfg(not(feature = "tls"))]
fn apply_tls(_builder: Server, _files: &TlsFiles) -> Result<Server, SecurityError> {
    Err(SecurityError::TlsUnavailable)
}

/// The learner service behind the token check.
pub type AuthedLearnerServer<T> = InterceptedService<LearnerServer<T>, AuthInterceptor>;

/// Wraps a `Learner` implementation: request size limit [`request_message_limit`], response limit `limits.max_policy_bytes` plus framing, and the
/// token check on every call.
pub fn learner_service<T: Learner>(
    svc: T,
    security: &ServerSecurity,
    limits: &Limits,
) -> AuthedLearnerServer<T> {
    let server = LearnerServer::new(svc)
        .max_decoding_message_size(request_message_limit(limits))
        .max_encoding_message_size(policy_message_limit(limits));
    InterceptedService::new(server, security.interceptor())
}

/// Decoding limit for requests: `max_part_bytes` plus 64 KiB for the small messages. Parts
/// between the two are refused by the assembler (INVALID_ARGUMENT, `too_large`), larger ones by
/// the transport before they are buffered (mapped to the same refusal by
/// [`crate::assemble_stream`]).
pub fn request_message_limit(limits: &Limits) -> usize {
    limits.max_part_bytes.saturating_add(64 << 10)
}

/// Encoded-size limit for a `PolicyUpdate` under `limits` (tensor bytes plus names and framing).
pub fn policy_message_limit(limits: &Limits) -> usize {
    let framing = limits
        .max_policy_tensors
        .saturating_mul(limits.max_name_len + 128);
    (limits.max_policy_bytes as usize)
        .saturating_add(framing)
        .saturating_add(1 << 16)
}

/// Binds `security.bind` and serves until `shutdown` completes. Refuses insecure configurations.
pub async fn serve<T: Learner>(
    svc: T,
    security: &ServerSecurity,
    limits: &Limits,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServeError> {
    security.check()?;
    let listener = TcpListener::bind(security.bind)
        .await
        .map_err(|source| ServeError::Bind {
            addr: security.bind,
            source,
        })?;
    serve_with_listener(svc, listener, security, limits, shutdown).await
}

/// Serves on an already bound listener (port 0 in tests). The listener's address is checked like
/// `security.bind`.
pub async fn serve_with_listener<T: Learner>(
    svc: T,
    listener: TcpListener,
    security: &ServerSecurity,
    limits: &Limits,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServeError> {
    let addr = listener.local_addr().map_err(|source| ServeError::Bind {
        addr: security.bind,
        source,
    })?;
    security.check_addr(addr)?;
    let mut builder = security.server_builder()?;
    builder
        .add_service(learner_service(svc, security, limits))
        .serve_with_incoming_shutdown(TcpListenerStream::new(listener), shutdown)
        .await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn public_address_needs_token() {
        let mut s = ServerSecurity {
            bind: "0.0.0.0:50051".parse().unwrap(),
            ..Default::default()
        };
        let e = s.check().unwrap_err();
        assert!(matches!(e, SecurityError::NoTokenOnPublicAddress(_)));
        assert!(e.to_string().contains("without a token"));
        s.token = Some(Token::new("0123456789abcdef-secret", "test").unwrap());
        s.check().unwrap();
        ServerSecurity::default().check().unwrap();
        ServerSecurity {
            bind: "[::1]:1".parse().unwrap(),
            ..Default::default()
        }
        .check()
        .unwrap();
        assert!(ServerSecurity {
            bind: "10.0.0.5:1".parse().unwrap(),
            ..Default::default()
        }
        .check()
        .is_err());
        assert_eq!(
            ServerSecurity::default().bind.to_string(),
            "127.0.0.1:50051"
        );
    }

    #[test]
    fn missing_tls_files() {
        let s = ServerSecurity {
            tls: Some(TlsFiles {
                cert: "/nonexistent/cert.pem".into(),
                key: "/nonexistent/key.pem".into(),
                client_ca: None,
            }),
            ..Default::default()
        };
        let Err(e) = s.server_builder() else {
            panic!("missing files must fail")
        };
        assert!(matches!(
            e,
            SecurityError::TlsFile { .. } | SecurityError::TlsUnavailable
        ));
    }
}
