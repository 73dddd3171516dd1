//! A minimal HTTP/1.1 responder for `GET /metrics`.
//!
//! It may be reachable from the network, so everything is bounded: request head size, time to
//! receive it, time to send the response, concurrent connections. One request per connection
//! (`Connection: close`), which every Prometheus scraper handles. Any input, however malformed,
//! gets at most a short error response and a closed connection; nothing panics.

use std::io;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tokio::task::JoinHandle;
use tokio::time::timeout;

use crate::prometheus::Registry;

/// The `Content-Type` of the text exposition format.
pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// Limits of the `/metrics` responder.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// Time allowed to receive the whole request head; then `408` and close.
    pub read_timeout: Duration,
    /// Time allowed to send the response.
    pub write_timeout: Duration,
    /// Largest request head (request line + headers) accepted; larger gets `431`.
    pub max_request_bytes: usize,
    /// Connections handled at once; further ones wait in the listen backlog.
    pub max_connections: usize,
    /// After an error response, unread input is discarded for up to this long (and
    /// [`Self::max_drain_bytes`]) before closing, so the client reads the response instead
    /// of a connection reset.
    pub drain_timeout: Duration,
    /// See [`Self::drain_timeout`].
    pub max_drain_bytes: usize,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            read_timeout: Duration::from_secs(5),
            write_timeout: Duration::from_secs(10),
            max_request_bytes: 8 * 1024,
            max_connections: 32,
            drain_timeout: Duration::from_secs(1),
            max_drain_bytes: 1024 * 1024,
        }
    }
}

/// Binds `addr` and spawns a task answering `GET /metrics` (and `HEAD`) with `registry`'s
/// current contents; every other path gets `404`. Returns the bound address (useful with port
/// 0) and the task's handle: `abort()` it to stop serving. Must be called inside a tokio
/// runtime.
pub async fn serve(
    registry: Registry,
    addr: SocketAddr,
) -> io::Result<(SocketAddr, JoinHandle<()>)> {
    serve_with(registry, addr, ServeConfig::default()).await
}

/// [`serve`] with explicit limits.
pub async fn serve_with(
    registry: Registry,
    addr: SocketAddr,
    config: ServeConfig,
) -> io::Result<(SocketAddr, JoinHandle<()>)> {
    let listener = TcpListener::bind(addr).await?;
    let local = listener.local_addr()?;
    let config = Arc::new(config);
    let handle = tokio::spawn(accept_loop(listener, registry, config));
    tracing::info!(addr = %local, "serving Prometheus metrics at /metrics");
    Ok((local, handle))
}

async fn accept_loop(listener: TcpListener, registry: Registry, config: Arc<ServeConfig>) {
    let permits = Arc::new(Semaphore::new(config.max_connections.max(1)));
    loop {
        let Ok(permit) = permits.clone().acquire_owned().await else {
            return;
        };
        let stream = match listener.accept().await {
            Ok((stream, _peer)) => stream,
            Err(e) => {
                // Typically EMFILE or a connection aborted before accept: back off, keep serving.
                tracing::debug!(error = %e, "metrics accept failed");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let registry = registry.clone();
        let config = config.clone();
        tokio::spawn(async move {
            handle_connection(stream, &registry, &config).await;
            drop(permit);
        });
    }
}

enum Head {
    /// The head ends at this many bytes into the buffer.
    Complete(usize),
    TooLarge,
    /// The peer closed before sending a whole head.
    Eof,
}

async fn read_head(stream: &mut TcpStream, buf: &mut Vec<u8>, max: usize) -> io::Result<Head> {
    let mut chunk = [0u8; 2048];
    loop {
        let room = max.saturating_sub(buf.len());
        if room == 0 {
            return Ok(Head::TooLarge);
        }
        let n = stream.read(&mut chunk[..room.min(2048)]).await?;
        if n == 0 {
            return Ok(Head::Eof);
        }
        let search_from = buf.len().saturating_sub(3);
        buf.extend_from_slice(&chunk[..n]);
        if let Some(end) = find_head_end(&buf[search_from..]) {
            return Ok(Head::Complete(search_from + end));
        }
    }
}

/// End of `\r\n\r\n` (or a bare `\n\n`, which some clients send).
fn find_head_end(buf: &[u8]) -> Option<usize> {
    for i in 0..buf.len() {
        if buf[i..].starts_with(b"\r\n\r\n") {
            return Some(i + 4);
        }
        if buf[i..].starts_with(b"\n\n") {
            return Some(i + 2);
        }
    }
    None
}

struct Response {
    status: u16,
    reason: &'static str,
    content_type: &'static str,
    body: Vec<u8>,
    send_body: bool,
    extra_headers: &'static str,
}

impl Response {
    fn error(status: u16, reason: &'static str) -> Response {
        Response {
            status,
            reason,
            content_type: "text/plain; charset=utf-8",
            body: format!("{status} {reason}\n").into_bytes(),
            send_body: true,
            extra_headers: "",
        }
    }

    fn to_bytes(&self) -> Vec<u8> {
        let mut out = format!(
            "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\n{}\r\n",
            self.status,
            self.reason,
            self.content_type,
            self.body.len(),
            self.extra_headers
        )
        .into_bytes();
        if self.send_body {
            out.extend_from_slice(&self.body);
        }
        out
    }
}

/// Routes a complete request head.
fn respond(head: &[u8], registry: &Registry) -> Response {
    let line_end = head.iter().position(|&b| b == b'\n').unwrap_or(head.len());
    let line = &head[..line_end];
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let Ok(line) = std::str::from_utf8(line) else {
        return Response::error(400, "Bad Request");
    };
    let mut parts = line.split(' ');
    let (Some(method), Some(target), Some(version), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Response::error(400, "Bad Request");
    };
    let valid_method = !method.is_empty() && method.bytes().all(|b| b.is_ascii_uppercase());
    if !valid_method || !target.starts_with('/') || !version.starts_with("HTTP/1.") {
        return Response::error(400, "Bad Request");
    }
    let path = target.split(['?', '#']).next().unwrap_or(target);
    if path != "/metrics" {
        return Response::error(404, "Not Found");
    }
    match method {
        "GET" | "HEAD" => Response {
            status: 200,
            reason: "OK",
            content_type: CONTENT_TYPE,
            body: registry.render().into_bytes(),
            send_body: method == "GET",
            extra_headers: "",
        },
        _ => Response {
            extra_headers: "Allow: GET, HEAD\r\n",
            ..Response::error(405, "Method Not Allowed")
        },
    }
}

async fn handle_connection(mut stream: TcpStream, registry: &Registry, config: &ServeConfig) {
    let _ = stream.set_nodelay(true);
    let mut buf = Vec::with_capacity(1024);
    let response = match timeout(
        config.read_timeout,
        read_head(&mut stream, &mut buf, config.max_request_bytes),
    )
    .await
    {
        Err(_elapsed) => Response::error(408, "Request Timeout"),
        Ok(Err(_)) => return,
        Ok(Ok(Head::Eof)) if buf.is_empty() => return,
        Ok(Ok(Head::Eof)) => Response::error(400, "Bad Request"),
        Ok(Ok(Head::TooLarge)) => Response::error(431, "Request Header Fields Too Large"),
        Ok(Ok(Head::Complete(end))) => respond(&buf[..end], registry),
    };
    drop(buf);
    let bytes = response.to_bytes();
    let sent = timeout(config.write_timeout, async {
        stream.write_all(&bytes).await?;
        stream.shutdown().await
    })
    .await;
    if !matches!(sent, Ok(Ok(()))) {
        return;
    }
    if response.status >= 400 {
        // Read and discard what the client is still sending, bounded, so that closing with
        // unread data does not reset the connection before the client has read the response.
        let _ = timeout(config.drain_timeout, async {
            let mut sink = [0u8; 4096];
            let mut drained = 0usize;
            while drained < config.max_drain_bytes {
                match stream.read(&mut sink).await {
                    Ok(0) | Err(_) => break,
                    Ok(n) => drained += n,
                }
            }
        })
        .await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routing() {
        let r = Registry::new();
        r.gauge_set("x", &[], 1.0);
        let ok = respond(b"GET /metrics HTTP/1.1\r\nHost: a\r\n\r\n", &r);
        assert_eq!(ok.status, 200);
        assert_eq!(ok.body, b"# TYPE x gauge\nx 1\n");
        assert_eq!(
            respond(b"GET /metrics?x=1 HTTP/1.0\r\n\r\n", &r).status,
            200
        );
        let head = respond(b"HEAD /metrics HTTP/1.1\r\n\r\n", &r);
        assert_eq!(head.status, 200);
        assert!(head.to_bytes().ends_with(b"\r\n\r\n"));
        assert_eq!(respond(b"GET / HTTP/1.1\r\n\r\n", &r).status, 404);
        assert_eq!(respond(b"GET /metricsx HTTP/1.1\r\n\r\n", &r).status, 404);
        assert_eq!(respond(b"POST /metrics HTTP/1.1\r\n\r\n", &r).status, 405);
        for bad in [
            &b"\r\n\r\n"[..],
            b"GET\r\n\r\n",
            b"GET /metrics\r\n\r\n",
            b"GET  /metrics HTTP/1.1\r\n\r\n",
            b"get /metrics HTTP/1.1\r\n\r\n",
            b"GET metrics HTTP/1.1\r\n\r\n",
            b"GET /metrics SPDY/3\r\n\r\n",
            b"\xff\xfe /metrics HTTP/1.1\r\n\r\n",
            b"GET /metrics HTTP/1.1 extra\r\n\r\n",
        ] {
            assert_eq!(
                respond(bad, &r).status,
                400,
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
    }

    #[test]
    fn head_end() {
        assert_eq!(find_head_end(b"GET / HTTP/1.1\r\n\r\n"), Some(18));
        assert_eq!(find_head_end(b"GET / HTTP/1.1\n\nrest"), Some(16));
        assert_eq!(find_head_end(b"GET / HTTP/1.1\r\n"), None);
        assert_eq!(find_head_end(b""), None);
    }
}
