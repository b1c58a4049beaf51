//! The worker runtime: registers with the coordinator, claims runs, executes each
//! on the compute pool while a separate task heartbeats, streams metrics and
//! artifacts, and reports the outcome. A job's error or panic is reported, never lost.
//!
//! On shutdown (SIGTERM) it stops claiming, lets the current run finish within a
//! grace period, and otherwise asks it to stop (`StopReason::WorkerStopping`: a job may
//! then keep its last resumable state rather than its latest) and gives its lease back.
//! Under a batch scheduler it also stops by itself: once idle for a while, or after so
//! many runs.

mod client;
mod placement;
mod sinks;

pub use client::{ClientAuth, CoordinatorClient, check_serving, connect};
pub use placement::Placement;

use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::job::{CancelFlag, ContextParts, JobContext, JobError, JobOutput, Progress, Registry};
use anyhow::Context as _;
use relnav_proto::v1::{
    ClaimRequest, CompleteRequest, FailRequest, HeartbeatRequest, Lease, RegisterRequest, ReleaseRequest, RunToken,
};
use tokio::sync::{oneshot, watch};
use tonic::Code;

use self::sinks::{GrpcArtifacts, MetricForwarder};

/// How a worker process runs.
pub struct WorkerConfig {
    /// The coordinator's gRPC URL.
    pub coordinator: String,
    /// Compute threads (the design card's budget is 2).
    pub threads: usize,
    /// The root of the real datasets.
    pub data_dir: Option<PathBuf>,
    /// Where regenerable files are cached.
    pub cache_dir: PathBuf,
    /// The bearer token each call carries.
    pub auth: ClientAuth,
    /// The git commit of its build, as it registers.
    pub code_version: String,
    /// The job kinds it runs.
    pub registry: Registry,
    /// How long one Claim waits for work.
    pub claim_wait: Duration,
    /// How long a stopping worker lets its current run finish.
    pub grace: Duration,
    /// The largest gRPC message either way.
    pub max_message_bytes: usize,
    /// Where it runs (host, Slurm job), as it registers.
    pub placement: Placement,
    /// Only runs of these sweeps and the runs they depend on; empty: any run.
    pub sweeps: Vec<i64>,
    /// Stop once no run was offered for this long.
    pub exit_when_idle: Option<Duration>,
    /// Stop after this many runs (whatever their outcome).
    pub max_runs: Option<u64>,
}

/// Why a worker stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ExitReason {
    /// It was told to (SIGTERM, Ctrl-C).
    #[default]
    Signal,
    /// No run was offered for `exit_when_idle`.
    Idle,
    /// It ran `max_runs` runs.
    MaxRuns,
}

/// What a worker did before it stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorkerStats {
    /// Runs completed.
    pub completed: u64,
    /// Runs reported as failed (including cancelled).
    pub failed: u64,
    /// Runs dropped because the lease was lost, or given back.
    pub dropped: u64,
    /// Why it stopped.
    pub reason: ExitReason,
}

impl WorkerStats {
    fn runs(&self) -> u64 {
        self.completed + self.failed + self.dropped
    }
}

/// How one run ended, as far as the worker is concerned.
enum Ending {
    Completed,
    Failed,
    Dropped,
    /// The job did not return within the grace period and [`STOP_WAIT`] after it: its
    /// lease was given back and the worker must exit, leaving its thread behind.
    Abandoned,
}

/// How long a job asked to stop at the end of the grace period has to return before the
/// worker gives its lease back and exits without it.
pub const STOP_WAIT: Duration = Duration::from_secs(5);

/// Runs the worker loop until `stop` turns true.
pub async fn run_worker(config: WorkerConfig, mut stop: watch::Receiver<bool>) -> anyhow::Result<WorkerStats> {
    let client = connect(&config.coordinator, &config.auth, config.max_message_bytes)?;
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads.max(1))
            .thread_name(|index| format!("relnav-compute-{index}"))
            .build()
            .context("building the compute pool")?,
    );
    let config = Arc::new(config);
    let mut stats = WorkerStats::default();
    let mut registration = None;
    let mut pause = Duration::from_millis(100);
    let mut last_offer = tokio::time::Instant::now();
    while !*stop.borrow() {
        if config.max_runs.is_some_and(|max| stats.runs() >= max) {
            stats.reason = ExitReason::MaxRuns;
            break;
        }
        let idle_left = match config.exit_when_idle {
            Some(idle) => match idle.checked_sub(last_offer.elapsed()) {
                Some(left) if !left.is_zero() => Some(left),
                _ => {
                    stats.reason = ExitReason::Idle;
                    break;
                }
            },
            None => None,
        };
        let (worker_id, heartbeat) = match &registration {
            Some(registered) => registered,
            None => match register(&client, &config).await {
                Ok(registered) => {
                    pause = Duration::from_millis(100);
                    registration.insert(registered)
                }
                Err(err) => {
                    tracing::warn!("registering with {}: {err}; retrying in {pause:?}", config.coordinator);
                    wait_or_stop(&mut stop, pause).await;
                    pause = (pause * 2).min(Duration::from_secs(5));
                    continue;
                }
            },
        };
        let wait = idle_left.map_or(config.claim_wait, |left| left.min(config.claim_wait));
        let request = ClaimRequest {
            worker_id: worker_id.clone(),
            cpus: config.threads as u32,
            wait_ms: wait.as_millis() as u32,
            sweep_ids: config.sweeps.clone(),
        };
        let lease = match client.clone().claim(request).await {
            Ok(reply) => reply.into_inner().lease,
            Err(status) if status.code() == Code::NotFound => {
                tracing::warn!("the coordinator does not know worker {worker_id}; registering again");
                registration = None;
                continue;
            }
            Err(status) if status.code() == Code::InvalidArgument => {
                anyhow::bail!("the coordinator refused to offer runs: {}", status.message());
            }
            Err(status) => {
                tracing::warn!("claim failed: {}; retrying in {pause:?}", status.message());
                wait_or_stop(&mut stop, pause).await;
                pause = (pause * 2).min(Duration::from_secs(5));
                continue;
            }
        };
        pause = Duration::from_millis(100);
        let Some(lease) = lease else { continue };
        let heartbeat = *heartbeat;
        match execute(&client, &config, &pool, lease, heartbeat, &mut stop).await {
            Ending::Completed => stats.completed += 1,
            Ending::Failed => stats.failed += 1,
            Ending::Dropped => stats.dropped += 1,
            Ending::Abandoned => {
                stats.dropped += 1;
                break;
            }
        }
        // Idle time counts from the end of the last run offered.
        last_offer = tokio::time::Instant::now();
    }
    Ok(stats)
}

async fn register(client: &CoordinatorClient, config: &WorkerConfig) -> Result<(String, Duration), tonic::Status> {
    let placement = &config.placement;
    let request = RegisterRequest {
        host: placement.host.clone(),
        cores: std::thread::available_parallelism().map_or(1, |n| n.get() as u32),
        code_version: config.code_version.clone(),
        kinds: config.registry.names().into_iter().map(str::to_owned).collect(),
        name: placement.name.clone(),
        slurm_job: placement.slurm_job.clone().unwrap_or_default(),
    };
    let reply = client.clone().register(request).await?.into_inner();
    let heartbeat = Duration::from_millis(u64::from(reply.heartbeat_interval_ms.max(50)));
    tracing::info!(worker = %reply.worker_id, name = %placement.name, "registered");
    Ok((reply.worker_id, heartbeat))
}

async fn wait_or_stop(stop: &mut watch::Receiver<bool>, pause: Duration) {
    tokio::select! {
        _ = stop.wait_for(|&stop| stop) => {}
        () = tokio::time::sleep(pause) => {}
    }
}

/// Runs one leased run to its end.
async fn execute(
    client: &CoordinatorClient,
    config: &Arc<WorkerConfig>,
    pool: &Arc<rayon::ThreadPool>,
    lease: Lease,
    heartbeat_interval: Duration,
    stop: &mut watch::Receiver<bool>,
) -> Ending {
    let run = RunToken { run_id: lease.run_id, lease_token: lease.lease_token.clone() };
    tracing::info!(run = lease.run_id, kind = %lease.kind, attempt = lease.attempt, "leased");
    if *stop.borrow() {
        return release(client, &run).await;
    }
    let Some(kind) = config.registry.get(&lease.kind) else {
        let error = format!("this worker cannot run kind `{}`", lease.kind);
        return report_failure(client, &run, error, false, false).await;
    };
    let canonical: serde_json::Value = match serde_json::from_str(&lease.config_json) {
        Ok(config) => config,
        Err(err) => return report_failure(client, &run, format!("config is not JSON: {err}"), false, false).await,
    };

    let cancel = CancelFlag::default();
    let progress = Progress::default();
    let lost = Arc::new(AtomicBool::new(false));
    let (metrics, forwarder) = MetricForwarder::start(client.clone(), run.clone(), lost.clone(), cancel.clone());
    let artifacts = GrpcArtifacts::new(client.clone(), run.clone(), tokio::runtime::Handle::current());
    let ctx = JobContext::new(ContextParts {
        seed: lease.seed,
        attempt: lease.attempt,
        pool: pool.clone(),
        metrics: Arc::new(metrics),
        artifacts: Arc::new(artifacts),
        cancel: cancel.clone(),
        progress: progress.clone(),
        data_dir: config.data_dir.clone(),
        cache_dir: config.cache_dir.clone(),
    });

    let _ = kind;
    let mut done_rx = match spawn_job(config.registry.clone(), lease.kind.clone(), canonical, ctx, lease.run_id) {
        Ok(done) => done,
        Err(err) => {
            return report_failure(client, &run, format!("cannot start a job thread: {err}"), true, false).await;
        }
    };

    let heartbeats = tokio::spawn(heartbeat_loop(
        client.clone(),
        run.clone(),
        heartbeat_interval,
        progress,
        cancel.clone(),
        lost.clone(),
    ));
    let outcome = wait_with_grace(&mut done_rx, stop, &cancel, config.grace, run.run_id).await;
    let Some((outcome, stopping)) = outcome else {
        tracing::warn!(run = run.run_id, "the run did not stop within the grace period: giving its lease back");
        heartbeats.abort();
        release(client, &run).await;
        return Ending::Abandoned;
    };
    heartbeats.abort();
    forwarder.finish().await;

    if lost.load(Ordering::Acquire) {
        tracing::warn!(run = run.run_id, "lease lost: dropping the run");
        return Ending::Dropped;
    }
    report_outcome(client, &run, outcome, stopping).await
}

/// What a job thread sends back: its result, or the panic it caught.
type JobOutcome = std::thread::Result<Result<JobOutput, JobError>>;

/// Runs kind `kind` of `registry` on `ctx` on a thread of its own (which hands it to the
/// compute pool, where the registry runs every kind, and waits), so neither the job nor
/// a panic in it can stall the async tasks that heartbeat. Returns where its outcome comes.
fn spawn_job(
    registry: Registry,
    kind: String,
    canonical: serde_json::Value,
    ctx: JobContext,
    run_id: i64,
) -> std::io::Result<oneshot::Receiver<JobOutcome>> {
    let (done_tx, done_rx) = oneshot::channel();
    std::thread::Builder::new().name(format!("relnav-run-{run_id}")).spawn(move || {
        let kind = registry.get(&kind).expect("the kind was looked up before spawning");
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| kind.run(&canonical, &ctx)));
        // Dropping the context closes the metric channel, so the forwarder can finish.
        drop(ctx);
        let _ = done_tx.send(outcome);
    })?;
    Ok(done_rx)
}

/// Waits for the job; once the worker is asked to stop, lets it finish for `grace`,
/// then asks it to stop too, and gives up on it [`STOP_WAIT`] later. Returns its
/// outcome (with whether the worker was stopping), or `None` when it was abandoned.
async fn wait_with_grace(
    done: &mut oneshot::Receiver<JobOutcome>,
    stop: &mut watch::Receiver<bool>,
    cancel: &CancelFlag,
    grace: Duration,
    run_id: i64,
) -> Option<(Result<JobOutcome, oneshot::error::RecvError>, bool)> {
    let mut stopping = false;
    let abandon = tokio::time::sleep(Duration::MAX);
    tokio::pin!(abandon);
    loop {
        tokio::select! {
            outcome = &mut *done => break Some((outcome, stopping)),
            _ = stop.wait_for(|&stop| stop), if !stopping => {
                stopping = true;
                tracing::info!(run = run_id, "stopping: letting the run finish for up to {grace:?}");
                let cancel = cancel.clone();
                tokio::spawn(async move {
                    tokio::time::sleep(grace).await;
                    cancel.stop_worker();
                });
                abandon.as_mut().reset(tokio::time::Instant::now() + grace + STOP_WAIT);
            }
            () = &mut abandon => break None,
        }
    }
}

/// Tells the coordinator how the run ended: its result, a failure (retryable or not),
/// or its lease given back (the worker stopping, the coordinator out of reach).
async fn report_outcome(
    client: &CoordinatorClient,
    run: &RunToken,
    outcome: Result<JobOutcome, oneshot::error::RecvError>,
    stopping: bool,
) -> Ending {
    match outcome {
        Err(_) => report_failure(client, run, "job thread vanished".into(), true, false).await,
        Ok(Err(panic)) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_owned());
            report_failure(client, run, format!("job panicked: {message}"), true, false).await
        }
        Ok(Ok(Ok(output))) => complete(client, run, &output).await,
        Ok(Ok(Err(JobError::Cancelled))) if stopping => release(client, run).await,
        Ok(Ok(Err(JobError::Unreachable(error)))) => {
            tracing::warn!(run = run.run_id, "giving the lease back: {error}");
            release(client, run).await
        }
        Ok(Ok(Err(JobError::Cancelled))) => report_failure(client, run, "cancelled".into(), false, true).await,
        Ok(Ok(Err(err))) => {
            let retryable = err.is_retryable();
            report_failure(client, run, err.to_string(), retryable, false).await
        }
    }
}

async fn heartbeat_loop(
    client: CoordinatorClient,
    run: RunToken,
    interval: Duration,
    progress: Progress,
    cancel: CancelFlag,
    lost: Arc<AtomicBool>,
) {
    loop {
        tokio::time::sleep(interval).await;
        let (phase, fraction) = progress.snapshot();
        let phase = phase.map(|phase| phase.name().to_owned()).unwrap_or_default();
        let request = HeartbeatRequest { run: Some(run.clone()), progress: fraction, phase };
        match client.clone().heartbeat(request).await {
            Ok(reply) if reply.get_ref().cancel => {
                tracing::info!(run = run.run_id, "cancel requested");
                cancel.cancel();
            }
            Ok(_) => {}
            Err(status) if status.code() == Code::FailedPrecondition => {
                lost.store(true, Ordering::Release);
                cancel.cancel();
                return;
            }
            Err(status) => tracing::warn!(run = run.run_id, "heartbeat failed: {}", status.message()),
        }
    }
}

/// Whether a call failed because the coordinator could not be reached or answered
/// (it may be restarting), not because it refused the call.
fn is_transient(status: &tonic::Status) -> bool {
    matches!(status.code(), Code::Unavailable | Code::Unknown | Code::Internal)
}

/// Retries a call while the coordinator is unreachable (it may be restarting),
/// for about a lease's length.
async fn with_retries<T, F, Fut>(what: &str, mut call: F) -> Result<T, tonic::Status>
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, tonic::Status>>,
{
    let mut pause = Duration::from_millis(100);
    let mut tries = 0;
    loop {
        match call().await {
            Err(status) if is_transient(&status) && tries < 40 => {
                tracing::warn!("{what}: {}; retrying in {pause:?}", status.message());
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(Duration::from_secs(2));
                tries += 1;
            }
            other => return other,
        }
    }
}

async fn complete(client: &CoordinatorClient, run: &RunToken, output: &JobOutput) -> Ending {
    let result_json = serde_json::to_string(output).expect("job outputs serialize");
    let request = CompleteRequest { run: Some(run.clone()), result_json };
    match with_retries("complete", || {
        let (mut client, request) = (client.clone(), request.clone());
        async move { client.complete(request).await }
    })
    .await
    {
        Ok(_) => {
            tracing::info!(run = run.run_id, "completed");
            Ending::Completed
        }
        Err(status) => {
            tracing::warn!(run = run.run_id, "completion refused: {}", status.message());
            Ending::Dropped
        }
    }
}

async fn report_failure(
    client: &CoordinatorClient,
    run: &RunToken,
    error: String,
    retryable: bool,
    cancelled: bool,
) -> Ending {
    tracing::warn!(run = run.run_id, retryable, "run failed: {error}");
    let request = FailRequest { run: Some(run.clone()), error, retryable, cancelled };
    match with_retries("fail", || {
        let (mut client, request) = (client.clone(), request.clone());
        async move { client.fail(request).await }
    })
    .await
    {
        Ok(_) => Ending::Failed,
        Err(status) => {
            tracing::warn!(run = run.run_id, "failure report refused: {}", status.message());
            Ending::Dropped
        }
    }
}

async fn release(client: &CoordinatorClient, run: &RunToken) -> Ending {
    let request = ReleaseRequest { run: Some(run.clone()) };
    if let Err(status) = with_retries("release", || {
        let (mut client, request) = (client.clone(), request.clone());
        async move { client.release(request).await }
    })
    .await
    {
        tracing::warn!(run = run.run_id, "release refused: {}", status.message());
    }
    Ending::Dropped
}
