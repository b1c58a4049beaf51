//! `relnav server`: the coordinator (REST API, gRPC for workers, SQLite queue) until SIGTERM.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use relnav_server::auth::Auth;
use relnav_server::coordinator::{self, CoordinatorConfig};
use relnav_server::listen::ConnectionLimits;
use relnav_server::queue::QueueSettings;

use super::{TokenArg, registry, seconds, terminated};

#[derive(Args)]
pub struct ServerArgs {
    /// The SQLite database file.
    #[arg(long, default_value = "relnav.db")]
    db: PathBuf,
    /// The REST address.
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: SocketAddr,
    /// The gRPC address workers connect to.
    #[arg(long, default_value = "127.0.0.1:50051")]
    grpc_listen: SocketAddr,
    #[command(flatten)]
    token: TokenArg,
    /// Seconds a lease lasts without a heartbeat.
    #[arg(long, default_value_t = 60.0)]
    lease_secs: f64,
    /// Seconds between a worker's heartbeats.
    #[arg(long, default_value_t = 20.0)]
    heartbeat_secs: f64,
    /// Delay before the first retry of a failed run, in milliseconds; doubles per attempt.
    #[arg(long, default_value_t = 5000)]
    backoff_base_ms: u64,
    /// The longest retry delay, in seconds.
    #[arg(long, default_value_t = 600)]
    backoff_cap_secs: u64,
    /// The most runs one sweep may expand to.
    #[arg(long, default_value_t = 10_000)]
    max_runs_per_sweep: usize,
    /// The most runs one submission may expand to, its sweeps together: they are
    /// stored in one transaction that every other write waits for (about 0.2 s per
    /// 1,000 runs on two cores).
    #[arg(long, default_value_t = 1_000)]
    max_runs_per_request: usize,
    /// The most workers registered at once (idle ones unseen for a lease period make
    /// room for a new registration; past it registrations are refused).
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u32).range(1..))]
    max_workers: u32,
    /// The largest REST request body, in bytes.
    #[arg(long, default_value_t = 4 << 20)]
    max_body_bytes: usize,
    /// The largest gRPC message, in bytes.
    #[arg(long, default_value_t = relnav_server::predictor::DEFAULT_MAX_MESSAGE_BYTES)]
    max_grpc_message_bytes: usize,
    /// Predictions the prediction endpoint runs at once.
    #[arg(long, default_value_t = relnav_server::predictor::DEFAULT_INFERENCE_THREADS)]
    inference_threads: usize,
    /// Open connections per listener (REST, gRPC) at most; one more is closed when accepted.
    #[arg(long, default_value_t = 1024)]
    max_connections: usize,
    /// Seconds a client has to send a request head (REST) or its HTTP/2 preface (gRPC),
    /// and the longest pause inside a REST body.
    #[arg(long, default_value_t = 10.0)]
    header_timeout_secs: f64,
    /// Accept the test-only job kinds (for relnav's own tests).
    #[arg(long, hide = true)]
    test_kinds: bool,
}

pub async fn run(args: ServerArgs) -> anyhow::Result<()> {
    let mut queue = QueueSettings::standard(relnav_server::CODE_VERSION);
    queue.lease = seconds("lease-secs", args.lease_secs)?;
    queue.heartbeat_interval = seconds("heartbeat-secs", args.heartbeat_secs)?;
    anyhow::ensure!(queue.heartbeat_interval < queue.lease, "--heartbeat-secs must be below --lease-secs");
    queue.backoff_base = Duration::from_millis(args.backoff_base_ms);
    queue.backoff_cap = Duration::from_secs(args.backoff_cap_secs);
    queue.max_runs_per_sweep = args.max_runs_per_sweep;
    queue.max_runs_per_request = args.max_runs_per_request;
    queue.max_workers = args.max_workers as usize;
    let config = CoordinatorConfig {
        db_path: args.db,
        rest_addr: args.listen,
        grpc_addr: args.grpc_listen,
        auth: Auth::new(args.token.token).context("--token")?,
        queue,
        registry: registry(args.test_kinds),
        max_body_bytes: args.max_body_bytes,
        max_grpc_message_bytes: args.max_grpc_message_bytes,
        reap_interval: Duration::from_millis(500),
        inference_threads: args.inference_threads,
        connections: ConnectionLimits {
            max_connections: args.max_connections,
            header_timeout: seconds("header-timeout-secs", args.header_timeout_secs)?,
            ..ConnectionLimits::default()
        },
    };
    anyhow::ensure!(0 < args.max_connections, "--max-connections must be at least 1");
    match relnav_server::listen::raise_open_files_limit() {
        Ok(limit) => tracing::info!("open files limit {limit}"),
        Err(err) => tracing::warn!("cannot raise the open files limit: {err}"),
    }
    let running = coordinator::start(config).await?;
    // One machine-readable line, so scripts and tests can find ports bound as 0.
    println!("relnav server listening rest={} grpc={}", running.rest_addr, running.grpc_addr);
    tokio::select! {
        result = running.wait() => result,
        () = terminated() => {
            tracing::info!("stopping");
            Ok(())
        }
    }
}
