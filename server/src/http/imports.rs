//! REST handler for importing a result bundle (`relnav import` sends it): the manifest and
//! its files in one JSON body, checked whole before anything is stored.
//!
//! One import runs at a time; a second is answered 409 before its body is read.

use std::collections::BTreeMap;

use axum::Json;
use axum::extract::{Request, State};
use base64::Engine as _;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::{ApiError, AppState, ErrorBody};
use crate::bundle::Manifest;
use crate::bundle::check::{self, CheckedBundle};
use crate::queue::{ImportReport, Queue};

/// A bundle as one request.
#[derive(Debug, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ImportBody {
    /// The bundle's `manifest.json`.
    #[schema(value_type = Object)]
    pub manifest: Value,
    /// Every file the manifest names, by its path in the bundle, as standard padded base64.
    pub files: BTreeMap<String, String>,
}

/// Imports a result bundle (`relnav export`'s folder). The whole bundle is checked first
/// (format version, every file's size and sha256, every kind and config valid for this
/// build, dependencies inside the bundle) and refused with a 422 naming the fault, storing
/// nothing. A run is matched by (kind, canonical config, seed) as submission deduplicates:
/// a run found here that already finished is kept, a queued one takes an imported result
/// (or an unfinished run's last checkpoint), and importing again changes nothing. A bundle
/// holds at most 1,000 runs, 128 MiB of files, a 32 MiB manifest and 2,000,000 metric
/// points a run (the coordinator's defaults); the body is refused (413) past the files'
/// base64 size plus the manifest's.
#[utoipa::path(post, path = "/v1/imports", operation_id = "import_bundle",
    request_body(content = ImportBody, content_type = "application/json"),
    responses((status = 200, body = ImportReport), (status = 400, body = ErrorBody), (status = 409, body = ErrorBody),
        (status = 413, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn import(State(state): State<AppState>, request: Request) -> Result<Json<ImportReport>, ApiError> {
    let _one_at_a_time = state
        .imports
        .try_acquire()
        .map_err(|_| ApiError::Conflict("another import is in progress; send this one when it ends".into()))?;
    let limit = state.queue.settings().bundle.max_request_bytes();
    let body = axum::body::to_bytes(request.into_body(), limit)
        .await
        .map_err(|_| ApiError::TooLarge(format!("the body was cut off or is over {limit} bytes")))?;
    let body: ImportBody = serde_json::from_slice(&body)
        .map_err(|err| ApiError::BadRequest { message: format!("the body: {err}"), field: None })?;
    let queue = state.queue.clone();
    let bundle = tokio::task::spawn_blocking(move || checked(&queue, body))
        .await
        .map_err(|err| ApiError::Internal(err.into()))??;
    let report = state.queue.import(&bundle).await?;
    let added = report.count(crate::queue::ImportOutcome::Added);
    tracing::info!(runs = report.runs.len(), added, sweeps = report.sweeps.len(), "imported a bundle");
    Ok(Json(report))
}

/// Decodes and checks the bundle (CPU work: base64, gunzip, sha256, config checks).
fn checked(queue: &Queue, body: ImportBody) -> Result<CheckedBundle, ApiError> {
    let invalid = |field: &str, message: String| ApiError::Invalid { message, field: Some(field.to_owned()) };
    let manifest: Manifest =
        serde_json::from_value(body.manifest).map_err(|err| invalid("manifest", err.to_string()))?;
    let engine = base64::engine::general_purpose::STANDARD;
    let mut files = BTreeMap::new();
    for (path, text) in body.files {
        let bytes = engine.decode(&text).map_err(|err| invalid("files", format!("{path:?} is not base64: {err}")))?;
        files.insert(path, bytes);
    }
    let limits = &queue.settings().bundle;
    let bytes: u64 = files.values().map(|bytes| bytes.len() as u64).sum();
    if limits.max_file_bytes < bytes {
        return Err(invalid(
            "files",
            format!("{bytes} bytes of files; a bundle holds at most {}", limits.max_file_bytes),
        ));
    }
    check::check(manifest, files, queue.registry(), limits).map_err(|err| invalid("manifest", err.to_string()))
}
