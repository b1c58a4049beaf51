//! `relnav`: the one user-facing binary: coordinator, worker, sweep submission,
//! status, result tables, the quickstart and the benchmarks.
//!
//! Thin over the `relnav_server` and `relnav_worker` libraries.

mod bench;
mod local;
mod plot;
mod predict;
mod quickstart;
mod slurm;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use relnav_server::auth::Auth;
use relnav_server::bundle;
use relnav_server::client::{ApiClient, TableRequest};
use relnav_server::coordinator::{self, CoordinatorConfig};
use relnav_server::listen::ConnectionLimits;
use relnav_server::queue::ImportOutcome;
use relnav_server::queue::QueueSettings;
use relnav_server::runtime::{Placement, StopReason, WorkerConfig, run_worker};
use relnav_server::table::{Table, TableFormat};
use relnav_server::terminal::printable;
use relnav_worker::job::Registry;
use tokio::sync::watch;

// burn-flex allocates and frees large tensors every step; mimalloc reuses that memory
// instead of glibc's mmap/munmap and page faults (STACK.md: 10-35 % of a training step).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `mi_option_purge_delay`: the 16th `mi_option_e` of mimalloc.h (v2 and
/// v3); libmimalloc-sys names no constant for it. A test checks its v3 default (1000 ms).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Keeps freed memory mapped instead of returning it to the OS a second later: every
/// training step and Predict call frees and reallocates the same large tensors, and
/// re-faulting them (the kernel zeroing pages) cost 10 % of a step. The process keeps
/// its peak memory instead (measured: `relnav bench serve` p50 270 -> 218 ms).
fn keep_freed_memory() {
    // SAFETY: mi_option_set is not thread safe; this runs first thing in main, before
    // any other thread of this process exists.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

#[derive(Parser)]
#[command(name = "relnav", version = relnav_server::CODE_VERSION, about = "relnav: relational reasoning for social robot navigation, as an experiment server")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs the coordinator: REST API, gRPC for workers, SQLite queue.
    Server(ServerArgs),
    /// Runs a worker that claims runs from a coordinator.
    Worker(WorkerArgs),
    /// Submits the sweeps of a YAML file (one per document).
    Submit(SubmitArgs),
    /// Shows sweeps, or one sweep's runs by status.
    Status(StatusArgs),
    /// Prints a sweep's result table.
    Table(TableArgs),
    /// Writes sweeps' runs (configs, results, metric series, artifacts) as a result bundle.
    Export(ExportArgs),
    /// Imports a result bundle: its runs matched as a submission deduplicates, so a
    /// bundle's finished runs complete queued ones and its checkpoints resume here.
    Import(ImportArgs),
    /// Names trained predictors for the prediction endpoint: set, list, rm.
    Alias(AliasArgs),
    /// Runs experiments/quickstart.yaml end to end on a local coordinator and worker.
    Quickstart(quickstart::QuickstartArgs),
    /// Calls the prediction endpoint with histories from a JSON file (the reference client).
    Predict(predict::PredictArgs),
    /// Draws the figures of stored predict.train runs (curves, heat maps, scenes) as PNG and SVG.
    Plot(plot::PlotArgs),
    /// Runs one job of a kind in this process, without a coordinator.
    Run(local::RunArgs),
    /// Draws one navigation episode: a PNG of the paths and an animated GIF.
    Render(local::RenderArgs),
    /// Runs a benchmark; the last line printed is a JSON object of figures.
    Bench(bench::BenchArgs),
    /// Workers on a Slurm cluster: `submit` a job array that drains a sweep.
    Slurm(slurm::SlurmArgs),
}

#[derive(Args, Clone)]
struct TokenArg {
    /// Bearer token for every REST and gRPC call.
    #[arg(long, env = "RELNAV_TOKEN", hide_env_values = true)]
    token: Option<String>,
}

#[derive(Args)]
struct ServerArgs {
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

#[derive(Args)]
struct WorkerArgs {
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

#[derive(Args, Clone)]
struct ServerUrl {
    /// The coordinator's REST URL.
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    server: String,
    #[command(flatten)]
    token: TokenArg,
}

#[derive(Args)]
struct SubmitArgs {
    /// A YAML (or JSON) file of sweeps, one per document.
    file: PathBuf,
    #[command(flatten)]
    server: ServerUrl,
}

#[derive(Args)]
struct StatusArgs {
    /// A sweep's id or name, to list its runs too (status, progress, attempts); without
    /// it, every sweep is listed.
    sweep: Option<String>,
    /// Lists the registered workers instead: where each runs, when last seen, its runs.
    #[arg(long, conflicts_with = "sweep")]
    workers: bool,
    /// Lists the workers of this Slurm job (the id `relnav slurm submit` printed).
    #[arg(long, value_name = "JOB", conflicts_with = "sweep")]
    slurm_job: Option<String>,
    #[command(flatten)]
    server: ServerUrl,
}

#[derive(Args)]
struct TableArgs {
    /// The sweep's id or name; several stack their tables under a leading `sweep` label
    /// (Table VI: `experiments/table6-navigation.yaml` has a sweep per row). A result
    /// bundle's folder reads that bundle instead of a coordinator: alone, all its sweeps;
    /// with names, those of its sweeps.
    #[arg(required = true)]
    sweeps: Vec<String>,
    /// Comma-separated config paths labelling the rows.
    #[arg(long)]
    rows: Option<String>,
    /// A config path whose values become columns.
    #[arg(long)]
    cols: Option<String>,
    /// Comma-separated metric names.
    #[arg(long)]
    metric: String,
    /// md, csv, tex or json.
    #[arg(long, default_value = "md")]
    format: String,
    /// Decimals shown.
    #[arg(long, default_value_t = 3)]
    digits: usize,
    /// Reads bundles with the test job kinds too (for tests).
    #[arg(long, hide = true)]
    test_kinds: bool,
    #[command(flatten)]
    server: ServerUrl,
}

#[derive(Args)]
struct ExportArgs {
    /// The sweeps, by id or name; the runs they depend on come along.
    #[arg(required = true)]
    sweeps: Vec<String>,
    /// The bundle's folder: new, empty, or an earlier bundle (replaced).
    #[arg(long)]
    out: PathBuf,
    /// Which artifacts to carry: none, final (succeeded runs' artifacts but their resume
    /// checkpoints) or all (every run's, so unfinished runs can resume elsewhere).
    #[arg(long, value_enum, default_value = "final")]
    artifacts: relnav_server::bundle::ArtifactChoice,
    #[command(flatten)]
    server: ServerUrl,
}

#[derive(Args)]
struct ImportArgs {
    /// The bundle's folder (`relnav export --out`).
    dir: PathBuf,
    #[command(flatten)]
    server: ServerUrl,
}

#[derive(Args)]
struct AliasArgs {
    #[command(subcommand)]
    action: AliasAction,
}

#[derive(Subcommand)]
enum AliasAction {
    /// Points NAME at a succeeded predict.train run (creating or moving it).
    Set {
        /// The alias: a letter, then letters, digits, '.', '_' or '-'.
        name: String,
        /// The predict.train run.
        run_id: i64,
        #[command(flatten)]
        server: ServerUrl,
    },
    /// Lists every alias.
    List {
        #[command(flatten)]
        server: ServerUrl,
    },
    /// Removes an alias (the run and its checkpoint stay).
    Rm {
        /// The alias.
        name: String,
        #[command(flatten)]
        server: ServerUrl,
    },
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("RELNAV_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_log_filter(&cli.command))),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let runtime = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(runtime) => runtime,
        Err(err) => {
            eprintln!("relnav: cannot start the async runtime: {err}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(dispatch(cli.command)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("relnav: {}", printable(&format!("{err:#}")));
            ExitCode::FAILURE
        }
    }
}

fn default_log_filter(command: &Command) -> &'static str {
    match command {
        Command::Server(_) | Command::Worker(_) => "info",
        _ => "warn",
    }
}

async fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Server(args) => server(args).await,
        Command::Worker(args) => worker(args).await,
        Command::Submit(args) => submit(args).await,
        Command::Status(args) => status(args).await,
        Command::Table(args) => table(args).await,
        Command::Export(args) => export(args).await,
        Command::Import(args) => import(args).await,
        Command::Alias(args) => alias(args).await,
        Command::Quickstart(args) => quickstart::run(args).await,
        Command::Predict(args) => predict::run(args).await,
        Command::Plot(args) => plot::run(args).await,
        Command::Run(args) => tokio::task::spawn_blocking(move || local::run(args)).await?,
        Command::Render(args) => tokio::task::spawn_blocking(move || local::render(args)).await?,
        Command::Bench(args) => bench::run(args).await,
        Command::Slurm(args) => slurm::run(args).await,
    }
}

fn registry(test_kinds: bool) -> Registry {
    match test_kinds {
        true => Registry::with_test_kinds(),
        false => Registry::standard(),
    }
}

fn seconds(field: &str, value: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(value)
        .map_err(|_| anyhow::anyhow!("--{field}: {value} is not a positive number of seconds"))
}

async fn server(args: ServerArgs) -> anyhow::Result<()> {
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

async fn worker(args: WorkerArgs) -> anyhow::Result<()> {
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
        auth: Auth::new(args.token.token).context("--token")?,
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
        StopReason::Signal => "signal",
        StopReason::Idle => "idle",
        StopReason::MaxRuns => "max-runs",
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

/// Resolves on SIGTERM or Ctrl-C.
async fn terminated() {
    #[cfg(unix)]
    {
        let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(term) => term,
            Err(_) => return std::future::pending().await,
        };
        tokio::select! {
            _ = term.recv() => {}
            _ = tokio::signal::ctrl_c() => {}
        }
    }
    #[cfg(not(unix))]
    let _ = tokio::signal::ctrl_c().await;
}

fn client(server: ServerUrl) -> anyhow::Result<ApiClient> {
    Ok(ApiClient::new(&server.server, Auth::new(server.token.token).context("--token")?))
}

async fn submit(args: SubmitArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    let client = client(args.server)?;
    let replies = client.submit_yaml(&text).await.with_context(|| format!("{}", args.file.display()))?;
    for reply in replies {
        println!("{}", serde_json::to_string(&reply)?);
    }
    Ok(())
}

async fn status(args: StatusArgs) -> anyhow::Result<()> {
    let client = client(args.server)?;
    if args.workers || args.slurm_job.is_some() {
        return workers(&client, args.slurm_job.as_deref()).await;
    }
    let one = match &args.sweep {
        Some(reference) => client.sweep_ids(std::slice::from_ref(reference)).await?.first().copied(),
        None => None,
    };
    let sweeps = match one {
        Some(id) => vec![client.sweep(id).await?],
        None => client.sweeps().await?.as_array().cloned().unwrap_or_default(),
    };
    println!("{:>5}  {:<28} {:<16} {:>6}  counts", "sweep", "name", "kind", "runs");
    for sweep in sweeps {
        let counts = sweep["counts"]
            .as_object()
            .map(|counts| counts.iter().map(|(status, n)| format!("{status}={n}")).collect::<Vec<_>>().join(" "))
            .unwrap_or_default();
        println!(
            "{:>5}  {:<28} {:<16} {:>6}  {counts}",
            // serde_json's Value ignores widths: pad its text.
            sweep["id"].to_string(),
            printable(sweep["name"].as_str().unwrap_or("")),
            printable(sweep["kind"].as_str().unwrap_or("")),
            sweep["total"].to_string()
        );
    }
    match one {
        Some(id) => sweep_runs(&client, id).await,
        None => Ok(()),
    }
}

/// Prints one line per run of sweep `id`: its status, progress, attempts and last error.
async fn sweep_runs(client: &ApiClient, id: i64) -> anyhow::Result<()> {
    println!("\n{:>5}  {:<10} {:>8} {:>8} {:>6}  last error", "run", "status", "progress", "attempts", "seed");
    for run in client.sweep_runs(id).await? {
        let progress = run["progress"].as_f64().map_or(String::new(), |p| format!("{:.1} %", 100.0 * p));
        let attempts = format!("{}/{}", run["attempts"], run["max_attempts"]);
        println!(
            "{:>5}  {:<10} {:>8} {:>8} {:>6}  {}",
            run["id"].to_string(),
            run["status"].as_str().unwrap_or(""),
            progress,
            attempts,
            run["seed"].to_string(),
            printable(run["last_error"].as_str().unwrap_or(""))
        );
    }
    Ok(())
}

async fn workers(client: &ApiClient, slurm_job: Option<&str>) -> anyhow::Result<()> {
    let workers = client.workers(slurm_job).await?;
    let workers = workers.as_array().cloned().unwrap_or_default();
    if let (Some(job), true) = (slurm_job, workers.is_empty()) {
        anyhow::bail!("no worker of Slurm job {job} has registered (yet)");
    }
    let now = relnav_server::time::now_ms();
    println!("{:<12} {:<32} {:>5} {:>10}  leased runs", "worker", "name", "cores", "last seen");
    for worker in workers {
        let seen =
            worker["last_seen_at"].as_i64().map_or(String::new(), |at| format!("{:.0} s ago", (now - at) as f64 / 1e3));
        let runs = worker["leased_runs"]
            .as_array()
            .map(|runs| runs.iter().map(ToString::to_string).collect::<Vec<_>>().join(" "))
            .unwrap_or_default();
        println!(
            "{:<12} {:<32} {:>5} {:>10}  {runs}",
            printable(worker["id"].as_str().unwrap_or("")),
            printable(worker["name"].as_str().unwrap_or("")),
            worker["cores"],
            seen
        );
    }
    Ok(())
}

async fn alias(args: AliasArgs) -> anyhow::Result<()> {
    match args.action {
        AliasAction::Set { name, run_id, server } => {
            let alias = client(server)?.set_alias(&name, run_id).await?;
            println!("{} -> run {}", alias["name"].as_str().unwrap_or(&name), alias["run_id"]);
        }
        AliasAction::List { server } => {
            let aliases = client(server)?.aliases().await?;
            println!("{:<24} {:>6}", "alias", "run");
            for alias in aliases.as_array().into_iter().flatten() {
                println!("{:<24} {:>6}", printable(alias["name"].as_str().unwrap_or("")), alias["run_id"]);
            }
        }
        AliasAction::Rm { name, server } => {
            client(server)?.remove_alias(&name).await?;
            println!("removed {name}");
        }
    }
    Ok(())
}

async fn table(args: TableArgs) -> anyhow::Result<()> {
    let (bundles, names): (Vec<String>, Vec<String>) =
        args.sweeps.iter().cloned().partition(|arg| bundle::local::is_bundle(std::path::Path::new(arg)));
    if bundles.is_empty() {
        let client = client(args.server.clone())?;
        let sweeps = client.sweep_ids(&names).await?;
        return print_table(&client, &sweeps, &args).await;
    }
    let dirs: Vec<PathBuf> = bundles.iter().map(PathBuf::from).collect();
    let local = bundle::local::LocalBundles::open(&dirs, registry(args.test_kinds)).await?;
    let sweeps = match names.is_empty() {
        true => local.sweeps(),
        false => local.client.sweep_ids(&names).await?,
    };
    let printed = print_table(&local.client, &sweeps, &args).await;
    local.close().await?;
    printed
}

/// Prints the table of `sweeps`, stacked under their names when there are several.
async fn print_table(client: &ApiClient, sweeps: &[i64], args: &TableArgs) -> anyhow::Result<()> {
    let request = TableRequest {
        rows: args.rows.clone(),
        cols: args.cols.clone(),
        metric: args.metric.clone(),
        format: Some(args.format.clone()),
        digits: Some(args.digits),
    };
    if let [sweep] = sweeps[..] {
        print!("{}", client.table(sweep, &request).await?);
        return Ok(());
    }
    let format: TableFormat = serde_json::from_value(serde_json::Value::String(args.format.clone()))
        .map_err(|_| anyhow::anyhow!("--format: `{}` is not md, csv, tex or json", args.format))?;
    let request = TableRequest { format: Some("json".into()), ..request };
    let mut parts = Vec::with_capacity(sweeps.len());
    for sweep in sweeps {
        let table: Table = serde_json::from_str(&client.table(*sweep, &request).await?)
            .with_context(|| format!("sweep {sweep}: reading its table"))?;
        let name =
            client.get_json(&format!("/v1/sweeps/{sweep}")).await?["name"].as_str().unwrap_or_default().to_owned();
        parts.push((name, table));
    }
    let stacked = Table::stack(parts).context("stacking the sweeps' tables")?;
    print!("{}", stacked.render(format, args.digits));
    Ok(())
}

async fn export(args: ExportArgs) -> anyhow::Result<()> {
    let client = client(args.server)?;
    let sweeps = client.sweep_ids(&args.sweeps).await?;
    let exported = relnav_server::bundle::export::export(&client, &sweeps, &args.out, args.artifacts).await?;
    println!(
        "{}: {} sweeps, {} runs, {} files of {} bytes",
        args.out.display(),
        exported.sweeps,
        exported.runs,
        exported.files,
        exported.bytes
    );
    Ok(())
}

async fn import(args: ImportArgs) -> anyhow::Result<()> {
    let limits = relnav_server::bundle::check::Limits::default();
    let body = bundle::files::import_body(&args.dir, &limits)?;
    let report = client(args.server)?.import(&body).await?;
    let new = report.sweeps.iter().filter(|sweep| sweep.new).count();
    println!(
        "{}: {} sweeps ({new} new); {} runs: {} added, {} completed, {} filled, {} kept",
        args.dir.display(),
        report.sweeps.len(),
        report.runs.len(),
        report.count(ImportOutcome::Added),
        report.count(ImportOutcome::Completed),
        report.count(ImportOutcome::Filled),
        report.count(ImportOutcome::Kept),
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_purge_delay_option_is_the_one_mimalloc_documents() {
        // Its neighbours' defaults differ (eager_commit_delay 1, use_numa_nodes 0), so a
        // renumbered header would show here (mimalloc v3's options.c: purge_delay 1000). The test binary never calls main.
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
            assert_eq!(unsafe { libmimalloc_sys::mi_option_get(MI_OPTION_PURGE_DELAY) }, 1000);
        }
    }
}
