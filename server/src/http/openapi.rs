//! The OpenAPI 3 document of the REST API, generated from the handlers' and
//! types' annotations by utoipa and served at `/v1/openapi.json`.
//!
//! Every handler in this folder must be listed here.

use axum::Json;
use utoipa::OpenApi;

use super::{aliases, runs, sweeps};

#[derive(OpenApi)]
#[openapi(
    info(title = "relnav", description = "Sweeps, runs and result tables of the relnav experiment server"),
    paths(
        sweeps::submit,
        sweeps::list,
        sweeps::get,
        sweeps::cancel,
        sweeps::table,
        sweeps::kinds,
        runs::list,
        runs::get,
        runs::metrics,
        runs::retry,
        runs::cancel,
        runs::artifact,
        aliases::list,
        aliases::get,
        aliases::set,
        aliases::remove,
    )
)]
struct ApiDoc;

/// The document.
pub async fn document() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}
