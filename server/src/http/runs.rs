//! REST handlers for runs: paged listing, detail, metrics (as points, or as series
//! for charts, both paged by a cursor), artifacts, retry and cancel.
//!
//! Each handler is one queue call; errors map through `ApiError`.

use axum::Json;
use axum::extract::State;
use axum::http::header::{CONTENT_TYPE, ETAG};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

use super::{ApiError, ApiPath, ApiQuery, AppState, BAD_ID, ErrorBody};
use crate::queue::{MetricPage, RunDetail, RunFilter, RunPage, RunStatus, SeriesFilter, SeriesPage};

/// The largest page of runs.
pub const MAX_LIMIT: u32 = 1000;
/// The most metric points one series reply carries (and its default).
pub const MAX_SERIES_POINTS: u32 = 500_000;
/// The metric points a page of `/v1/runs/{id}/metrics` carries unless asked for fewer
/// or more (about 60 bytes of JSON each).
pub const DEFAULT_METRIC_POINTS: u32 = 10_000;
/// The most metric points one page of `/v1/runs/{id}/metrics` carries.
pub const MAX_METRIC_POINTS: u32 = 100_000;

/// Filters and paging of the run listing.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct RunListQuery {
    /// Only runs of this sweep.
    sweep: Option<i64>,
    /// Only runs with this status.
    #[param(value_type = Option<RunStatus>)]
    status: Option<RunStatus>,
    /// Only runs of this kind.
    kind: Option<String>,
    /// Runs with ids above this (the previous page's `cursor`; default 0, from the first).
    after: Option<i64>,
    /// Page size, 1-1000 (default 100).
    #[param(minimum = 1, maximum = 1000)]
    limit: Option<u32>,
}

/// Lists runs by id, a page at a time.
#[utoipa::path(get, path = "/v1/runs", operation_id = "list_runs", params(RunListQuery),
    responses((status = 200, body = RunPage), (status = 400, body = ErrorBody)))]
pub async fn list(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<RunListQuery>,
) -> Result<Json<RunPage>, ApiError> {
    let limit = query.limit.unwrap_or(100);
    if !(1..=MAX_LIMIT).contains(&limit) {
        return Err(ApiError::BadRequest {
            message: format!("limit: {limit} is outside 1..={MAX_LIMIT}"),
            field: Some("limit".into()),
        });
    }
    let filter = RunFilter { sweep: query.sweep, status: query.status, kind: query.kind, after: query.after, limit };
    Ok(Json(state.queue.runs(&filter).await?))
}

/// Shows a run: config, attempts, dependencies, result and artifact names.
#[utoipa::path(get, path = "/v1/runs/{id}", operation_id = "get_run", params(("id" = i64, Path)),
    responses((status = 200, body = RunDetail), (status = 400, body = ErrorBody, description = BAD_ID),
        (status = 404, body = ErrorBody)))]
pub async fn get(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Json<RunDetail>, ApiError> {
    Ok(Json(state.queue.run(id).await?))
}

/// Which metric points a metrics reply holds.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct MetricsQuery {
    /// Only points after this cursor (the previous reply's `cursor`; default 0, every point).
    #[param(minimum = 0)]
    after: Option<i64>,
    /// Only this metric.
    name: Option<String>,
    /// The most points returned, 1-100000 (default 10000).
    #[param(minimum = 1, maximum = 100000)]
    limit: Option<u32>,
}

/// A run's metric points, a page at a time: those reported after `after`, in report
/// order, with a cursor to pass as the next `after` while `more` is true.
#[utoipa::path(get, path = "/v1/runs/{id}/metrics", operation_id = "run_metrics", params(("id" = i64, Path), MetricsQuery),
    responses((status = 200, body = MetricPage),
        (status = 400, body = ErrorBody, description = "a bad parameter, or an id beyond i64"),
        (status = 404, body = ErrorBody)))]
pub async fn metrics(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<MetricsQuery>,
) -> Result<Json<MetricPage>, ApiError> {
    let limit = query.limit.unwrap_or(DEFAULT_METRIC_POINTS);
    let filter = points_filter(query.after, query.name, limit, MAX_METRIC_POINTS)?;
    Ok(Json(state.queue.metrics(id, &filter).await?))
}

/// Which metric points a series reply holds.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct SeriesQuery {
    /// Only points after this cursor (the previous reply's `cursor`; default 0, every point).
    #[param(minimum = 0)]
    after: Option<i64>,
    /// Only this metric.
    name: Option<String>,
    /// The most points returned, 1-500000 (default 500000).
    #[param(minimum = 1, maximum = 500000)]
    limit: Option<u32>,
}

/// A run's metric points as columns per metric, for charts that poll: the points
/// reported after `after`, in report order, with a cursor to pass as the next `after`.
#[utoipa::path(get, path = "/v1/runs/{id}/series", operation_id = "run_series", params(("id" = i64, Path), SeriesQuery),
    responses((status = 200, body = SeriesPage),
        (status = 400, body = ErrorBody, description = "a bad parameter, or an id beyond i64"),
        (status = 404, body = ErrorBody)))]
pub async fn series(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<SeriesQuery>,
) -> Result<Json<SeriesPage>, ApiError> {
    let limit = query.limit.unwrap_or(MAX_SERIES_POINTS);
    let filter = points_filter(query.after, query.name, limit, MAX_SERIES_POINTS)?;
    Ok(Json(state.queue.series(id, &filter).await?))
}

/// The points a page of metrics or series holds: after the cursor `after` (default 0,
/// never negative), of the metric `name` if given, at most `limit` (within 1..=`max`).
fn points_filter(after: Option<i64>, name: Option<String>, limit: u32, max: u32) -> Result<SeriesFilter, ApiError> {
    let after = after.unwrap_or(0);
    if after < 0 {
        return Err(ApiError::BadRequest {
            message: format!("after: {after} is negative; give a cursor a reply returned, or 0"),
            field: Some("after".into()),
        });
    }
    if !(1..=max).contains(&limit) {
        return Err(ApiError::BadRequest {
            message: format!("limit: {limit} is outside 1..={max}"),
            field: Some("limit".into()),
        });
    }
    Ok(SeriesFilter { after, name, limit })
}

/// A run's status after a call.
#[derive(Debug, Serialize, Deserialize, utoipa::ToSchema)]
pub struct StatusReply {
    /// The run.
    pub id: i64,
    /// Its status now.
    pub status: RunStatus,
}

/// Queues a failed, dead or cancelled run again.
#[utoipa::path(post, path = "/v1/runs/{id}/retry", operation_id = "retry_run", params(("id" = i64, Path)),
    responses((status = 200, body = StatusReply), (status = 400, body = ErrorBody, description = BAD_ID),
        (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn retry(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Json<StatusReply>, ApiError> {
    state.queue.retry_run(id).await?;
    Ok(Json(StatusReply { id, status: RunStatus::Queued }))
}

/// Cancels a run: queued runs stop now, leased ones at their next heartbeat.
#[utoipa::path(post, path = "/v1/runs/{id}/cancel", operation_id = "cancel_run", params(("id" = i64, Path)),
    responses((status = 200, body = StatusReply), (status = 400, body = ErrorBody, description = BAD_ID),
        (status = 404, body = ErrorBody)))]
pub async fn cancel(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Json<StatusReply>, ApiError> {
    let status = state.queue.cancel_run(id).await?;
    Ok(Json(StatusReply { id, status }))
}

/// An artifact's bytes, as the worker stored them.
#[derive(utoipa::ToSchema)]
#[schema(value_type = String, format = Binary)]
pub struct ArtifactBody(pub Vec<u8>);

impl IntoResponse for ArtifactBody {
    fn into_response(self) -> Response {
        ([(CONTENT_TYPE, "application/octet-stream")], self.0).into_response()
    }
}

/// Downloads an artifact of a run.
#[utoipa::path(get, path = "/v1/runs/{id}/artifacts/{name}", operation_id = "get_artifact",
    params(("id" = i64, Path), ("name" = String, Path)),
    responses((status = 200, content_type = "application/octet-stream", body = ArtifactBody,
            headers(("ETag" = String, description = "the SHA-256 of the bytes, quoted"))),
        (status = 400, body = ErrorBody, description = BAD_ID), (status = 404, body = ErrorBody)))]
pub async fn artifact(
    State(state): State<AppState>,
    ApiPath((id, name)): ApiPath<(i64, String)>,
) -> Result<impl IntoResponse, ApiError> {
    let artifact = state.queue.artifact(id, &name).await?;
    Ok(([(ETAG, format!("\"{}\"", artifact.sha256))], ArtifactBody(artifact.data)))
}
