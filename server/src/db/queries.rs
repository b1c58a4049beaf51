//! The queue's SQL statements, one `.sql` file each, embedded at build time.
//!
//! Each file's own comment says what the statement does and why it is safe.

/// `queries/alias_run.sql`.
pub const ALIAS_RUN: &str = include_str!("queries/alias_run.sql");
/// `queries/alias_target.sql`.
pub const ALIAS_TARGET: &str = include_str!("queries/alias_target.sql");
/// `queries/artifact_sha.sql`.
pub const ARTIFACT_SHA: &str = include_str!("queries/artifact_sha.sql");
/// `queries/attempt_outcome.sql`.
pub const ATTEMPT_OUTCOME: &str = include_str!("queries/attempt_outcome.sql");
/// `queries/cancel_queued.sql`.
pub const CANCEL_QUEUED: &str = include_str!("queries/cancel_queued.sql");
/// `queries/cancellable_sweep_runs.sql`.
pub const CANCELLABLE_SWEEP_RUNS: &str = include_str!("queries/cancellable_sweep_runs.sql");
/// `queries/claim.sql`.
pub const CLAIM: &str = include_str!("queries/claim.sql");
/// `queries/complete_run.sql`.
pub const COMPLETE_RUN: &str = include_str!("queries/complete_run.sql");
/// `queries/count_deps_among.sql`.
pub const COUNT_DEPS_AMONG: &str = include_str!("queries/count_deps_among.sql");
/// `queries/count_workers.sql`.
pub const COUNT_WORKERS: &str = include_str!("queries/count_workers.sql");
/// `queries/delete_alias.sql`.
pub const DELETE_ALIAS: &str = include_str!("queries/delete_alias.sql");
/// `queries/delete_orphan_blob.sql`.
pub const DELETE_ORPHAN_BLOB: &str = include_str!("queries/delete_orphan_blob.sql");
/// `queries/delete_stale_workers.sql`.
pub const DELETE_STALE_WORKERS: &str = include_str!("queries/delete_stale_workers.sql");
/// `queries/end_attempt.sql`.
pub const END_ATTEMPT: &str = include_str!("queries/end_attempt.sql");
/// `queries/end_lease.sql`.
pub const END_LEASE: &str = include_str!("queries/end_lease.sql");
/// `queries/expired_leases.sql`.
pub const EXPIRED_LEASES: &str = include_str!("queries/expired_leases.sql");
/// `queries/fail_orphans.sql`.
pub const FAIL_ORPHANS: &str = include_str!("queries/fail_orphans.sql");
/// `queries/find_reusable_run.sql`.
pub const FIND_REUSABLE_RUN: &str = include_str!("queries/find_reusable_run.sql");
/// `queries/fixture_attempts.sql`.
pub const FIXTURE_ATTEMPTS: &str = include_str!("queries/fixture_attempts.sql");
/// `queries/fixture_metric_points.sql`.
pub const FIXTURE_METRIC_POINTS: &str = include_str!("queries/fixture_metric_points.sql");
/// `queries/fixture_results.sql`.
pub const FIXTURE_RESULTS: &str = include_str!("queries/fixture_results.sql");
/// `queries/fixture_succeed_runs.sql`.
pub const FIXTURE_SUCCEED_RUNS: &str = include_str!("queries/fixture_succeed_runs.sql");
/// `queries/fixture_worker.sql`.
pub const FIXTURE_WORKER: &str = include_str!("queries/fixture_worker.sql");
/// `queries/get_alias.sql`.
pub const GET_ALIAS: &str = include_str!("queries/get_alias.sql");
/// `queries/get_artifact.sql`.
pub const GET_ARTIFACT: &str = include_str!("queries/get_artifact.sql");
/// `queries/heartbeat.sql`.
pub const HEARTBEAT: &str = include_str!("queries/heartbeat.sql");
/// `queries/import_attempt.sql`.
pub const IMPORT_ATTEMPT: &str = include_str!("queries/import_attempt.sql");
/// `queries/import_complete.sql`.
pub const IMPORT_COMPLETE: &str = include_str!("queries/import_complete.sql");
/// `queries/import_fill.sql`.
pub const IMPORT_FILL: &str = include_str!("queries/import_fill.sql");
/// `queries/import_match.sql`.
pub const IMPORT_MATCH: &str = include_str!("queries/import_match.sql");
/// `queries/import_run.sql`.
pub const IMPORT_RUN: &str = include_str!("queries/import_run.sql");
/// `queries/import_sweep.sql`.
pub const IMPORT_SWEEP: &str = include_str!("queries/import_sweep.sql");
/// `queries/import_sweep_match.sql`.
pub const IMPORT_SWEEP_MATCH: &str = include_str!("queries/import_sweep_match.sql");
/// `queries/insert_attempt.sql`.
pub const INSERT_ATTEMPT: &str = include_str!("queries/insert_attempt.sql");
/// `queries/insert_blob.sql`.
pub const INSERT_BLOB: &str = include_str!("queries/insert_blob.sql");
/// `queries/insert_dep.sql`.
pub const INSERT_DEP: &str = include_str!("queries/insert_dep.sql");
/// `queries/insert_metrics.sql`.
pub const INSERT_METRICS: &str = include_str!("queries/insert_metrics.sql");
/// `queries/insert_result.sql`.
pub const INSERT_RESULT: &str = include_str!("queries/insert_result.sql");
/// `queries/insert_run.sql`.
pub const INSERT_RUN: &str = include_str!("queries/insert_run.sql");
/// `queries/insert_sweep.sql`.
pub const INSERT_SWEEP: &str = include_str!("queries/insert_sweep.sql");
/// `queries/insert_sweep_run.sql`.
pub const INSERT_SWEEP_RUN: &str = include_str!("queries/insert_sweep_run.sql");
/// `queries/insert_worker.sql`.
pub const INSERT_WORKER: &str = include_str!("queries/insert_worker.sql");
/// `queries/is_dependency.sql`.
pub const IS_DEPENDENCY: &str = include_str!("queries/is_dependency.sql");
/// `queries/keep_stale_worker_names.sql`.
pub const KEEP_STALE_WORKER_NAMES: &str = include_str!("queries/keep_stale_worker_names.sql");
/// `queries/lease_holder.sql`.
pub const LEASE_HOLDER: &str = include_str!("queries/lease_holder.sql");
/// `queries/list_aliases.sql`.
pub const LIST_ALIASES: &str = include_str!("queries/list_aliases.sql");
/// `queries/list_runs.sql`.
pub const LIST_RUNS: &str = include_str!("queries/list_runs.sql");
/// `queries/list_sweeps.sql`.
pub const LIST_SWEEPS: &str = include_str!("queries/list_sweeps.sql");
/// `queries/list_workers.sql`.
pub const LIST_WORKERS: &str = include_str!("queries/list_workers.sql");
/// `queries/mark_sweep_cancelled.sql`.
pub const MARK_SWEEP_CANCELLED: &str = include_str!("queries/mark_sweep_cancelled.sql");
/// `queries/one_sweep_status_counts.sql`.
pub const ONE_SWEEP_STATUS_COUNTS: &str = include_str!("queries/one_sweep_status_counts.sql");
/// `queries/request_cancel.sql`.
pub const REQUEST_CANCEL: &str = include_str!("queries/request_cancel.sql");
/// `queries/retry_run.sql`.
pub const RETRY_RUN: &str = include_str!("queries/retry_run.sql");
/// `queries/run_artifact_names.sql`.
pub const RUN_ARTIFACT_NAMES: &str = include_str!("queries/run_artifact_names.sql");
/// `queries/run_attempts.sql`.
pub const RUN_ATTEMPTS: &str = include_str!("queries/run_attempts.sql");
/// `queries/run_dependencies.sql`.
pub const RUN_DEPENDENCIES: &str = include_str!("queries/run_dependencies.sql");
/// `queries/run_detail.sql`.
pub const RUN_DETAIL: &str = include_str!("queries/run_detail.sql");
/// `queries/run_exists.sql`.
pub const RUN_EXISTS: &str = include_str!("queries/run_exists.sql");
/// `queries/run_series.sql`.
pub const RUN_SERIES: &str = include_str!("queries/run_series.sql");
/// `queries/run_sweeps.sql`.
pub const RUN_SWEEPS: &str = include_str!("queries/run_sweeps.sql");
/// `queries/sweep_by_id.sql`.
pub const SWEEP_BY_ID: &str = include_str!("queries/sweep_by_id.sql");
/// `queries/sweep_exists.sql`.
pub const SWEEP_EXISTS: &str = include_str!("queries/sweep_exists.sql");
/// `queries/sweep_fields.sql`.
pub const SWEEP_FIELDS: &str = include_str!("queries/sweep_fields.sql");
/// `queries/sweep_run_ids.sql`.
pub const SWEEP_RUN_IDS: &str = include_str!("queries/sweep_run_ids.sql");
/// `queries/sweep_status_counts.sql`.
pub const SWEEP_STATUS_COUNTS: &str = include_str!("queries/sweep_status_counts.sql");
/// `queries/touch_worker.sql`.
pub const TOUCH_WORKER: &str = include_str!("queries/touch_worker.sql");
/// `queries/upsert_alias.sql`.
pub const UPSERT_ALIAS: &str = include_str!("queries/upsert_alias.sql");
/// `queries/upsert_artifact.sql`.
pub const UPSERT_ARTIFACT: &str = include_str!("queries/upsert_artifact.sql");
