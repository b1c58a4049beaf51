//! The relnav.v1 protobuf messages and gRPC services, generated at build time.
//!
//! Only this crate knows protobuf: the coordinator and the worker runtime convert
//! to and from their own types at their edges.
#![allow(missing_docs, clippy::all)]

/// Package `relnav.v1`.
pub mod v1 {
    tonic::include_proto!("relnav.v1");
}

/// The encoded file descriptor set of every relnav .proto, for server reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/relnav_descriptor.bin"));

/// The bytes of one artifact chunk on the wire, either way (PutArtifact, GetArtifact).
pub const ARTIFACT_CHUNK_BYTES: usize = 1 << 20;
