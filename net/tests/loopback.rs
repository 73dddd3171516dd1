//! End-to-end tests over real tonic on 127.0.0.1 (port 0).

mod common;

use std::time::Duration;

use bytes::Bytes;
use common::{random_chunk, start, Dims, Running, TestLearner};
use futures::StreamExt;
use tonic::Code;
use wbc_net::v1::{
    Capabilities, ChunkField, ChunkPart, DType, HeartbeatRequest, RegisterReply, RegisterRequest,
    StatusRequest, WatchRequest,
};
use wbc_net::{
    connect, encode_policy, push_chunk, refusal_reason, Chunk, Client, ClientConfig, Layout,
    Limits, ServerSecurity, Token, PROTOCOL_VERSION,
};

const DIMS: Dims = Dims {
    steps: 4,
    obs_dim: 6,
    critic_obs_dim: 7,
    action_dim: 3,
};
const ENVS: u32 = 5;
const PART: usize = 1024;

fn limits() -> Limits {
    Limits {
        max_part_bytes: 4096,
        chunk_timeout: Duration::from_secs(5),
        ..Limits::default()
    }
}

async fn server(max_lag: u64) -> Running {
    start(
        TestLearner::new(limits(), DIMS, max_lag, true),
        ServerSecurity::loopback(0),
    )
    .await
}

async fn client(srv: &Running, token: Option<Token>) -> Client {
    let mut cfg = ClientConfig::new(srv.endpoint()).with_token(token);
    cfg.max_attempts = Some(3);
    connect(&cfg).await.expect("connect")
}

fn register_req(name: &str, envs: u32) -> RegisterRequest {
    RegisterRequest {
        actor_name: name.into(),
        num_envs: envs,
        protocol_version: PROTOCOL_VERSION,
        capabilities: Some(Capabilities {
            max_part_bytes: PART as u64,
            inference_device: "cpu".into(),
            ..Default::default()
        }),
    }
}

async fn register(c: &mut Client, envs: u32) -> RegisterReply {
    c.register(register_req("actor", envs))
        .await
        .expect("register")
        .into_inner()
}

fn chunk_for(reply: &RegisterReply, seq: u64, seed: u64) -> Chunk {
    let layout = Layout::from_proto(reply.layout.as_ref().unwrap()).unwrap();
    let mut c = random_chunk(layout, seed, seed.is_multiple_of(2), 0.2, 0.1);
    c.actor_id = reply.actor_id;
    c.chunk_seq = seq;
    c.policy_version = reply.policy_version;
    c
}

async fn push_parts(c: &mut Client, parts: Vec<ChunkPart>) -> Result<(), tonic::Status> {
    c.push_chunk(tokio_stream::iter(parts)).await.map(|_| ())
}

#[track_caller]
fn assert_refused(r: Result<(), tonic::Status>, code: Code, reason: &str) {
    let s = r.expect_err("must be refused");
    assert_eq!(s.code(), code, "{s:?}");
    assert_eq!(refusal_reason(&s), Some(reason), "{s:?}");
}

#[tokio::test]
async fn register_then_multi_part_chunk_is_accepted() {
    let srv = server(2).await;
    let mut c = client(&srv, None).await;
    let reply = register(&mut c, ENVS).await;
    assert_eq!(reply.actor_id, 1);
    assert_eq!(reply.run_config, common::RUN_CONFIG);
    assert_eq!(reply.seed_count, ENVS);
    assert_eq!(reply.max_part_bytes, PART as u64);
    let l = reply.layout.unwrap();
    assert_eq!(
        (
            l.steps_per_chunk,
            l.num_envs,
            l.obs_dim,
            l.critic_obs_dim,
            l.action_dim
        ),
        (4, ENVS, 6, 7, 3)
    );

    let chunk = chunk_for(&reply, 0, 7);
    assert!(chunk.num_truncated() > 0, "the test wants bootstrap rows");
    let parts = chunk.to_parts(PART).unwrap();
    assert!(parts.len() >= 3, "{} parts", parts.len());
    let ack = push_chunk(&mut c, &chunk, PART).await.expect("accepted");
    assert!(ack.accepted);
    assert_eq!(ack.chunk_seq, 0);
    assert_eq!(ack.bytes_received, chunk.tensor_bytes());
    assert_eq!(srv.state().chunks.lock().unwrap().last(), Some(&chunk));

    // A second chunk with per-step std.
    let chunk = chunk_for(&reply, 1, 8);
    push_chunk(&mut c, &chunk, PART).await.expect("accepted");
    assert_eq!(srv.state().chunks.lock().unwrap().last(), Some(&chunk));

    let st = c.status(StatusRequest {}).await.unwrap().into_inner();
    assert_eq!(st.chunks_accepted, 2);
    assert_eq!(st.actors.len(), 1);
    assert_eq!(st.actors[0].num_envs, ENVS);
    assert_eq!(st.actors[0].chunks_accepted, 2);
    assert!(st.chunks_refused.is_empty());
}

/// Every malformed push is refused with its code and reason, and the server goes on accepting
/// valid chunks afterwards.
#[tokio::test]
async fn bad_chunks_are_refused_and_the_server_keeps_serving() {
    let srv = server(1).await;
    let mut c = client(&srv, None).await;
    let reply = register(&mut c, ENVS).await;
    let mut seq = 0u64;
    let mut next_good = |c: &mut Client| {
        seq += 1;
        let chunk = chunk_for(&reply, seq, seq);
        let mut c = c.clone();
        async move {
            push_chunk(&mut c, &chunk, PART)
                .await
                .expect("valid chunk after a refusal")
        }
    };
    next_good(&mut c).await;
    let base = chunk_for(&reply, 1000, 3);
    let parts = || base.to_parts(PART).unwrap();
    let ia = Code::InvalidArgument;
    let fp = Code::FailedPrecondition;

    // NaN / inf in a float tensor (encoded by hand: Chunk::to_parts does not check values).
    for (field, value) in [
        (0usize, f32::NAN),
        (2, f32::INFINITY),
        (3, f32::NEG_INFINITY),
    ] {
        let mut bad = base.clone();
        match field {
            0 => bad.obs[5] = value,
            2 => bad.actions[1] = value,
            _ => bad.log_probs[0] = value,
        }
        assert_refused(
            push_parts(&mut c, bad.to_parts(PART).unwrap()).await,
            ia,
            "non_finite",
        );
        next_good(&mut c).await;
    }
    // A declared shape that does not match the layout.
    let mut p = parts();
    p[0].header.as_mut().unwrap().tensors[0].shape = vec![4, ENVS as u64, 5];
    assert_refused(push_parts(&mut c, p).await, ia, "shape");
    // The header's T.
    let mut p = parts();
    p[0].header.as_mut().unwrap().steps = 3;
    assert_refused(push_parts(&mut c, p).await, ia, "shape");
    // Wrong dtype.
    let mut p = parts();
    p[0].header.as_mut().unwrap().tensors[1].dtype = DType::DtypeU8 as i32;
    assert_refused(push_parts(&mut c, p).await, ia, "dtype");
    // Unknown field / missing field / duplicate field.
    let mut p = parts();
    p[0].header.as_mut().unwrap().tensors[1].field = 99;
    assert_refused(push_parts(&mut c, p).await, ia, "malformed");
    let mut p = parts();
    p[0].header.as_mut().unwrap().tensors.remove(0);
    assert_refused(push_parts(&mut c, p).await, ia, "malformed");
    next_good(&mut c).await;
    // Truncated: the last part missing, or cut short.
    let mut p = parts();
    p.pop();
    assert_refused(push_parts(&mut c, p).await, ia, "incomplete");
    let mut p = parts();
    let last = p.last_mut().unwrap().pieces.last_mut().unwrap();
    last.data = last.data.slice(..last.data.len() - 1);
    assert_refused(push_parts(&mut c, p).await, ia, "data_length");
    let mut p = parts();
    let last = p.last_mut().unwrap().pieces.last_mut().unwrap();
    last.data = last.data.slice(..last.data.len() - 4);
    assert_refused(push_parts(&mut c, p).await, ia, "incomplete");
    // Piece data past the end of its tensor.
    let mut p = parts();
    let last = p.last_mut().unwrap().pieces.last_mut().unwrap();
    last.data = Bytes::from([last.data.as_ref(), &[0u8; 4]].concat());
    assert_refused(push_parts(&mut c, p).await, ia, "data_length");
    // Empty stream.
    assert_refused(push_parts(&mut c, vec![]).await, ia, "incomplete");
    next_good(&mut c).await;
    // Parts out of order, repeated, of another chunk, after the last.
    let mut p = parts();
    p.swap(1, 2);
    assert_refused(push_parts(&mut c, p).await, ia, "part_sequence");
    let mut p = parts();
    let dup = p[1].clone();
    p.insert(2, dup);
    assert_refused(push_parts(&mut c, p).await, ia, "part_sequence");
    let mut p = parts();
    p[2].chunk_seq += 1;
    assert_refused(push_parts(&mut c, p).await, ia, "part_sequence");
    let mut p = parts();
    let extra = ChunkPart {
        part_index: p.len() as u32,
        ..p.last().unwrap().clone()
    };
    p.push(extra);
    assert_refused(push_parts(&mut c, p).await, ia, "part_sequence");
    // Flags that are not 0/1, std ≤ 0, bootstrap rows not matching the truncated flags.
    let mut p = parts();
    let flag_piece = p
        .iter_mut()
        .flat_map(|p| p.pieces.iter_mut())
        .find(|pc| pc.tensor == 7)
        .unwrap();
    let mut v = flag_piece.data.to_vec();
    v[0] = 2;
    flag_piece.data = v.into();
    assert_refused(push_parts(&mut c, p).await, ia, "invalid_value");
    let mut bad = base.clone();
    let (wbc_net::ActionStd::Shared(std) | wbc_net::ActionStd::PerStep(std)) = &mut bad.action_std;
    std[0] = 0.0;
    assert_refused(
        push_parts(&mut c, bad.to_parts(PART).unwrap()).await,
        ia,
        "invalid_value",
    );
    // One more truncated flag on the wire than bootstrap rows.
    let mut p = parts();
    let trunc_piece = p
        .iter_mut()
        .flat_map(|p| p.pieces.iter_mut())
        .find(|pc| pc.tensor == 8)
        .unwrap();
    let mut v = trunc_piece.data.to_vec();
    let j = v.iter().position(|&b| b == 0).unwrap();
    v[j] = 1;
    trunc_piece.data = v.into();
    assert_refused(push_parts(&mut c, p).await, ia, "shape");
    next_good(&mut c).await;

    // State: unknown actor, policy version newer than the server's.
    let mut p = parts();
    for part in &mut p {
        part.actor_id = 4242;
    }
    assert_refused(push_parts(&mut c, p).await, fp, "unknown_actor");
    let mut p = parts();
    p[0].header.as_mut().unwrap().policy_version = 5;
    assert_refused(push_parts(&mut c, p).await, fp, "policy_too_new");
    // A duplicate sequence number.
    let dup = chunk_for(&reply, 1, 1);
    let s = push_chunk(&mut c, &dup, PART).await.unwrap_err();
    assert_eq!(
        (s.code(), refusal_reason(&s)),
        (Code::AlreadyExists, Some("duplicate_chunk"))
    );
    next_good(&mut c).await;

    // Policy moves to 3 with max_lag 1: version 1 is too old, 2 is fine.
    for v in 1..=3 {
        srv.state()
            .policy
            .publish(encode_policy(v, [("w", &[1usize][..], &[0.0f32][..])], ""))
            .unwrap();
    }
    let mut old = chunk_for(&reply, 5000, 1);
    old.policy_version = 1;
    let s = push_chunk(&mut c, &old, PART).await.unwrap_err();
    assert_eq!((s.code(), refusal_reason(&s)), (fp, Some("policy_too_old")));
    old.policy_version = 2;
    push_chunk(&mut c, &old, PART)
        .await
        .expect("within the lag");

    // Wrong protocol version at Register.
    let mut req = register_req("old-actor", ENVS);
    req.protocol_version = 0;
    let s = c.register(req).await.unwrap_err();
    assert_eq!(
        (s.code(), refusal_reason(&s)),
        (fp, Some("protocol_version"))
    );

    let st = c.status(StatusRequest {}).await.unwrap().into_inner();
    let refused = &st.chunks_refused;
    assert_eq!(refused.get("non_finite"), Some(&3));
    assert_eq!(refused.get("part_sequence"), Some(&4));
    assert_eq!(refused.get("unknown_actor"), Some(&1));
    assert_eq!(refused.get("policy_too_old"), Some(&1));
    assert_eq!(refused.get("duplicate_chunk"), Some(&1));
    assert_eq!(st.actors[0].chunks_accepted, st.chunks_accepted);
    assert!(srv
        .state()
        .chunks
        .lock()
        .unwrap()
        .iter()
        .all(|ch| ch.chunk_seq != 1000));
}

#[tokio::test]
async fn oversized_parts_are_refused_before_buffering() {
    let srv = server(1).await;
    let mut c = client(&srv, None).await;
    // Over max_part_bytes (4096) but within the transport limit: the assembler refuses.
    let reply = register(&mut c, 100).await;
    let chunk = chunk_for(&reply, 0, 1);
    let p = chunk.to_parts(16 << 10).unwrap();
    assert!(p.len() > 1);
    assert_refused(
        push_parts(&mut c, p).await,
        Code::InvalidArgument,
        "too_large",
    );
    // Over the transport limit (4096 + 64 KiB): tonic refuses from the length prefix; reported
    // the same way.
    let reply = register(&mut c, 2000).await;
    let chunk = chunk_for(&reply, 0, 1);
    let p = chunk.to_parts(1 << 20).unwrap();
    assert!(p.len() == 1 && prost::Message::encoded_len(&p[0]) > 4096 + (64 << 10));
    assert_refused(
        push_parts(&mut c, p).await,
        Code::InvalidArgument,
        "too_large",
    );
    // A declared num_parts above the limit.
    let mut p = chunk.to_parts(PART).unwrap();
    for part in &mut p {
        part.num_parts = 1_000_000;
    }
    assert_refused(
        push_parts(&mut c, p).await,
        Code::InvalidArgument,
        "too_large",
    );
    // Still serving, and big layouts work in small parts.
    push_chunk(&mut c, &chunk, 4096)
        .await
        .expect("valid chunk in 4 KiB parts");
}

#[tokio::test]
async fn register_refuses_a_layout_over_the_chunk_limit() {
    let limits = Limits {
        max_chunk_bytes: 10_000,
        ..limits()
    };
    let srv = start(
        TestLearner::new(limits, DIMS, 1, false),
        ServerSecurity::loopback(0),
    )
    .await;
    let mut c = client(&srv, None).await;
    let s = c.register(register_req("big", 1000)).await.unwrap_err();
    assert_eq!(
        (s.code(), refusal_reason(&s)),
        (Code::InvalidArgument, Some("too_large"))
    );
    let s = c.register(register_req("", 5)).await.unwrap_err();
    assert_eq!(
        (s.code(), refusal_reason(&s)),
        (Code::InvalidArgument, Some("malformed"))
    );
}

#[tokio::test]
async fn policy_watch_gets_newest_on_subscribe_then_each_version_once() {
    let srv = server(1).await;
    let mut c = client(&srv, None).await;
    let reply = register(&mut c, ENVS).await;
    let policy = &srv.state().policy;
    let weights = |v: u64| {
        (
            vec![2usize, 3],
            (0..6).map(|i| i as f32 + v as f32).collect::<Vec<f32>>(),
        )
    };
    let publish = |v: u64| {
        let (shape, data) = weights(v);
        policy
            .publish(encode_policy(
                v,
                [("actor.0.weight", &shape[..], &data[..])],
                "mlp",
            ))
            .unwrap();
    };
    publish(1);
    publish(2);
    let watch = |have: u64| {
        let mut c = c.clone();
        let id = reply.actor_id;
        async move {
            c.watch_policy(WatchRequest {
                actor_id: id,
                have_version: have,
            })
            .await
            .unwrap()
            .into_inner()
        }
    };
    let mut s = watch(0).await;
    let first = s.next().await.unwrap().unwrap();
    assert_eq!(first.version, 2, "the newest version on subscribe, not 1");
    let w = wbc_net::decode_policy(&first, &Limits::default()).unwrap();
    assert_eq!((w[0].shape.clone(), w[0].data.clone()), weights(2));
    assert_eq!(first.meta, "mlp");

    let mut s2 = watch(2).await; // already has 2: waits for 3
    for v in 3..=5 {
        publish(v);
        assert_eq!(s.next().await.unwrap().unwrap().version, v);
        assert_eq!(s2.next().await.unwrap().unwrap().version, v);
    }
    // Nothing is sent twice.
    assert!(tokio::time::timeout(Duration::from_millis(200), s.next())
        .await
        .is_err());
    // A slow subscriber skips versions instead of queueing them.
    publish(6);
    publish(7);
    publish(8);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let got = s.next().await.unwrap().unwrap().version;
    assert!(got == 8 || got == 6, "got {got}");
    let mut seen = vec![got];
    while *seen.last().unwrap() < 8 {
        seen.push(s.next().await.unwrap().unwrap().version);
    }
    assert!(seen.windows(2).all(|w| w[0] < w[1]), "{seen:?}");
    // Unknown actors cannot watch.
    let mut c2 = c.clone();
    let e = c2
        .watch_policy(WatchRequest {
            actor_id: 999,
            have_version: 0,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition);
}

#[tokio::test]
async fn heartbeat_and_status() {
    let srv = server(1).await;
    let mut c = client(&srv, None).await;
    let reply = register(&mut c, ENVS).await;
    let mut stats = std::collections::BTreeMap::new();
    stats.insert("env_steps_per_s".to_string(), 1234.5);
    let hb = c
        .heartbeat(HeartbeatRequest {
            actor_id: reply.actor_id,
            stats: stats.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!((hb.policy_version, hb.shutdown), (0, false));
    let s = c
        .heartbeat(HeartbeatRequest {
            actor_id: 77,
            stats: stats.clone(),
        })
        .await
        .unwrap_err();
    assert_eq!(
        (s.code(), refusal_reason(&s)),
        (Code::FailedPrecondition, Some("unknown_actor"))
    );
    stats.insert("bad".into(), f64::NAN);
    let s = c
        .heartbeat(HeartbeatRequest {
            actor_id: reply.actor_id,
            stats,
        })
        .await
        .unwrap_err();
    assert_eq!(
        (s.code(), refusal_reason(&s)),
        (Code::InvalidArgument, Some("non_finite"))
    );
    srv.state()
        .shutdown
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let hb = c
        .heartbeat(HeartbeatRequest {
            actor_id: reply.actor_id,
            stats: Default::default(),
        })
        .await
        .unwrap();
    assert!(hb.into_inner().shutdown);
    let st = c.status(StatusRequest {}).await.unwrap().into_inner();
    assert_eq!(st.actors[0].name, "actor");
    assert!(st.actors[0].last_seen_unix_ms > 0);
}

const TOKEN: &str = "wbc-test-token-0123456789";

#[tokio::test]
async fn missing_or_wrong_token_is_unauthenticated() {
    let token = Token::new(TOKEN, "test").unwrap();
    let security = ServerSecurity {
        token: Some(token.clone()),
        ..ServerSecurity::loopback(0)
    };
    let srv = start(TestLearner::new(limits(), DIMS, 1, false), security).await;

    let mut good = client(&srv, Some(token)).await;
    let reply = register(&mut good, ENVS).await;
    push_chunk(&mut good, &chunk_for(&reply, 0, 1), PART)
        .await
        .expect("authenticated push");

    let wrong = Token::new("wbc-test-token-0123456780", "test").unwrap();
    for token in [None, Some(wrong)] {
        let mut c = client(&srv, token).await;
        let e = c
            .register(register_req("intruder", ENVS))
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::Unauthenticated);
        let e = push_chunk(&mut c, &chunk_for(&reply, 1, 1), PART)
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::Unauthenticated);
        let e = c
            .watch_policy(WatchRequest {
                actor_id: reply.actor_id,
                have_version: 0,
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::Unauthenticated);
        let e = c
            .heartbeat(HeartbeatRequest {
                actor_id: reply.actor_id,
                stats: Default::default(),
            })
            .await
            .unwrap_err();
        assert_eq!(e.code(), Code::Unauthenticated);
        let e = c.status(StatusRequest {}).await.unwrap_err();
        assert_eq!(e.code(), Code::Unauthenticated);
    }
    assert_eq!(
        srv.state()
            .accepted
            .load(std::sync::atomic::Ordering::Relaxed),
        1
    );
    assert_eq!(srv.state().registry.len(), 1);
}

#[tokio::test]
async fn public_bind_without_token_is_refused() {
    let security = ServerSecurity {
        bind: "0.0.0.0:0".parse().unwrap(),
        ..Default::default()
    };
    let e = wbc_net::serve(
        TestLearner::new(limits(), DIMS, 1, false),
        &security,
        &limits(),
        async {},
    )
    .await
    .unwrap_err();
    assert!(
        matches!(
            e,
            wbc_net::ServeError::Security(wbc_net::SecurityError::NoTokenOnPublicAddress(_))
        ),
        "{e}"
    );
}

#[tokio::test]
async fn connect_retries_until_the_learner_is_up() {
    // Reserve a port, free it, connect before anything listens there.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut cfg = ClientConfig::new(format!("http://127.0.0.1:{port}"));
    cfg.backoff = wbc_net::Backoff {
        base: Duration::from_millis(20),
        max: Duration::from_millis(100),
        ..Default::default()
    };
    cfg.max_attempts = Some(200);
    let connecting = tokio::spawn(async move { connect(&cfg).await });
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(!connecting.is_finished());
    let listener = tokio::net::TcpListener::bind(("127.0.0.1", port))
        .await
        .unwrap();
    let srv = common::serve_on(
        listener,
        TestLearner::new(limits(), DIMS, 1, false),
        ServerSecurity::loopback(0),
    )
    .await;
    let mut c = tokio::time::timeout(Duration::from_secs(10), connecting)
        .await
        .unwrap()
        .unwrap()
        .expect("connected");
    register(&mut c, ENVS).await;
    drop(srv);
}

/// TLS with a CA-signed certificate made by the `openssl` CLI (skipped when it is missing).
#[cfg(feature = "tls")]
#[tokio::test]
async fn tls_with_token() {
    use std::process::Command;
    let dir = std::env::temp_dir().join(format!("wbc-net-tls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        Command::new("openssl")
            .args(args)
            .current_dir(&dir)
            .output()
    };
    if run(&["version"]).is_err() {
        eprintln!("openssl not found: skipping the TLS test");
        return;
    }
    std::fs::write(dir.join("leaf.ext"), "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\nkeyUsage=digitalSignature,keyEncipherment\nextendedKeyUsage=serverAuth\n").unwrap();
    for args in [
        &[
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-keyout",
            "ca.key",
            "-out",
            "ca.pem",
            "-days",
            "2",
            "-subj",
            "/CN=wbc-test-ca",
        ][..],
        &[
            "req",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-keyout",
            "leaf.key",
            "-out",
            "leaf.csr",
            "-subj",
            "/CN=localhost",
        ][..],
        &[
            "x509",
            "-req",
            "-in",
            "leaf.csr",
            "-CA",
            "ca.pem",
            "-CAkey",
            "ca.key",
            "-CAcreateserial",
            "-out",
            "leaf.pem",
            "-days",
            "2",
            "-extfile",
            "leaf.ext",
        ][..],
    ] {
        let out = run(args).unwrap();
        assert!(
            out.status.success(),
            "openssl {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let token = Token::new(TOKEN, "test").unwrap();
    let security = ServerSecurity {
        token: Some(token.clone()),
        tls: Some(wbc_net::TlsFiles {
            cert: dir.join("leaf.pem"),
            key: dir.join("leaf.key"),
            client_ca: None,
        }),
        ..ServerSecurity::loopback(0)
    };
    let srv = start(TestLearner::new(limits(), DIMS, 1, false), security).await;
    let mut cfg =
        ClientConfig::new(format!("https://localhost:{}", srv.addr.port())).with_token(Some(token));
    cfg.tls = Some(wbc_net::ClientTls {
        ca_cert: Some(dir.join("ca.pem")),
        domain: Some("localhost".into()),
        identity: None,
    });
    cfg.max_attempts = Some(3);
    let mut c = connect(&cfg).await.expect("TLS connect");
    let reply = register(&mut c, ENVS).await;
    push_chunk(&mut c, &chunk_for(&reply, 0, 2), PART)
        .await
        .expect("push over TLS");
    // Plaintext against the TLS port fails.
    let mut plain = ClientConfig::new(srv.endpoint());
    plain.max_attempts = Some(1);
    plain.connect_timeout = Duration::from_secs(2);
    if let Ok(mut c) = connect(&plain).await {
        assert!(c.status(StatusRequest {}).await.is_err());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test]
async fn chunk_field_numbers_are_stable() {
    // The wire numbers are part of the protocol.
    assert_eq!(ChunkField::Obs as i32, 1);
    assert_eq!(ChunkField::Terminated as i32, 8);
    assert_eq!(ChunkField::LastCriticObs as i32, 11);
    assert_eq!(DType::DtypeF32 as i32, 1);
    assert_eq!(DType::DtypeU8 as i32, 2);
}
