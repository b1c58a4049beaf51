//! The `relnav.v1.Predictor` gRPC service (issue 4, point 7): lists the servable
//! models and samples futures for a scene on a bounded blocking pool.
//!
//! A model name is looked up as a built-in model, then as an alias (the
//! `model_aliases` table, read on every call so a moved alias takes effect at
//! once), then as a `predict.train` run id. Bad requests (empty, ragged, non-finite, too many agents, K or horizon out of
//! range) are INVALID_ARGUMENT; unknown models are NOT_FOUND.

use std::collections::BTreeMap;
use std::sync::Arc;

use relnav_proto::v1::predictor_server::Predictor;
use relnav_proto::v1::{
    GetModelRequest, ListModelsReply, ListModelsRequest, ModelInfo, PredictReply, PredictRequest, RelationalStep,
};
use relnav_worker::predict::checkpoint;
use relnav_worker::predict::inference::{ConstantVelocityModel, ModelLimits, PredictionRequest, TrajectoryModel};
use relnav_worker::predict::serving::{limits_of, load_trained};
use tokio::sync::{Mutex, Semaphore};

use tonic::{Request, Response, Status};

use crate::queue::{ArtifactBytes, Queue, RunDetail, RunStatus, SERVED_KIND};

/// The artifact of a `predict.train` run that is served.
pub use relnav_worker::predict::train::BEST_CHECKPOINT as CHECKPOINT;
/// The built-in models' names (no alias may take one).
pub const BUILTIN_MODELS: &[&str] = &[CONSTANT_VELOCITY];
/// The built-in constant-velocity model.
const CONSTANT_VELOCITY: &str = "constant-velocity";
/// Trained runs listed by ListModels at most.
const MAX_LISTED: usize = 100;

/// A model with its listing.
#[derive(Clone)]
struct Served {
    info: ModelInfo,
    model: Arc<dyn TrajectoryModel>,
}

/// The service: the built-in models, trained runs loaded on first use, and a
/// bound on concurrent inference.
pub struct PredictorService {
    models: BTreeMap<String, Served>,
    trained: Mutex<BTreeMap<i64, Served>>,
    /// Listings of trained runs read from their checkpoints' headers (ListModels).
    listed: Mutex<BTreeMap<i64, ModelInfo>>,
    queue: Queue,
    permits: Arc<Semaphore>,
}

impl PredictorService {
    /// A service with the built-in models, running at most `concurrency`
    /// predictions at once on tokio's blocking pool.
    pub fn new(queue: Queue, concurrency: usize) -> Self {
        let mut models = BTreeMap::new();
        let constant_velocity = ConstantVelocityModel::default();
        let limits = constant_velocity.limits();
        models.insert(
            CONSTANT_VELOCITY.to_owned(),
            Served {
                info: ModelInfo {
                    name: CONSTANT_VELOCITY.into(),
                    run_id: 0,
                    description: "constant velocity: extends each agent's last displacement (built in)".into(),
                    history_len: limits.history_len as u32,
                    max_agents: limits.max_agents as u32,
                    max_horizon: limits.max_horizon as u32,
                    config_json: String::new(),
                    metrics: Default::default(),
                },
                model: Arc::new(constant_velocity),
            },
        );
        Self {
            models,
            trained: Mutex::default(),
            listed: Mutex::default(),
            queue,
            permits: Arc::new(Semaphore::new(concurrency.max(1))),
        }
    }

    /// A built-in model, an aliased run, or a succeeded `predict.train` run by id;
    /// the reply's `name` is the name asked for.
    async fn find(&self, name: &str) -> Result<Served, Status> {
        if let Some(served) = self.models.get(name) {
            return Ok(served.clone());
        }
        let alias = self.queue.alias(name).await.map_err(|err| Status::internal(err.to_string()))?;
        let run_id = match alias {
            Some(alias) => alias.run_id,
            None => name.parse().map_err(|_| {
                let known: Vec<&str> = self.models.keys().map(String::as_str).collect();
                Status::not_found(format!(
                    "model `{name}` not found: give an alias, a {SERVED_KIND} run id or one of {}",
                    known.join(", ")
                ))
            })?,
        };
        let mut served = self.trained_run(run_id).await?;
        served.info.name = name.to_owned();
        Ok(served)
    }

    /// A succeeded `predict.train` run, its checkpoint loaded on first use and cached.
    async fn trained_run(&self, run_id: i64) -> Result<Served, Status> {
        if let Some(served) = self.trained.lock().await.get(&run_id) {
            return Ok(served.clone());
        }
        let (run, artifact) = self.servable_run(run_id).await?;
        let model = tokio::task::spawn_blocking(move || load_trained(&artifact.data))
            .await
            .map_err(|err| Status::internal(format!("loading panicked: {err}")))?
            .map_err(|err| Status::internal(format!("run {run_id}: {err}")))?;
        let served = Served { info: run_info(&run, model.limits()), model: Arc::new(model) };
        self.trained.lock().await.insert(run_id, served.clone());
        Ok(served)
    }

    /// A trained run's listing: from the loaded model when it is loaded, else from its
    /// checkpoint's header alone (no model is decoded or kept for ListModels), cached.
    async fn listing(&self, run_id: i64) -> Result<ModelInfo, Status> {
        if let Some(served) = self.trained.lock().await.get(&run_id) {
            return Ok(served.info.clone());
        }
        if let Some(info) = self.listed.lock().await.get(&run_id) {
            return Ok(info.clone());
        }
        let (run, artifact) = self.servable_run(run_id).await?;
        let header =
            checkpoint::header(&artifact.data).map_err(|err| Status::internal(format!("run {run_id}: {err}")))?;
        let info = run_info(&run, limits_of(&header.model));
        self.listed.lock().await.insert(run_id, info.clone());
        Ok(info)
    }

    /// A succeeded `predict.train` run and its checkpoint artifact.
    async fn servable_run(&self, run_id: i64) -> Result<(RunDetail, ArtifactBytes), Status> {
        let not_found = || Status::not_found(format!("model `{run_id}` not found: no run {run_id}"));
        let run = self.queue.run(run_id).await.map_err(|_| not_found())?;
        if run.run.kind != SERVED_KIND || run.run.status != RunStatus::Succeeded {
            return Err(Status::not_found(format!("run {run_id} is not a succeeded {SERVED_KIND} run")));
        }
        let artifact = self
            .queue
            .artifact(run_id, CHECKPOINT)
            .await
            .map_err(|_| Status::not_found(format!("run {run_id} has no {CHECKPOINT}")))?;
        Ok((run, artifact))
    }
}

/// A trained run's listing with its limits.
fn run_info(run: &RunDetail, limits: ModelLimits) -> ModelInfo {
    let run_id = run.run.id;
    let metrics = run
        .result
        .as_ref()
        .and_then(|result| result["metrics"].as_object())
        .map(|metrics| metrics.iter().filter_map(|(name, value)| Some((name.clone(), value.as_f64()?))).collect());
    let preset = run.config["model"]["preset"].as_str().unwrap_or("?").to_owned();
    ModelInfo {
        name: run_id.to_string(),
        run_id,
        description: format!("predict.train run {run_id}, preset {preset}"),
        history_len: limits.history_len as u32,
        max_agents: limits.max_agents as u32,
        max_horizon: limits.max_horizon as u32,
        config_json: run.config.to_string(),
        metrics: metrics.unwrap_or_default(),
    }
}

#[tonic::async_trait]
impl Predictor for PredictorService {
    async fn list_models(&self, _: Request<ListModelsRequest>) -> Result<Response<ListModelsReply>, Status> {
        let mut models: Vec<ModelInfo> = self.models.values().map(|served| served.info.clone()).collect();
        let filter = crate::queue::RunFilter {
            status: Some(RunStatus::Succeeded),
            kind: Some(SERVED_KIND.into()),
            limit: MAX_LISTED as u32,
            ..Default::default()
        };
        let page = self.queue.runs(&filter).await.map_err(|err| Status::internal(err.to_string()))?;
        let aliases = self.queue.aliases().await.map_err(|err| Status::internal(err.to_string()))?;
        let runs = aliases.iter().map(|alias| (alias.name.clone(), alias.run_id));
        for (name, run_id) in runs.chain(page.runs.iter().map(|run| (run.id.to_string(), run.id))) {
            match self.listing(run_id).await {
                Ok(info) => models.push(ModelInfo { name, ..info }),
                Err(status) => tracing::warn!(run = run_id, "not servable: {}", status.message()),
            }
        }
        Ok(Response::new(ListModelsReply { models }))
    }

    async fn get_model(&self, request: Request<GetModelRequest>) -> Result<Response<ModelInfo>, Status> {
        Ok(Response::new(self.find(&request.into_inner().model).await?.info))
    }

    async fn predict(&self, request: Request<PredictRequest>) -> Result<Response<PredictReply>, Status> {
        let request = request.into_inner();
        let served = self.find(&request.model).await?;
        let mut histories = Vec::with_capacity(request.agents.len());
        for (agent, history) in request.agents.iter().enumerate() {
            if history.xy.len() % 2 == 1 {
                return Err(Status::invalid_argument(format!("histories[{agent}]: an odd number of coordinates")));
            }
            histories.push(history.xy.chunks_exact(2).map(|xy| [xy[0], xy[1]]).collect::<Vec<_>>());
        }
        let agent_types = (!request.agent_types.is_empty()).then_some(request.agent_types);
        let checked = PredictionRequest::new(
            &histories,
            agent_types,
            request.num_samples,
            request.horizon,
            request.seed,
            &served.model.limits(),
        )
        .map_err(|err| Status::invalid_argument(err.to_string()))?;
        let permit = self.permits.clone().acquire_owned().await.map_err(|_| Status::unavailable("shutting down"))?;
        let model = served.model.clone();
        let prediction = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            model.predict(&checked)
        })
        .await
        .map_err(|err| Status::internal(format!("prediction panicked: {err}")))?
        .map_err(|err| Status::internal(err.to_string()))?;
        Ok(Response::new(PredictReply {
            model: request.model,
            num_samples: request.num_samples,
            num_agents: histories.len() as u32,
            horizon: request.horizon,
            samples: prediction.samples,
            relations: prediction
                .relations
                .into_iter()
                .map(|step| RelationalStep {
                    step: step.step as u32,
                    num_edge_types: step.n_edge_types as u32,
                    edge_type_probs: step.edge_type_probs,
                    num_hyperedges: step.n_hyperedges as u32,
                    incidence: step.incidence,
                    num_hyperedge_types: step.n_hyperedge_types as u32,
                    hyperedge_type_probs: step.hyperedge_type_probs,
                })
                .collect(),
            membership_probs: prediction.membership_probs,
        }))
    }
}
