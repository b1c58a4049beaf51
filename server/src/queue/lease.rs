//! Leases: a worker's claim, heartbeats, metric reports and the attempt's end (completed,
//! failed, released), and the reaper that requeues what an expired lease held.

use std::time::Duration;

use rand::Rng;
use relnav_worker::job::JobOutput;
use sqlx::Row;
use tokio::time::Instant;

use super::{
    FailOutcome, Failure, Lease, Offer, Queue, QueueError, Result, RunStatus, duration_ms, random_token, read,
};
use crate::db::{WriteTx, queries};
use crate::sweep::SpecError;
use crate::time::now_ms;

impl Queue {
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
            if !read::sweep_exists(self.db.pool(), sweep).await? {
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

    /// Renews a lease and stores the run's phase and progress (the fraction of that
    /// phase done); returns whether the run should stop and the new expiry.
    pub async fn heartbeat(&self, run_id: i64, token: &str, phase: Option<&str>, progress: f64) -> Result<(bool, i64)> {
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
            .bind(phase)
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
                let end = LeaseEnd::new(RunStatus::Cancelled, "cancelled", "cancelled before it completed");
                self.end_and_commit(tx, run_id, token, &end, now).await?;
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
        let end = LeaseEnd { not_before, ..LeaseEnd::new(status, outcome, &failure.error) };
        self.end_and_commit(tx, run_id, token, &end, now).await?;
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
        let end = LeaseEnd {
            uncount_attempt: true,
            ..LeaseEnd::new(status, "released", "lease released by a stopping worker")
        };
        self.end_and_commit(tx, run_id, token, &end, now).await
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
            let end = LeaseEnd { not_before: now, ..LeaseEnd::new(status, "lost", &error) };
            end_lease(&mut tx, run_id, &token, &end, now).await?;
        }
        fail_orphans(&mut tx, now).await?;
        tx.commit().await?;
        if !expired.is_empty() {
            self.wakeup.notify_waiters();
        }
        Ok(expired.len())
    }

    /// Ends a held lease as `end` says, fails the runs that waited on it for nothing,
    /// commits and wakes the claimers.
    async fn end_and_commit(
        &self,
        mut tx: WriteTx,
        run_id: i64,
        token: &str,
        end: &LeaseEnd<'_>,
        now: i64,
    ) -> Result<()> {
        end_lease(&mut tx, run_id, token, end, now).await?;
        fail_orphans(&mut tx, now).await?;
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
pub(super) struct Holder {
    pub(super) attempt: u32,
    max_attempts: u32,
    cancel_requested: bool,
}

/// Stores metric points of run `run_id`'s attempt `attempt` inside `tx`.
pub(super) async fn insert_metrics(
    tx: &mut WriteTx,
    run_id: i64,
    attempt: u32,
    points: &[(u64, String, f64)],
) -> Result<()> {
    // Five parameters a row, well under SQLite's limit of 32,766 a statement.
    for chunk in points.chunks(500) {
        let mut sql = format!("{} ", queries::INSERT_METRICS.trim_end());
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

pub(super) async fn lease_holder(tx: &mut WriteTx, run_id: i64, token: &str) -> Result<Holder> {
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

/// How a lease ends without a result: the run's next status and its attempt's outcome.
struct LeaseEnd<'a> {
    /// The run's status after it.
    status: RunStatus,
    /// The attempt's outcome: cancelled, failed, released or lost.
    outcome: &'static str,
    /// Stored with the run and with its attempt.
    error: &'a str,
    /// The earliest time the run may be claimed again (epoch ms; 0: at once).
    not_before: i64,
    /// Whether the attempt stops counting (a stopping worker gave the lease back).
    uncount_attempt: bool,
}

impl<'a> LeaseEnd<'a> {
    /// An end that counts the attempt and lets the run be claimed again at once.
    fn new(status: RunStatus, outcome: &'static str, error: &'a str) -> Self {
        Self { status, outcome, error, not_before: 0, uncount_attempt: false }
    }
}

/// Ends the lease `token` holds on `run_id` and closes its attempt, as `end` says.
async fn end_lease(tx: &mut WriteTx, run_id: i64, token: &str, end: &LeaseEnd<'_>, now: i64) -> Result<()> {
    sqlx::query(queries::END_LEASE)
        .bind(run_id)
        .bind(token)
        .bind(end.status.as_str())
        .bind(end.not_before)
        .bind(end.error)
        .bind(now)
        .bind(i64::from(end.uncount_attempt))
        .execute(&mut **tx)
        .await?;
    end_attempt(tx, run_id, token, end.outcome, Some(end.error), now).await?;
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
pub(super) async fn fail_orphans(tx: &mut WriteTx, now: i64) -> Result<()> {
    while 0 < sqlx::query(queries::FAIL_ORPHANS).bind(now).execute(&mut **tx).await?.rows_affected() {}
    Ok(())
}
