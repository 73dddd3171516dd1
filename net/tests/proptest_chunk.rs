//! Property tests of the decode/validate path: random bytes, shapes, mutations and truncations
//! never panic and are refused unless valid; encode → parts → assemble is the identity.

mod common;

use bytes::Bytes;
use common::random_chunk;
use proptest::prelude::*;
use prost::Message;
use wbc_net::tensor::{decode_f32, decode_u8};
use wbc_net::v1::{ChunkPart, DType, Tensor};
use wbc_net::{Chunk, ChunkAssembler, Layout, Limits, Refusal};

fn limits() -> Limits {
    Limits {
        max_part_bytes: 1 << 16,
        ..Limits::default()
    }
}

fn arb_layout() -> impl Strategy<Value = Layout> {
    (1usize..5, 1usize..6, 1usize..7, 1usize..7, 1usize..5).prop_map(
        |(steps, num_envs, obs_dim, critic_obs_dim, action_dim)| Layout {
            steps,
            num_envs,
            obs_dim,
            critic_obs_dim,
            action_dim,
        },
    )
}

/// (chunk, max_part_bytes)
fn arb_chunk() -> impl Strategy<Value = (Chunk, usize)> {
    (
        arb_layout(),
        any::<u64>(),
        any::<bool>(),
        0.0f64..1.0,
        0.0f64..0.5,
        1024usize..6000,
    )
        .prop_map(|(layout, seed, per_step, trunc_p, term_p, max_part)| {
            let mut c = random_chunk(layout, seed, per_step, trunc_p, term_p);
            c.actor_id = seed % 1000 + 1;
            c.chunk_seq = seed >> 40;
            c.policy_version = seed % 7;
            (c, max_part)
        })
}

/// Feeds parts to a fresh assembler for `layout`; never panics by construction of the test.
fn assemble(parts: Vec<ChunkPart>, layout: &Layout) -> Result<Chunk, Refusal> {
    let mut it = parts.into_iter();
    let first = it
        .next()
        .ok_or_else(|| Refusal::Incomplete("no parts".into()))?;
    let mut asm = ChunkAssembler::start(first, layout, &limits())?;
    for p in it {
        asm.push(p)?;
    }
    asm.finish()
}

/// Through the wire format: encode every part to bytes and decode it again.
fn through_bytes(parts: &[ChunkPart]) -> Vec<Vec<u8>> {
    parts.iter().map(|p| p.encode_to_vec()).collect()
}

/// Decodes the byte buffers and assembles; a decoding failure counts as a refusal.
fn decode_and_assemble(bufs: &[Vec<u8>], layout: &Layout) -> Result<Chunk, ()> {
    let parts: Result<Vec<ChunkPart>, _> = bufs.iter().map(|b| ChunkPart::decode(&b[..])).collect();
    assemble(parts.map_err(|_| ())?, layout).map_err(|_| ())
}

/// Whatever the assembler accepts is a valid chunk of the layout.
fn assert_accepted_is_valid(c: &Chunk, layout: &Layout) {
    assert_eq!(&c.layout, layout);
    c.validate(&limits())
        .expect("an accepted chunk must validate");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn round_trip((chunk, max_part) in arb_chunk()) {
        chunk.validate(&limits()).unwrap();
        let parts = chunk.to_parts(max_part).unwrap();
        for p in &parts {
            prop_assert!(p.encoded_len() <= max_part, "part of {} bytes > {max_part}", p.encoded_len());
        }
        let bufs = through_bytes(&parts);
        let back = decode_and_assemble(&bufs, &chunk.layout).expect("valid chunk refused");
        prop_assert_eq!(&back, &chunk);
        prop_assert_eq!(assemble(parts, &chunk.layout).unwrap(), chunk);
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048), layout in arb_layout()) {
        if let Ok(part) = ChunkPart::decode(&bytes[..]) {
            if let Ok(c) = assemble(vec![part], &layout) {
                assert_accepted_is_valid(&c, &layout);
            }
        }
    }

    #[test]
    fn byte_flips_never_panic_and_accepted_means_valid(
        (chunk, max_part) in arb_chunk(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<prop::sample::Index>(), 1u8..=255), 1..6),
    ) {
        let mut bufs = through_bytes(&chunk.to_parts(max_part).unwrap());
        for (part, byte, xor) in flips {
            let n = bufs.len();
            let b = &mut bufs[part.index(n)];
            if !b.is_empty() {
                let i = byte.index(b.len());
                b[i] ^= xor;
            }
        }
        if let Ok(c) = decode_and_assemble(&bufs, &chunk.layout) {
            assert_accepted_is_valid(&c, &chunk.layout);
        }
    }

    #[test]
    fn truncations_are_refused((chunk, max_part) in arb_chunk(), which in any::<prop::sample::Index>(), cut in any::<prop::sample::Index>()) {
        let bufs = through_bytes(&chunk.to_parts(max_part).unwrap());
        // Cut one part's encoding short.
        let mut short = bufs.clone();
        let p = which.index(short.len());
        let len = short[p].len();
        short[p].truncate(cut.index(len));
        prop_assert!(decode_and_assemble(&short, &chunk.layout).is_err());
        // Drop a part.
        let mut missing = bufs.clone();
        missing.remove(p);
        prop_assert!(decode_and_assemble(&missing, &chunk.layout).is_err());
        // Repeat a part.
        let mut repeated = bufs.clone();
        repeated.insert(p, bufs[p].clone());
        prop_assert!(decode_and_assemble(&repeated, &chunk.layout).is_err());
        // Swap two parts.
        if bufs.len() > 1 {
            let mut swapped = bufs.clone();
            swapped.swap(p, (p + 1) % bufs.len());
            prop_assert!(decode_and_assemble(&swapped, &chunk.layout).is_err());
        }
    }

    #[test]
    fn non_finite_values_are_refused((chunk, max_part) in arb_chunk(), field in 0usize..7, at in any::<prop::sample::Index>(), kind in 0usize..3) {
        let bad_value = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][kind];
        let mut bad = chunk.clone();
        let v: &mut Vec<f32> = match field {
            0 => &mut bad.obs,
            1 => &mut bad.critic_obs,
            2 => &mut bad.actions,
            3 => &mut bad.log_probs,
            4 => &mut bad.action_mean,
            5 => &mut bad.rewards,
            _ => &mut bad.last_critic_obs,
        };
        let i = at.index(v.len());
        v[i] = bad_value;
        let r = assemble(bad.to_parts(max_part).unwrap(), &chunk.layout);
        prop_assert_eq!(r.unwrap_err().reason(), "non_finite");
        prop_assert_eq!(bad.validate(&limits()).unwrap_err().reason(), "non_finite");
    }

    #[test]
    fn wrong_layout_is_refused((chunk, max_part) in arb_chunk(), dim in 0usize..5) {
        let mut other = chunk.layout;
        match dim {
            0 => other.steps += 1,
            1 => other.num_envs += 1,
            2 => other.obs_dim += 1,
            3 => other.critic_obs_dim += 1,
            _ => other.action_dim += 1,
        }
        let r = assemble(chunk.to_parts(max_part).unwrap(), &other);
        prop_assert_eq!(r.unwrap_err().reason(), "shape");
    }

    #[test]
    fn tensor_decode_never_panics(
        shape in proptest::collection::vec(any::<u64>(), 0..5),
        small_shape in proptest::collection::vec(0u64..6, 0..4),
        data in proptest::collection::vec(any::<u8>(), 0..512),
        dtype in -1i32..4,
        use_small in any::<bool>(),
    ) {
        let shape = if use_small { small_shape } else { shape };
        let t = Tensor { name: "t".into(), shape: shape.clone(), dtype, data: Bytes::from(data.clone()) };
        let numel = shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d));
        let f = decode_f32(&t, 1 << 20);
        let valid_f32 = dtype == DType::DtypeF32 as i32
            && numel.is_some_and(|n| n <= 1 << 20 && n * 4 == data.len() as u64)
            && data.chunks_exact(4).all(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite());
        prop_assert_eq!(f.is_ok(), valid_f32);
        if let Ok((s, v)) = f {
            prop_assert_eq!(s.iter().map(|&d| d as u64).collect::<Vec<_>>(), shape.clone());
            prop_assert_eq!(v.len() * 4, data.len());
        }
        let u = decode_u8(&t, 1 << 20);
        let valid_u8 = dtype == DType::DtypeU8 as i32 && numel.is_some_and(|n| n <= 1 << 20 && n == data.len() as u64);
        prop_assert_eq!(u.is_ok(), valid_u8);
    }
}
