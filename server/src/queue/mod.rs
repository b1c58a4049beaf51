//! The leased run queue: submission with deduplication, claims with fencing
//! tokens, heartbeats, completion exactly once, failure with capped exponential
//! backoff and dead-lettering, lease expiry, cancellation and retry.
//!
//! Every write is one `BEGIN IMMEDIATE` transaction. A lease token is the fencing
//! token of one attempt: a call carrying any other token changes nothing.

mod aliases;
mod artifacts;
mod control;
mod import;
mod inputs;
mod lease;
mod read;
mod submit;
mod workers;

pub use crate::run::{AttemptView, RunStatus, config_hash, is_artifact_name};
pub use aliases::{AliasView, MAX_ALIAS_LEN, SERVED_KIND, check_alias};
pub use import::{ImportOutcome, ImportReport, ImportedRun, ImportedSweep};
pub use read::{
    ArtifactBytes, MetricPage, MetricPointView, MetricSeries, RunDetail, RunFilter, RunPage, RunSummary, SeriesFilter,
    SeriesPage, StatusCounts, SweepFields, SweepView,
};
pub use workers::{WorkerInfo, WorkerView};

use std::sync::Arc;
use std::time::Duration;

use rand::Rng;
use relnav_worker::job::Registry;
use serde::Serialize;
use tokio::sync::Notify;

use self::artifacts::store_artifact;
use self::lease::{fail_orphans, insert_metrics};
use crate::db::{Db, WriteTx};
use crate::sweep::SpecError;

/// How the queue behaves; set from the server's flags.
#[derive(Debug, Clone)]
pub struct QueueSettings {
    /// How long a lease lasts without a heartbeat.
    pub lease: Duration,
    /// How often workers are told to heartbeat.
    pub heartbeat_interval: Duration,
    /// The first retry's delay; each later retry doubles it.
    pub backoff_base: Duration,
    /// The longest retry delay.
    pub backoff_cap: Duration,
    /// The most runs one sweep may expand to.
    pub max_runs_per_sweep: usize,
    /// The most runs one submission may expand to, its sweeps together. They are
    /// stored in one transaction, and every other write (heartbeats, claims, the
    /// reaper) waits for it: about 0.2 s per 1,000 runs on two cores.
    pub max_runs_per_request: usize,
    /// The most workers registered at once; a registration past it first forgets the
    /// idle workers unseen for a lease period (a live one registers again on its next
    /// call), and is refused when that frees nothing.
    pub max_workers: usize,
    /// The largest artifact accepted, in bytes.
    pub max_artifact_bytes: usize,
    /// What one imported bundle may hold.
    pub bundle: crate::bundle::check::Limits,
    /// The git commit of this build, recorded with every run queued.
    pub code_version: String,
}

impl QueueSettings {
    /// The defaults: 60 s leases renewed every 20 s, retries
    /// after 5 s doubling to at most 10 min, at most 10,000 runs a sweep; and at most
    /// 1,000 runs a submission, so that its transaction holds the write lock for
    /// well under a second.
    pub fn standard(code_version: impl Into<String>) -> Self {
        Self {
            lease: Duration::from_secs(60),
            heartbeat_interval: Duration::from_secs(20),
            backoff_base: Duration::from_secs(5),
            backoff_cap: Duration::from_secs(600),
            max_runs_per_sweep: 10_000,
            max_runs_per_request: 1_000,
            max_workers: 10_000,
            max_artifact_bytes: 512 << 20,
            bundle: crate::bundle::check::Limits::default(),
            code_version: code_version.into(),
        }
    }
}

/// Why a queue call was refused.
#[derive(Debug, thiserror::Error)]
pub enum QueueError {
    /// The sweep, run, worker or artifact does not exist.
    #[error("{0} not found")]
    NotFound(String),
    /// The token no longer holds the run's lease (it expired, was given back, or
    /// the run finished): the caller must drop the run.
    #[error("run {run_id}: the lease is no longer held by this token")]
    StaleLease {
        /// The run concerned.
        run_id: i64,
    },
    /// The sweep spec or a call's arguments are invalid.
    #[error(transparent)]
    Invalid(#[from] SpecError),
    /// The call does not fit the run's state (retrying a run that succeeded, say).
    #[error("{0}")]
    Conflict(String),
    /// The caller may not see it (another run's artifact that is not an input).
    #[error("{0}")]
    Forbidden(String),
    /// A bound on what the coordinator holds is reached (registered workers).
    #[error("{0}")]
    Exhausted(String),
    /// The database failed.
    #[error("database: {0}")]
    Db(#[from] sqlx::Error),
}

type Result<T, E = QueueError> = std::result::Result<T, E>;

/// A lease handed to a worker.
#[derive(Debug, Clone, PartialEq)]
pub struct Lease {
    /// The run.
    pub run_id: i64,
    /// The attempt's fencing token.
    pub token: String,
    /// The run's kind.
    pub kind: String,
    /// The canonical config, JSON text.
    pub config: String,
    /// The run's seed.
    pub seed: u64,
    /// The attempt number, from 1.
    pub attempt: u32,
    /// When the lease expires, in epoch milliseconds.
    pub expires_at_ms: i64,
}

/// What a claiming worker takes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Offer {
    /// Compute threads it offers; runs needing more are not offered.
    pub cpus: u32,
    /// Only runs of these sweeps and the runs they depend on; empty: any run.
    pub sweeps: Vec<i64>,
}

impl Offer {
    /// Any run needing at most `cpus` threads.
    pub fn cpus(cpus: u32) -> Self {
        Self { cpus, sweeps: Vec::new() }
    }
}

/// The reply to a sweep submission.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Submitted {
    /// The new sweep's id.
    pub sweep_id: i64,
    /// Its runs, in expansion order (a run reused twice is listed once).
    pub run_ids: Vec<i64>,
    /// Runs created by this sweep.
    pub new: usize,
    /// Existing runs this sweep reused.
    pub reused: usize,
}

/// What a failure did to the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FailOutcome {
    /// The run's status after the failure.
    pub status: RunStatus,
}

/// A worker's failure report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// The error message.
    pub error: String,
    /// Whether a retry may help.
    pub retryable: bool,
    /// Whether the job stopped because it was cancelled.
    pub cancelled: bool,
}

/// The queue (cheap to clone).
#[derive(Clone)]
pub struct Queue {
    db: Db,
    settings: Arc<QueueSettings>,
    registry: Arc<Registry>,
    wakeup: Arc<Notify>,
}

impl Queue {
    /// A queue over `db`, validating sweeps against `registry`.
    pub fn new(db: Db, settings: QueueSettings, registry: Registry) -> Self {
        Self { db, settings: Arc::new(settings), registry: Arc::new(registry), wakeup: Arc::new(Notify::new()) }
    }

    /// The settings.
    pub fn settings(&self) -> &QueueSettings {
        &self.settings
    }

    /// The job kinds sweeps may use.
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// The database.
    pub fn db(&self) -> &Db {
        &self.db
    }
}

fn random_token(bytes: usize) -> String {
    let mut buffer = vec![0u8; bytes];
    rand::rng().fill(buffer.as_mut_slice());
    hex::encode(buffer)
}

fn duration_ms(duration: Duration) -> i64 {
    i64::try_from(duration.as_millis()).unwrap_or(i64::MAX)
}
