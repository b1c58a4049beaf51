//! The `relnav.v1.Predictor` gRPC service: lists the servable
//! models and samples futures for a scene on a bounded blocking pool.
//!
//! The coordinator shares one service between gRPC and REST: `GET /v1/models` is
//! [`PredictService::models`], the listing ListModels answers with.
//!
//! A model name is looked up as a built-in model, then as an alias (the
//! `model_aliases` table, read on every call so a moved alias takes effect at
//! once), then as a `predict.train` run id. Bad requests (empty, ragged, non-finite, too many agents, K or horizon out of
//! range, a reply that would not fit the gRPC message limit, a model name over 256 bytes) are INVALID_ARGUMENT, all
//! refused before predicting; a prediction that came out non-finite (inputs near f32's range) is INVALID_ARGUMENT
//! too, never sent; unknown models are NOT_FOUND.

use std::collections::BTreeMap;
use std::sync::Arc;

use relnav_proto::v1::predictor_server::Predictor;
use relnav_proto::v1::{
    GetModelRequest, ListModelsReply, ListModelsRequest, ModelInfo, PredictReply, PredictRequest, RelationalStep,
};
use relnav_worker::predict::inference::{
    ConstantVelocityModel, MAX_SAMPLES, ModelLimits, Prediction, PredictionRequest, ReplySize, TrajectoryModel,
};
use relnav_worker::predict::model::RelationalPredictor;
use relnav_worker::predict::serving::{limits_of, load_trained, reply_size_of};
use relnav_worker::tensor::checkpoint;
use tokio::sync::{Mutex, Semaphore};

use tonic::{Request, Response, Status};

use crate::queue::{ArtifactBytes, Queue, QueueError, RunDetail, RunStatus, SERVED_KIND};

/// The artifact of a `predict.train` run that is served.
pub use relnav_worker::predict::train::BEST_CHECKPOINT as CHECKPOINT;
/// The built-in models' names (no alias may take one).
pub const BUILTIN_MODELS: &[&str] = &[CONSTANT_VELOCITY];
/// The built-in constant-velocity model.
const CONSTANT_VELOCITY: &str = "constant-velocity";
/// Predictions run at once by default (`relnav server --inference-threads`).
pub const DEFAULT_INFERENCE_THREADS: usize = 2;
/// The gRPC message limit by default (`relnav server --max-grpc-message-bytes`).
pub const DEFAULT_MAX_MESSAGE_BYTES: usize = 16 << 20;
/// Trained runs listed by ListModels at most.
const MAX_LISTED: usize = 100;
/// The longest model name a request may give, bytes (aliases are at most 64).
pub const MAX_MODEL_NAME_BYTES: usize = 256;
/// Bytes of a reply besides its float arrays: the model name (at most
/// [`MAX_MODEL_NAME_BYTES`]), four counts, the arrays' tags and length prefixes.
const REPLY_OVERHEAD_BYTES: usize = 1024;
/// Bytes of one relational step besides its float arrays.
const STEP_OVERHEAD_BYTES: usize = 64;

/// An upper bound on the encoded size of a reply of `size`.
fn reply_bytes(size: ReplySize) -> usize {
    size.values
        .saturating_mul(4)
        .saturating_add(REPLY_OVERHEAD_BYTES)
        .saturating_add(size.relational_steps.saturating_mul(STEP_OVERHEAD_BYTES))
}

/// The most sample values (`K * N * T_f * 2`) a reply of a model with `limits` may carry
/// within `max_message_bytes`, keeping room for the relations of `max_agents` agents
/// over `max_horizon` (`relations`: the reply size with no samples). Relations grow
/// with agents and horizon, so any request within the limits and this fits.
fn max_sample_values(limits: &ModelLimits, relations: ReplySize, max_message_bytes: usize) -> u64 {
    let room = max_message_bytes.saturating_sub(reply_bytes(relations)) / 4;
    let most = (MAX_SAMPLES as usize).saturating_mul(limits.max_agents).saturating_mul(limits.max_horizon) * 2;
    (room.min(most) & !1) as u64
}

/// A model with its listing (whose `max_sample_values` is checked before predicting).
#[derive(Clone)]
struct Served {
    info: ModelInfo,
    model: Arc<dyn TrajectoryModel>,
}

/// The service: the built-in models, trained runs loaded on first use, and a
/// bound on concurrent inference.
pub struct PredictService {
    models: BTreeMap<String, Served>,
    trained: Mutex<BTreeMap<i64, Served>>,
    /// Listings of trained runs read from their checkpoints' headers (ListModels).
    listed: Mutex<BTreeMap<i64, ModelInfo>>,
    queue: Queue,
    permits: Arc<Semaphore>,
    /// The gRPC message limit replies must fit.
    max_message_bytes: usize,
}

impl PredictService {
    /// A service with the built-in models, running at most `concurrency`
    /// predictions at once on tokio's blocking pool, whose replies must fit
    /// `max_message_bytes` (the server's gRPC encoding limit).
    pub fn new(queue: Queue, concurrency: usize, max_message_bytes: usize) -> Self {
        let mut models = BTreeMap::new();
        let constant_velocity = ConstantVelocityModel::default();
        let limits = constant_velocity.limits();
        let relations = constant_velocity.reply_size(limits.max_agents, 0, limits.max_horizon);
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
                    max_samples: MAX_SAMPLES,
                    max_sample_values: max_sample_values(&limits, relations, max_message_bytes),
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
            max_message_bytes,
        }
    }

    /// The servable models, as ListModels and `GET /v1/models` list them: the
    /// built-in ones, then every alias, then the first succeeded `predict.train`
    /// runs by id (at most 100). A run that cannot be served (no checkpoint, an
    /// unreadable header) is logged and left out; only the database can fail this.
    pub async fn models(&self) -> Result<Vec<ModelInfo>, QueueError> {
        let mut models: Vec<ModelInfo> = self.models.values().map(|served| served.info.clone()).collect();
        let filter = crate::queue::RunFilter {
            status: Some(RunStatus::Succeeded),
            kind: Some(SERVED_KIND.into()),
            limit: MAX_LISTED as u32,
            ..Default::default()
        };
        let page = self.queue.runs(&filter).await?;
        let aliases = self.queue.aliases().await?;
        let runs = aliases.iter().map(|alias| (alias.name.clone(), alias.run_id));
        for (name, run_id) in runs.chain(page.runs.iter().map(|run| (run.id.to_string(), run.id))) {
            match self.listing(run_id).await {
                Ok(info) => models.push(ModelInfo { name, ..info }),
                Err(status) => tracing::warn!(run = run_id, "not servable: {}", status.message()),
            }
        }
        Ok(models)
    }

    /// A built-in model, an aliased run, or a succeeded `predict.train` run by id;
    /// the reply's `name` is the name asked for.
    async fn find(&self, name: &str) -> Result<Served, Status> {
        if MAX_MODEL_NAME_BYTES < name.len() {
            return Err(Status::invalid_argument(format!(
                "model: a name of {} bytes; names are at most {MAX_MODEL_NAME_BYTES}",
                name.len()
            )));
        }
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
        let relations = model.reply_size(model.limits().max_agents, 0, model.limits().max_horizon);
        let info = run_info(&run, model.limits(), relations, self.max_message_bytes);
        let served = Served { info, model: Arc::new(model) };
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
        let header = checkpoint::header::<RelationalPredictor>(&artifact.data)
            .map_err(|err| Status::internal(format!("run {run_id}: {err}")))?;
        let limits = limits_of(&header.model);
        let relations = reply_size_of(&header.model, limits.max_agents, 0, limits.max_horizon);
        let info = run_info(&run, limits, relations, self.max_message_bytes);
        self.listed.lock().await.insert(run_id, info.clone());
        Ok(info)
    }

    /// Whether a run an alias is about to name can be served: `Err` with the reason when
    /// it is a succeeded `predict.train` run with a checkpoint that does not load (the
    /// model stays cached when it does); anything else is for the alias's own checks.
    pub async fn check_servable(&self, run_id: i64) -> Result<(), String> {
        if self.servable_run(run_id).await.is_err() {
            return Ok(());
        }
        match self.trained_run(run_id).await {
            Ok(_) => Ok(()),
            Err(status) => Err(format!("run {run_id}'s {CHECKPOINT} does not load: {}", status.message())),
        }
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

/// A trained run's listing with its limits (`relations`: its reply size with no samples
/// at its limits).
fn run_info(run: &RunDetail, limits: ModelLimits, relations: ReplySize, max_message_bytes: usize) -> ModelInfo {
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
        max_samples: MAX_SAMPLES,
        max_sample_values: max_sample_values(&limits, relations, max_message_bytes),
    }
}

/// Refuses a checked request whose reply would carry more sample values than the
/// model's listing advertises, or would not fit `max_message_bytes`, before any
/// computing.
fn check_reply_fits(served: &Served, request: &PredictionRequest, max_message_bytes: usize) -> Result<(), Status> {
    let (n, k, horizon) = (request.n_agents(), request.num_samples(), request.horizon());
    let samples = (k as u64) * (n as u64) * (horizon as u64) * 2;
    let bytes = reply_bytes(served.model.reply_size(n, k, horizon));
    if served.info.max_sample_values < samples || max_message_bytes < bytes {
        return Err(Status::invalid_argument(format!(
            "num_samples: {k} samples x {n} agents x {horizon} steps x 2 = {samples} values, over the {} one reply may \
             carry within the {max_message_bytes}-byte message limit (ModelInfo.max_sample_values): ask for fewer \
             samples, agents or steps",
            served.info.max_sample_values
        )));
    }
    Ok(())
}

/// Refuses a prediction holding a non-finite value (inputs near the range of f32
/// extrapolate past it): it is never sent.
fn check_finite(prediction: &Prediction) -> Result<(), Status> {
    let relations = prediction
        .relations
        .iter()
        .flat_map(|step| step.edge_type_probs.iter().chain(&step.incidence).chain(&step.hyperedge_type_probs));
    let mut values = prediction.samples.iter().chain(&prediction.membership_probs).chain(relations);
    match values.all(|value| value.is_finite()) {
        true => Ok(()),
        false => Err(Status::invalid_argument(
            "histories: the prediction is not finite: coordinates or displacements too large for f32; \
             give positions in metres near the origin",
        )),
    }
}

#[tonic::async_trait]
impl Predictor for PredictService {
    async fn list_models(&self, _: Request<ListModelsRequest>) -> Result<Response<ListModelsReply>, Status> {
        let models = self.models().await.map_err(|err| Status::internal(err.to_string()))?;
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
        check_reply_fits(&served, &checked, self.max_message_bytes)?;
        let permit = self.permits.clone().acquire_owned().await.map_err(|_| Status::unavailable("shutting down"))?;
        let model = served.model.clone();
        let prediction = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            model.predict(&checked)
        })
        .await
        .map_err(|err| Status::internal(format!("prediction panicked: {err}")))?
        .map_err(|err| Status::internal(err.to_string()))?;
        check_finite(&prediction)?;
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

#[cfg(test)]
mod tests {
    use prost::Message as _;
    use relnav_proto::v1::AgentHistory;
    use relnav_worker::job::Registry;

    use super::*;
    use crate::db::Db;
    use crate::queue::QueueSettings;

    async fn service(max_message_bytes: usize) -> (PredictService, tempfile::TempDir) {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let db = Db::open(&dir.path().join("relnav.db")).await.expect("the database opens");
        let queue = Queue::new(db, QueueSettings::standard("test"), Registry::with_test_kinds());
        (PredictService::new(queue, 2, max_message_bytes), dir)
    }

    fn request(model: &str, agents: Vec<Vec<f32>>, num_samples: u32, horizon: u32) -> Request<PredictRequest> {
        let agents = agents.into_iter().map(|xy| AgentHistory { xy }).collect();
        Request::new(PredictRequest { model: model.into(), agents, agent_types: vec![], num_samples, horizon, seed: 1 })
    }

    fn walkers(n: usize) -> Vec<Vec<f32>> {
        (0..n).map(|i| vec![i as f32, 0.0, i as f32, 0.5]).collect()
    }

    async fn info(service: &PredictService) -> ModelInfo {
        let asked = Request::new(GetModelRequest { model: CONSTANT_VELOCITY.into() });
        service.get_model(asked).await.expect("the built-in model").into_inner()
    }

    #[tokio::test]
    async fn requests_within_the_advertised_limits_fit_the_message_limit_and_others_are_refused_first() {
        for max_message_bytes in [16 << 20, 1 << 20] {
            let (service, _dir) = service(max_message_bytes).await;
            let info = info(&service).await;
            let (n, h) = (info.max_agents as usize, info.max_horizon as usize);
            assert_eq!((info.max_samples, n, h), (MAX_SAMPLES, 256, 100));
            // The largest K the advertised values allow at N and T_f at their maxima.
            let k = (info.max_sample_values as usize / (n * h * 2)).min(MAX_SAMPLES as usize);
            assert!(0 < k, "{info:?}");
            let reply = service.predict(request(CONSTANT_VELOCITY, walkers(n), k as u32, h as u32)).await;
            let reply = reply.unwrap_or_else(|status| panic!("K = {k} is within the limits: {status:?}")).into_inner();
            assert!(reply.encoded_len() <= max_message_bytes, "{} > {max_message_bytes}", reply.encoded_len());
            if k < MAX_SAMPLES as usize {
                let status = service.predict(request(CONSTANT_VELOCITY, walkers(n), k as u32 + 1, h as u32)).await;
                let status = status.expect_err("past max_sample_values");
                assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status:?}");
                assert!(status.message().contains("max_sample_values"), "{status:?}");
            }
        }
        // The largest reply asked of the endpoint: N = 256, K = 100, T_f = 100 (20.5 MB) under 16 MiB.
        let (service, _dir) = service(16 << 20).await;
        let status = service.predict(request(CONSTANT_VELOCITY, walkers(256), 100, 100)).await.expect_err("too big");
        assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status:?}");
    }

    #[tokio::test]
    async fn predictions_that_would_not_be_finite_are_refused() {
        let (service, _dir) = service(16 << 20).await;
        let status = service.predict(request(CONSTANT_VELOCITY, vec![vec![0.0, 0.0, 3e38, 0.0]], 1, 2)).await;
        let status = status.expect_err("3e38 + 2 x 3e38 overflows f32");
        assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status:?}");
        assert!(status.message().contains("not finite"), "{status:?}");
        let fine = service.predict(request(CONSTANT_VELOCITY, vec![vec![0.0, 0.0, 1e3, 0.0]], 1, 2)).await;
        assert_eq!(fine.expect("finite").into_inner().samples, vec![2e3, 0.0, 3e3, 0.0]);
    }

    #[tokio::test]
    async fn nan_before_the_steps_read_is_refused() {
        let (service, _dir) = service(16 << 20).await;
        let status =
            service.predict(request(CONSTANT_VELOCITY, vec![vec![f32::NAN, 0.0, 0.0, 0.0, 1.0, 0.0]], 1, 2)).await;
        let status = status.expect_err("NaN at step 0");
        assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status:?}");
        assert!(status.message().contains("histories[0][0]"), "{status:?}");
    }

    #[tokio::test]
    async fn long_model_names_are_refused_without_being_echoed() {
        let (service, _dir) = service(16 << 20).await;
        for name in ["m".repeat(16 << 10), format!("{}7", "0".repeat(16 << 10))] {
            let status = service.predict(request(&name, walkers(1), 1, 1)).await.expect_err("too long");
            assert_eq!(status.code(), tonic::Code::InvalidArgument, "{}", status.message());
            assert!(status.message().len() < 200, "{}", status.message());
            let asked = Request::new(GetModelRequest { model: name.clone() });
            assert_eq!(service.get_model(asked).await.expect_err("too long").code(), tonic::Code::InvalidArgument);
        }
        let unknown = service.predict(request("no-such-model", walkers(1), 1, 1)).await.expect_err("unknown");
        assert_eq!(unknown.code(), tonic::Code::NotFound, "{unknown:?}");
    }
}
