//! The `wbc.v1` protocol: messages and the `Learner` service (tonic client and server).
//!
//! Generated at build time from `proto/wbc/v1/wbc.proto` (protox + tonic-prost-build). Bytes
//! fields are [`bytes::Bytes`](prost::bytes::Bytes) and maps are `BTreeMap`s.
//!
//! Validation, auth, tensor encoding and chunking live in the `wbc-net` crate.

/// The `wbc.v1` package.
pub mod v1 {
    #![allow(clippy::all, missing_docs)]
    tonic::include_proto!("wbc.v1");
}

pub use v1::learner_client::LearnerClient;
pub use v1::learner_server::{Learner, LearnerServer};

/// The protocol version this build speaks (`RegisterRequest.protocol_version`).
pub const PROTOCOL_VERSION: u32 = 1;

/// The `.proto` source, for tooling and documentation.
pub const PROTO_SOURCE: &str = include_str!("../wbc/v1/wbc.proto");

#[cfg(test)]
mod tests {
    use super::v1;
    use prost::Message;

    #[test]
    fn messages_round_trip() {
        let part = v1::ChunkPart {
            actor_id: 3,
            chunk_seq: 9,
            part_index: 0,
            num_parts: 1,
            header: Some(v1::ChunkHeader {
                policy_version: 2,
                steps: 24,
                num_envs: 64,
                ..Default::default()
            }),
            pieces: vec![v1::TensorPiece {
                tensor: 1,
                offset: 0,
                data: vec![1u8, 2, 3, 4].into(),
            }],
        };
        let bytes = part.encode_to_vec();
        assert_eq!(v1::ChunkPart::decode(&bytes[..]).unwrap(), part);
        assert_eq!(v1::DType::try_from(1), Ok(v1::DType::DtypeF32));
        assert!(v1::ChunkField::try_from(12).is_err());
        assert!(super::PROTO_SOURCE.contains("package wbc.v1;"));
    }
}
