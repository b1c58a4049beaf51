//! Serving a trained relational predictor (Section IV) behind the prediction endpoint's [`TrajectoryModel`] trait.
//! Loads a checkpoint onto burn-flex, predicts K futures per request with their inferred relations, and times it.
//!
//! A request's histories are centred on the centroid of its agents at the last
//! observed frame, exactly as training batches are ([`Batch`](super::data::Batch)
//! without rotation), run through [`RelationalPredictor::rollout`] with hard relation
//! samples (the encoder's first step once for all K samples, as
//! [`evaluate`](super::evaluate::evaluate) does), and mapped back to the request's
//! units. The K samples are drawn in two rollouts of K/2 (run side by side on a
//! pool of two threads), whose Gumbel noise comes from
//! `ChaCha8Rng::seed_from_u64(request.seed())` on streams 0 and 1, so a request always
//! gets the same answer, whatever the thread count.

use std::sync::Arc;
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::PredictError;
use super::checkpoint::CheckpointHeader;
use super::config::{ModelConfig, Preset};
use super::inference::{
    InferenceError, ModelLimits, Prediction, PredictionRequest, RelationalStep, ReplySize, TrajectoryModel,
};
use super::model::{HostKernels, Kernels, RelationalPredictor, Rollout, RolloutInput};
use super::nn::Noise;
use crate::tensor::checkpoint as codec;

/// The most agents one request may have (the pairwise part costs `O(N^2)` per sample).
pub const MAX_AGENTS: usize = 128;

/// How many times its trained prediction length a dynamic model may roll out.
/// Dynamic variants re-infer their relations every period over the window of
/// their own predictions, so a longer rollout just runs more relational steps
/// (beyond `pred_len` it extrapolates past what the model was trained on);
/// static variants decode their whole trained future at once and stop there.
pub const DYNAMIC_HORIZON_FACTOR: usize = 2;

/// What a served model of `config` accepts: its observed length, [`MAX_AGENTS`], and
/// its prediction length, times [`DYNAMIC_HORIZON_FACTOR`] for dynamic variants. The
/// same as [`TrainedModel::limits`], from a checkpoint's header alone.
pub fn limits_of(config: &ModelConfig) -> ModelLimits {
    let factor = if config.is_dynamic() { DYNAMIC_HORIZON_FACTOR } else { 1 };
    ModelLimits { history_len: config.obs_len, max_agents: MAX_AGENTS, max_horizon: config.pred_len * factor }
}

/// What a served model of `config` returns for `n_agents`, `num_samples` and `horizon`,
/// from its config alone: the samples, then per relational step `[n, n, edge_types]`
/// edge-type probabilities, `[n, M]` incidence and `[M, hyperedge_types]` probabilities
/// (for the branches that are on), and `[n, M]` membership probabilities.
pub fn reply_size_of(config: &ModelConfig, n_agents: usize, num_samples: usize, horizon: usize) -> ReplySize {
    let n = n_agents;
    let (edge_types, hyperedges, hyperedge_types) = (
        if config.pairwise.is_on() { config.edge_types } else { 0 },
        if config.group.is_on() { config.max_hyperedges } else { 0 },
        if config.group.is_on() { config.hyperedge_types } else { 0 },
    );
    let steps = match config.is_dynamic() {
        true => horizon.div_ceil(config.period()),
        false => 1,
    };
    let per_step = n * n * edge_types + n * hyperedges + hyperedges * hyperedge_types;
    let samples = num_samples.saturating_mul(n).saturating_mul(horizon).saturating_mul(2);
    ReplySize {
        values: samples.saturating_add(steps.saturating_mul(per_step)).saturating_add(n * hyperedges),
        relational_steps: steps,
    }
}

/// A trained predictor on burn-flex (CPU, no autodiff), ready to serve.
///
/// burn's modules are `Sync`, so concurrent requests share the one model
/// without a lock (each rollout only reads the parameters).
pub struct TrainedModel {
    model: RelationalPredictor,
    config: ModelConfig,
    device: Device,
    /// The host kernels, copied once at load (`None`: burn's ops).
    kernels: Option<Arc<HostKernels>>,
}

impl std::fmt::Debug for TrainedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrainedModel").field("config", &self.config).finish_non_exhaustive()
    }
}

/// Decodes a checkpoint (a best-model or resumable one; the optimizer record is
/// dropped) onto burn-flex for serving.
pub fn load_trained(checkpoint: &[u8]) -> Result<TrainedModel, PredictError> {
    let device = Device::flex();
    let decoded = codec::decode::<RelationalPredictor>(checkpoint, &device)?;
    let kernels = decoded.model.host_kernels().ok().map(Arc::new);
    Ok(TrainedModel { model: decoded.model, config: decoded.header.model, device, kernels })
}

impl TrainedModel {
    /// The model's resolved config (from the checkpoint's header).
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Whether predictions run on the host kernels (the default: the encoder's
    /// pairwise part, the decoder's edge functions, GRU-CG / GRU-HG) or on burn's ops
    /// alone; the answer is the same, only the speed differs (`relnav bench serve`
    /// times both).
    #[must_use]
    pub fn with_host_kernels(self, host_kernels: bool) -> Self {
        let kernels = match host_kernels {
            true => self.kernels.or_else(|| self.model.host_kernels().ok().map(Arc::new)),
            false => None,
        };
        Self { kernels, ..self }
    }

    /// Relational steps a rollout of `horizon` frames runs: one per period for
    /// dynamic variants, one for static ones.
    pub fn relational_steps(&self, horizon: usize) -> usize {
        match self.config.is_dynamic() {
            true => horizon.div_ceil(self.config.period()),
            false => 1,
        }
    }
}

impl TrajectoryModel for TrainedModel {
    /// `history_len` is the model's observed length; `max_horizon` its prediction
    /// length, times [`DYNAMIC_HORIZON_FACTOR`] for dynamic variants.
    fn limits(&self) -> ModelLimits {
        limits_of(&self.config)
    }

    /// See [`reply_size_of`].
    fn reply_size(&self, n_agents: usize, num_samples: usize, horizon: usize) -> ReplySize {
        reply_size_of(&self.config, n_agents, num_samples, horizon)
    }

    /// Predicts K futures; agent types are not read (the model has no type input).
    ///
    /// Relations are those of sample 0, one [`RelationalStep`] per relational step
    /// (at prediction step `beta * period`): the edge-type probabilities
    /// q(z'_CG) after GRU-CG for a dynamic pairwise branch, softmax of the encoder
    /// for a static one, with self-edges (the diagonal) set to 0; the sampled
    /// (hard, 0/1) incidence matrix f_im; and the hyperedge-type probabilities
    /// q(z'_HG) given that incidence. A static branch's relations, inferred once,
    /// are repeated at every step of a variant whose other branch is dynamic; an
    /// absent branch gives empty vectors and counts 0.
    ///
    /// # Shapes
    /// - histories: `[n_agents, history_len, 2]`; the last `obs_len` steps are read
    /// - samples: `[num_samples, n_agents, horizon, 2]`, in the request's units
    /// - per step: `edge_type_probs` `[n_agents, n_agents, edge_types]`,
    ///   `incidence` `[n_agents, max_hyperedges]`,
    ///   `hyperedge_type_probs` `[max_hyperedges, hyperedge_types]`
    fn predict(&self, request: &PredictionRequest) -> Result<Prediction, InferenceError> {
        let (samples, rollout) = self.samples(request)?;
        let relations = self.relations(&rollout, request.n_agents())?;
        let membership_probs = match rollout.membership {
            Some(probs) => host(probs, "membership probabilities")?, // [n, M]
            None => Vec::new(),
        };
        Ok(Prediction { samples, relations, membership_probs })
    }
}

/// The last `obs` positions of each agent of `request`, centred on the agents'
/// centroid at the last observed frame (f64 sums, as `Batch` does), and that centre.
fn centred_observed(request: &PredictionRequest, obs: usize) -> (Vec<f32>, [f32; 2]) {
    let (n, t_h, histories) = (request.n_agents(), request.history_len(), request.histories());
    let (mut cx, mut cy) = (0.0f64, 0.0f64);
    for agent in 0..n {
        let at = (agent * t_h + t_h - 1) * 2;
        cx += f64::from(histories[at]);
        cy += f64::from(histories[at + 1]);
    }
    let (cx, cy) = ((cx / n as f64) as f32, (cy / n as f64) as f32);
    let mut observed = Vec::with_capacity(n * obs * 2);
    for agent in 0..n {
        let track = &histories[(agent * t_h + t_h - obs) * 2..(agent + 1) * t_h * 2];
        observed.extend(track.chunks_exact(2).flat_map(|point| [point[0] - cx, point[1] - cy]));
    }
    (observed, [cx, cy])
}

impl TrainedModel {
    /// The K futures of [`TrajectoryModel::predict`] alone, without its relations
    /// (what a forecaster reads): `[num_samples, n_agents, horizon, 2]`.
    pub fn forecast(&self, request: &PredictionRequest) -> Result<Vec<f32>, InferenceError> {
        Ok(self.samples(request)?.0)
    }

    /// The request's samples in its units (`[k, n, horizon, 2]`) and the first rollout.
    fn samples(&self, request: &PredictionRequest) -> Result<(Vec<f32>, Rollout), InferenceError> {
        request.check_fits(&self.limits())?;
        let (n, k, horizon) = (request.n_agents(), request.num_samples(), request.horizon());
        let (observed, centre) = centred_observed(request, self.config.obs_len);
        let input = RolloutInput {
            observed: Tensor::<4>::from_data(TensorData::new(observed, [1, n, self.config.obs_len, 2]), &self.device),
            mask: Tensor::<2>::ones([1, n], &self.device),
            output_sigma: None,
            kernels: self.kernels.clone().map_or(Kernels::Burn, Kernels::Host),
        };
        let (means, rollout) = self.sample(&input, horizon, k, request.seed());
        let mut samples = host(means, "samples")?; // [k, n, horizon, 2]
        if samples.len() != k * n * horizon * 2 {
            return Err(InferenceError(format!("{} sample values for [{k}, {n}, {horizon}, 2]", samples.len())));
        }
        for point in samples.chunks_exact_mut(2) {
            point[0] += centre[0];
            point[1] += centre[1];
        }
        Ok((samples, rollout))
    }

    /// K = `k` rollouts of `horizon` steps: their means `[k, n, horizon, 2]` and the
    /// first rollout (sample 0's relations). The K samples are drawn in SAMPLE_CHUNKS
    /// independent rollouts, each with its own noise stream, side by side when the pool
    /// has threads to spare: burn-flex runs element-wise ops (the GRUs' sigmoid and
    /// tanh) on one thread, so this is what uses the second core. The answer does not
    /// depend on the thread count.
    fn sample(&self, input: &RolloutInput, horizon: usize, k: usize, seed: u64) -> (Tensor<4>, Rollout) {
        let variant = ModelConfig { pred_len: horizon, ..self.config.clone() };
        let chunks = sample_chunks(k);
        let rollout_chunk = |chunk: usize| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(chunk as u64);
            self.model.rollout(input, &variant, chunks[chunk], true, &mut Noise::new(rng))
        };
        let mut rollouts: Vec<Rollout> = (0..chunks.len()).into_par_iter().map(rollout_chunk).collect();
        let means = Tensor::cat(rollouts.iter().map(|rollout| rollout.means.clone()).collect(), 0);
        (means, rollouts.swap_remove(0))
    }

    /// Sample 0's relations at each relational step, with the self-edges zeroed.
    fn relations(&self, rollout: &Rollout, n: usize) -> Result<Vec<RelationalStep>, InferenceError> {
        let first_sample = |tensor: Option<&Tensor<4>>| -> Result<Vec<f32>, InferenceError> {
            tensor.map_or(Ok(Vec::new()), |t| host(t.clone().narrow(0, 0, 1), "edge-type probabilities"))
        };
        let (edge_types, hyperedges, hyperedge_types) = (
            if self.config.pairwise.is_on() { self.config.edge_types } else { 0 },
            if self.config.group.is_on() { self.config.max_hyperedges } else { 0 },
            if self.config.group.is_on() { self.config.hyperedge_types } else { 0 },
        );
        let steps = rollout.edge_probs.len().max(rollout.hyperedge_probs.len());
        // A static branch has one entry, in force at every step.
        let pick = |beta: usize, len: usize| beta.min(len.saturating_sub(1));
        let mut relations = Vec::with_capacity(steps);
        for beta in 0..steps {
            let mut edge_type_probs = first_sample(rollout.edge_probs.get(pick(beta, rollout.edge_probs.len())))?; // [n, n, E]
            if !edge_type_probs.is_empty() {
                if edge_type_probs.len() != n * n * edge_types {
                    let given = edge_type_probs.len();
                    return Err(InferenceError(format!("{given} edge values for [{n}, {n}, {edge_types}]")));
                }
                for i in 0..n {
                    let at = (i * n + i) * edge_types;
                    edge_type_probs[at..at + edge_types].fill(0.0);
                }
            }
            let incidence = match rollout.incidences.get(pick(beta, rollout.incidences.len())) {
                Some(t) => host(t.clone().narrow(0, 0, 1), "incidence")?, // [n, M]
                None => Vec::new(),
            };
            let hyperedge_type_probs = match rollout.hyperedge_probs.get(pick(beta, rollout.hyperedge_probs.len())) {
                Some(t) => host(t.clone().narrow(0, 0, 1), "hyperedge-type probabilities")?, // [M, H]
                None => Vec::new(),
            };
            relations.push(RelationalStep {
                step: beta * self.config.period(),
                n_edge_types: edge_types,
                edge_type_probs,
                n_hyperedges: hyperedges,
                incidence,
                n_hyperedge_types: hyperedge_types,
                hyperedge_type_probs,
            });
        }
        Ok(relations)
    }
}

/// Rollouts one prediction's samples are split into (at most).
pub const SAMPLE_CHUNKS: usize = 2;

/// The samples of each rollout: `k` split as evenly as [`SAMPLE_CHUNKS`] allows, larger first.
fn sample_chunks(k: usize) -> Vec<usize> {
    let chunks = SAMPLE_CHUNKS.min(k).max(1);
    (0..chunks).map(|chunk| k / chunks + usize::from(chunk < k % chunks)).collect()
}

/// A tensor's values on the host.
fn host<const D: usize>(tensor: Tensor<D>, what: &str) -> Result<Vec<f32>, InferenceError> {
    tensor.into_data().try_to_vec::<f32>().map_err(|err| InferenceError(format!("{what}: {err:?}")))
}

/// Agents per scene in the standard serving benchmark.
pub const BENCH_AGENTS: usize = 20;
/// Samples per request in the standard serving benchmark.
pub const BENCH_SAMPLES: usize = 20;

/// The figures of [`bench_predict`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PredictBench {
    /// Median latency of one `predict` call (request to host-side samples), milliseconds.
    pub p50_ms: f64,
    /// 90th percentile latency, milliseconds.
    pub p90_ms: f64,
    /// 99th percentile latency, milliseconds.
    pub p99_ms: f64,
    /// Mean latency, milliseconds.
    pub mean_ms: f64,
    /// Slowest call, milliseconds.
    pub max_ms: f64,
    /// Calls per second over the timed calls, one at a time.
    pub requests_per_second: f64,
    /// Timed calls (one more untimed warm-up call runs first).
    pub requests: usize,
    /// Agents per request (N).
    pub n_agents: usize,
    /// Samples per request (K).
    pub num_samples: usize,
    /// Predicted frames per request (the model's `pred_len`).
    pub horizon: usize,
    /// Relational steps per rollout.
    pub relational_steps: usize,
    /// The variant timed.
    pub preset: Preset,
    /// Compute threads (the current rayon pool's).
    pub threads: usize,
}

/// Times `requests` calls of [`TrainedModel::predict`] (after one untimed
/// warm-up call) on synthetic scenes of `n_agents` agents walking straight lines
/// (random start in a 20 m square, random heading, 0.2-0.6 m per step) with `k`
/// samples each and the model's own `pred_len` as horizon. `seed` draws the
/// scenes; call i (0: the warm-up) uses sampling seed `seed + i`.
/// `relnav bench predict` uses N = [`BENCH_AGENTS`], K = [`BENCH_SAMPLES`].
pub fn bench_predict(
    model: &TrainedModel,
    n_agents: usize,
    k: usize,
    requests: usize,
    seed: u64,
) -> Result<PredictBench, PredictError> {
    if requests == 0 {
        return Err(PredictError::Empty("bench_predict needs at least one request".into()));
    }
    let limits = model.limits();
    let horizon = model.config.pred_len;
    let samples = u32::try_from(k).unwrap_or(u32::MAX);
    let steps = u32::try_from(horizon).unwrap_or(u32::MAX);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut times = Vec::with_capacity(requests);
    for call in 0..=requests {
        let histories = straight_lines(n_agents, limits.history_len, &mut rng);
        let request =
            PredictionRequest::new(&histories, None, samples, steps, seed.wrapping_add(call as u64), &limits)?;
        let started = Instant::now();
        let prediction = model.predict(&request)?;
        let elapsed = started.elapsed().as_secs_f64() * 1e3;
        std::hint::black_box(&prediction);
        if 0 < call {
            times.push(elapsed);
        }
    }
    times.sort_by(f64::total_cmp);
    let total: f64 = times.iter().sum();
    Ok(PredictBench {
        p50_ms: percentile(&times, 0.5),
        p90_ms: percentile(&times, 0.9),
        p99_ms: percentile(&times, 0.99),
        mean_ms: total / times.len() as f64,
        max_ms: times.last().copied().unwrap_or(0.0),
        requests_per_second: times.len() as f64 / (total / 1e3),
        requests: times.len(),
        n_agents,
        num_samples: k,
        horizon,
        relational_steps: model.relational_steps(horizon),
        preset: model.config.preset,
        threads: rayon::current_num_threads(),
    })
}

/// The nearest-rank `q` quantile of sorted, non-empty `times`.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    let rank = ((sorted.len() as f64 * q).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// `n_agents` straight-line histories of `len` steps in a 20 m square.
fn straight_lines(n_agents: usize, len: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<[f32; 2]>> {
    (0..n_agents)
        .map(|_| {
            let start = [rng.random_range(-10.0f32..10.0), rng.random_range(-10.0f32..10.0)];
            let angle = rng.random_range(0.0f32..std::f32::consts::TAU);
            let speed = rng.random_range(0.2f32..0.6);
            let (sin, cos) = angle.sin_cos();
            (0..len).map(|t| [start[0] + speed * cos * t as f32, start[1] + speed * sin * t as f32]).collect()
        })
        .collect()
}

/// An untrained model of `preset` for ETH-UCY's protocol (`obs_len` / `pred_len`),
/// round-tripped through a checkpoint as served models are: for timing the endpoint
/// without a training run (`relnav bench serve`).
pub fn untrained(preset: Preset, obs_len: usize, pred_len: usize) -> Result<TrainedModel, PredictError> {
    load_trained(&untrained_checkpoint(preset, obs_len, pred_len)?)
}

/// The checkpoint bytes of [`untrained`]'s model (for tests and benchmarks that read
/// checkpoints as users give them).
pub fn untrained_checkpoint(preset: Preset, obs_len: usize, pred_len: usize) -> Result<Vec<u8>, PredictError> {
    let config =
        super::config::ModelSection::preset(preset).resolve(super::data::DatasetName::EthUcy, obs_len, pred_len);
    let model = RelationalPredictor::new(&config, &Device::flex());
    let header =
        CheckpointHeader { model: config, epochs_done: 0, best_val: None, val_curve: Vec::new(), train_seconds: 0.0 };
    Ok(codec::encode(&header, &model, None)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::checkpoint::CheckpointHeader;
    use crate::predict::fixtures;

    fn trained(preset: Preset) -> TrainedModel {
        let config = fixtures::model_config(preset);
        let device = Device::flex();
        device.seed(11);
        let model = RelationalPredictor::new(&config, &device);
        let header = CheckpointHeader {
            model: config,
            epochs_done: 0,
            best_val: None,
            val_curve: Vec::new(),
            train_seconds: 0.0,
        };
        let bytes = codec::encode(&header, &model, None).expect("encodes");
        load_trained(&bytes).expect("loads")
    }

    /// Three agents walking different straight lines, shifted by `shift` metres.
    fn scene(shift: f32) -> Vec<Vec<[f32; 2]>> {
        let walk = |x: f32, y: f32, vx: f32, vy: f32| -> Vec<[f32; 2]> {
            (0..fixtures::OBS).map(|t| [shift + x + vx * t as f32, shift + y + vy * t as f32]).collect()
        };
        vec![walk(0.0, 0.0, 0.4, 0.0), walk(1.0, 2.0, 0.0, -0.3), walk(-2.0, 1.0, 0.3, 0.3)]
    }

    fn request(model: &TrainedModel, histories: &[Vec<[f32; 2]>], seed: u64) -> PredictionRequest {
        PredictionRequest::new(histories, None, 4, fixtures::PRED as u32, seed, &model.limits()).expect("valid request")
    }

    #[test]
    fn a_trained_model_is_send_and_sync() {
        fn servable<T: TrajectoryModel>() {}
        servable::<TrainedModel>();
    }

    #[test]
    fn limits_follow_the_checkpoint() {
        let (scg, full) = (trained(Preset::Scg), trained(Preset::Full));
        let expected = ModelLimits { history_len: fixtures::OBS, max_agents: MAX_AGENTS, max_horizon: fixtures::PRED };
        assert_eq!(scg.limits(), expected);
        assert_eq!(full.limits(), ModelLimits { max_horizon: fixtures::PRED * DYNAMIC_HORIZON_FACTOR, ..expected });
        assert!(load_trained(b"not a checkpoint").is_err());
        // The header alone gives the same limits.
        for preset in [Preset::Scg, Preset::Full] {
            let model = trained(preset);
            let header = CheckpointHeader {
                model: model.config().clone(),
                epochs_done: 0,
                best_val: None,
                val_curve: Vec::new(),
                train_seconds: 0.0,
            };
            let bytes = codec::encode(&header, &model.model, None).expect("encodes");
            let read = codec::header::<RelationalPredictor>(&bytes).expect("a header");
            assert_eq!((limits_of(&read.model), &read), (model.limits(), &header));
            assert!(codec::header::<RelationalPredictor>(&bytes[..20]).is_err(), "a truncated header is an error");
        }
    }

    #[test]
    fn a_single_agent_has_no_edges_and_is_still_predicted() {
        for preset in [Preset::Full, Preset::Scg] {
            let model = trained(preset);
            let one = &scene(0.0)[..1];
            let prediction = model.predict(&request(&model, one, 2)).expect("predicts");
            assert_eq!(prediction.samples.len(), 4 * fixtures::PRED * 2, "{preset:?}");
            assert!(prediction.samples.iter().all(|v| v.is_finite()), "{preset:?}");
            // The burn path agrees.
            let limits = request(&model, one, 2);
            let burn = model.with_host_kernels(false).predict(&limits).expect("predicts");
            for (a, b) in prediction.samples.iter().zip(&burn.samples) {
                assert!((a - b).abs() < 1e-4, "{preset:?}: host {a}, burn {b}");
            }
        }
    }

    #[test]
    fn predictions_have_the_documented_shapes_and_repeat_for_a_seed() {
        for preset in [Preset::Full, Preset::Scg] {
            let model = trained(preset);
            let config = model.config().clone();
            let (n, k, t) = (3, 4, fixtures::PRED);
            let prediction = model.predict(&request(&model, &scene(0.0), 5)).expect("predicts");
            assert_eq!(prediction.samples.len(), k * n * t * 2, "{preset:?}");
            assert!(prediction.samples.iter().all(|v| v.is_finite()), "{preset:?}");
            assert_eq!(prediction, model.predict(&request(&model, &scene(0.0), 5)).expect("predicts"), "{preset:?}");
            let forecast = model.forecast(&request(&model, &scene(0.0), 5)).expect("forecasts");
            assert_eq!(forecast, prediction.samples, "{preset:?}: a forecast is the prediction's samples");
            let other = model.predict(&request(&model, &scene(0.0), 6)).expect("predicts");
            assert_eq!(other.samples.len(), prediction.samples.len());

            let steps = match preset {
                Preset::Full => t.div_ceil(config.period()),
                _ => 1,
            };
            assert_eq!(prediction.relations.len(), steps, "{preset:?}");
            assert_eq!(model.relational_steps(t), steps);
            // The size announced before predicting is the size returned.
            let values = prediction.samples.len()
                + prediction.membership_probs.len()
                + prediction
                    .relations
                    .iter()
                    .map(|r| r.edge_type_probs.len() + r.incidence.len() + r.hyperedge_type_probs.len())
                    .sum::<usize>();
            assert_eq!(model.reply_size(n, k, t), ReplySize { values, relational_steps: steps }, "{preset:?}");
            for (beta, step) in prediction.relations.iter().enumerate() {
                assert_eq!(step.step, beta * config.period());
                assert_eq!(step.n_edge_types, config.edge_types);
                assert_eq!(step.edge_type_probs.len(), n * n * config.edge_types);
                for (cell, row) in step.edge_type_probs.chunks(config.edge_types).enumerate() {
                    let sum: f32 = row.iter().sum();
                    let want = if cell / n == cell % n { 0.0 } else { 1.0 };
                    assert!((sum - want).abs() < 1e-4, "{preset:?} edge {cell}: sum {sum}");
                }
                match preset {
                    Preset::Full => {
                        let (m, h) = (config.max_hyperedges, config.hyperedge_types);
                        assert_eq!((step.n_hyperedges, step.n_hyperedge_types), (m, h));
                        assert_eq!(step.incidence.len(), n * m);
                        assert!(step.incidence.iter().all(|&v| v.abs() < 1e-6 || (v - 1.0).abs() < 1e-6));
                        assert_eq!(step.hyperedge_type_probs.len(), m * h);
                        for row in step.hyperedge_type_probs.chunks(h) {
                            assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-4);
                        }
                    }
                    _ => {
                        assert_eq!((step.n_hyperedges, step.n_hyperedge_types), (0, 0));
                        assert!(step.incidence.is_empty() && step.hyperedge_type_probs.is_empty());
                    }
                }
            }
        }
    }

    #[test]
    fn the_answer_does_not_depend_on_the_thread_count() {
        let model = trained(Preset::Full);
        let predict_with = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            pool.install(|| model.predict(&request(&model, &scene(0.0), 3)).expect("predicts"))
        };
        let (one, two) = (predict_with(1), predict_with(2));
        assert_eq!(one, two, "the sample chunks run side by side or one after the other alike");
        // The chunks draw different noise: the two halves of K are not copies.
        let half = one.samples.len() / 2;
        assert_ne!(one.samples[..half], one.samples[half..]);
        assert_eq!(sample_chunks(1), [1]);
        assert_eq!(sample_chunks(5), [3, 2]);
        assert_eq!(sample_chunks(20), [10, 10]);
    }

    #[test]
    fn samples_are_in_the_requests_units() {
        for preset in [Preset::Full, Preset::Scg] {
            let model = trained(preset);
            let here = model.predict(&request(&model, &scene(0.0), 3)).expect("predicts");
            let there = model.predict(&request(&model, &scene(100.0), 3)).expect("predicts");
            for (a, b) in here.samples.iter().zip(&there.samples) {
                assert!((b - a - 100.0).abs() < 1e-3, "{preset:?}: {a} + 100 vs {b}");
            }
            // Near the walkers, not near the origin of the normalised frame.
            assert!(there.samples.iter().all(|&v| 90.0 < v && v < 110.0), "{preset:?}");
            // The relations do not depend on the origin (up to rounding of the centred input).
            assert_eq!(here.relations.len(), there.relations.len());
            for (a, b) in here.relations.iter().zip(&there.relations) {
                let pairs = a.edge_type_probs.iter().zip(&b.edge_type_probs);
                let pairs = pairs.chain(a.hyperedge_type_probs.iter().zip(&b.hyperedge_type_probs));
                assert!(pairs.into_iter().all(|(x, y)| (x - y).abs() < 1e-4), "{preset:?} step {}", a.step);
                assert_eq!(a.incidence, b.incidence, "{preset:?} step {}", a.step);
            }
        }
    }

    #[test]
    fn horizons_shorter_and_longer_than_trained_roll_out() {
        let model = trained(Preset::Full);
        let period = model.config().period();
        for horizon in [1, fixtures::PRED * DYNAMIC_HORIZON_FACTOR] {
            let request =
                PredictionRequest::new(&scene(0.0), None, 2, horizon as u32, 1, &model.limits()).expect("valid");
            let prediction = model.predict(&request).expect("predicts");
            assert_eq!(prediction.samples.len(), 2 * 3 * horizon * 2);
            assert!(prediction.samples.iter().all(|v| v.is_finite()));
            assert_eq!(prediction.relations.len(), horizon.div_ceil(period));
        }
        let scg = trained(Preset::Scg);
        let too_long = PredictionRequest::new(&scene(0.0), None, 2, fixtures::PRED as u32 + 1, 1, &scg.limits());
        assert!(too_long.is_err(), "a static model stops at its trained horizon");
    }

    #[test]
    fn the_bench_reports_ordered_percentiles() {
        let model = trained(Preset::Full);
        let bench = bench_predict(&model, 5, 3, 4, 0).expect("runs");
        assert_eq!((bench.requests, bench.n_agents, bench.num_samples, bench.horizon), (4, 5, 3, fixtures::PRED));
        assert!(0.0 < bench.p50_ms && bench.p50_ms <= bench.p90_ms && bench.p90_ms <= bench.p99_ms);
        assert!(bench.p99_ms <= bench.max_ms && 0.0 < bench.requests_per_second);
        assert!(bench_predict(&model, 5, 3, 0, 0).is_err());
        assert!(bench_predict(&model, MAX_AGENTS + 1, 3, 1, 0).is_err(), "too many agents is an error, not a panic");
    }
}
