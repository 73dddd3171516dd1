//! Compiles `wbc/v1/wbc.proto` with protox (a pure-Rust protobuf compiler, so no `protoc` binary is
//! needed) and generates prost messages and the tonic client and server.

use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = Path::new("wbc/v1/wbc.proto");
    println!("cargo:rerun-if-changed={}", proto.display());
    let fds = protox::compile([proto], ["."])?;
    tonic_prost_build::configure()
        // Tensor payloads decode as `bytes::Bytes` slices of the receive buffer (no copy).
        .bytes(".")
        // Deterministic map order (stats, counters) for encoding and tests.
        .btree_map(".")
        .build_client(true)
        .build_server(true)
        .compile_fds(fds)?;
    Ok(())
}
