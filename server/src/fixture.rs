//! Synthetic finished sweeps for the benchmarks (`relnav bench table`, the dashboard's
//! browser timings): a `test.sleep` sweep's runs marked succeeded with results and metric points.
//!
//! Written straight in SQL, so a million points take seconds; never used by the server.

use sqlx::SqlitePool;

/// The worker id the fixture's attempts carry.
const WORKER: &str = "fixture";

/// Marks every run of `sweep_id` succeeded by one attempt, with the result
/// `{value: config.value + 0.1 * seed, steps: config.steps}` (a `test.sleep` grid over
/// `value` and `steps` then has a spread over seeds).
pub async fn succeed_sweep(pool: &SqlitePool, sweep_id: i64) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT OR IGNORE INTO workers (id, host, cores, code_version, kinds, registered_at, last_seen_at) \
         VALUES (?1, ?1, 2, ?1, '[]', 0, 0)",
    )
    .bind(WORKER)
    .execute(pool)
    .await?;
    sqlx::query(
        "INSERT INTO attempts (run_id, number, worker_id, lease_token, code_version, started_at, ended_at, outcome) \
         SELECT run_id, 1, ?2, ?2 || '-' || run_id, ?2, 0, 1, 'succeeded' FROM sweep_runs WHERE sweep_id = ?1",
    )
    .bind(sweep_id)
    .bind(WORKER)
    .execute(pool)
    .await?;
    sqlx::query(
        "UPDATE runs SET status = 'succeeded', attempts = 1, progress = 1.0, finished_at = 1 \
         WHERE id IN (SELECT run_id FROM sweep_runs WHERE sweep_id = ?1)",
    )
    .bind(sweep_id)
    .execute(pool)
    .await?;
    sqlx::query(
        "INSERT INTO results (run_id, attempt_id, result, created_at) \
         SELECT r.id, a.id, json_object('metrics', json_object('value', json_extract(r.config, '$.value') + r.seed * 0.1, \
         'steps', json_extract(r.config, '$.steps'))), 1 \
         FROM sweep_runs s JOIN runs r ON r.id = s.run_id JOIN attempts a ON a.run_id = r.id WHERE s.sweep_id = ?1",
    )
    .bind(sweep_id)
    .execute(pool)
    .await?;
    Ok(())
}

/// Stores `steps` points (steps 0..steps) of each metric in `names` for every run of
/// `sweep_id`; values are a deterministic saw-tooth in [0, 1).
pub async fn metric_points(pool: &SqlitePool, sweep_id: i64, names: &[&str], steps: u64) -> sqlx::Result<()> {
    for name in names {
        sqlx::query(
            "WITH RECURSIVE seq(x) AS (SELECT 0 UNION ALL SELECT x + 1 FROM seq WHERE x + 1 < ?3) \
             INSERT INTO metrics (run_id, attempt, step, name, value) \
             SELECT s.run_id, 1, seq.x, ?2, ((s.run_id * 31 + seq.x) % 977) / 977.0 \
             FROM sweep_runs s, seq WHERE s.sweep_id = ?1 ORDER BY s.run_id, seq.x",
        )
        .bind(sweep_id)
        .bind(name)
        .bind(steps as i64)
        .execute(pool)
        .await?;
    }
    Ok(())
}
