//! What users do to runs after submission: cancel a run or a sweep, retry a run that
//! ended without success.

use super::lease::fail_orphans;
use super::{Queue, QueueError, Result, RunStatus, read};
use crate::db::{WriteTx, queries};
use crate::time::now_ms;

impl Queue {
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
}

async fn cancel_one(tx: &mut WriteTx, run_id: i64) -> Result<RunStatus> {
    let now = now_ms();
    if 0 < sqlx::query(queries::CANCEL_QUEUED).bind(run_id).bind(now).execute(&mut **tx).await?.rows_affected() {
        return Ok(RunStatus::Cancelled);
    }
    sqlx::query(queries::REQUEST_CANCEL).bind(run_id).bind(now).execute(&mut **tx).await?;
    run_status(tx, run_id).await
}

pub(super) async fn run_status(tx: &mut WriteTx, run_id: i64) -> Result<RunStatus> {
    let status: Option<String> = sqlx::query_scalar(queries::RUN_EXISTS).bind(run_id).fetch_optional(&mut **tx).await?;
    let status = status.ok_or_else(|| QueueError::NotFound(format!("run {run_id}")))?;
    Ok(status.parse().expect("the schema's CHECK allows only known statuses"))
}
