//! The leased run queue: submission with deduplication, claims with fencing
//! tokens, heartbeats, completion exactly once, failure with capped exponential
//! backoff and dead-lettering, lease expiry, cancellation and retry.
//!
//! Every write is one `BEGIN IMMEDIATE` transaction. A lease token is the fencing
//! token of one attempt: a call carrying any other token changes nothing.

mod aliases;
mod import;
mod inputs;
mod read;
mod status;
mod workers;

pub use aliases::{AliasView, MAX_ALIAS_LEN, SERVED_KIND, check_alias};
pub use import::{ImportOutcome, ImportReport, ImportedRun, ImportedSweep};
pub use read::{
    ArtifactBytes, AttemptView, MetricPage, MetricPointView, RunDetail, RunFilter, RunPage, RunSummary, Series,
    SeriesFilter, SeriesPage, StatusCounts, SweepFields, SweepView,
};
pub use status::RunStatus;
pub use workers::{WorkerInfo, WorkerView};

use std::sync::Arc;
use std::time::Duration;

use rand::Rng;
use relnav_worker::job::{JobOutput, Registry};
use serde::Serialize;
use sha2::{Digest, Sha256};
use sqlx::Row;
use tokio::sync::Notify;
use tokio::time::Instant;

use crate::db::{Db, WriteTx, queries};
use crate::sweep::{Dependency, PlannedRun, SpecError, SweepSpec};
use crate::time::now_ms;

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
    /// The defaults the issue asks for: 60 s leases renewed every 20 s, retries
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

    /// Validates, expands and stores a sweep. Nothing is stored unless every run
    /// of it is valid.
    pub async fn submit(&self, spec: &SweepSpec) -> Result<Submitted> {
        let mut submitted = self.submit_all(std::slice::from_ref(spec)).await?;
        Ok(submitted.remove(0))
    }

    /// Validates, expands and stores several sweeps in one transaction: nothing is
    /// stored unless every run of every sweep is valid, and nothing is expanded when
    /// they ask for more than `max_runs_per_request` runs together. With several
    /// sweeps, an error's message names the document (1-based) at fault.
    ///
    /// Expansion and validation run before the transaction starts, so the write lock
    /// is held only while the runs are inserted.
    pub async fn submit_all(&self, specs: &[SweepSpec]) -> Result<Vec<Submitted>> {
        check_request_runs(specs, self.settings.max_runs_per_request)?;
        let mut planned = Vec::with_capacity(specs.len());
        for (index, spec) in specs.iter().enumerate() {
            let runs =
                spec.expand(&self.registry, self.settings.max_runs_per_sweep).map_err(|err| match specs.len() {
                    1 => err,
                    _ => SpecError { message: format!("document {}: {}", index + 1, err.message), ..err },
                })?;
            planned.push(runs);
        }
        let now = now_ms();
        let mut tx = self.db.write().await?;
        let mut submitted = Vec::with_capacity(specs.len());
        for (spec, planned) in specs.iter().zip(&mut planned) {
            submitted.push(self.insert_sweep(&mut tx, spec, planned, now).await?);
        }
        fail_orphans(&mut tx, now).await?;
        tx.commit().await?;
        self.wakeup.notify_waiters();
        Ok(submitted)
    }

    /// Stores one expanded sweep inside `tx`.
    async fn insert_sweep(
        &self,
        tx: &mut WriteTx,
        spec: &SweepSpec,
        planned: &mut [PlannedRun],
        now: i64,
    ) -> Result<Submitted> {
        let spec_json = serde_json::to_string(spec).expect("sweep specs serialize");
        let depends_on = resolve_dependencies(tx, &spec.depends_on).await?;
        let sweep_id: i64 = sqlx::query_scalar(queries::INSERT_SWEEP)
            .bind(&spec.name)
            .bind(&spec.kind)
            .bind(&spec_json)
            .bind(now)
            .fetch_one(&mut **tx)
            .await?;
        let mut run_ids = Vec::with_capacity(planned.len());
        let (mut new, mut reused) = (0, 0);
        for PlannedRun { point, prepared, seed } in planned.iter_mut() {
            let inputs = inputs::resolve(tx, spec, prepared).await?;
            let hash = config_hash(&spec.kind, prepared.revision, &prepared.canonical_text);
            let seed = i64::try_from(*seed).expect("seeds are at most 2^53");
            let existing: Option<i64> = match spec.rerun {
                true => None,
                false => {
                    sqlx::query_scalar(queries::FIND_REUSABLE_RUN)
                        .bind(&spec.kind)
                        .bind(&hash)
                        .bind(seed)
                        .fetch_optional(&mut **tx)
                        .await?
                }
            };
            let run_id = match existing {
                Some(run_id) => {
                    check_reuse_waits(tx, run_id, &depends_on).await?;
                    run_id
                }
                None => {
                    let run_id: i64 = sqlx::query_scalar(queries::INSERT_RUN)
                        .bind(&spec.kind)
                        .bind(&prepared.canonical_text)
                        .bind(&hash)
                        .bind(seed)
                        .bind(&self.settings.code_version)
                        .bind(spec.priority)
                        .bind(i64::from(spec.max_attempts))
                        .bind(i64::from(prepared.requires.cpus))
                        .bind(now)
                        .fetch_one(&mut **tx)
                        .await?;
                    for dependency in dedup(depends_on.iter().chain(&inputs)) {
                        sqlx::query(queries::INSERT_DEP).bind(run_id).bind(dependency).execute(&mut **tx).await?;
                    }
                    run_id
                }
            };
            let inserted = sqlx::query(queries::INSERT_SWEEP_RUN)
                .bind(sweep_id)
                .bind(run_id)
                .bind(point.to_string())
                .bind(existing.is_some())
                .execute(&mut **tx)
                .await?
                .rows_affected();
            if inserted == 1 {
                run_ids.push(run_id);
                match existing {
                    Some(_) => reused += 1,
                    None => new += 1,
                }
            }
        }
        Ok(Submitted { sweep_id, run_ids, new, reused })
    }

    /// Leases a ready run that fits `offer`, waiting up to `wait` for one to become ready.
    pub async fn claim(&self, worker_id: &str, offer: &Offer, wait: Duration) -> Result<Option<Lease>> {
        let sweeps = self.offered_sweeps(offer).await?;
        let deadline = Instant::now() + wait;
        loop {
            let notified = self.wakeup.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            if let Some(lease) = self.try_claim(worker_id, offer.cpus, sweeps.as_deref()).await? {
                return Ok(Some(lease));
            }
            let now = Instant::now();
            if deadline <= now {
                return Ok(None);
            }
            // Backoffs expire without a notification, so look again now and then.
            let pause = (deadline - now).min(Duration::from_millis(250));
            tokio::select! {
                () = &mut notified => {}
                () = tokio::time::sleep(pause) => {}
            }
        }
    }

    /// The offer's sweeps as a JSON array for claim.sql (None: any run), each checked to exist.
    async fn offered_sweeps(&self, offer: &Offer) -> Result<Option<String>> {
        if offer.sweeps.is_empty() {
            return Ok(None);
        }
        for &sweep in &offer.sweeps {
            let found: Option<i64> = sqlx::query_scalar("SELECT id FROM sweeps WHERE id = ?1")
                .bind(sweep)
                .fetch_optional(self.db.pool())
                .await?;
            if found.is_none() {
                return Err(QueueError::Invalid(SpecError {
                    field: Some("sweep_ids".into()),
                    message: format!("sweep {sweep} does not exist"),
                    malformed: false,
                }));
            }
        }
        Ok(Some(serde_json::to_string(&offer.sweeps).expect("ids serialize")))
    }

    async fn try_claim(&self, worker_id: &str, cpus: u32, sweeps: Option<&str>) -> Result<Option<Lease>> {
        let now = now_ms();
        let token = random_token(16);
        let expires_at_ms = now + duration_ms(self.settings.lease);
        let mut tx = self.db.write().await?;
        let touched = sqlx::query(queries::TOUCH_WORKER).bind(worker_id).bind(now).execute(&mut *tx).await?;
        if touched.rows_affected() == 0 {
            return Err(QueueError::NotFound(format!("worker {worker_id}")));
        }
        let row = sqlx::query(queries::CLAIM)
            .bind(&token)
            .bind(expires_at_ms)
            .bind(worker_id)
            .bind(now)
            .bind(i64::from(cpus))
            .bind(sweeps)
            .fetch_optional(&mut *tx)
            .await?;
        let Some(row) = row else {
            tx.commit().await?;
            return Ok(None);
        };
        let lease = Lease {
            run_id: row.get("id"),
            token,
            kind: row.get("kind"),
            config: row.get("config"),
            seed: row.get::<i64, _>("seed") as u64,
            attempt: row.get::<i64, _>("attempts") as u32,
            expires_at_ms,
        };
        sqlx::query(queries::INSERT_ATTEMPT)
            .bind(lease.run_id)
            .bind(i64::from(lease.attempt))
            .bind(worker_id)
            .bind(&lease.token)
            .bind(now)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(Some(lease))
    }

    /// Renews a lease and stores progress; returns whether the run should stop and
    /// the new expiry.
    pub async fn heartbeat(&self, run_id: i64, token: &str, progress: f64) -> Result<(bool, i64)> {
        let now = now_ms();
        let expires_at_ms = now + duration_ms(self.settings.lease);
        let progress = if progress.is_finite() { progress.clamp(0.0, 1.0) } else { 0.0 };
        let mut tx = self.db.write().await?;
        let row = sqlx::query(queries::HEARTBEAT)
            .bind(run_id)
            .bind(token)
            .bind(expires_at_ms)
            .bind(progress)
            .bind(now)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or(QueueError::StaleLease { run_id })?;
        let worker_id: Option<String> = row.get("worker_id");
        if let Some(worker_id) = worker_id {
            sqlx::query(queries::TOUCH_WORKER).bind(worker_id).bind(now).execute(&mut *tx).await?;
        }
        tx.commit().await?;
        Ok((row.get::<bool, _>("cancel_requested"), expires_at_ms))
    }

    /// Stores a batch of metric points of the leased attempt.
    pub async fn report_metrics(&self, run_id: i64, token: &str, points: &[(u64, String, f64)]) -> Result<usize> {
        let mut tx = self.db.write().await?;
        let attempt = lease_holder(&mut tx, run_id, token).await?.attempt;
        insert_metrics(&mut tx, run_id, attempt, points).await?;
        tx.commit().await?;
        Ok(points.len())
    }

    /// Refuses an upload before its bytes arrive: `name` must be a valid artifact name and
    /// `token` must hold run `run_id`'s lease now (a read; [`Queue::put_artifact`] checks
    /// again in its write).
    pub async fn check_upload(&self, run_id: i64, token: &str, name: &str) -> Result<()> {
        check_artifact_name(name)?;
        sqlx::query(queries::LEASE_HOLDER)
            .bind(run_id)
            .bind(token)
            .fetch_optional(self.db.pool())
            .await?
            .map(|_| ())
            .ok_or(QueueError::StaleLease { run_id })
    }

    /// Stores an artifact of the leased run; returns its sha256.
    pub async fn put_artifact(&self, run_id: i64, token: &str, name: &str, bytes: &[u8]) -> Result<String> {
        check_artifact_name(name)?;
        let sha256 = hex::encode(Sha256::digest(bytes));
        let mut tx = self.db.write().await?;
        let attempt = lease_holder(&mut tx, run_id, token).await?.attempt;
        store_artifact(&mut tx, run_id, name, bytes, &sha256, attempt, now_ms()).await?;
        tx.commit().await?;
        Ok(sha256)
    }

    /// Reads an artifact of the leased run (stored by any attempt), or of `owner` when
    /// the leased run depends on it (its inputs).
    pub async fn get_leased_artifact(
        &self,
        run_id: i64,
        token: &str,
        owner: i64,
        name: &str,
    ) -> Result<Option<ArtifactBytes>> {
        let mut tx = self.db.pool().begin().await?;
        may_read(&mut tx, run_id, token, owner).await?;
        let artifact = read::artifact(&mut *tx, owner, name).await?;
        tx.commit().await?;
        Ok(artifact)
    }

    /// The sha256 of the artifact [`get_leased_artifact`](Self::get_leased_artifact)
    /// would read, without reading its bytes (a worker's cache is by content).
    pub async fn leased_artifact_sha256(
        &self,
        run_id: i64,
        token: &str,
        owner: i64,
        name: &str,
    ) -> Result<Option<String>> {
        let mut tx = self.db.pool().begin().await?;
        may_read(&mut tx, run_id, token, owner).await?;
        let sha256 = sqlx::query_scalar(queries::ARTIFACT_SHA).bind(owner).bind(name).fetch_optional(&mut *tx).await?;
        tx.commit().await?;
        Ok(sha256)
    }

    /// Records the result of the leased attempt. Returns `false` (and changes
    /// nothing) when that attempt had already completed.
    pub async fn complete(&self, run_id: i64, token: &str, output: &JobOutput) -> Result<bool> {
        let now = now_ms();
        let result = serde_json::to_string(output).expect("job outputs serialize");
        let mut tx = self.db.write().await?;
        let completed =
            sqlx::query(queries::COMPLETE_RUN).bind(run_id).bind(token).bind(now).fetch_optional(&mut *tx).await?;
        if completed.is_none() {
            // A run cancelled while it ran is cancelled, whatever its job did after.
            if let Some(holder) = held_lease(&mut tx, run_id, token).await?
                && holder.cancel_requested
            {
                let error = "cancelled before it completed";
                end_lease(&mut tx, run_id, token, RunStatus::Cancelled, 0, Some(error), false, now).await?;
                end_attempt(&mut tx, run_id, token, "cancelled", Some(error), now).await?;
                fail_orphans(&mut tx, now).await?;
                tx.commit().await?;
                self.wakeup.notify_waiters();
                return Ok(true);
            }
            let outcome: Option<String> =
                sqlx::query_scalar(queries::ATTEMPT_OUTCOME).bind(run_id).bind(token).fetch_optional(&mut *tx).await?;
            return match outcome.as_deref() {
                Some("succeeded") => Ok(false),
                _ => Err(QueueError::StaleLease { run_id }),
            };
        }
        let attempt_id = end_attempt(&mut tx, run_id, token, "succeeded", None, now)
            .await?
            .expect("a held lease has a running attempt");
        sqlx::query(queries::INSERT_RESULT)
            .bind(run_id)
            .bind(attempt_id)
            .bind(result)
            .bind(now)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        self.wakeup.notify_waiters();
        Ok(true)
    }

    /// Records a failure of the leased attempt: requeued with backoff while
    /// attempts remain and a retry may help, `dead` after the last attempt,
    /// `failed` when retrying cannot help, `cancelled` when cancelling was asked.
    pub async fn fail(&self, run_id: i64, token: &str, failure: &Failure) -> Result<FailOutcome> {
        let now = now_ms();
        let mut tx = self.db.write().await?;
        let holder = lease_holder(&mut tx, run_id, token).await?;
        // Only a cancel someone asked for makes a run cancelled, not a worker's say-so.
        let status = match (holder.cancel_requested, failure.retryable) {
            (true, _) => RunStatus::Cancelled,
            (false, false) => RunStatus::Failed,
            (false, true) if holder.max_attempts <= holder.attempt => RunStatus::Dead,
            (false, true) => RunStatus::Queued,
        };
        let not_before = match status {
            RunStatus::Queued => now + duration_ms(self.backoff(holder.attempt)),
            _ => 0,
        };
        let outcome = match status {
            RunStatus::Cancelled => "cancelled",
            _ => "failed",
        };
        end_lease(&mut tx, run_id, token, status, not_before, Some(&failure.error), false, now).await?;
        end_attempt(&mut tx, run_id, token, outcome, Some(&failure.error), now).await?;
        fail_orphans(&mut tx, now).await?;
        tx.commit().await?;
        self.wakeup.notify_waiters();
        Ok(FailOutcome { status })
    }

    /// Gives a lease back without counting the attempt (the worker is stopping).
    pub async fn release(&self, run_id: i64, token: &str) -> Result<()> {
        let now = now_ms();
        let mut tx = self.db.write().await?;
        let holder = lease_holder(&mut tx, run_id, token).await?;
        let status = match holder.cancel_requested {
            true => RunStatus::Cancelled,
            false => RunStatus::Queued,
        };
        end_lease(&mut tx, run_id, token, status, 0, Some("lease released by a stopping worker"), true, now).await?;
        end_attempt(&mut tx, run_id, token, "released", Some("worker stopped"), now).await?;
        fail_orphans(&mut tx, now).await?;
        tx.commit().await?;
        self.wakeup.notify_waiters();
        Ok(())
    }

    /// Requeues runs whose lease expired, counting each as a lost attempt; a run
    /// with no attempts left is dead. Returns how many leases were reaped.
    pub async fn reap(&self) -> Result<usize> {
        let now = now_ms();
        let mut tx = self.db.write().await?;
        let expired = sqlx::query(queries::EXPIRED_LEASES).bind(now).fetch_all(&mut *tx).await?;
        for row in &expired {
            let run_id: i64 = row.get("id");
            let token: String = row.get("lease_token");
            let attempts = row.get::<i64, _>("attempts");
            let status = match (row.get::<bool, _>("cancel_requested"), row.get::<i64, _>("max_attempts") <= attempts) {
                (true, _) => RunStatus::Cancelled,
                (false, true) => RunStatus::Dead,
                (false, false) => RunStatus::Queued,
            };
            let error = format!("lease expired: attempt {attempts} lost");
            end_lease(&mut tx, run_id, &token, status, now, Some(&error), false, now).await?;
            end_attempt(&mut tx, run_id, &token, "lost", Some(&error), now).await?;
        }
        fail_orphans(&mut tx, now).await?;
        tx.commit().await?;
        if !expired.is_empty() {
            self.wakeup.notify_waiters();
        }
        Ok(expired.len())
    }

    /// Cancels a run: a queued run stops at once, a leased one is told through
    /// its next heartbeat. Returns the status after the call.
    pub async fn cancel_run(&self, run_id: i64) -> Result<RunStatus> {
        let mut tx = self.db.write().await?;
        let status = cancel_one(&mut tx, run_id).await?;
        fail_orphans(&mut tx, now_ms()).await?;
        tx.commit().await?;
        Ok(status)
    }

    /// Cancels every run of a sweep that no other live sweep shares.
    pub async fn cancel_sweep(&self, sweep_id: i64) -> Result<usize> {
        let now = now_ms();
        let mut tx = self.db.write().await?;
        let runs: Vec<i64> =
            sqlx::query_scalar(queries::CANCELLABLE_SWEEP_RUNS).bind(sweep_id).fetch_all(&mut *tx).await?;
        let marked = sqlx::query(queries::MARK_SWEEP_CANCELLED).bind(sweep_id).bind(now).execute(&mut *tx).await?;
        if marked.rows_affected() == 0 && !read::sweep_exists(&mut *tx, sweep_id).await? {
            return Err(QueueError::NotFound(format!("sweep {sweep_id}")));
        }
        let mut stopped = 0;
        for run_id in runs {
            if matches!(cancel_one(&mut tx, run_id).await?, RunStatus::Cancelled | RunStatus::Leased) {
                stopped += 1;
            }
        }
        fail_orphans(&mut tx, now).await?;
        tx.commit().await?;
        Ok(stopped)
    }

    /// Queues a failed, dead or cancelled run again with a fresh attempt count.
    pub async fn retry_run(&self, run_id: i64) -> Result<()> {
        let mut tx = self.db.write().await?;
        let retried = sqlx::query(queries::RETRY_RUN).bind(run_id).bind(now_ms()).execute(&mut *tx).await?;
        if retried.rows_affected() == 0 {
            let status = run_status(&mut tx, run_id).await?;
            return Err(QueueError::Conflict(format!(
                "run {run_id} is {status}; only failed, dead or cancelled runs can be retried"
            )));
        }
        tx.commit().await?;
        self.wakeup.notify_waiters();
        Ok(())
    }

    /// The delay before attempt `attempt + 1`: the base doubled per attempt,
    /// capped, times a jitter factor in [0.5, 1.5).
    fn backoff(&self, attempt: u32) -> Duration {
        let exponent = attempt.saturating_sub(1).min(30);
        let delay = self.settings.backoff_base.saturating_mul(1 << exponent).min(self.settings.backoff_cap);
        delay.mul_f64(rand::rng().random_range(0.5..1.5))
    }
}

/// The state of a lease that a token still holds.
struct Holder {
    attempt: u32,
    max_attempts: u32,
    cancel_requested: bool,
}

/// Stores metric points of run `run_id`'s attempt `attempt` inside `tx`.
async fn insert_metrics(tx: &mut WriteTx, run_id: i64, attempt: u32, points: &[(u64, String, f64)]) -> Result<()> {
    // Five parameters a row, well under SQLite's limit of 32,766 a statement.
    for chunk in points.chunks(500) {
        let mut sql = String::from("INSERT INTO metrics (run_id, attempt, step, name, value) VALUES ");
        sql.push_str(&vec!["(?, ?, ?, ?, ?)"; chunk.len()].join(", "));
        let mut query = sqlx::query(sqlx::AssertSqlSafe(sql));
        for (step, name, value) in chunk {
            let step = i64::try_from(*step).map_err(|_| SpecError {
                field: Some("step".into()),
                message: "step is above 2^63".into(),
                malformed: false,
            })?;
            query = query.bind(run_id).bind(i64::from(attempt)).bind(step).bind(name.as_str()).bind(*value);
        }
        query.execute(&mut **tx).await?;
    }
    Ok(())
}

/// Stores artifact `name` of run `run_id` inside `tx` (replacing one of that name, whose
/// blob is dropped when nothing else points at it).
async fn store_artifact(
    tx: &mut WriteTx,
    run_id: i64,
    name: &str,
    bytes: &[u8],
    sha256: &str,
    attempt: u32,
    at: i64,
) -> Result<()> {
    let replaced: Option<String> =
        sqlx::query_scalar(queries::ARTIFACT_SHA).bind(run_id).bind(name).fetch_optional(&mut **tx).await?;
    sqlx::query(queries::INSERT_BLOB).bind(sha256).bind(bytes.len() as i64).bind(bytes).execute(&mut **tx).await?;
    sqlx::query(queries::UPSERT_ARTIFACT)
        .bind(run_id)
        .bind(name)
        .bind(sha256)
        .bind(bytes.len() as i64)
        .bind(i64::from(attempt))
        .bind(at)
        .execute(&mut **tx)
        .await?;
    if let Some(replaced) = replaced.filter(|replaced| replaced != sha256) {
        sqlx::query(queries::DELETE_ORPHAN_BLOB).bind(replaced).execute(&mut **tx).await?;
    }
    Ok(())
}

async fn lease_holder(tx: &mut WriteTx, run_id: i64, token: &str) -> Result<Holder> {
    held_lease(tx, run_id, token).await?.ok_or(QueueError::StaleLease { run_id })
}

/// The lease `token` holds on `run_id`, if it still holds one.
async fn held_lease(tx: &mut WriteTx, run_id: i64, token: &str) -> Result<Option<Holder>> {
    let row = sqlx::query(queries::LEASE_HOLDER).bind(run_id).bind(token).fetch_optional(&mut **tx).await?;
    Ok(row.map(|row| Holder {
        attempt: row.get::<i64, _>("attempts") as u32,
        max_attempts: row.get::<i64, _>("max_attempts") as u32,
        cancel_requested: row.get("cancel_requested"),
    }))
}

#[allow(clippy::too_many_arguments)]
async fn end_lease(
    tx: &mut WriteTx,
    run_id: i64,
    token: &str,
    status: RunStatus,
    not_before: i64,
    error: Option<&str>,
    uncount_attempt: bool,
    now: i64,
) -> Result<()> {
    sqlx::query(queries::END_LEASE)
        .bind(run_id)
        .bind(token)
        .bind(status.as_str())
        .bind(not_before)
        .bind(error)
        .bind(now)
        .bind(i64::from(uncount_attempt))
        .execute(&mut **tx)
        .await?;
    Ok(())
}

/// Closes the running attempt of a lease with `outcome`; returns its id.
async fn end_attempt(
    tx: &mut WriteTx,
    run_id: i64,
    token: &str,
    outcome: &str,
    error: Option<&str>,
    now: i64,
) -> Result<Option<i64>> {
    let attempt_id = sqlx::query_scalar(queries::END_ATTEMPT)
        .bind(run_id)
        .bind(token)
        .bind(outcome)
        .bind(error)
        .bind(now)
        .fetch_optional(&mut **tx)
        .await?;
    Ok(attempt_id)
}

/// Fails queued runs whose dependencies ended without success, until none is
/// left (a failure can orphan a chain).
async fn fail_orphans(tx: &mut WriteTx, now: i64) -> Result<()> {
    while 0 < sqlx::query(queries::FAIL_ORPHANS).bind(now).execute(&mut **tx).await?.rows_affected() {}
    Ok(())
}

async fn cancel_one(tx: &mut WriteTx, run_id: i64) -> Result<RunStatus> {
    let now = now_ms();
    if 0 < sqlx::query(queries::CANCEL_QUEUED).bind(run_id).bind(now).execute(&mut **tx).await?.rows_affected() {
        return Ok(RunStatus::Cancelled);
    }
    sqlx::query(queries::REQUEST_CANCEL).bind(run_id).bind(now).execute(&mut **tx).await?;
    run_status(tx, run_id).await
}

async fn run_status(tx: &mut WriteTx, run_id: i64) -> Result<RunStatus> {
    let status: Option<String> = sqlx::query_scalar(queries::RUN_EXISTS).bind(run_id).fetch_optional(&mut **tx).await?;
    let status = status.ok_or_else(|| QueueError::NotFound(format!("run {run_id}")))?;
    Ok(status.parse().expect("the schema's CHECK allows only known statuses"))
}

/// A run another sweep made can be reused by a sweep with dependencies once it has
/// succeeded or already waits for all of them (the same file submitted again); any other
/// would not wait for them (its dependencies were set when it was made, and adding some
/// could close a cycle).
async fn check_reuse_waits(tx: &mut WriteTx, run_id: i64, depends_on: &[i64]) -> Result<()> {
    if depends_on.is_empty() {
        return Ok(());
    }
    let among = serde_json::to_string(depends_on).expect("run ids serialize");
    let waits: i64 =
        sqlx::query_scalar(queries::COUNT_DEPS_AMONG).bind(run_id).bind(among).fetch_one(&mut **tx).await?;
    match run_status(tx, run_id).await? {
        RunStatus::Succeeded => Ok(()),
        _ if waits as usize == depends_on.len() => Ok(()),
        status => Err(QueueError::Invalid(SpecError {
            field: Some("depends_on".to_owned()),
            message: format!(
                "run {run_id} of another sweep has the same config and seed and is {status}: it would not wait \
                 for these dependencies; submit with `rerun: true` to run it again after them"
            ),
            malformed: false,
        })),
    }
}

async fn resolve_dependencies(tx: &mut WriteTx, dependencies: &[Dependency]) -> Result<Vec<i64>> {
    let mut run_ids = Vec::new();
    for (index, dependency) in dependencies.iter().enumerate() {
        let field = format!("depends_on[{index}]");
        match *dependency {
            Dependency::Run(run_id) => {
                run_status(tx, run_id).await.map_err(|err| match err {
                    QueueError::NotFound(what) => invalid(&field, format!("{what} not found")),
                    other => other,
                })?;
                run_ids.push(run_id);
            }
            Dependency::Sweep(sweep_id) => {
                let runs: Vec<i64> =
                    sqlx::query_scalar(queries::SWEEP_RUN_IDS).bind(sweep_id).fetch_all(&mut **tx).await?;
                if runs.is_empty() && !read::sweep_exists(&mut **tx, sweep_id).await? {
                    return Err(invalid(&field, format!("sweep {sweep_id} not found")));
                }
                run_ids.extend(runs);
            }
        }
    }
    run_ids.sort_unstable();
    run_ids.dedup();
    return Ok(run_ids);

    fn invalid(field: &str, message: String) -> QueueError {
        QueueError::Invalid(SpecError { field: Some(field.to_owned()), message, malformed: false })
    }
}

/// Refuses a submission whose sweeps ask for more than `cap` runs together, before
/// any is expanded: they would be stored in one transaction that holds the write lock
/// for about 0.2 s per 1,000 runs.
fn check_request_runs(specs: &[SweepSpec], cap: usize) -> Result<(), SpecError> {
    let count = specs.iter().fold(0usize, |count, spec| count.saturating_add(spec.run_count()));
    if count <= cap {
        return Ok(());
    }
    Err(SpecError::invalid(
        "grid",
        format!("the request expands to {count} runs, over max_runs_per_request ({cap}); submit fewer runs at a time"),
    ))
}

/// The distinct ids, sorted.
fn dedup<'a>(ids: impl Iterator<Item = &'a i64>) -> Vec<i64> {
    let mut ids: Vec<i64> = ids.copied().collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// Whether `name` is an artifact name: 1-200 characters of `[A-Za-z0-9._-]`, not
/// starting with `.`, so it is also a plain file name (bundles store artifacts by it).
pub fn is_artifact_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 200
        && name.chars().all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '.' | '_' | '-'))
        && !name.starts_with('.')
}

fn check_artifact_name(name: &str) -> Result<()> {
    match is_artifact_name(name) {
        true => Ok(()),
        false => Err(QueueError::Invalid(SpecError {
            field: Some("name".into()),
            message: format!(
                "artifact name `{name}` must be 1-200 characters of [A-Za-z0-9._-], not starting with '.'"
            ),
            malformed: false,
        })),
    }
}

/// The deduplication hash of a run's kind, the kind's revision and canonical config.
/// Revision 1 hashes as before revisions existed, so stored runs of unrevised kinds
/// are still found.
pub fn config_hash(kind: &str, revision: u32, canonical_text: &str) -> String {
    let mut hasher = Sha256::new();
    hasher.update(kind.as_bytes());
    if revision > 1 {
        hasher.update(format!("@{revision}").as_bytes());
    }
    hasher.update(b"\n");
    hasher.update(canonical_text.as_bytes());
    hex::encode(hasher.finalize())
}

/// Whether the holder of `run_id`'s lease `token` may read `owner`'s artifacts: its own,
/// or those of a run it depends on.
async fn may_read(tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>, run_id: i64, token: &str, owner: i64) -> Result<()> {
    let holder = sqlx::query(queries::LEASE_HOLDER).bind(run_id).bind(token).fetch_optional(&mut **tx).await?;
    if holder.is_none() {
        return Err(QueueError::StaleLease { run_id });
    }
    if owner != run_id {
        let dependency: Option<i64> =
            sqlx::query_scalar(queries::IS_DEPENDENCY).bind(run_id).bind(owner).fetch_optional(&mut **tx).await?;
        if dependency.is_none() {
            return Err(QueueError::Forbidden(format!("run {run_id} does not depend on run {owner}")));
        }
    }
    Ok(())
}

fn random_token(bytes: usize) -> String {
    let mut buffer = vec![0u8; bytes];
    rand::rng().fill(buffer.as_mut_slice());
    hex::encode(buffer)
}

fn duration_ms(duration: Duration) -> i64 {
    i64::try_from(duration.as_millis()).unwrap_or(i64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kinds_revision_is_part_of_the_dedup_hash_and_revision_1_hashes_as_before() {
        let text = r#"{"steps":3}"#;
        // The hash every run stored before revisions existed.
        let before = hex::encode(Sha256::digest(format!("test.sleep\n{text}").as_bytes()));
        assert_eq!(config_hash("test.sleep", 1, text), before);
        assert_ne!(config_hash("test.sleep", 2, text), before);
        assert_ne!(config_hash("test.sleep", 2, text), config_hash("test.sleep", 3, text));
    }
}
