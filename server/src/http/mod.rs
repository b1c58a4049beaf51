//! The REST API: sweeps, runs, metrics, artifacts, result tables, model aliases, models and workers under
//! `/v1`, the OpenAPI document at `/v1/openapi.json`, `/healthz`, and the browser dashboard at `/`.
//!
//! Handlers stay thin: extract, call one queue function, map the error through
//! [`ApiError`]. `app` builds the router apart from serving, so tests need no socket.

mod aliases;
mod dashboard;
mod error;
mod imports;
mod models;
mod openapi;
mod runs;
mod sweeps;
mod workers;

pub use error::{ApiError, ErrorBody};
pub use imports::ImportBody;
pub use models::ModelView;

use std::sync::Arc;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::header::AUTHORIZATION;
use axum::middleware::{self, Next};
use axum::response::Response;
use axum::routing::{get, post};
use tower_http::trace::TraceLayer;

use crate::auth::Auth;
use crate::predictor::{DEFAULT_INFERENCE_THREADS, DEFAULT_MAX_MESSAGE_BYTES, PredictService};
use crate::queue::Queue;

/// What every handler can reach (cheap to clone).
#[derive(Clone)]
pub struct AppState {
    /// The queue.
    pub queue: Queue,
    /// The token check.
    pub auth: Auth,
    /// The prediction endpoint's service, for its model listing (the coordinator
    /// shares one with the gRPC server, so both list the same models and limits).
    pub predictor: Arc<PredictService>,
    /// One import at a time: each holds its bundle in memory while it is checked.
    pub imports: Arc<tokio::sync::Semaphore>,
}

impl AppState {
    /// State over `queue` with a prediction service of its own, at `relnav server`'s
    /// default inference threads and gRPC message limit.
    pub fn new(queue: Queue, auth: Auth) -> Self {
        let predictor = PredictService::new(queue.clone(), DEFAULT_INFERENCE_THREADS, DEFAULT_MAX_MESSAGE_BYTES);
        Self::with_predictor(queue, auth, Arc::new(predictor))
    }

    /// State sharing `predictor` (the one the gRPC server serves).
    pub fn with_predictor(queue: Queue, auth: Auth, predictor: Arc<PredictService>) -> Self {
        Self { queue, auth, predictor, imports: Arc::new(tokio::sync::Semaphore::new(1)) }
    }
}

/// The REST router. `max_body_bytes` bounds every request body.
pub fn app(state: AppState, max_body_bytes: usize) -> Router {
    let v1 = Router::new()
        .route("/sweeps", post(sweeps::submit).get(sweeps::list))
        .route("/sweeps/{id}", get(sweeps::get))
        .route("/sweeps/{id}/cancel", post(sweeps::cancel))
        .route("/sweeps/{id}/table", get(sweeps::table))
        .route("/sweeps/{id}/fields", get(sweeps::fields))
        .route("/imports", post(imports::import))
        .route("/runs", get(runs::list))
        .route("/runs/{id}", get(runs::get))
        .route("/runs/{id}/metrics", get(runs::metrics))
        .route("/runs/{id}/series", get(runs::series))
        .route("/runs/{id}/retry", post(runs::retry))
        .route("/runs/{id}/cancel", post(runs::cancel))
        .route("/runs/{id}/artifacts/{name}", get(runs::artifact))
        .route("/aliases", get(aliases::list))
        .route("/aliases/{name}", get(aliases::get).put(aliases::set).delete(aliases::remove))
        .route("/models", get(models::list))
        .route("/kinds", get(sweeps::kinds))
        .route("/workers", get(workers::list))
        .route("/openapi.json", get(openapi::document));
    let api = Router::new()
        .nest("/v1", v1)
        .route("/healthz", get(healthz))
        .fallback(|| async { ApiError::NotFound("no such route".into()) })
        .layer(middleware::from_fn_with_state(state.clone(), require_token));
    // The dashboard's page and scripts hold no data: served without the token.
    Router::new()
        .merge(dashboard::routes())
        .merge(api)
        .layer(DefaultBodyLimit::max(max_body_bytes))
        .layer(TraceLayer::new_for_http())
        .with_state(state)
}

/// The description of the 400 every route with an `{id}` gives.
const BAD_ID: &str = "the id is not an integer within i64";

/// Liveness: `ok` while the server answers.
#[utoipa::path(get, path = "/healthz", operation_id = "healthz",
    responses((status = 200, content_type = "text/plain", body = String, example = "ok")))]
async fn healthz() -> &'static str {
    "ok"
}

async fn require_token(State(state): State<AppState>, request: Request, next: Next) -> Result<Response, ApiError> {
    let header = request.headers().get(AUTHORIZATION).map(|value| value.as_bytes());
    state.auth.check_header(header).map_err(|err| {
        tracing::warn!(path = %request.uri().path(), "refused: {err}");
        ApiError::Unauthorized(err.to_string())
    })?;
    Ok(next.run(request).await)
}

/// `axum::extract::Query` whose rejection is an [`ApiError`] (JSON, 400).
#[derive(axum::extract::FromRequestParts)]
#[from_request(via(axum::extract::Query), rejection(ApiError))]
pub struct ApiQuery<T>(pub T);

/// `axum::extract::Path` whose rejection is an [`ApiError`] (JSON, 400).
#[derive(axum::extract::FromRequestParts)]
#[from_request(via(axum::extract::Path), rejection(ApiError))]
pub struct ApiPath<T>(pub T);
