//! REST handler for the prediction endpoint's models: the listing gRPC `ListModels`
//! gives (built-in models, aliases, succeeded `predict.train` runs), as JSON.
//!
//! The listing is [`PredictService::models`](crate::predictor::PredictService::models),
//! the one the gRPC service answers with, read from the service both servers share.

use std::collections::BTreeMap;

use axum::Json;
use axum::extract::State;
use relnav_proto::v1::ModelInfo;
use serde::Serialize;
use serde_json::Value;

use super::{ApiError, AppState};

/// A servable model: what to put in `PredictRequest.model` and what a request to it may ask.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct ModelView {
    /// The name to put in `PredictRequest.model`: a built-in name, an alias or a run id.
    pub name: String,
    /// The `predict.train` run it serves; null for a built-in model.
    pub run_id: Option<i64>,
    /// What it is: the built-in model, or the training run and its preset.
    pub description: String,
    /// History steps it reads (requests give at least this many; the last are used).
    pub history_len: u32,
    /// The most agents a request may give.
    pub max_agents: u32,
    /// The longest horizon a request may ask for.
    pub max_horizon: u32,
    /// K, at most.
    pub max_samples: u32,
    /// The most sample values (`K * agents * horizon * 2`) one reply may carry within
    /// the gRPC message limit.
    pub max_sample_values: u64,
    /// The training run's final numeric metrics, by name (empty for a built-in model).
    pub metrics: BTreeMap<String, f64>,
    /// The training run's canonical config; null for a built-in model.
    #[schema(value_type = Option<Object>)]
    pub config: Option<Value>,
}

impl From<ModelInfo> for ModelView {
    fn from(info: ModelInfo) -> Self {
        Self {
            run_id: (info.run_id != 0).then_some(info.run_id),
            config: serde_json::from_str(&info.config_json).ok(),
            metrics: info.metrics.into_iter().collect(),
            name: info.name,
            description: info.description,
            history_len: info.history_len,
            max_agents: info.max_agents,
            max_horizon: info.max_horizon,
            max_samples: info.max_samples,
            max_sample_values: info.max_sample_values,
        }
    }
}

/// Lists the models the prediction endpoint serves, as gRPC `ListModels` does: the
/// built-in ones, every alias, then succeeded `predict.train` runs by id (at most 100).
#[utoipa::path(get, path = "/v1/models", operation_id = "list_models", responses((status = 200, body = Vec<ModelView>)))]
pub async fn list(State(state): State<AppState>) -> Result<Json<Vec<ModelView>>, ApiError> {
    Ok(Json(state.predictor.models().await?.into_iter().map(ModelView::from).collect()))
}
