//! `relnav worker`: claims and runs a coordinator's runs until SIGTERM, idleness or its run budget.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use clap::Args;
use relnav_server::auth::Auth;
use relnav_worker::runtime::{ExitReason, Placement, WorkerConfig, run_worker};
use tokio::sync::watch;

use super::{TokenArg, registry, seconds, terminated};

#[derive(Args)]
pub struct WorkerArgs {
    /// The coordinator's gRPC URL.
    #[arg(long, default_value = "http://127.0.0.1:50051")]
    coordinator: String,
    /// Compute threads [default: the Slurm allocation's SLURM_CPUS_PER_TASK, else the machine's cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Only runs of this sweep and the runs it depends on (repeatable); default: any run.
    #[arg(long = "sweep", value_name = "ID")]
    sweeps: Vec<i64>,
    /// Exit (status 0) once no run was offered for this many seconds.
    #[arg(long, value_name = "SECS")]
    exit_when_idle: Option<f64>,
    /// Exit after this many runs, whatever their outcome.
    #[arg(long, value_name = "N")]
    max_runs: Option<u64>,
    /// The name the coordinator shows [default: the host, or slurm-JOB_TASK@host in a Slurm job].
    #[arg(long)]
    name: Option<String>,
    /// Root of the real datasets (ETH-UCY, SDD, NBA).
    #[arg(long, env = "RELNAV_DATA")]
    data: Option<PathBuf>,
    /// Cache for regenerable files (synthetic datasets).
    #[arg(long, default_value = ".relnav/cache")]
    cache: PathBuf,
    #[command(flatten)]
    token: TokenArg,
    /// Seconds a stopping worker lets its current run finish before giving it back.
    #[arg(long, default_value_t = 30)]
    grace_secs: u64,
    /// The largest gRPC message, in bytes.
    #[arg(long, default_value_t = 16 << 20)]
    max_grpc_message_bytes: usize,
    /// Run the test-only job kinds (for relnav's own tests).
    #[arg(long, hide = true)]
    test_kinds: bool,
}

pub async fn run(args: WorkerArgs) -> anyhow::Result<()> {
    let mut placement = Placement::from_env();
    let threads = args.threads.unwrap_or_else(|| placement.default_threads());
    anyhow::ensure!(0 < threads, "--threads must be at least 1");
    anyhow::ensure!(args.max_runs != Some(0), "--max-runs must be at least 1");
    let exit_when_idle = args.exit_when_idle.map(|secs| seconds("exit-when-idle", secs)).transpose()?;
    if let Some(name) = args.name {
        anyhow::ensure!(!name.trim().is_empty(), "--name must not be empty");
        placement.name = name;
    }
    let config = WorkerConfig {
        coordinator: args.coordinator,
        threads,
        data_dir: args.data,
        cache_dir: args.cache,
        auth: Auth::new(args.token.token).context("--token")?.client().context("--token")?,
        code_version: relnav_server::CODE_VERSION.to_owned(),
        registry: registry(args.test_kinds),
        claim_wait: Duration::from_secs(10),
        grace: Duration::from_secs(args.grace_secs),
        max_message_bytes: args.max_grpc_message_bytes,
        placement,
        sweeps: args.sweeps,
        exit_when_idle,
        max_runs: args.max_runs,
    };
    let (stop, stopped) = watch::channel(false);
    tokio::spawn(async move {
        terminated().await;
        tracing::info!("stopping: no new claims");
        let _ = stop.send(true);
    });
    let stats = run_worker(config, stopped).await?;
    let reason = match stats.reason {
        ExitReason::Signal => "signal",
        ExitReason::Idle => "idle",
        ExitReason::MaxRuns => "max-runs",
    };
    tracing::info!(
        completed = stats.completed,
        failed = stats.failed,
        dropped = stats.dropped,
        reason,
        "worker stopped"
    );
    Ok(())
}
