//! REST handlers for sweeps: submit, list, show, cancel, result tables and the
//! fields a table can be built from.
//!
//! A submission is validated whole before anything is stored (see `crate::sweep`).

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::extract::rejection::BytesRejection;
use axum::http::header::CONTENT_TYPE;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

use super::{ApiError, ApiPath, ApiQuery, AppState, BAD_ID, ErrorBody};
use crate::queue::{Submitted, SweepFields, SweepView};
use crate::sweep::{Format, SweepSpec};
use crate::table::{self, Table, TableFormat, TableSpec};

/// The reply to a submission: the sweep, or one per YAML document when the body
/// held several.
#[derive(Debug, Serialize, utoipa::ToSchema)]
#[serde(untagged)]
pub enum SubmitReply {
    /// A body holding one sweep.
    One(Submitted),
    /// A YAML body holding several sweeps (`---` between them), in order.
    Several(Vec<Submitted>),
}

/// Submits a sweep (YAML, or JSON with `Content-Type: application/json`). A YAML body
/// may hold several sweeps as documents separated by `---`: all are stored, in one
/// transaction, or none. By default a sweep expands to at most 10,000 runs and a body's sweeps to
/// at most 1,000 together (the coordinator's `--max-runs-per-sweep` and
/// `--max-runs-per-request`), or the body is refused with a 422 naming `grid`.
#[utoipa::path(post, path = "/v1/sweeps", operation_id = "submit_sweeps",
    request_body(description = "one sweep (JSON or YAML), or several as YAML documents separated by `---`", content(
        (SweepSpec = "application/json"),
        (SweepSpec = "application/yaml"),
    )),
    responses((status = 201, body = SubmitReply), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 413, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn submit(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<(StatusCode, Json<SubmitReply>), ApiError> {
    let body = body?;
    let format = match headers.get(CONTENT_TYPE).and_then(|value| value.to_str().ok()) {
        Some(content_type) if content_type.contains("json") => Format::Json,
        _ => Format::Yaml,
    };
    let specs = SweepSpec::parse_all(&body, format)?;
    let mut submitted = state.queue.submit_all(&specs).await?;
    for (spec, submitted) in specs.iter().zip(&submitted) {
        tracing::info!(
            sweep = submitted.sweep_id,
            new = submitted.new,
            reused = submitted.reused,
            "sweep {}",
            spec.name
        );
    }
    let reply = match submitted.len() {
        1 => SubmitReply::One(submitted.remove(0)),
        _ => SubmitReply::Several(submitted),
    };
    Ok((StatusCode::CREATED, Json(reply)))
}

/// Lists every sweep, newest first, with run counts per status.
#[utoipa::path(get, path = "/v1/sweeps", operation_id = "list_sweeps", responses((status = 200, body = Vec<SweepView>)))]
pub async fn list(State(state): State<AppState>) -> Result<Json<Vec<SweepView>>, ApiError> {
    Ok(Json(state.queue.sweeps().await?))
}

/// Shows one sweep: its spec and run counts per status.
#[utoipa::path(get, path = "/v1/sweeps/{id}", operation_id = "get_sweep", params(("id" = i64, Path)),
    responses((status = 200, body = SweepView), (status = 400, body = ErrorBody, description = BAD_ID),
        (status = 404, body = ErrorBody)))]
pub async fn get(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Json<SweepView>, ApiError> {
    Ok(Json(state.queue.sweep(id).await?))
}

/// What a cancel did.
#[derive(Debug, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Cancelled {
    /// Runs stopped now or told to stop.
    pub stopped: usize,
}

/// Cancels a sweep's runs (those no other live sweep shares).
#[utoipa::path(post, path = "/v1/sweeps/{id}/cancel", operation_id = "cancel_sweep", params(("id" = i64, Path)),
    responses((status = 200, body = Cancelled), (status = 400, body = ErrorBody, description = BAD_ID),
        (status = 404, body = ErrorBody)))]
pub async fn cancel(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Json<Cancelled>, ApiError> {
    Ok(Json(Cancelled { stopped: state.queue.cancel_sweep(id).await? }))
}

/// The table's query parameters.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct TableQuery {
    /// Comma-separated config paths labelling the rows; `seed` labels them by the runs' seeds.
    #[serde(default)]
    rows: Option<String>,
    /// A config path (or `seed`) whose values become column groups.
    #[serde(default)]
    cols: Option<String>,
    /// Comma-separated metric names.
    #[param(min_length = 1, pattern = r"[^,\s]")]
    metric: String,
    /// md (default), csv, tex or json.
    #[serde(default)]
    #[param(value_type = Option<TableFormat>)]
    format: Option<TableFormat>,
    /// Decimals shown, 0-12 (default 3).
    #[serde(default)]
    #[param(minimum = 0, maximum = 12)]
    digits: Option<usize>,
}

/// A sweep's results: mean ± std over seeds per cell, with n and failures.
#[utoipa::path(get, path = "/v1/sweeps/{id}/table", operation_id = "sweep_table", params(("id" = i64, Path), TableQuery),
    responses((status = 200, description = "the table in the requested format", content(
            (String = "text/markdown"), (String = "text/csv"), (String = "application/x-tex"),
            (Table = "application/json"))),
        (status = 400, body = ErrorBody, description = "a bad parameter, or an id beyond i64"),
        (status = 404, body = ErrorBody)))]
pub async fn table(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<TableQuery>,
) -> Result<Response, ApiError> {
    let split = |text: &str| text.split(',').map(str::trim).filter(|s| !s.is_empty()).map(str::to_owned).collect();
    let spec = TableSpec {
        rows: query.rows.as_deref().map(split).unwrap_or_default(),
        cols: query.cols.filter(|cols| !cols.is_empty()),
        metrics: split(&query.metric),
    };
    let digits = query.digits.unwrap_or(3);
    if 12 < digits {
        return Err(ApiError::BadRequest { message: "digits must be at most 12".into(), field: Some("digits".into()) });
    }
    spec.check()?;
    let runs = state.queue.table_rows(id, &spec).await?;
    let table = table::compute(&spec, &runs)?;
    let format = query.format.unwrap_or(TableFormat::Md);
    let content_type = match format {
        TableFormat::Md => "text/markdown; charset=utf-8",
        TableFormat::Csv => "text/csv; charset=utf-8",
        TableFormat::Tex => "application/x-tex; charset=utf-8",
        TableFormat::Json => "application/json",
    };
    Ok(([(CONTENT_TYPE, content_type)], table.render(format, digits)).into_response())
}

/// What a result table of a sweep can be built from: its grid's config paths (for
/// `rows` and `cols`) and the numeric metrics of its succeeded runs (for `metric`).
#[utoipa::path(get, path = "/v1/sweeps/{id}/fields", operation_id = "sweep_fields", params(("id" = i64, Path)),
    responses((status = 200, body = SweepFields), (status = 400, body = ErrorBody, description = BAD_ID),
        (status = 404, body = ErrorBody)))]
pub async fn fields(State(state): State<AppState>, ApiPath(id): ApiPath<i64>) -> Result<Json<SweepFields>, ApiError> {
    Ok(Json(state.queue.sweep_fields(id).await?))
}

/// A job kind users may submit.
#[derive(Debug, Serialize, Deserialize, utoipa::ToSchema)]
pub struct KindView {
    /// Its name.
    pub name: String,
    /// What it does.
    pub description: String,
}

/// Lists the job kinds sweeps may use.
#[utoipa::path(get, path = "/v1/kinds", operation_id = "list_kinds", responses((status = 200, body = Vec<KindView>)))]
pub async fn kinds(State(state): State<AppState>) -> Json<Vec<KindView>> {
    Json(
        state
            .queue
            .registry()
            .kinds()
            .map(|kind| KindView { name: kind.name().to_owned(), description: kind.description().to_owned() })
            .collect(),
    )
}
