//! `/metrics` over real sockets: a raw `std::net::TcpStream` client against `serve`.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use wbc_metrics::{serve, serve_with, MetricKind, Registry, ServeConfig};

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// Sends `request` (then half-closes), returns everything the server sent.
fn exchange(addr: SocketAddr, request: &[u8]) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(request).unwrap();
    s.shutdown(Shutdown::Write).unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    String::from_utf8(out).unwrap()
}

fn split(response: &str) -> (&str, &str) {
    response
        .split_once("\r\n\r\n")
        .unwrap_or_else(|| panic!("no head end in {response:?}"))
}

/// Parses `name{labels} value` sample lines into (series, value).
fn samples(body: &str) -> Vec<(String, f64)> {
    body.lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
        .map(|l| {
            let (series, value) = l.rsplit_once(' ').unwrap();
            (series.to_string(), value.parse().unwrap())
        })
        .collect()
}

fn get_metrics(addr: SocketAddr) -> (String, String) {
    let response = exchange(addr, b"GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n");
    let (head, body) = split(&response);
    (head.to_string(), body.to_string())
}

#[test]
fn serves_metrics_and_rejects_garbage() {
    let rt = runtime();
    let registry = Registry::new();
    registry.describe(
        "wbc_samples_total",
        "Samples received from actors.",
        MetricKind::Counter,
    );
    registry.counter_add("wbc_samples_total", &[("actor", "a-1")], 4096.0);
    registry.counter_add("wbc_samples_total", &[("actor", "b \"2\"")], 10.0);
    registry.gauge_set("wbc_policy_version", &[], 7.0);
    let (addr, handle) = rt
        .block_on(serve(registry.clone(), "127.0.0.1:0".parse().unwrap()))
        .unwrap();

    let (head, body) = get_metrics(addr);
    assert!(head.starts_with("HTTP/1.1 200 OK\r\n"), "{head}");
    assert!(
        head.contains("\r\nContent-Type: text/plain; version=0.0.4"),
        "{head}"
    );
    let length: usize = head
        .lines()
        .find_map(|l| l.strip_prefix("Content-Length: "))
        .expect("Content-Length")
        .parse()
        .unwrap();
    assert_eq!(length, body.len());
    assert!(body.contains("# HELP wbc_samples_total Samples received from actors.\n# TYPE wbc_samples_total counter\n"));
    assert_eq!(
        samples(&body),
        vec![
            ("wbc_policy_version".to_string(), 7.0),
            ("wbc_samples_total{actor=\"a-1\"}".to_string(), 4096.0),
            ("wbc_samples_total{actor=\"b \\\"2\\\"\"}".to_string(), 10.0),
        ]
    );

    // Values are live.
    registry.gauge_set("wbc_policy_version", &[], 8.0);
    let (_, body) = get_metrics(addr);
    assert!(samples(&body).contains(&("wbc_policy_version".to_string(), 8.0)));

    // Other paths and methods.
    assert!(exchange(addr, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n").starts_with("HTTP/1.1 404 "));
    assert!(exchange(addr, b"GET /metrics/../etc HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 404 "));
    assert!(exchange(addr, b"DELETE /metrics HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 405 "));
    let head_only = exchange(addr, b"HEAD /metrics HTTP/1.1\r\n\r\n");
    assert!(
        head_only.starts_with("HTTP/1.1 200 ") && head_only.ends_with("\r\n\r\n"),
        "{head_only}"
    );

    // Garbage, binary, truncated.
    assert!(exchange(addr, b"\x00\x01\x02garbage\xff\xfe\r\n\r\n").starts_with("HTTP/1.1 400 "));
    assert!(exchange(addr, b"hello\n\n").starts_with("HTTP/1.1 400 "));
    assert!(exchange(addr, b"GET /metr").starts_with("HTTP/1.1 400 "));
    assert_eq!(exchange(addr, b""), "");

    // Oversized head (8 KiB limit): a 64 KiB header line, then a 1 MiB request line.
    let mut big = b"GET /metrics HTTP/1.1\r\nX-Big: ".to_vec();
    big.extend(std::iter::repeat_n(b'a', 64 * 1024));
    big.extend_from_slice(b"\r\n\r\n");
    assert!(exchange(addr, &big).starts_with("HTTP/1.1 431 "));
    let huge = vec![b'G'; 1024 * 1024];
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    // The server stops reading after its drain limit; a write error is a fine outcome too.
    let _ = s.write_all(&huge);
    let mut first = [0u8; 12];
    if s.read_exact(&mut first).is_ok() {
        assert_eq!(&first, b"HTTP/1.1 431");
    }
    drop(s);

    // Still serving, with the same data.
    let (head, body) = get_metrics(addr);
    assert!(head.starts_with("HTTP/1.1 200 OK"));
    assert_eq!(samples(&body).len(), 3);
    handle.abort();
}

#[test]
fn slow_clients_time_out_and_do_not_block_others() {
    let rt = runtime();
    let registry = Registry::new();
    registry.gauge_set("up", &[], 1.0);
    let config = ServeConfig {
        read_timeout: Duration::from_millis(300),
        max_connections: 4,
        ..ServeConfig::default()
    };
    let (addr, handle) = rt
        .block_on(serve_with(registry, "127.0.0.1:0".parse().unwrap(), config))
        .unwrap();

    // Two idle connections and a half-sent request hold slots; a full request still succeeds.
    let idle: Vec<TcpStream> = (0..2).map(|_| TcpStream::connect(addr).unwrap()).collect();
    let mut partial = TcpStream::connect(addr).unwrap();
    partial.write_all(b"GET /metrics HTTP/1.1\r\nHost").unwrap();
    let (head, body) = get_metrics(addr);
    assert!(head.starts_with("HTTP/1.1 200 OK"));
    assert_eq!(body, "# TYPE up gauge\nup 1\n");

    // The half-sent request is answered 408 and closed after the read timeout.
    let started = Instant::now();
    partial
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut response = String::new();
    partial.read_to_string(&mut response).unwrap();
    assert!(response.starts_with("HTTP/1.1 408 "), "{response}");
    assert!(started.elapsed() < Duration::from_secs(5));

    // More connections than slots: once the idle ones time out, all are served.
    let extra: Vec<TcpStream> = (0..6).map(|_| TcpStream::connect(addr).unwrap()).collect();
    let (head, _) = get_metrics(addr);
    assert!(head.starts_with("HTTP/1.1 200 OK"));
    drop((idle, extra));
    handle.abort();
}
