//! Importing a checked bundle: each run matched by (kind, config hash, seed) as submission
//! deduplicates, then added, completing a queued run, filling an empty queued one, or kept.
//!
//! Dependencies and artifact references are remapped to this coordinator's run ids. Each
//! run is one short write, its metric points more of [`POINT_BATCH`] each, the sweeps one
//! at the end, so the lock is never held for long; a bundle cut short by a crash is
//! finished by importing it again (a run whose attempts all came from an import and that
//! holds fewer points than the bundle gets the rest).

use std::collections::HashMap;

use relnav_worker::job::{ArtifactRef, canonical_text};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use sqlx::Row;

use super::AttemptView;
use super::{
    Queue, Result, RunStatus, WriteTx, config_hash, fail_orphans, insert_metrics, random_token, store_artifact,
};
use crate::bundle::check::{CheckedBundle, CheckedRun, CheckedSweep};
use crate::bundle::series;
use crate::db::queries;
use crate::sweep::{get_path, get_path_mut};
use crate::time::now_ms;

/// What an import did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ImportReport {
    /// The bundle's sweeps, in its order.
    pub sweeps: Vec<ImportedSweep>,
    /// The bundle's runs, each after those it depends on.
    pub runs: Vec<ImportedRun>,
}

/// Where a bundle's sweep went.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ImportedSweep {
    /// Its id in the bundle.
    pub bundle_id: i64,
    /// Its id here.
    pub id: i64,
    /// Whether it was stored now (false: a sweep of the same name, kind and spec was here).
    pub new: bool,
}

/// Where a bundle's run went.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ImportedRun {
    /// Its id in the bundle.
    pub bundle_id: i64,
    /// Its id here.
    pub id: i64,
    /// What became of it.
    pub outcome: ImportOutcome,
}

/// What became of an imported run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum ImportOutcome {
    /// No run here matched: stored with its state, attempts, result, series, artifacts.
    Added,
    /// It succeeded; the queued run here that matched took its result.
    Completed,
    /// It was unfinished; the empty queued run here that matched took its artifacts
    /// (its last checkpoint) and series, so a worker resumes it.
    Filled,
    /// A run here matched and was left as it was (finished, running, or holding state).
    Kept,
}

impl ImportReport {
    /// How many runs had `outcome`.
    pub fn count(&self, outcome: ImportOutcome) -> usize {
        self.runs.iter().filter(|run| run.outcome == outcome).count()
    }

    /// The id here of the bundle's run `bundle_id`.
    pub fn run_id(&self, bundle_id: i64) -> Option<i64> {
        self.runs.iter().find(|run| run.bundle_id == bundle_id).map(|run| run.id)
    }
}

/// Metric points written in one transaction: about 0.1 s of the write lock on two cores.
pub const POINT_BATCH: usize = 40_000;

/// The run here an imported run matched.
struct Match {
    id: i64,
    status: RunStatus,
    attempts: u32,
    artifacts: i64,
    points: usize,
    only_imported: bool,
}

impl Match {
    fn is_empty(&self) -> bool {
        self.artifacts == 0 && self.points == 0
    }
}

/// Where a run's metric points go after its own write: run `id`, attempt `attempt`, the
/// bundle's points from `from` on.
struct Points {
    id: i64,
    attempt: u32,
    from: usize,
}

impl Queue {
    /// Stores `bundle` (see the module comment); importing it again changes nothing.
    pub async fn import(&self, bundle: &CheckedBundle) -> Result<ImportReport> {
        let mut ids = HashMap::with_capacity(bundle.runs.len());
        let mut runs = Vec::with_capacity(bundle.runs.len());
        for run in &bundle.runs {
            let (id, outcome) = self.import_run(run, &ids).await?;
            ids.insert(run.source.id, id);
            runs.push(ImportedRun { bundle_id: run.source.id, id, outcome });
        }
        let sweeps = self.import_sweeps(bundle, &ids, &runs).await?;
        self.wakeup.notify_waiters();
        Ok(ImportReport { sweeps, runs })
    }

    async fn import_run(&self, run: &CheckedRun, ids: &HashMap<i64, i64>) -> Result<(i64, ImportOutcome)> {
        let (config, hash) = remapped(run, ids);
        let seed = i64::try_from(run.source.seed).expect("checked: seeds are within i64");
        let mut tx = self.db.write().await?;
        let found = sqlx::query(queries::IMPORT_MATCH)
            .bind(&run.source.kind)
            .bind(&hash)
            .bind(seed)
            .fetch_optional(&mut *tx)
            .await?
            .map(|row| Match {
                id: row.get("id"),
                status: row.get::<String, _>("status").parse().expect("the schema checks statuses"),
                attempts: row.get::<i64, _>("attempts") as u32,
                artifacts: row.get("artifacts"),
                points: row.get::<i64, _>("points") as usize,
                only_imported: row.get("only_imported"),
            });
        let ended_badly = run.status.is_terminal() && run.status != RunStatus::Succeeded;
        let (id, outcome, points) = match found {
            Some(found) if reusable(found.status) || ended_badly => settle(&mut tx, run, found).await?,
            _ => {
                let id = add_run(&mut tx, run, &config, &hash, ids).await?;
                (id, ImportOutcome::Added, Some(Points { id, attempt: run.attempts.len() as u32, from: 0 }))
            }
        };
        tx.commit().await?;
        if let Some(points) = points {
            self.append_points(&run.points, points).await?;
        }
        Ok((id, outcome))
    }

    /// Writes the bundle's points from `to.from` on, [`POINT_BATCH`] a transaction.
    async fn append_points(&self, points: &[series::Point], to: Points) -> Result<()> {
        for batch in points.get(to.from..).unwrap_or_default().chunks(POINT_BATCH) {
            let mut tx = self.db.write().await?;
            insert_metrics(&mut tx, to.id, to.attempt, batch).await?;
            tx.commit().await?;
        }
        Ok(())
    }

    async fn import_sweeps(
        &self,
        bundle: &CheckedBundle,
        ids: &HashMap<i64, i64>,
        runs: &[ImportedRun],
    ) -> Result<Vec<ImportedSweep>> {
        let configs: HashMap<i64, (&Value, u64)> =
            bundle.runs.iter().map(|run| (run.source.id, (&run.prepared.canonical, run.source.seed))).collect();
        let mut tx = self.db.write().await?;
        let mut sweeps = Vec::with_capacity(bundle.sweeps.len());
        for sweep in &bundle.sweeps {
            let (id, new) = match same_sweep(&mut tx, sweep).await? {
                Some(id) => (id, false),
                None => (add_sweep(&mut tx, sweep).await?, true),
            };
            for bundle_run in &sweep.source.runs {
                let (config, seed) = configs[bundle_run];
                let added = runs.iter().any(|r| r.bundle_id == *bundle_run && r.outcome == ImportOutcome::Added);
                sqlx::query(queries::INSERT_SWEEP_RUN)
                    .bind(id)
                    .bind(ids[bundle_run])
                    .bind(point(sweep, config, seed).to_string())
                    .bind(!added)
                    .execute(&mut *tx)
                    .await?;
            }
            sweeps.push(ImportedSweep { bundle_id: sweep.source.id, id, new });
        }
        fail_orphans(&mut tx, now_ms()).await?;
        tx.commit().await?;
        Ok(sweeps)
    }
}

/// What becomes of an imported run that a run here matched, and the points it still needs.
async fn settle(tx: &mut WriteTx, run: &CheckedRun, found: Match) -> Result<(i64, ImportOutcome, Option<Points>)> {
    let attempt = found.attempts + run.attempts.len() as u32;
    let all_points = Some(Points { id: found.id, attempt, from: 0 });
    match (found.status, run.status) {
        (RunStatus::Queued, RunStatus::Succeeded) => {
            store_state(tx, found.id, found.attempts, run).await?;
            let now = now_ms();
            sqlx::query(queries::IMPORT_COMPLETE)
                .bind(found.id)
                .bind(run.attempts.len() as i64)
                .bind(now)
                .bind(run.source.finished_at.unwrap_or(now))
                .execute(&mut **tx)
                .await?;
            Ok((found.id, ImportOutcome::Completed, all_points))
        }
        (RunStatus::Queued, RunStatus::Queued) if found.is_empty() && has_state(run) => {
            store_state(tx, found.id, found.attempts, run).await?;
            sqlx::query(queries::IMPORT_FILL)
                .bind(found.id)
                .bind(run.attempts.len() as i64)
                .bind(now_ms())
                .execute(&mut **tx)
                .await?;
            Ok((found.id, ImportOutcome::Filled, all_points))
        }
        // An earlier import of this run, cut short while writing its points.
        (here, there) if here == there && found.only_imported && found.points < run.points.len() => {
            let rest = Points { id: found.id, attempt: found.attempts, from: found.points };
            Ok((found.id, ImportOutcome::Kept, Some(rest)))
        }
        _ => Ok((found.id, ImportOutcome::Kept, None)),
    }
}

/// A run submission would reuse.
fn reusable(status: RunStatus) -> bool {
    matches!(status, RunStatus::Queued | RunStatus::Leased | RunStatus::Succeeded)
}

fn has_state(run: &CheckedRun) -> bool {
    !run.artifacts.is_empty() || !run.points.is_empty()
}

/// The config as stored here (run references renamed to this coordinator's ids) and its
/// hash: this build's for its own revision, the exporter's for an earlier one (kept as a
/// record; it matches no submission of this build).
fn remapped(run: &CheckedRun, ids: &HashMap<i64, i64>) -> (String, String) {
    let mut config = match run.same_revision {
        true => run.prepared.canonical.clone(),
        false => run.source.config.clone(),
    };
    for input in &run.prepared.inputs {
        if let ArtifactRef::Run { run: from, artifact } = &input.reference {
            let to = ids.get(from).expect("checked: a run's inputs are among its dependencies, imported first");
            if let Some(slot) = get_path_mut(&mut config, &input.field) {
                *slot = json!({ "run": to, "artifact": artifact });
            }
        }
    }
    let text = canonical_text(&config);
    let hash = match run.same_revision {
        true => config_hash(&run.source.kind, run.prepared.revision, &text),
        false => run.source.config_hash.clone(),
    };
    (text, hash)
}

/// Stores a run no run here matched, with its dependencies, attempts, result, series and
/// artifacts.
async fn add_run(tx: &mut WriteTx, run: &CheckedRun, config: &str, hash: &str, ids: &HashMap<i64, i64>) -> Result<i64> {
    let source = &run.source;
    let finished_at = run.status.is_terminal().then_some(source.finished_at).flatten();
    let id: i64 = sqlx::query_scalar(queries::IMPORT_RUN)
        .bind(&source.kind)
        .bind(config)
        .bind(hash)
        .bind(source.seed as i64)
        .bind(&source.code_version)
        .bind(source.priority)
        .bind(run.status.as_str())
        .bind(i64::from(source.attempts))
        .bind(i64::from(source.max_attempts))
        .bind(i64::from(run.requires_cpus))
        .bind(if run.status == RunStatus::Succeeded { 1.0 } else { 0.0 })
        .bind(&run.last_error)
        .bind(source.created_at)
        .bind(finished_at.unwrap_or(source.created_at))
        .bind(finished_at)
        .fetch_one(&mut **tx)
        .await?;
    for dependency in &source.depends_on {
        sqlx::query(queries::INSERT_DEP).bind(id).bind(ids[dependency]).execute(&mut **tx).await?;
    }
    store_state(tx, id, 0, run).await?;
    Ok(id)
}

/// Stores the run's attempts (numbered after the `earlier` ones here), result and
/// artifacts on run `id` (its points follow in batches).
async fn store_state(tx: &mut WriteTx, id: i64, earlier: u32, run: &CheckedRun) -> Result<()> {
    let mut succeeded = None;
    for (index, attempt) in run.attempts.iter().enumerate() {
        let attempt_id = add_attempt(tx, id, earlier + index as u32 + 1, attempt).await?;
        if attempt.outcome == "succeeded" {
            succeeded = Some(attempt_id);
        }
    }
    let at = run.source.finished_at.unwrap_or(run.source.created_at);
    if let (Some(attempt_id), Some(result)) = (succeeded, &run.source.result) {
        sqlx::query(queries::INSERT_RESULT)
            .bind(id)
            .bind(attempt_id)
            .bind(result.to_string())
            .bind(at)
            .execute(&mut **tx)
            .await?;
    }
    let last = earlier + run.attempts.len() as u32;
    for (name, bytes, sha256) in &run.artifacts {
        store_artifact(tx, id, name, bytes, sha256, last, at).await?;
    }
    Ok(())
}

async fn add_attempt(tx: &mut WriteTx, run_id: i64, number: u32, attempt: &AttemptView) -> Result<i64> {
    let outcome = match attempt.outcome.as_str() {
        "running" => "lost",
        outcome => outcome,
    };
    let id = sqlx::query_scalar(queries::IMPORT_ATTEMPT)
        .bind(run_id)
        .bind(i64::from(number))
        .bind(&attempt.worker_id)
        .bind(&attempt.worker_name)
        .bind(format!("imported-{}", random_token(16)))
        .bind(&attempt.code_version)
        .bind(attempt.started_at)
        .bind(attempt.ended_at)
        .bind(outcome)
        .bind(&attempt.error)
        .fetch_one(&mut **tx)
        .await?;
    Ok(id)
}

/// A sweep here with the bundle sweep's name, kind and spec.
async fn same_sweep(tx: &mut WriteTx, sweep: &CheckedSweep) -> Result<Option<i64>> {
    let spec = serde_json::to_value(&sweep.spec).expect("sweep specs serialize");
    let candidates: Vec<(i64, String)> = sqlx::query_as(queries::IMPORT_SWEEP_MATCH)
        .bind(&sweep.source.name)
        .bind(&sweep.source.kind)
        .fetch_all(&mut **tx)
        .await?;
    Ok(candidates
        .into_iter()
        .find(|(_, text)| serde_json::from_str::<Value>(text).is_ok_and(|stored| stored == spec))
        .map(|(id, _)| id))
}

async fn add_sweep(tx: &mut WriteTx, sweep: &CheckedSweep) -> Result<i64> {
    let id = sqlx::query_scalar(queries::IMPORT_SWEEP)
        .bind(&sweep.source.name)
        .bind(&sweep.source.kind)
        .bind(serde_json::to_string(&sweep.spec).expect("sweep specs serialize"))
        .bind(sweep.source.created_at)
        .bind(sweep.source.cancelled_at)
        .fetch_one(&mut **tx)
        .await?;
    Ok(id)
}

/// The sweep point of a run, as expansion writes it: each grid path's value, and the seed.
fn point(sweep: &CheckedSweep, config: &Value, seed: u64) -> Value {
    let mut point = Map::new();
    for path in sweep.spec.grid.keys() {
        point.insert(path.clone(), get_path(config, path).cloned().unwrap_or(Value::Null));
    }
    point.insert("seed".into(), Value::from(seed));
    Value::Object(point)
}
