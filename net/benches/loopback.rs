//! Chunk throughput over loopback gRPC for a realistic chunk (T=24, N=64, obs 54, critic obs 62,
//! act 18): encode (to_parts) + send + assemble + validate, one JSON line per measurement.
//!
//! `cargo bench -p wbc-net --bench loopback` (env `WBC_BENCH_SECS`, default 3 s per case).

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use common::{random_chunk, realistic_layout, start, Dims, TestLearner};
use prost::Message;
use wbc_net::v1::{Capabilities, ChunkPart, RegisterRequest};
use wbc_net::{
    connect, push_chunk, Chunk, ChunkAssembler, ClientConfig, Limits, ServerSecurity, Token,
    PROTOCOL_VERSION,
};

fn secs() -> f64 {
    std::env::var("WBC_BENCH_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0)
}

/// Runs `f` repeatedly for about `secs()`; returns (iterations, elapsed seconds).
fn time_loop(mut f: impl FnMut(u64)) -> (u64, f64) {
    let budget = Duration::from_secs_f64(secs());
    for i in 0..3 {
        f(i); // warm-up
    }
    let t0 = Instant::now();
    let mut n = 0;
    while t0.elapsed() < budget {
        f(n + 3);
        n += 1;
    }
    (n, t0.elapsed().as_secs_f64())
}

fn report(
    case: &str,
    part_bytes: usize,
    parts: usize,
    n: u64,
    secs: f64,
    chunk_bytes: u64,
    extra: &str,
) {
    let cps = n as f64 / secs;
    println!(
        "{{\"bench\":\"wbc-net/{case}\",\"part_bytes\":{part_bytes},\"parts_per_chunk\":{parts},\"chunks\":{n},\"secs\":{secs:.3},\"chunks_per_s\":{cps:.1},\"MB_per_s\":{:.1},\"us_per_chunk\":{:.1}{extra}}}",
        cps * chunk_bytes as f64 / 1e6,
        1e6 / cps
    );
}

fn main() {
    let layout = realistic_layout();
    let mut chunk = random_chunk(layout, 42, false, 0.02, 0.01);
    let bytes = chunk.tensor_bytes();
    let limits = Limits {
        max_part_bytes: 1 << 20,
        ..Limits::default()
    };
    println!(
        "{{\"bench\":\"wbc-net/chunk\",\"T\":{},\"N\":{},\"obs\":{},\"critic_obs\":{},\"act\":{},\"truncated\":{},\"tensor_bytes\":{bytes}}}",
        layout.steps, layout.num_envs, layout.obs_dim, layout.critic_obs_dim, layout.action_dim, chunk.num_truncated()
    );

    let only = std::env::var("WBC_BENCH_ONLY").unwrap_or_default();
    // 1 MiB twice: the first round also pays for the allocator's cold start (fresh mmap pages).
    let cpu_cases: &[usize] = if only == "loopback" {
        &[]
    } else {
        &[1 << 20, 256 << 10, 64 << 10, 1 << 20]
    };
    for &part_bytes in cpu_cases {
        let parts = chunk.to_parts(part_bytes).unwrap();
        let n_parts = parts.len();
        // CPU only: split into parts (one copy into LE bytes).
        let (n, s) = time_loop(|i| {
            chunk.chunk_seq = i;
            std::hint::black_box(chunk.to_parts(part_bytes).unwrap());
        });
        report("encode_to_parts", part_bytes, n_parts, n, s, bytes, "");
        // CPU only: protobuf encode + decode of the parts (what tonic does on each side).
        let (n, s) = time_loop(|_| {
            for p in &parts {
                let buf = p.encode_to_vec();
                std::hint::black_box(ChunkPart::decode(bytes::Bytes::from(buf)).unwrap());
            }
        });
        report(
            "protobuf_encode_decode",
            part_bytes,
            n_parts,
            n,
            s,
            bytes,
            "",
        );
        // CPU only: assemble + validate.
        let (n, s) = time_loop(|_| {
            let mut it = parts.clone().into_iter();
            let mut asm = ChunkAssembler::start(it.next().unwrap(), &layout, &limits).unwrap();
            for p in it {
                asm.push(p).unwrap();
            }
            std::hint::black_box(asm.finish().unwrap());
        });
        report("assemble_validate", part_bytes, n_parts, n, s, bytes, "");
    }

    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let dims = Dims { steps: layout.steps, obs_dim: layout.obs_dim, critic_obs_dim: layout.critic_obs_dim, action_dim: layout.action_dim };
        let token = Token::new("bench-token-0123456789abcdef", "bench").unwrap();
        let security = ServerSecurity { token: Some(token.clone()), ..ServerSecurity::loopback(0) };
        let srv = start(TestLearner::new(limits.clone(), dims, 1_000_000, false), security).await;
        for (part_bytes, actors) in [(1usize << 20, 1usize), (256 << 10, 1), (64 << 10, 1), (1 << 20, 2), (1 << 20, 4)] {
            let mut tasks = Vec::new();
            let t_start = Instant::now();
            let budget = Duration::from_secs_f64(secs());
            for a in 0..actors {
                let cfg = ClientConfig::new(srv.endpoint()).with_token(Some(token.clone()));
                let mut chunk: Chunk = chunk.clone();
                tasks.push(tokio::spawn(async move {
                    let mut c = connect(&cfg).await.unwrap();
                    let reply = c
                        .register(RegisterRequest {
                            actor_name: format!("bench-{a}"),
                            num_envs: layout.num_envs as u32,
                            protocol_version: PROTOCOL_VERSION,
                            capabilities: Some(Capabilities { max_part_bytes: part_bytes as u64, ..Default::default() }),
                        })
                        .await
                        .unwrap()
                        .into_inner();
                    chunk.actor_id = reply.actor_id;
                    let mut n = 0u64;
                    let mut lat = Vec::new();
                    for i in 0..3 {
                        chunk.chunk_seq = i;
                        push_chunk(&mut c, &chunk, part_bytes).await.unwrap();
                    }
                    let t0 = Instant::now();
                    while t0.elapsed() < budget {
                        chunk.chunk_seq = n + 3;
                        let t = Instant::now();
                        let ack = push_chunk(&mut c, &chunk, part_bytes).await.unwrap();
                        lat.push(t.elapsed().as_secs_f64() * 1e3);
                        assert!(ack.accepted);
                        n += 1;
                    }
                    (n, t0.elapsed().as_secs_f64(), lat)
                }));
            }
            let mut total = 0;
            let mut lat = Vec::new();
            let mut longest: f64 = 0.0;
            for t in tasks {
                let (n, s, l) = t.await.unwrap();
                total += n;
                longest = longest.max(s);
                lat.extend(l);
            }
            let _ = t_start;
            lat.sort_by(|a, b| a.total_cmp(b));
            let p50 = lat[lat.len() / 2];
            let p99 = lat[(lat.len() * 99 / 100).min(lat.len() - 1)];
            let n_parts = chunk.to_parts(part_bytes).unwrap().len();
            report(
                "loopback_push",
                part_bytes,
                n_parts,
                total,
                longest,
                bytes,
                &format!(",\"actors\":{actors},\"latency_ms_p50\":{p50:.3},\"latency_ms_p99\":{p99:.3},\"auth\":true,\"tls\":false"),
            );
        }
        assert_eq!(srv.state().refused.total(), 0);
    });
}
