//! Workers: registration (where each runs: host, name, Slurm job) and the view of
//! registered workers with the runs they hold, for `relnav status --workers`.

use serde::Serialize;
use sqlx::Row;

use super::{Queue, QueueError, random_token};
use crate::db::queries;
use crate::time::now_ms;

type Result<T, E = QueueError> = std::result::Result<T, E>;

/// A worker process as it registers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorkerInfo {
    /// The machine.
    pub host: String,
    /// Where it runs, for people (`slurm-JOB_TASK@host` under Slurm); stored as the host when empty.
    pub name: String,
    /// The Slurm job it belongs to (an array's job id), if any.
    pub slurm_job: Option<String>,
    /// The machine's cores.
    pub cores: u32,
    /// The git commit of its build.
    pub code_version: String,
    /// The job kinds it runs.
    pub kinds: Vec<String>,
}

impl WorkerInfo {
    /// A worker outside any batch scheduler, named after its host.
    pub fn on_host(host: &str, cores: u32, code_version: &str, kinds: &[&str]) -> Self {
        Self {
            host: host.to_owned(),
            name: host.to_owned(),
            slurm_job: None,
            cores,
            code_version: code_version.to_owned(),
            kinds: kinds.iter().map(|kind| (*kind).to_owned()).collect(),
        }
    }
}

/// A registered worker, as the REST API lists it.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct WorkerView {
    /// The id its runs and attempts carry.
    pub id: String,
    /// Where it runs (`slurm-JOB_TASK@host` under Slurm).
    pub name: String,
    /// The machine.
    pub host: String,
    /// The Slurm job it belongs to.
    pub slurm_job: Option<String>,
    /// The machine's cores.
    pub cores: u32,
    /// The git commit of its build.
    pub code_version: String,
    /// When it registered (epoch ms).
    pub registered_at: i64,
    /// Its last claim or heartbeat (epoch ms).
    pub last_seen_at: i64,
    /// The runs it holds leases on now.
    pub leased_runs: Vec<i64>,
}

/// How long a worker may go unseen (no claim, no heartbeat) before a registration
/// forgets it: a day, far past any lease.
pub const FORGET_WORKERS_AFTER: std::time::Duration = std::time::Duration::from_secs(24 * 3600);

impl Queue {
    /// Registers a worker process and returns its id; workers unseen for
    /// [`FORGET_WORKERS_AFTER`] that hold no lease are forgotten first (their attempts keep
    /// their names), so registrations do not pile up. At `max_workers` registrations the
    /// idle ones unseen for a lease period are forgotten too, and the registration is
    /// refused when none was.
    pub async fn register_worker(&self, worker: &WorkerInfo) -> Result<String> {
        let worker_id = format!("w-{}", random_token(8));
        let kinds = serde_json::to_string(&worker.kinds).expect("kind names serialize");
        let name = if worker.name.is_empty() { &worker.host } else { &worker.name };
        let mut tx = self.db.write().await?;
        forget_workers_unseen_since(&mut tx, now_ms() - FORGET_WORKERS_AFTER.as_millis() as i64).await?;
        let cap = self.settings.max_workers;
        if registered_workers(&mut tx).await? >= cap {
            forget_workers_unseen_since(&mut tx, now_ms() - self.settings.lease.as_millis() as i64).await?;
            if registered_workers(&mut tx).await? >= cap {
                return Err(QueueError::Exhausted(format!(
                    "{cap} workers are registered and seen within the last lease period (max_workers); \
                     try again later or start the coordinator with a larger --max-workers"
                )));
            }
        }
        sqlx::query(queries::INSERT_WORKER)
            .bind(&worker_id)
            .bind(&worker.host)
            .bind(i64::from(worker.cores))
            .bind(&worker.code_version)
            .bind(kinds)
            .bind(now_ms())
            .bind(name)
            .bind(worker.slurm_job.as_deref())
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(worker_id)
    }

    /// Registered workers, newest first; only those of one Slurm job when given.
    pub async fn workers(&self, slurm_job: Option<&str>) -> Result<Vec<WorkerView>> {
        let rows = sqlx::query(queries::LIST_WORKERS).bind(slurm_job).fetch_all(self.db.pool()).await?;
        Ok(rows
            .iter()
            .map(|row| WorkerView {
                id: row.get("id"),
                name: row.get("name"),
                host: row.get("host"),
                slurm_job: row.get("slurm_job"),
                cores: row.get::<i64, _>("cores") as u32,
                code_version: row.get("code_version"),
                registered_at: row.get("registered_at"),
                last_seen_at: row.get("last_seen_at"),
                leased_runs: serde_json::from_str(row.get("leased")).expect("json_group_array gives a JSON array"),
            })
            .collect())
    }
}

/// Forgets the workers unseen since `unseen_since` (epoch ms) that hold no lease, moving
/// their names to their attempts first.
async fn forget_workers_unseen_since(tx: &mut sqlx::SqliteConnection, unseen_since: i64) -> Result<()> {
    sqlx::query(queries::KEEP_STALE_WORKER_NAMES).bind(unseen_since).execute(&mut *tx).await?;
    sqlx::query(queries::DELETE_STALE_WORKERS).bind(unseen_since).execute(&mut *tx).await?;
    Ok(())
}

/// Workers registered now.
async fn registered_workers(tx: &mut sqlx::SqliteConnection) -> Result<usize> {
    let count: i64 = sqlx::query_scalar(queries::COUNT_WORKERS).fetch_one(&mut *tx).await?;
    Ok(count as usize)
}
