//! relnav's coordinator: a leased SQLite run queue behind a REST API (sweeps, runs,
//! result tables) and a gRPC service for workers.
//!
//! A sweep submitted over REST ([`http`]) is expanded and validated against the
//! job-kind registry ([`sweep`]), stored as runs ([`queue`]), leased to workers
//! over gRPC ([`grpc`]), executed by `relnav_worker::runtime`, and summarised into
//! the paper's tables ([`table`]). Only this crate knows HTTP routes and SQL.
#![deny(missing_docs)]

/// Bearer-token checks shared by REST and gRPC.
pub mod auth;
/// Result bundles: sweeps' runs written to a folder and read back.
pub mod bundle;
/// The REST client behind the `submit`, `status` and `table` subcommands.
pub mod client;
/// Starting and stopping a coordinator.
pub mod coordinator;
/// The SQLite database.
pub mod db;
/// The gRPC service workers talk to.
pub mod grpc;
/// The REST API.
pub mod http;
/// Connection guards of the two listeners: bounds, timeouts, the open-files limit.
pub mod listen;
/// The prediction endpoint (gRPC `relnav.v1.Predictor`).
pub mod predictor;
/// The leased run queue.
pub mod queue;
/// Bounded quoting of client text in error messages.
pub mod quote;
/// Bounds on names, counts and error texts a worker sends over gRPC.
pub mod reported;
/// What a run is: status, attempts, config hash, artifact names.
pub mod run;
/// Sweep specs and their expansion.
pub mod sweep;
/// Result tables.
pub mod table;
/// Stored text made safe to print on a terminal.
pub mod terminal;
/// Timestamps.
pub mod time;

/// The git commit this binary was built from.
pub const CODE_VERSION: &str = env!("RELNAV_CODE_VERSION");
