//! The job kinds `predict.train` and `predict.eval` and their config sections.
//! They run the Section IV predictor on the Section VI-B benchmarks (Tables I-III).
//!
//! `predict.train` trains on a dataset's train split, selects on val, and scores
//! the best-validation model on test; its artifacts are `checkpoint.best.bpk` and
//! `checkpoint.last.bpk`. `predict.eval` scores a checkpoint file on a split. The
//! worker cannot look a run id up (it knows no queue), so `predict.eval` takes
//! the checkpoint as a path the worker can read: a downloaded artifact of a
//! `predict.train` run. Synthetic datasets are looked up under the worker's cache
//! directory first (where `crowd.dataset` writes), then under the data root.

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use rand::RngCore;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::PredictError;
use super::checkpoint::CheckpointHeader;
use super::config::{EvalConfig, ModelConfig, ModelSection, TrainConfig};
use super::data::{DatasetConfig, DatasetName, Part, WindowSet};
use super::evaluate::{EvalOptions, Evaluation, evaluate};
use super::model::RelationalPredictor;
use super::nn::Noise;
use super::train::{
    self, BEST_CHECKPOINT, EpochReport, EpochStreams, EpochWatch, LAST_CHECKPOINT, PredictorTrainer, streams,
};
use crate::job::{
    ArtifactInput, ArtifactRef, ConfigError, JobContext, JobError, JobKind, JobOutput, NamedPath, Phase, Requires,
    Tally,
};
use crate::tensor::checkpoint as codec;

/// `predict.train`: trains, validates and tests one variant of the predictor.
pub struct PredictTrainKind;

/// The config of [`PredictTrainKind`]. `{ dataset: { name: synthetic }, train: { epochs: 1 } }` is valid.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainJobConfig {
    /// Which data and protocol.
    #[serde(default)]
    pub dataset: DatasetConfig,
    /// The variant: a preset plus overrides.
    #[serde(default)]
    pub model: ModelSection,
    /// The optimisation.
    #[serde(default)]
    pub train: TrainConfig,
    /// The evaluation (validation during training and the final test).
    #[serde(default)]
    pub eval: EvalConfig,
    /// For `dataset.name: synthetic`: make (or find in the cache) the crowd
    /// dataset with this simulator config instead of reading `dataset.split`. A
    /// synthetic dataset with neither a split nor this section is generated with the
    /// section's defaults, so the shortest synthetic config runs as it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generate: Option<GenerateSection>,
}

/// The synthetic data `predict.train` makes for itself (the simulator's
/// `crowd.dataset`, cached by config and seed, so every seed of a sweep trains on
/// the same cases and any worker can regenerate them).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateSection {
    /// The dataset's own seed, independent of the run's (default 0).
    #[serde(default)]
    pub seed: u64,
    /// The `crowd.dataset` config (case counts, steps, scenario).
    #[serde(default)]
    pub crowd: crate::sim::dataset::CrowdDatasetConfig,
}

impl TrainJobConfig {
    /// The resolved model config for this config's dataset.
    pub fn model_config(&self) -> ModelConfig {
        resolve_model(&self.model, &self.dataset)
    }

    /// The synthetic crowds this run makes for itself: its `generate` section, or the
    /// default one for a synthetic dataset named by no split.
    pub fn generated(&self) -> Option<GenerateSection> {
        let by_default = self.dataset.name == DatasetName::Synthetic && self.dataset.split.is_none();
        self.generate.clone().or_else(|| by_default.then(GenerateSection::default))
    }
}

/// `predict.eval`: scores a stored checkpoint on a split of a dataset.
pub struct PredictEvalKind;

/// The config of [`PredictEvalKind`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalJobConfig {
    /// The checkpoint: `{run: ID, artifact: checkpoint.best.bpk}` of a `predict.train`
    /// run (or `{alias, artifact}`), or a file on the worker (absolute, or relative to
    /// the data root). Required: there is no sensible default.
    pub checkpoint: ArtifactRef,
    /// Which data and protocol; its observed / predicted lengths must match the checkpoint's.
    #[serde(default)]
    pub dataset: DatasetConfig,
    /// `test` (default) or `val`.
    #[serde(default)]
    pub part: EvalPart,
    /// Samples and batching.
    #[serde(default)]
    pub eval: EvalConfig,
}

/// The split `predict.eval` scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalPart {
    /// The test split.
    #[default]
    Test,
    /// The validation split.
    Val,
}

impl JobKind for PredictTrainKind {
    const NAME: &'static str = "predict.train";
    const DESCRIPTION: &'static str = "train a relational trajectory predictor variant, select on val, score on test";
    /// 2: the paper's L_Rec (sigma^2 = 1/2), equal attention on the hypergraph only,
    /// static variants decoded through the sliding window. 3: variants with a group
    /// branch default to one hyperedge per node and L_IM at 30 (ours).
    const REVISION: u32 = 3;
    type Config = TrainJobConfig;

    fn validate(config: &TrainJobConfig) -> Result<(), ConfigError> {
        config.dataset.validate().map_err(|err| err.within("dataset"))?;
        if let Some(generate) = &config.generated() {
            if config.dataset.name != DatasetName::Synthetic {
                return Err(ConfigError::field("generate", "only synthetic datasets can be generated"));
            }
            <crate::sim::dataset::CrowdDatasetKind as JobKind>::validate(&generate.crowd)
                .map_err(|err| err.within("generate.crowd"))?;
        }
        config.train.validate().map_err(|err| err.within("train"))?;
        config.eval.validate().map_err(|err| err.within("eval"))?;
        config.model_config().validate().map_err(|err| err.within("model"))
    }

    fn paths(config: &TrainJobConfig) -> Vec<NamedPath> {
        dataset_folder(&config.dataset).into_iter().collect()
    }

    fn requires(_config: &TrainJobConfig) -> Requires {
        Requires { cpus: 1 }
    }

    fn run(config: TrainJobConfig, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let model_config = config.model_config();
        let (train_set, val_set, test_set) =
            (config.load(Part::Train, ctx)?, config.load(Part::Val, ctx)?, config.load(Part::Test, ctx)?);
        // The registry runs every kind on its context's pool, so burn's kernels use the job's threads.
        let validation = train::validation_options(&config.eval, &config.train, config.dataset.name);
        let trained = train_through(&model_config, &config.train, &validation, (&train_set, &val_set), ctx)?;
        ctx.check_cancelled()?;
        let device = crate::tensor::device::training_device().inner();
        let (sigma, sigma_scores) = pick_output_sigma(&trained.best, &val_set, &config, &device, ctx);
        let options = EvalOptions { output_sigma: sigma, ..eval_options(&config.eval, &config.dataset, Part::Test) };
        let mut tally = ctx.tally(Phase::Test, 2 * options.batches(test_set.len()) as u64);
        let mut noise = Noise::new(ctx.rng(streams::TEST_NOISE));
        let scores = evaluate(&trained.best, &test_set, &options, &device, &mut noise, &mut || tally.add());
        // K = 1 beside K: how much of minADE_K the samples' diversity buys.
        let single = EvalOptions { samples: 1, output_sigma: None, difficult: None, ..options.clone() };
        let mut noise = Noise::new(ctx.rng(streams::TEST_NOISE + 1));
        let one = evaluate(&trained.best, &test_set, &single, &device, &mut noise, &mut || tally.add());
        let mut output = report(&scores, "test");
        let metrics = &mut output.metrics;
        metrics.insert("test_min_ade_1".into(), one.overall.min_ade);
        metrics.insert("test_min_fde_1".into(), one.overall.min_fde);
        if !sigma_scores.is_empty() {
            metrics.insert("selected_output_sigma".into(), sigma.unwrap_or(0.0));
        }
        metrics.insert("val_best_min_ade".into(), trained.best_val.0);
        metrics.insert("val_best_epoch".into(), trained.best_val.1 as f64);
        metrics.insert("epochs_trained".into(), trained.header.epochs_done as f64);
        metrics.insert("train_seconds".into(), trained.header.train_seconds);
        metrics.insert("train_windows".into(), train_set.len() as f64);
        output.details = serde_json::json!({
            "model": model_config,
            "val_curve": trained.header.val_curve,
            "resumed_after_epochs": trained.resumed_after,
            "artifacts": [BEST_CHECKPOINT, LAST_CHECKPOINT],
            "test": details(&scores),
            "output_sigma_val_min_ade": sigma_scores.iter().map(|(s, ade)| json!([s, ade.is_finite().then_some(*ade)])).collect::<Vec<_>>(),
        });
        Ok(output)
    }
}

/// The outcome of a training run.
struct Trained {
    /// The best-validation model, in validation mode.
    best: RelationalPredictor,
    /// Its validation minADE and the 1-based epoch.
    best_val: (f64, usize),
    /// The last checkpoint's header: the validation curve, the training seconds.
    header: CheckpointHeader,
    /// Whether this attempt resumed from a checkpoint, and after how many epochs.
    resumed_after: Option<usize>,
}

/// Trains a model of `config` through `ctx`: from the run's `checkpoint.last.bpk` when
/// it has one, else fresh (parameters from the run's `INIT` stream); each epoch with its
/// own random streams, logged at its 1-based step; `checkpoint.best.bpk` stored whenever
/// an epoch is the best so far, `checkpoint.last.bpk` after every epoch. Returns the best
/// model, read back.
fn train_through(
    config: &ModelConfig,
    options: &TrainConfig,
    validation: &EvalOptions,
    sets: (&WindowSet, &WindowSet),
    ctx: &JobContext,
) -> Result<Trained, JobError> {
    let (mut trainer, resumed_after) = match ctx.get_artifact(LAST_CHECKPOINT)? {
        Some(bytes) => {
            let trainer = PredictorTrainer::resume(config, options, validation, sets, &bytes)?;
            let done = trainer.epochs_done();
            (trainer, Some(done))
        }
        None => (PredictorTrainer::new(config, options, validation, sets, ctx.rng(streams::INIT).next_u64())?, None),
    };
    let per_epoch = trainer.units_per_epoch() as u64;
    let mut watch = JobWatch { ctx, tally: ctx.tally(Phase::Train, options.epochs as u64 * per_epoch) };
    watch.tally.add_units(trainer.epochs_done() as u64 * per_epoch);
    while !trainer.is_done() {
        let e = trainer.epochs_done() as u64;
        let epoch_streams = EpochStreams {
            shuffle: ctx.rng(streams::SHUFFLE + e),
            train_noise: ctx.rng(streams::TRAIN_NOISE + e),
            val_noise: ctx.rng(streams::VAL_NOISE + e),
        };
        let report = trainer.epoch(epoch_streams, &mut watch)?;
        log_epoch(ctx, &report);
        if report.best {
            ctx.put_artifact(BEST_CHECKPOINT, &trainer.best_checkpoint()?)?;
        }
        ctx.put_artifact(LAST_CHECKPOINT, &trainer.last_checkpoint()?)?;
    }
    let header = trainer.header().clone();
    let best_val =
        header.best_val.ok_or_else(|| JobError::from(PredictError::Diverged("no best validation score".into())))?;
    let best_bytes = ctx
        .get_artifact(BEST_CHECKPOINT)?
        .ok_or_else(|| JobError::from(PredictError::Diverged("no epoch produced a finite validation score".into())))?;
    let best = codec::decode::<RelationalPredictor>(&best_bytes, &crate::tensor::device::training_device().inner())
        .map_err(|err| JobError::from(PredictError::from(err)))?;
    Ok(Trained { best: best.model, best_val, header, resumed_after })
}

/// A training run's progress and cancellation, as the trainer sees them.
struct JobWatch<'c> {
    ctx: &'c JobContext,
    tally: Tally<'c>,
}

impl EpochWatch for JobWatch<'_> {
    fn check(&mut self) -> Result<(), PredictError> {
        Ok(self.ctx.check_cancelled()?)
    }

    fn unit_done(&mut self) {
        self.tally.add();
    }
}

/// Logs an epoch's loss terms, learning rate and validation scores at its 1-based step
/// (non-finite figures are left out).
fn log_epoch(ctx: &JobContext, report: &EpochReport) {
    let step = report.epoch as u64;
    let (means, relations) = (&report.means, &report.scores.relations);
    for (name, value) in [
        ("loss", means.total),
        ("loss_rec", means.reconstruction),
        ("loss_kl", means.kl),
        ("loss_sm", means.smoothness),
        ("loss_sh", means.sharpness),
        ("loss_sp", means.sparsity),
        ("loss_im", means.membership_information),
        ("grad_norm_membership", means.membership_grad_norm),
        ("grad_norm_hyperedge_types", means.hyperedge_type_grad_norm),
        ("lr", report.lr),
        ("warm_up", f64::from(u8::from(report.warm_up))),
        ("val_min_ade", report.scores.overall.min_ade),
        ("val_min_fde", report.scores.overall.min_fde),
        ("edge_no_relation", relations.edge_no_relation),
        ("edge_entropy", relations.edge_entropy),
        ("hyperedge_no_relation", relations.hyperedge_no_relation),
        ("hyperedge_entropy", relations.hyperedge_entropy),
        ("membership_mean", relations.membership),
        ("epoch_seconds", report.seconds),
    ] {
        if value.is_finite() {
            ctx.metric(step, name, value);
        }
    }
    if let Some(groups) = report.scores.groups {
        ctx.metric(step, "val_ari", groups.ari);
        ctx.metric(step, "val_groups_found", groups.found);
        ctx.metric(step, "val_groups_true", groups.truth);
        ctx.metric(step, "val_largest_group_share", groups.largest_share);
    }
}

/// `eval.output_sigma`, or the one of the means (0) and `eval.output_sigma_candidates`
/// with the lowest validation minADE_K (the same noise for each), with every score.
fn pick_output_sigma(
    model: &RelationalPredictor,
    val: &WindowSet,
    config: &TrainJobConfig,
    device: &Device,
    ctx: &JobContext,
) -> (Option<f64>, Vec<(f64, f64)>) {
    let eval = &config.eval;
    if eval.output_sigma_candidates.is_empty() {
        return (eval.output_sigma, Vec::new());
    }
    let base = train::validation_options(eval, &config.train, config.dataset.name);
    let candidates = 1 + eval.output_sigma_candidates.len();
    let mut tally = ctx.tally(Phase::Validate, (candidates * base.batches(val.len())) as u64);
    let scores: Vec<(f64, f64)> = std::iter::once(0.0)
        .chain(eval.output_sigma_candidates.iter().copied())
        .map(|sigma| {
            let options = EvalOptions { output_sigma: (0.0 < sigma).then_some(sigma), ..base.clone() };
            let mut noise = Noise::new(ctx.rng(streams::SIGMA_NOISE));
            (sigma, evaluate(model, val, &options, device, &mut noise, &mut || tally.add()).overall.min_ade)
        })
        .collect();
    let best = scores.iter().filter(|(_, ade)| ade.is_finite()).min_by(|a, b| a.1.total_cmp(&b.1)).map(|&(s, _)| s);
    (best.filter(|&sigma| 0.0 < sigma), scores)
}

impl JobKind for PredictEvalKind {
    const NAME: &'static str = "predict.eval";
    const DESCRIPTION: &'static str = "score a stored predictor checkpoint on a dataset split";
    type Config = EvalJobConfig;

    fn validate(config: &EvalJobConfig) -> Result<(), ConfigError> {
        if config.checkpoint.is_empty() {
            return Err(ConfigError::field("checkpoint", "must name a checkpoint file"));
        }
        config.dataset.validate().map_err(|err| err.within("dataset"))?;
        config.eval.validate().map_err(|err| err.within("eval"))
    }

    fn paths(config: &EvalJobConfig) -> Vec<NamedPath> {
        dataset_folder(&config.dataset).into_iter().collect()
    }

    fn inputs(config: &EvalJobConfig) -> Vec<ArtifactInput> {
        vec![ArtifactInput {
            field: "checkpoint".into(),
            reference: config.checkpoint.clone(),
            kinds: &[PredictTrainKind::NAME],
        }]
    }

    fn run(config: EvalJobConfig, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let bytes = ctx.read_input(&config.checkpoint)?;
        let device = crate::tensor::device::training_device().inner();
        let restored = codec::decode::<RelationalPredictor>(&bytes, &device)
            .map_err(|err| JobError::from(PredictError::from(err)))?;
        let root = data_root(&config.dataset, ctx)?;
        let (part, phase) = match config.part {
            EvalPart::Test => (Part::Test, Phase::Test),
            EvalPart::Val => (Part::Val, Phase::Validate),
        };
        let set = config.dataset.load(&root, part).map_err(PredictError::from)?;
        check_protocol(&restored.header.model, &set)?;
        let options = eval_options(&config.eval, &config.dataset, part);
        let mut tally = ctx.tally(phase, options.batches(set.len()) as u64);
        let mut noise = Noise::new(ctx.rng(streams::TEST_NOISE));
        let scores = evaluate(&restored.model, &set, &options, &device, &mut noise, &mut || tally.add());
        let mut output = report(&scores, part.name());
        output.details = serde_json::json!({ "model": restored.header.model, part.name(): details(&scores) });
        Ok(output)
    }
}

impl TrainJobConfig {
    /// Loads `part` of the run's dataset: from the data root, or for a run with a
    /// `generate` section from the synthetic crowds it writes (or finds) in the cache.
    pub fn load(&self, part: Part, ctx: &JobContext) -> Result<WindowSet, JobError> {
        let (dataset, root) = match &self.generated() {
            Some(generate) => {
                let (dir, _) = crate::sim::dataset::write_dataset(&generate.crowd, &ctx.reseeded(generate.seed))?;
                // The cache may be given relative to the worker's folder; the loader needs it whole.
                let dir = std::path::absolute(&dir)?;
                let dataset = DatasetConfig { split: Some(dir.display().to_string()), ..self.dataset.clone() };
                (dataset, PathBuf::from("/"))
            }
            None => (self.dataset.clone(), data_root(&self.dataset, ctx)?),
        };
        Ok(dataset.load(&root, part).map_err(PredictError::from)?)
    }
}

/// How the final scoring of `part` samples and batches (within `eval.max_batches` or
/// the dataset's budget for the part), with the dataset's difficult-subset rule.
fn eval_options(eval: &EvalConfig, dataset: &DatasetConfig, part: Part) -> EvalOptions {
    EvalOptions {
        samples: eval.samples,
        batch_size: eval.batch_size,
        max_batches: dataset.name.eval_batches(part, eval.max_batches, eval.batch_size),
        difficult: Some(dataset.difficult),
        output_sigma: eval.output_sigma,
    }
}

/// The model config of `section` for the data `dataset` describes.
fn resolve_model(section: &ModelSection, dataset: &DatasetConfig) -> ModelConfig {
    let full = dataset.with_defaults();
    section.resolve(dataset.name, full.obs_len.unwrap_or(8), full.pred_len.unwrap_or(12))
}

/// The folder a synthetic dataset's `split` names, read in place on the worker's host.
fn dataset_folder(dataset: &DatasetConfig) -> Option<NamedPath> {
    let split = dataset.split.as_ref().filter(|_| dataset.name == DatasetName::Synthetic)?;
    Some(NamedPath { field: "dataset.split".into(), path: PathBuf::from(split) })
}

/// The root `dataset` is read under: for synthetic data the cache directory when
/// the dataset is there, else the data root.
fn data_root(dataset: &DatasetConfig, ctx: &JobContext) -> Result<PathBuf, JobError> {
    if dataset.name == DatasetName::Synthetic {
        let split = dataset.with_defaults().split.unwrap_or_default();
        if Path::new(&split).is_absolute() {
            return Ok(PathBuf::from("/"));
        }
        if ctx.cache_dir().join(&split).is_dir() {
            return Ok(ctx.cache_dir().to_owned());
        }
    }
    Ok(ctx.data_dir()?.to_owned())
}

fn check_protocol(model: &ModelConfig, set: &WindowSet) -> Result<(), JobError> {
    let protocol = set.protocol();
    match (protocol.obs_len, protocol.pred_len) == (model.obs_len, model.pred_len) {
        true => Ok(()),
        false => Err(JobError::Input(format!(
            "the checkpoint predicts {} frames from {}, the dataset has {} / {}",
            model.pred_len, model.obs_len, protocol.pred_len, protocol.obs_len
        ))),
    }
}

/// Result metrics `<prefix>_min_ade`, `<prefix>_min_fde`, the joint variants, the
/// difficult subset's and `ari` where they exist.
fn report(scores: &Evaluation, prefix: &str) -> JobOutput {
    let mut output = JobOutput::default();
    let mut put = |name: String, value: f64| {
        if value.is_finite() {
            output.metrics.insert(name, value);
        }
    };
    put(format!("{prefix}_min_ade"), scores.overall.min_ade);
    put(format!("{prefix}_min_fde"), scores.overall.min_fde);
    put(format!("{prefix}_joint_min_ade"), scores.overall.joint_min_ade);
    put(format!("{prefix}_joint_min_fde"), scores.overall.joint_min_fde);
    put(format!("{prefix}_windows"), scores.n_windows as f64);
    if let Some(difficult) = &scores.difficult {
        put(format!("{prefix}_difficult_min_ade"), difficult.min_ade);
        put(format!("{prefix}_difficult_min_fde"), difficult.min_fde);
        put(format!("{prefix}_difficult_windows"), difficult.n_scenes as f64);
    }
    if let Some(groups) = scores.groups {
        put("ari".into(), groups.ari);
        put("groups_found".into(), groups.found);
        put("groups_true".into(), groups.truth);
        put("largest_group_share".into(), groups.largest_share);
    }
    put("edge_no_relation".into(), scores.relations.edge_no_relation);
    put("hyperedge_no_relation".into(), scores.relations.hyperedge_no_relation);
    output
}

fn details(scores: &Evaluation) -> serde_json::Value {
    let finite = |values: &[f64]| -> Vec<Option<f64>> { values.iter().map(|v| v.is_finite().then_some(*v)).collect() };
    serde_json::json!({
        "min_ade_by_horizon": finite(&scores.overall.min_ade_by_horizon),
        "min_fde_by_horizon": finite(&scores.overall.min_fde_by_horizon),
        "difficult_min_ade_by_horizon": scores.difficult.as_ref().map(|d| finite(&d.min_ade_by_horizon)),
        "difficult_min_fde_by_horizon": scores.difficult.as_ref().map(|d| finite(&d.min_fde_by_horizon)),
        "agents": scores.overall.n_agents,
    })
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use serde_json::json;

    use super::*;
    use crate::job::{ArtifactStore, CancelFlag, ContextParts, MemoryArtifacts, MemoryMetrics, Progress, Registry};
    use crate::predict::fixtures;

    fn context(root: &Path, artifacts: Arc<MemoryArtifacts>, metrics: Arc<MemoryMetrics>) -> JobContext {
        watched_context(root, artifacts, metrics, Progress::default())
    }

    fn watched_context(
        root: &Path,
        artifacts: Arc<MemoryArtifacts>,
        metrics: Arc<MemoryMetrics>,
        progress: Progress,
    ) -> JobContext {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
        JobContext::new(ContextParts {
            seed: 5,
            attempt: 1,
            pool: Arc::new(pool),
            metrics,
            artifacts,
            cancel: CancelFlag::default(),
            progress,
            data_dir: None,
            cache_dir: root.to_owned(),
        })
    }

    fn tiny_config(epochs: usize) -> serde_json::Value {
        json!({
            "dataset": { "name": "synthetic", "split": "tiny", "obs_len": fixtures::OBS, "pred_len": fixtures::PRED },
            "model": { "preset": "full", "hidden": 16, "gru_hidden": 16 },
            "train": { "epochs": epochs, "warmup_epochs": 1, "batch_size": 8 },
            "eval": { "samples": 3 },
        })
    }

    #[test]
    fn the_minimal_config_is_valid_and_filled_in() {
        let registry = Registry::standard();
        let kind = registry.get("predict.train").expect("registered");
        let prepared =
            kind.prepare(&json!({ "dataset": { "name": "synthetic" }, "train": { "epochs": 1 } })).expect("valid");
        assert_eq!(prepared.canonical["train"]["batch_size"], 32);
        assert_eq!(prepared.canonical["eval"]["samples"], 20);
        assert_eq!(prepared.canonical["model"]["preset"], "full");
        let err = kind.prepare(&json!({ "model": { "preset": "scg", "tau": -1.0 } })).expect_err("bad tau");
        assert_eq!(err.field.as_deref(), Some("model.tau"));
        let err = kind.prepare(&json!({ "train": { "epoch": 3 } })).expect_err("typo");
        assert!(err.to_string().contains("unknown field `epoch`"), "{err}");
        let eval = registry.get("predict.eval").expect("registered");
        assert!(eval.prepare(&json!({})).is_err(), "predict.eval needs a checkpoint");
    }

    #[test]
    fn the_shortest_synthetic_config_generates_its_crowds() {
        let parse = |config: serde_json::Value| -> TrainJobConfig { serde_json::from_value(config).expect("parses") };
        let shortest = parse(json!({ "dataset": { "name": "synthetic" }, "train": { "epochs": 1 } }));
        assert_eq!(shortest.generated(), Some(GenerateSection::default()));
        let named = parse(json!({ "dataset": { "name": "synthetic", "split": "tiny" } }));
        assert_eq!(named.generated(), None, "a split names data that exists");
        let sized = parse(json!({ "generate": { "seed": 3 } }));
        assert_eq!(sized.generated().map(|g| g.seed), Some(3));
        let real = parse(json!({ "dataset": { "name": "eth_ucy" } }));
        assert_eq!(real.generated(), None);
    }

    /// What a coordinator shows of a run only moves forward: generate, train (each
    /// epoch's validation included), validate, test, each from nothing done to all of it.
    #[test]
    fn a_runs_phase_and_progress_only_move_forward_and_each_phase_is_finished() {
        let root = std::env::temp_dir().join(format!("relnav-predict-phases-{}", std::process::id()));
        let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let record = seen.clone();
        let progress = Progress::watched(Box::new(move |phase, fraction| {
            record.lock().expect("not poisoned").push((phase, fraction));
        }));
        let config = json!({
            "dataset": { "name": "synthetic" },
            "generate": { "crowd": { "train_cases": 3, "val_cases": 2, "test_cases": 2 } },
            "model": { "preset": "full", "hidden": 16, "gru_hidden": 16 },
            "train": { "epochs": 2, "warmup_epochs": 1, "batch_size": 4 },
            "eval": { "samples": 2, "batch_size": 4, "output_sigma_candidates": [0.1] },
        });
        let registry = Registry::standard();
        let kind = registry.get("predict.train").expect("registered");
        let prepared = kind.prepare(&config).expect("valid");
        let (artifacts, metrics) = (Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
        kind.run(&prepared.canonical, &watched_context(&root, artifacts, metrics, progress)).expect("trains");
        let seen = seen.lock().expect("not poisoned").clone();
        let phases: Vec<Phase> = seen.iter().filter_map(|(phase, _)| *phase).collect();
        assert!(seen.iter().all(|(phase, _)| phase.is_some()), "every report names its phase");
        assert!(seen.windows(2).all(|pair| pair[0] <= pair[1]), "phase, then fraction, never go back: {seen:?}");
        for phase in [Phase::Generate, Phase::Train, Phase::Validate, Phase::Test] {
            assert!(phases.contains(&phase), "{phase:?} never entered: {seen:?}");
            let last = seen.iter().rev().find(|(p, _)| *p == Some(phase)).expect("entered").1;
            assert_eq!(last, 1.0, "{phase:?} ends with all of it done");
        }
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    /// With a patience, training ends exactly `patience` epochs after its best validation
    /// epoch or at the last epoch, whichever comes first, and the best epoch is the curve's
    /// lowest point after the warm-up.
    #[test]
    fn training_stops_patience_epochs_after_its_best_validation_epoch() {
        let registry = Registry::standard();
        let kind = registry.get("predict.train").expect("registered");
        let mut stopped_early = 0;
        for (patience, lr) in [(1, 3e-2), (2, 3e-2), (9, 1e-3)] {
            let root = fixtures::dataset_root(&format!("patience-{patience}-{lr}"));
            let mut config = tiny_config(6);
            config["train"]["patience"] = json!(patience);
            config["train"]["lr"] = json!(lr);
            let prepared = kind.prepare(&config).expect("valid");
            let ctx = context(&root, Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
            let output = kind.run(&prepared.canonical, &ctx).expect("runs");
            let trained = output.metrics["epochs_trained"] as usize;
            let best = output.metrics["val_best_epoch"] as usize;
            let curve: Vec<f64> = output.details["val_curve"]
                .as_array()
                .expect("the curve")
                .iter()
                .map(|pair| pair[0].as_f64().unwrap_or(f64::NAN))
                .collect();
            assert_eq!(curve.len(), trained, "one validation score per epoch trained");
            assert_eq!(trained, (best + patience).min(6), "patience {patience}, lr {lr}: {curve:?}");
            let lowest = curve[1..].iter().copied().filter(|ade| ade.is_finite()).fold(f64::INFINITY, f64::min);
            assert_eq!(curve[best - 1], lowest, "the best epoch is the lowest after the warm-up: {curve:?}");
            stopped_early += usize::from(trained < 6);
            std::fs::remove_dir_all(&root).expect("clean up");
        }
        assert!(stopped_early > 0, "no case stopped before its last epoch: the rule was never exercised");
        let err = kind.prepare(&json!({ "train": { "patience": 0 } })).expect_err("no patience of 0");
        assert_eq!(err.field.as_deref(), Some("train.patience"));
    }

    #[test]
    fn train_reports_tests_keeps_checkpoints_resumes_and_eval_reads_them() {
        let root = fixtures::dataset_root("kinds");
        let artifacts = Arc::new(MemoryArtifacts::default());
        let metrics = Arc::new(MemoryMetrics::default());
        let registry = Registry::standard();
        let kind = registry.get("predict.train").expect("registered");
        let prepared = kind.prepare(&tiny_config(2)).expect("valid");
        let ctx = context(&root, artifacts.clone(), metrics.clone());
        let output = kind.run(&prepared.canonical, &ctx).expect("runs");
        for name in ["test_min_ade", "test_min_fde", "val_best_min_ade", "train_seconds", "ari"] {
            let value = output.metrics.get(name).unwrap_or_else(|| panic!("{name} missing: {:?}", output.metrics));
            assert!(value.is_finite(), "{name} = {value}");
        }
        assert!((-1.0..=1.0).contains(&output.metrics["ari"]));
        let names: Vec<String> = metrics.points().into_iter().map(|(_, name, _)| name).collect();
        for name in [
            "loss",
            "loss_rec",
            "loss_kl",
            "loss_sm",
            "loss_sh",
            "loss_sp",
            "lr",
            "val_min_ade",
            "val_min_fde",
            "grad_norm_membership",
        ] {
            assert!(names.iter().any(|n| n == name), "metric {name} never reported");
        }
        let best = artifacts.get(BEST_CHECKPOINT).expect("store").expect("best checkpoint stored");
        assert!(artifacts.get(LAST_CHECKPOINT).expect("store").is_some());

        assert!(output.metrics["test_min_ade_1"].is_finite(), "minADE_1 beside minADE_K");
        assert!(!output.metrics.contains_key("selected_output_sigma"), "nothing to pick from");

        // Re-leased with more epochs: it resumes after the 2 done, and now picks its
        // sampling scale on validation windows from the means and two candidates.
        let mut config = tiny_config(3);
        config["eval"]["output_sigma_candidates"] = json!([0.05, 0.2]);
        let prepared = kind.prepare(&config).expect("valid");
        let output = kind.run(&prepared.canonical, &context(&root, artifacts.clone(), metrics)).expect("resumes");
        assert_eq!(output.details["resumed_after_epochs"], 2);
        assert_eq!(output.details["val_curve"].as_array().map(Vec::len), Some(3));
        let scored: Vec<(f64, f64)> = output.details["output_sigma_val_min_ade"]
            .as_array()
            .expect("the validation scores")
            .iter()
            .map(|pair| (pair[0].as_f64().expect("sigma"), pair[1].as_f64().expect("finite")))
            .collect();
        assert_eq!(scored.iter().map(|(sigma, _)| *sigma).collect::<Vec<_>>(), [0.0, 0.05, 0.2]);
        let lowest = scored.iter().min_by(|a, b| a.1.total_cmp(&b.1)).expect("scores").0;
        assert_eq!(output.metrics["selected_output_sigma"], lowest);
        let err = kind.prepare(&json!({ "eval": { "output_sigma": 0.1, "output_sigma_candidates": [0.2] } }));
        assert_eq!(err.expect_err("both").field.as_deref(), Some("eval.output_sigma_candidates"));

        // predict.eval scores the stored best checkpoint.
        let path = root.join("best.bpk");
        std::fs::write(&path, &best).expect("write checkpoint");
        let eval = registry.get("predict.eval").expect("registered");
        let config = json!({ "checkpoint": path, "dataset": tiny_config(1)["dataset"], "eval": { "samples": 2 } });
        let prepared = eval.prepare(&config).expect("valid");
        let ctx = context(&root, Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
        let scored = eval.run(&prepared.canonical, &ctx).expect("evaluates");
        assert!(scored.metrics["test_min_ade"].is_finite());
        std::fs::write(&path, b"not a checkpoint").expect("write");
        let err = eval.run(&prepared.canonical, &ctx).expect_err("damaged");
        assert!(!err.is_retryable(), "{err}");
        std::fs::remove_dir_all(&root).expect("clean up");
    }
}
