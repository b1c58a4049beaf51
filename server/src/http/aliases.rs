//! REST handlers for model aliases: name a trained predictor so the
//! prediction endpoint serves it as `PredictRequest.model = "<alias>"`.
//!
//! Each handler is one queue call; errors map through `ApiError`.

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::extract::rejection::BytesRejection;
use axum::http::StatusCode;
use serde::Deserialize;

use super::{ApiError, ApiPath, AppState, ErrorBody};
use crate::predictor::BUILTIN_MODELS;
use crate::queue::{AliasView, check_alias};

/// The body of `PUT /v1/aliases/{name}`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SetAlias {
    /// The succeeded `predict.train` run the alias names.
    pub run_id: i64,
}

/// Lists every alias, by name.
#[utoipa::path(get, path = "/v1/aliases", operation_id = "list_aliases", responses((status = 200, body = Vec<AliasView>)))]
pub async fn list(State(state): State<AppState>) -> Result<Json<Vec<AliasView>>, ApiError> {
    Ok(Json(state.queue.aliases().await?))
}

/// Shows one alias.
#[utoipa::path(get, path = "/v1/aliases/{name}", operation_id = "get_alias", params(("name" = String, Path, pattern = r"^[A-Za-z][A-Za-z0-9._-]*$", min_length = 1, max_length = 64)),
    responses((status = 200, body = AliasView), (status = 404, body = ErrorBody)))]
pub async fn get(State(state): State<AppState>, ApiPath(name): ApiPath<String>) -> Result<Json<AliasView>, ApiError> {
    let alias = state.queue.alias(&name).await?;
    alias.map(Json).ok_or_else(|| ApiError::NotFound(format!("alias `{name}` not found")))
}

/// Points an alias at a succeeded `predict.train` run (creating it, or moving it).
#[utoipa::path(put, path = "/v1/aliases/{name}", operation_id = "set_alias", params(("name" = String, Path, pattern = r"^[A-Za-z][A-Za-z0-9._-]*$", min_length = 1, max_length = 64)),
    request_body(content = SetAlias, content_type = "application/json"),
    responses((status = 200, body = AliasView), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, body = ErrorBody), (status = 413, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn set(
    State(state): State<AppState>,
    ApiPath(name): ApiPath<String>,
    body: Result<Bytes, BytesRejection>,
) -> Result<Json<AliasView>, ApiError> {
    let body = body?;
    let request: SetAlias = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_slice(&body))
        .map_err(|err| {
            let path = err.path().to_string();
            let inner = err.into_inner();
            match inner.is_data() && path != "." {
                true => ApiError::BadRequest { message: format!("body: {inner}"), field: Some(path) },
                false => ApiError::BadRequest { message: format!("body: malformed JSON: {inner}"), field: None },
            }
        })?;
    check_alias(&name, BUILTIN_MODELS)?;
    // An alias is for serving: a checkpoint that does not load is refused before it is named.
    state.predictor.check_servable(request.run_id).await.map_err(ApiError::Conflict)?;
    let alias = state.queue.set_alias(&name, request.run_id).await?;
    tracing::info!(alias = %alias.name, run = alias.run_id, "alias set");
    Ok(Json(alias))
}

/// Removes an alias (the run and its checkpoint stay).
#[utoipa::path(delete, path = "/v1/aliases/{name}", operation_id = "remove_alias", params(("name" = String, Path, pattern = r"^[A-Za-z][A-Za-z0-9._-]*$", min_length = 1, max_length = 64)),
    responses((status = 204), (status = 404, body = ErrorBody)))]
pub async fn remove(State(state): State<AppState>, ApiPath(name): ApiPath<String>) -> Result<StatusCode, ApiError> {
    state.queue.remove_alias(&name).await?;
    Ok(StatusCode::NO_CONTENT)
}
