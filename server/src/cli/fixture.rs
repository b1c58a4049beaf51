//! Synthetic finished sweeps for the benchmarks (`relnav bench table`, the dashboard's
//! browser timings): a `test.sleep` sweep's runs marked succeeded with results and metric points.
//!
//! Written straight in SQL (`db/queries/fixture_*.sql`), so a million points take seconds;
//! never used by the server.

use sqlx::SqlitePool;

use relnav_server::db::queries;

/// The worker id the fixture's attempts carry.
const WORKER: &str = "fixture";

/// Marks every run of `sweep_id` succeeded by one attempt, with the result
/// `{value: config.value + 0.1 * seed, steps: config.steps}` (a `test.sleep` grid over
/// `value` and `steps` then has a spread over seeds).
pub async fn succeed_sweep(pool: &SqlitePool, sweep_id: i64) -> sqlx::Result<()> {
    sqlx::query(queries::FIXTURE_WORKER).bind(WORKER).execute(pool).await?;
    sqlx::query(queries::FIXTURE_ATTEMPTS).bind(sweep_id).bind(WORKER).execute(pool).await?;
    sqlx::query(queries::FIXTURE_SUCCEED_RUNS).bind(sweep_id).execute(pool).await?;
    sqlx::query(queries::FIXTURE_RESULTS).bind(sweep_id).execute(pool).await?;
    Ok(())
}

/// Stores `steps` points (steps 0..steps) of each metric in `names` for every run of
/// `sweep_id`; values are a deterministic saw-tooth in [0, 1).
pub async fn metric_points(pool: &SqlitePool, sweep_id: i64, names: &[&str], steps: u64) -> sqlx::Result<()> {
    for name in names {
        sqlx::query(queries::FIXTURE_METRIC_POINTS).bind(sweep_id).bind(name).bind(steps as i64).execute(pool).await?;
    }
    Ok(())
}
