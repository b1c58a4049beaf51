//! REST handler for the registered workers: where each runs (its host, or
//! `slurm-JOB_TASK@host`), when it was last seen, and the runs it holds now.

use axum::Json;
use axum::extract::State;
use serde::Deserialize;

use super::{ApiError, ApiQuery, AppState, ErrorBody};
use crate::queue::WorkerView;

/// Filters of the worker listing.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct WorkerListQuery {
    /// Only the workers of this Slurm job (the id `sbatch` printed).
    slurm_job: Option<String>,
}

/// Lists the registered workers, newest first.
#[utoipa::path(get, path = "/v1/workers", operation_id = "list_workers", params(WorkerListQuery),
    responses((status = 200, body = Vec<WorkerView>), (status = 400, body = ErrorBody)))]
pub async fn list(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<WorkerListQuery>,
) -> Result<Json<Vec<WorkerView>>, ApiError> {
    Ok(Json(state.queue.workers(query.slurm_job.as_deref()).await?))
}
