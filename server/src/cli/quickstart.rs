//! `relnav quickstart`: a coordinator on `./relnav.db`, one in-process worker, the
//! sweeps of `experiments/quickstart.yaml`, progress bars, then the result tables.
//!
//! Everything goes through the real REST and gRPC paths on loopback ports; the REST
//! address (`--listen`, 127.0.0.1:8080 unless taken) also serves the dashboard, which
//! `--serve` keeps up after the tables until Ctrl-C.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use relnav_server::auth::Auth;
use relnav_server::client::{ApiClient, TableRequest, sweep_documents};
use relnav_server::coordinator::{self, CoordinatorConfig};
use relnav_server::predictor::{DEFAULT_INFERENCE_THREADS, DEFAULT_MAX_MESSAGE_BYTES};
use relnav_server::queue::QueueSettings;
use relnav_server::sweep::{Format, SweepSpec};
use relnav_worker::job::Registry;
use relnav_worker::runtime::{ClientAuth, Placement, WorkerConfig, run_worker};
use tokio::sync::watch;

/// The quickstart's options.
#[derive(clap::Args)]
pub struct QuickstartArgs {
    /// The SQLite database file (kept: a second quickstart reuses its results).
    #[arg(long, default_value = "relnav.db")]
    db: PathBuf,
    /// The sweeps to run.
    #[arg(long, default_value = "experiments/quickstart.yaml")]
    file: PathBuf,
    /// Compute threads of the in-process worker.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Root of the real datasets, if any sweep needs them.
    #[arg(long, env = "RELNAV_DATA")]
    data: Option<PathBuf>,
    /// Cache for regenerable files.
    #[arg(long, default_value = ".relnav/cache")]
    cache: PathBuf,
    /// The REST address, where the dashboard is; a free loopback port when it is taken.
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: SocketAddr,
    /// Keep the coordinator and its dashboard up after the tables, until Ctrl-C.
    #[arg(long)]
    serve: bool,
}

/// Runs the quickstart.
pub async fn run(args: QuickstartArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    let documents = sweep_documents(&text).with_context(|| format!("{}", args.file.display()))?;
    anyhow::ensure!(!documents.is_empty(), "{}: no sweep in the file", args.file.display());

    let coordinator = start_coordinator(&args).await?;
    let (stop, stopped) = watch::channel(false);
    let worker = tokio::spawn(run_worker(worker_config(&args, coordinator.grpc_url()), stopped));
    let client = ApiClient::new(&coordinator.rest_url(), Auth::default());
    let sweeps = submit(&client, &documents).await?;
    let failed_runs = watch_until_done(&client, &sweeps).await?;
    for (id, spec) in &sweeps {
        print_table(&client, *id, spec).await?;
    }

    if args.serve {
        eprintln!("\ndashboard: {}/ (Ctrl-C stops)", coordinator.rest_url());
        tokio::signal::ctrl_c().await.context("waiting for Ctrl-C")?;
    }
    let _ = stop.send(true);
    worker.await.context("the worker task panicked")??;
    coordinator.shutdown().await?;
    anyhow::ensure!(failed_runs == 0, "{failed_runs} runs failed: see `relnav status` and GET /v1/runs?status=dead");
    Ok(())
}

/// A coordinator on `args.db`, REST on `args.listen` (or a free port), gRPC on a free
/// loopback port.
async fn start_coordinator(args: &QuickstartArgs) -> anyhow::Result<coordinator::RunningCoordinator> {
    let loopback: SocketAddr = "127.0.0.1:0".parse().expect("a literal address");
    let coordinator = coordinator::start(CoordinatorConfig {
        db_path: args.db.clone(),
        rest_addr: free_or_any(args.listen),
        grpc_addr: loopback,
        auth: Auth::default(),
        queue: QueueSettings::standard(relnav_server::CODE_VERSION),
        registry: Registry::standard(),
        max_body_bytes: 4 << 20,
        max_grpc_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
        reap_interval: Duration::from_millis(500),
        inference_threads: DEFAULT_INFERENCE_THREADS,
        connections: Default::default(),
    })
    .await?;
    let rest = coordinator.rest_url();
    eprintln!("coordinator on {} (REST {rest}, gRPC {})", args.db.display(), coordinator.grpc_url());
    eprintln!("dashboard: {rest}/");
    Ok(coordinator)
}

/// The in-process worker: `args.threads` compute threads, claiming from `coordinator`.
fn worker_config(args: &QuickstartArgs, coordinator: String) -> WorkerConfig {
    WorkerConfig {
        coordinator,
        threads: args.threads,
        data_dir: args.data.clone(),
        cache_dir: args.cache.clone(),
        auth: ClientAuth::anonymous(),
        code_version: relnav_server::CODE_VERSION.to_owned(),
        registry: Registry::standard(),
        claim_wait: Duration::from_secs(2),
        grace: Duration::from_secs(5),
        max_message_bytes: 16 << 20,
        placement: Placement::from_env(),
        sweeps: Vec::new(),
        exit_when_idle: None,
        max_runs: None,
    }
}

/// Submits each sweep document; returns the sweeps' ids and specs.
async fn submit(client: &ApiClient, documents: &[serde_json::Value]) -> anyhow::Result<Vec<(i64, SweepSpec)>> {
    let mut sweeps = Vec::new();
    for document in documents {
        let reply = client.submit(document).await?;
        let id = reply["sweep_id"].as_i64().context("the reply names the sweep")?;
        let spec = SweepSpec::parse(document.to_string().as_bytes(), Format::Json)?;
        eprintln!("sweep {id} `{}`: {} new runs, {} reused", spec.name, reply["new"], reply["reused"]);
        sweeps.push((id, spec));
    }
    Ok(sweeps)
}

/// A progress bar per sweep, polled until every run has ended; returns how many failed.
async fn watch_until_done(client: &ApiClient, sweeps: &[(i64, SweepSpec)]) -> anyhow::Result<u64> {
    let bars = MultiProgress::new();
    let style = ProgressStyle::with_template("{prefix:<28} [{bar:32}] {pos}/{len} {msg} ({elapsed})")
        .expect("a valid template")
        .progress_chars("=> ");
    let progress: Vec<ProgressBar> = sweeps
        .iter()
        .map(|(_, spec)| bars.add(ProgressBar::new(0).with_style(style.clone()).with_prefix(spec.name.clone())))
        .collect();
    let failed_runs = loop {
        let mut all_done = true;
        let mut failed_runs = 0;
        for ((id, _), bar) in sweeps.iter().zip(&progress) {
            let sweep = client.sweep(*id).await?;
            let count = |status: &str| sweep["counts"][status].as_u64().unwrap_or(0);
            let total = sweep["total"].as_u64().unwrap_or(0);
            let done = count("succeeded") + count("failed") + count("dead") + count("cancelled");
            failed_runs += count("failed") + count("dead");
            bar.set_length(total);
            bar.set_position(done);
            bar.set_message(format!("running {}, queued {}", count("leased"), count("queued")));
            all_done &= done == total;
        }
        if all_done {
            break failed_runs;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    };
    progress.iter().for_each(ProgressBar::finish);
    Ok(failed_runs)
}

/// Prints sweep `id`'s result table as its spec's `table` hint asks (its grid's keys as
/// rows and every metric when it gives none).
async fn print_table(client: &ApiClient, id: i64, spec: &SweepSpec) -> anyhow::Result<()> {
    let hint = spec.table.clone().unwrap_or_default();
    let metrics = match hint.metrics.is_empty() {
        true => metric_names(client, id).await?,
        false => hint.metrics,
    };
    if metrics.is_empty() {
        println!("\n## {} (sweep {id}): no run succeeded", spec.name);
        return Ok(());
    }
    let rows = match hint.rows.is_empty() {
        true => spec.grid.keys().cloned().collect::<Vec<_>>(),
        false => hint.rows,
    };
    let request = TableRequest {
        rows: Some(rows.join(",")).filter(|rows| !rows.is_empty()),
        cols: hint.cols,
        metric: metrics.join(","),
        format: Some("md".into()),
        digits: Some(2),
    };
    println!("\n## {} (sweep {id})\n", spec.name);
    print!("{}", client.table(id, &request).await?);
    Ok(())
}

/// `addr` when it can be bound now, else a free port on the same host (a second
/// quickstart, or another server on 8080, must not stop this one).
fn free_or_any(addr: SocketAddr) -> SocketAddr {
    match std::net::TcpListener::bind(addr) {
        Ok(_) => addr,
        Err(err) => {
            eprintln!("{addr} is not free ({err}); serving on a free port");
            SocketAddr::new(addr.ip(), 0)
        }
    }
}

/// The metric names of a sweep's first succeeded run, in order.
async fn metric_names(client: &ApiClient, sweep: i64) -> anyhow::Result<Vec<String>> {
    let page = client.get_json(&format!("/v1/runs?sweep={sweep}&status=succeeded&limit=1")).await?;
    let Some(run_id) = page["runs"].get(0).and_then(|run| run["id"].as_i64()) else { return Ok(Vec::new()) };
    let run = client.get_json(&format!("/v1/runs/{run_id}")).await?;
    Ok(run["result"]["metrics"].as_object().map(|metrics| metrics.keys().cloned().collect()).unwrap_or_default())
}
