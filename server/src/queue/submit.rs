//! Submission: a sweep validated, expanded and stored with its runs, reusing a finished or
//! pending run of the same kind, config and seed, in one short write transaction.

use super::control::run_status;
use super::lease::fail_orphans;
use super::{Queue, QueueError, Result, RunStatus, Submitted, config_hash, inputs, read};
use crate::db::{WriteTx, queries};
use crate::sweep::{Dependency, PlannedRun, SpecError, SweepSpec};
use crate::time::now_ms;

impl Queue {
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
