//! Read-only views of the queue for the REST API and the tables: sweeps with
//! status counts and table fields, paged run listings, a run's attempts, metrics
//! (as points, or as columnar series, both paged by a cursor) and artifacts.
//!
//! Reads run on the pool outside write transactions (WAL lets them overlap writes).

use std::collections::BTreeMap;

use futures::TryStreamExt as _;
use serde::Serialize;
use serde_json::Value;
use sqlx::sqlite::SqliteRow;
use sqlx::{Executor, Row, Sqlite};

use super::{AttemptView, Queue, QueueError, RunStatus};
use crate::db::queries;
use crate::table::{RunRow, SEED_PATH, TableSpec};

type Result<T, E = QueueError> = std::result::Result<T, E>;

/// Runs per status.
pub type StatusCounts = BTreeMap<RunStatus, u64>;

/// A sweep with its runs counted by status.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepView {
    /// The sweep's id.
    pub id: i64,
    /// Its name.
    pub name: String,
    /// Its job kind.
    pub kind: String,
    /// When it was submitted (epoch ms).
    pub created_at: i64,
    /// When it was cancelled (epoch ms), if it was.
    pub cancelled_at: Option<i64>,
    /// Its runs.
    pub total: u64,
    /// Its runs by status.
    #[schema(value_type = Object)]
    pub counts: StatusCounts,
    /// The spec as submitted (only in single-sweep replies).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub spec: Option<Value>,
}

/// A run in a listing.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunSummary {
    /// The run's id.
    pub id: i64,
    /// Its kind.
    pub kind: String,
    /// Its seed.
    pub seed: u64,
    /// Its status.
    pub status: RunStatus,
    /// Attempts made since it was last queued fresh.
    pub attempts: u32,
    /// Attempts allowed.
    pub max_attempts: u32,
    /// Priority (higher first).
    pub priority: i64,
    /// Fraction done of `phase` (of the whole run when it names none), as last reported.
    pub progress: f64,
    /// The stage the run last reported it was in (`generate`, `warm-start`, `train`,
    /// `validate`, `test`); none before its first report, for kinds that name none,
    /// and once it succeeded.
    pub phase: Option<String>,
    /// The last error, if any.
    pub last_error: Option<String>,
    /// The worker holding its lease.
    pub worker_id: Option<String>,
    /// The git commit of the coordinator that queued it.
    pub code_version: String,
    /// When it was queued (epoch ms).
    pub created_at: i64,
    /// When it ended (epoch ms).
    pub finished_at: Option<i64>,
}

/// One page of runs.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunPage {
    /// The runs, by id.
    pub runs: Vec<RunSummary>,
    /// The largest run id returned, or the `after` asked for when none was: pass it
    /// as `after` for the next page (as the metric and series pages' cursors).
    pub cursor: i64,
    /// Whether more runs follow the cursor (the reply was cut at `limit`).
    pub more: bool,
}

/// Filters of a run listing.
#[derive(Debug, Clone, Default)]
pub struct RunFilter {
    /// Only runs of this sweep.
    pub sweep: Option<i64>,
    /// Only runs with this status.
    pub status: Option<RunStatus>,
    /// Only runs of this kind.
    pub kind: Option<String>,
    /// Only runs with a larger id (keyset paging).
    pub after: Option<i64>,
    /// Page size.
    pub limit: u32,
}

/// A run with everything stored about it.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunDetail {
    /// The listing fields.
    #[serde(flatten)]
    pub run: RunSummary,
    /// The canonical config.
    #[schema(value_type = Object)]
    pub config: Value,
    /// The config hash it is deduplicated on.
    pub config_hash: String,
    /// Runs it waits for.
    pub depends_on: Vec<i64>,
    /// Sweeps it belongs to.
    pub sweeps: Vec<i64>,
    /// Its attempts, oldest first.
    pub attempts_log: Vec<AttemptView>,
    /// Its result, once succeeded.
    #[schema(value_type = Option<Object>)]
    pub result: Option<Value>,
    /// Names of its artifacts.
    pub artifacts: Vec<String>,
}

/// A stored metric point.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MetricPointView {
    /// The attempt that reported it.
    pub attempt: u32,
    /// Its step.
    pub step: u64,
    /// The metric's name.
    pub name: String,
    /// Its value.
    pub value: f64,
}

/// One metric of a run in columnar form: `steps[i]` and `values[i]` are one point.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MetricSeries {
    /// The metric's name.
    pub name: String,
    /// The points' steps, in the order they were reported (a resumed run's later
    /// attempt may repeat steps an earlier one reported).
    pub steps: Vec<u64>,
    /// The points' values, beside `steps`. Stored values are finite (the worker
    /// protocol refuses others); one that is not would be written as `null`, as in
    /// `/v1/runs/{id}/metrics`, since JSON has no NaN or infinity.
    pub values: Vec<f64>,
}

/// A run's metric points after a cursor, in the order they were reported.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MetricPage {
    /// The points.
    pub points: Vec<MetricPointView>,
    /// The largest point id returned, or the `after` asked for when nothing is
    /// new: pass it as `after` for the next page.
    pub cursor: i64,
    /// Whether more points follow the cursor now (the reply was cut at `limit`).
    pub more: bool,
}

/// A run's metric points after a cursor, grouped per metric.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SeriesPage {
    /// The metrics with new points, by name.
    pub series: Vec<MetricSeries>,
    /// The largest point id returned, or the `after` asked for when nothing is
    /// new: pass it as `after` to get only the points reported since.
    pub cursor: i64,
    /// Whether more points follow the cursor now (the reply was cut at `limit`).
    pub more: bool,
}

/// Which metric points a page holds, of series or of points.
#[derive(Debug, Clone, Default)]
pub struct SeriesFilter {
    /// Only points with a larger id (the previous page's `cursor`).
    pub after: i64,
    /// Only this metric.
    pub name: Option<String>,
    /// The most points returned.
    pub limit: u32,
}

/// What a result table of a sweep can be built from.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepFields {
    /// The dotted config paths of the sweep's grid, in the spec's order (the table's
    /// `rows` and `cols`).
    pub config_paths: Vec<String>,
    /// The names of the numeric metrics in the results of its succeeded runs, sorted
    /// (the table's `metric`).
    pub metrics: Vec<String>,
}

/// An artifact's content.
#[derive(Debug, Clone)]
pub struct ArtifactBytes {
    /// The bytes.
    pub data: Vec<u8>,
    /// Their sha256, hex.
    pub sha256: String,
}

impl Queue {
    /// Every sweep, newest first, with counts.
    pub async fn sweeps(&self) -> Result<Vec<SweepView>> {
        let rows = sqlx::query(queries::LIST_SWEEPS).fetch_all(self.db.pool()).await?;
        let counts = sqlx::query(queries::SWEEP_STATUS_COUNTS).fetch_all(self.db.pool()).await?;
        let mut by_sweep: BTreeMap<i64, StatusCounts> = BTreeMap::new();
        for row in counts {
            let status: String = row.get("status");
            let status = status.parse().expect("the schema allows only known statuses");
            by_sweep.entry(row.get("sweep_id")).or_default().insert(status, row.get::<i64, _>("n") as u64);
        }
        Ok(rows
            .iter()
            .map(|row| {
                let counts = by_sweep.remove(&row.get::<i64, _>("id")).unwrap_or_default();
                sweep_view(row, counts, None)
            })
            .collect())
    }

    /// One sweep with counts and its spec.
    pub async fn sweep(&self, sweep_id: i64) -> Result<SweepView> {
        let row = sqlx::query(queries::SWEEP_BY_ID)
            .bind(sweep_id)
            .fetch_optional(self.db.pool())
            .await?
            .ok_or_else(|| QueueError::NotFound(format!("sweep {sweep_id}")))?;
        let counts = sqlx::query(queries::ONE_SWEEP_STATUS_COUNTS)
            .bind(sweep_id)
            .fetch_all(self.db.pool())
            .await?
            .iter()
            .map(|row| {
                let status: String = row.get("status");
                (status.parse().expect("the schema allows only known statuses"), row.get::<i64, _>("n") as u64)
            })
            .collect();
        let spec: String = row.get("spec");
        Ok(sweep_view(&row, counts, serde_json::from_str(&spec).ok()))
    }

    /// A page of runs matching `filter`, by id.
    pub async fn runs(&self, filter: &RunFilter) -> Result<RunPage> {
        let limit = filter.limit.clamp(1, 1000);
        let rows = sqlx::query(queries::LIST_RUNS)
            .bind(filter.after.unwrap_or(0))
            .bind(filter.sweep)
            .bind(filter.status.map(RunStatus::as_str))
            .bind(filter.kind.as_deref())
            .bind(i64::from(limit) + 1)
            .fetch_all(self.db.pool())
            .await?;
        let mut runs: Vec<RunSummary> = rows.iter().map(run_summary).collect();
        let more = runs.len() > limit as usize;
        runs.truncate(limit as usize);
        let cursor = runs.last().map_or(filter.after.unwrap_or(0), |run| run.id);
        Ok(RunPage { runs, cursor, more })
    }

    /// Everything about one run.
    pub async fn run(&self, run_id: i64) -> Result<RunDetail> {
        let pool = self.db.pool();
        let row = sqlx::query(queries::RUN_DETAIL)
            .bind(run_id)
            .fetch_optional(pool)
            .await?
            .ok_or_else(|| QueueError::NotFound(format!("run {run_id}")))?;
        let depends_on = sqlx::query_scalar(queries::RUN_DEPENDENCIES).bind(run_id).fetch_all(pool).await?;
        let sweeps = sqlx::query_scalar(queries::RUN_SWEEPS).bind(run_id).fetch_all(pool).await?;
        let attempts_log = sqlx::query(queries::RUN_ATTEMPTS)
            .bind(run_id)
            .fetch_all(pool)
            .await?
            .iter()
            .map(|row| AttemptView {
                number: row.get::<i64, _>("number") as u32,
                worker_id: row.get("worker_id"),
                worker_name: row.get("worker_name"),
                code_version: row.get("code_version"),
                outcome: row.get("outcome"),
                error: row.get("error"),
                started_at: row.get("started_at"),
                ended_at: row.get("ended_at"),
            })
            .collect();
        let artifacts = sqlx::query_scalar(queries::RUN_ARTIFACT_NAMES).bind(run_id).fetch_all(pool).await?;
        let config: String = row.get("config");
        let result: Option<String> = row.get("result");
        Ok(RunDetail {
            run: run_summary(&row),
            config: serde_json::from_str(&config).unwrap_or(Value::Null),
            config_hash: row.get("config_hash"),
            depends_on,
            sweeps,
            attempts_log,
            result: result.and_then(|text| serde_json::from_str(&text).ok()),
            artifacts,
        })
    }

    /// A run's metric points with ids above `filter.after`, at most `filter.limit`,
    /// in the order they were reported (see [`series`](Self::series)).
    pub async fn metrics(&self, run_id: i64, filter: &SeriesFilter) -> Result<MetricPage> {
        let mut points = Vec::new();
        let (cursor, more) = self
            .points_after(run_id, filter, |row| {
                points.push(MetricPointView {
                    attempt: row.get::<i64, _>("attempt") as u32,
                    step: row.get::<i64, _>("step") as u64,
                    name: row.get("name"),
                    value: row.get("value"),
                });
            })
            .await?;
        Ok(MetricPage { points, cursor, more })
    }

    /// A run's metric points with ids above `filter.after`, at most `filter.limit`,
    /// grouped per metric (by name), each metric's points in the order they were
    /// reported. The id is the point's rowid, which only grows (see the migration
    /// `metrics_by_run`), so polling with the returned cursor misses nothing.
    pub async fn series(&self, run_id: i64, filter: &SeriesFilter) -> Result<SeriesPage> {
        let mut by_name: BTreeMap<String, MetricSeries> = BTreeMap::new();
        let (cursor, more) = self
            .points_after(run_id, filter, |row| {
                let (name, step, value): (&str, u64, f64) =
                    (row.get("name"), row.get::<i64, _>("step") as u64, row.get("value"));
                match by_name.get_mut(name) {
                    Some(series) => {
                        series.steps.push(step);
                        series.values.push(value);
                    }
                    None => {
                        let series = MetricSeries { name: name.to_owned(), steps: vec![step], values: vec![value] };
                        by_name.insert(name.to_owned(), series);
                    }
                }
            })
            .await?;
        Ok(SeriesPage { series: by_name.into_values().collect(), cursor, more })
    }

    /// Hands each of a run's metric points with ids above `filter.after` to `take`, in
    /// the order they were reported, at most `filter.limit` of them; returns the id of
    /// the last one taken (or `filter.after`) and whether more follow. Rows are
    /// streamed, so only what `take` keeps is held, never every row at once.
    async fn points_after(
        &self,
        run_id: i64,
        filter: &SeriesFilter,
        mut take: impl FnMut(&SqliteRow),
    ) -> Result<(i64, bool)> {
        self.run_exists(run_id).await?;
        // One row past the limit tells whether more follow.
        let mut rows = sqlx::query(crate::db::queries::RUN_SERIES)
            .bind(run_id)
            .bind(filter.after)
            .bind(filter.name.as_deref())
            .bind(i64::from(filter.limit) + 1)
            .fetch(self.db.pool());
        let (mut cursor, mut taken) = (filter.after, 0u32);
        while let Some(row) = rows.try_next().await? {
            if taken == filter.limit {
                return Ok((cursor, true));
            }
            take(&row);
            cursor = row.get("id");
            taken += 1;
        }
        Ok((cursor, false))
    }

    /// A sweep's grid paths and the numeric metrics its succeeded runs' results hold,
    /// in one query (SQLite's JSON functions; no result is parsed here).
    pub async fn sweep_fields(&self, sweep_id: i64) -> Result<SweepFields> {
        let row = sqlx::query(crate::db::queries::SWEEP_FIELDS)
            .bind(sweep_id)
            .fetch_optional(self.db.pool())
            .await?
            .ok_or_else(|| QueueError::NotFound(format!("sweep {sweep_id}")))?;
        let names = |column: &str| -> Result<Vec<String>> {
            let text: String = row.get(column);
            serde_json::from_str(&text).map_err(|err| {
                QueueError::Db(sqlx::Error::Decode(format!("{column} is not a JSON array of strings: {err}").into()))
            })
        };
        Ok(SweepFields { config_paths: names("config_paths")?, metrics: names("metrics")? })
    }

    /// A run's artifact.
    pub async fn artifact(&self, run_id: i64, name: &str) -> Result<ArtifactBytes> {
        self.run_exists(run_id).await?;
        artifact(self.db.pool(), run_id, name)
            .await?
            .ok_or_else(|| QueueError::NotFound(format!("artifact `{name}` of run {run_id}")))
    }

    /// The runs of a sweep as `spec` needs them: SQLite's JSON operators pull out
    /// just the labels and metric values, so no config or result is parsed here.
    pub async fn table_rows(&self, sweep_id: i64, spec: &TableSpec) -> Result<Vec<RunRow>> {
        if !sweep_exists(self.db.pool(), sweep_id).await? {
            return Err(QueueError::NotFound(format!("sweep {sweep_id}")));
        }
        let labels: Vec<String> = spec.label_paths().map(|path| json_path(path)).collect::<Result<_>>()?;
        let metrics: Vec<(String, String)> = spec
            .metrics
            .iter()
            .map(|metric| Ok((json_path(&format!("metrics.{metric}"))?, json_path(metric)?)))
            .collect::<Result<_>>()?;
        // One row comes back, holding every run as a JSON array
        // [status, labels..., metric values...]: crossing the driver once per run
        // costs more than SQLite's JSON work.
        let mut columns = vec!["r.status AS c0".to_owned()];
        columns.extend(spec.label_paths().enumerate().map(|(index, path)| match path == SEED_PATH {
            true => format!("json_quote(r.seed) AS c{}", index + 1),
            false => format!("r.config -> ?{} AS c{}", index + 2, index + 1),
        }));
        let first_metric = labels.len() + 2;
        columns.extend((0..metrics.len()).map(|index| {
            let (named, rooted) = (first_metric + 2 * index, first_metric + 2 * index + 1);
            format!("COALESCE(res.result -> ?{named}, res.result -> ?{rooted}) AS c{}", labels.len() + 1 + index)
        }));
        // json() restores the JSON subtype, which a subquery column may lose.
        let packed: Vec<String> = (0..columns.len())
            .map(|index| if index == 0 { "c0".to_owned() } else { format!("json(c{index})") })
            .collect();
        let sql = format!(
            "SELECT json_group_array(json_array({})) FROM (SELECT {} FROM sweep_runs sr JOIN runs r ON r.id = sr.run_id \
             LEFT JOIN results res ON res.run_id = r.id WHERE sr.sweep_id = ?1 ORDER BY r.id)",
            packed.join(", "),
            columns.join(", ")
        );
        let mut query = sqlx::query_scalar(sqlx::AssertSqlSafe(sql)).bind(sweep_id);
        for path in &labels {
            query = query.bind(path.as_str());
        }
        for (named, rooted) in &metrics {
            query = query.bind(named.as_str()).bind(rooted.as_str());
        }
        let packed: String = query.fetch_one(self.db.pool()).await?;
        let runs: Vec<Vec<Value>> = serde_json::from_str(&packed).map_err(|err| {
            QueueError::Db(sqlx::Error::Decode(format!("table rows are not JSON arrays: {err}").into()))
        })?;
        Ok(runs
            .into_iter()
            .map(|run| {
                let status = run[0].as_str().and_then(|status| status.parse().ok());
                RunRow {
                    labels: run[1..=labels.len()]
                        .iter()
                        .map(|value| (!value.is_null()).then(|| value.to_string()))
                        .collect(),
                    status: status.expect("the schema allows only known statuses"),
                    // Only numbers count as values.
                    values: run[1 + labels.len()..].iter().map(Value::as_f64).collect(),
                }
            })
            .collect())
    }

    async fn run_exists(&self, run_id: i64) -> Result<()> {
        let found: Option<String> =
            sqlx::query_scalar(queries::RUN_EXISTS).bind(run_id).fetch_optional(self.db.pool()).await?;
        found.map(|_| ()).ok_or_else(|| QueueError::NotFound(format!("run {run_id}")))
    }
}

/// Whether a sweep exists.
pub(super) async fn sweep_exists<'e, E: Executor<'e, Database = Sqlite>>(executor: E, sweep_id: i64) -> Result<bool> {
    let found: Option<i64> = sqlx::query_scalar(queries::SWEEP_EXISTS).bind(sweep_id).fetch_optional(executor).await?;
    Ok(found.is_some())
}

/// An artifact's bytes, if stored.
pub(super) async fn artifact<'e, E: Executor<'e, Database = Sqlite>>(
    executor: E,
    run_id: i64,
    name: &str,
) -> Result<Option<ArtifactBytes>> {
    let row = sqlx::query(crate::db::queries::GET_ARTIFACT).bind(run_id).bind(name).fetch_optional(executor).await?;
    Ok(row.map(|row| ArtifactBytes { data: row.get("data"), sha256: row.get("sha256") }))
}

/// A dotted config path as an SQLite JSON path with every key quoted.
fn json_path(path: &str) -> Result<String> {
    if path.contains(['"', '\\']) || path.contains(char::is_control) || path.split('.').any(str::is_empty) {
        return Err(QueueError::Invalid(crate::sweep::SpecError {
            field: Some("path".into()),
            message: format!("`{path}` is not a dotted path of plain keys"),
            malformed: true,
        }));
    }
    Ok(path.split('.').fold(String::from("$"), |mut out, key| {
        out.push_str(".\"");
        out.push_str(key);
        out.push('"');
        out
    }))
}

fn sweep_view(row: &SqliteRow, counts: StatusCounts, spec: Option<Value>) -> SweepView {
    SweepView {
        id: row.get("id"),
        name: row.get("name"),
        kind: row.get("kind"),
        created_at: row.get("created_at"),
        cancelled_at: row.get("cancelled_at"),
        total: counts.values().sum(),
        counts,
        spec,
    }
}

fn run_summary(row: &SqliteRow) -> RunSummary {
    let status: String = row.get("status");
    RunSummary {
        id: row.get("id"),
        kind: row.get("kind"),
        seed: row.get::<i64, _>("seed") as u64,
        status: status.parse().expect("the schema allows only known statuses"),
        attempts: row.get::<i64, _>("attempts") as u32,
        max_attempts: row.get::<i64, _>("max_attempts") as u32,
        priority: row.get("priority"),
        progress: row.get("progress"),
        phase: row.get("phase"),
        last_error: row.get("last_error"),
        worker_id: row.get("worker_id"),
        code_version: row.get("code_version"),
        created_at: row.get("created_at"),
        finished_at: row.get("finished_at"),
    }
}
