//! The training loop: warm-up of the pairwise parts, then the full loss, with Adam and a step-decayed learning rate.
//! Implements Section IV-F's training strategy with NOTES.md section 1's hyperparameters; resumable from artifacts.
//!
//! Each epoch shuffles the training windows with its own random stream, runs the
//! model with soft Gumbel samples on batches (optionally rotated), steps Adam at
//! `lr * lr_decay^(epoch / lr_step_epochs)` with per-parameter gradient-norm
//! clipping, then scores the validation split with K hard samples. Every epoch reports its
//! loss terms, learning rate, validation minADE/minFDE and relation statistics
//! through the job context. Two artifacts are kept: `checkpoint.best.bpk`
//! (the best-validation model and its config) and `checkpoint.last.bpk` (model,
//! optimizer and progress after the latest epoch); a run leased again after a
//! crash resumes from the latter. Every epoch's randomness depends only on the
//! seed and the epoch number, so a resumed run continues as an uninterrupted one.

use std::borrow::Cow;
use std::ops::Range;
use std::time::Instant;

use burn::module::Module;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsAccumulator, GradientsParams, ModuleOptimizer};
use burn::tensor::Device;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::PredictError;
use super::checkpoint::CheckpointHeader;
use super::config::{EvalConfig, ModelConfig, TrainConfig};
use super::data::{Batch, DatasetName, Part, WindowSet, batch_count, epoch_order};
use super::evaluate::{EvalOptions, Evaluation, batch_tensors, evaluate};
use super::loss::loss;
use super::model::{Kernels, RelationalPredictor, RolloutInput};
use super::nn::Noise;
use super::split;
use crate::tensor::checkpoint::{self, restore_optimizer};
use crate::tensor::device::training_device;
use crate::tensor::grads::squared_norm;

/// Artifact name of the best-validation checkpoint.
pub const BEST_CHECKPOINT: &str = "checkpoint.best.bpk";
/// Artifact name of the latest checkpoint (for resuming).
pub const LAST_CHECKPOINT: &str = "checkpoint.last.bpk";

/// Random streams of a run (`ctx.rng(stream)`).
pub(crate) mod streams {
    /// Parameter initialisation.
    pub const INIT: u64 = 1;
    /// Shuffling and rotation of epoch `e`: `SHUFFLE + e`.
    pub const SHUFFLE: u64 = 1_000_000;
    /// Gumbel noise of training epoch `e`: `TRAIN_NOISE + e`.
    pub const TRAIN_NOISE: u64 = 2_000_000;
    /// Gumbel noise of validation after epoch `e`: `VAL_NOISE + e`.
    pub const VAL_NOISE: u64 = 3_000_000;
    /// Gumbel noise of the test evaluation.
    pub const TEST_NOISE: u64 = 4_000_000;
    /// Noise of the validation scoring that picks `eval.output_sigma` (the same draws for every candidate).
    pub const SIGMA_NOISE: u64 = 5_000_000;
}

/// Windows per bucket, in batches: a shuffled epoch is cut into buckets of this
/// many batches, each sorted by agent count before it is split into batches.
const BUCKET_BATCHES: usize = 16;

/// The batches of one epoch from a shuffled `order`: windows of similar agent
/// count share a batch, so padding (and the O(N^2) pair work on it) stays small;
/// the batch order is shuffled again with `rng`.
pub fn bucketed_batches(
    set: &WindowSet,
    order: &[usize],
    batch_size: usize,
    rng: &mut impl rand::Rng,
) -> Vec<Vec<usize>> {
    use rand::seq::SliceRandom;
    let mut batches = Vec::with_capacity(order.len().div_ceil(batch_size));
    for bucket in order.chunks(batch_size * BUCKET_BATCHES) {
        let mut bucket = bucket.to_vec();
        bucket.sort_by_key(|&index| set.window(index).n_agents());
        batches.extend(bucket.chunks(batch_size).map(<[usize]>::to_vec));
    }
    batches.shuffle(rng);
    batches
}

/// Loss values of one step, as plain numbers.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepLosses {
    /// The weighted total.
    pub total: f64,
    /// L_Rec.
    pub reconstruction: f64,
    /// L_KL.
    pub kl: f64,
    /// L_SM (unweighted).
    pub smoothness: f64,
    /// L_SH (unweighted).
    pub sharpness: f64,
    /// L_SP (unweighted).
    pub sparsity: f64,
    /// L_IM (unweighted).
    pub membership_information: f64,
    /// The L2 norm of the step's gradient on f_PIM, the membership MLP (0 without a
    /// group branch, as in the warm-up): how much the loss teaches the incidence.
    pub membership_grad_norm: f64,
    /// The L2 norm of the step's gradient on f^2_HG,e, the hyperedge-type head.
    pub hyperedge_type_grad_norm: f64,
}

impl StepLosses {
    fn add(&mut self, other: &Self) {
        self.total += other.total;
        self.reconstruction += other.reconstruction;
        self.kl += other.kl;
        self.smoothness += other.smoothness;
        self.sharpness += other.sharpness;
        self.sparsity += other.sparsity;
        self.membership_information += other.membership_information;
        self.membership_grad_norm += other.membership_grad_norm;
        self.hyperedge_type_grad_norm += other.hyperedge_type_grad_norm;
    }

    fn scaled(&self, factor: f64) -> Self {
        Self {
            total: self.total * factor,
            reconstruction: self.reconstruction * factor,
            kl: self.kl * factor,
            smoothness: self.smoothness * factor,
            sharpness: self.sharpness * factor,
            sparsity: self.sparsity * factor,
            membership_information: self.membership_information * factor,
            membership_grad_norm: self.membership_grad_norm * factor,
            hyperedge_type_grad_norm: self.hyperedge_type_grad_norm * factor,
        }
    }
}

/// The trainer's optimizer: Adam, with per-parameter gradient-norm clipping when `clip > 0`.
pub fn new_optimizer(clip: f64) -> ModuleOptimizer {
    let config = AdamConfig::new();
    let config = match 0.0 < clip {
        true => config.with_grad_clipping(Some(GradientClippingConfig::Norm(clip as f32))),
        false => config,
    };
    config.init()
}

/// How [`train_step`] runs a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Passes {
    /// The whole batch in one forward and backward pass.
    One,
    /// Sub-batches of similar agent counts ([`split::plan`] with this run cost in
    /// padded pairs), their gradients summed before one optimizer step.
    Split {
        /// The fixed cost of a sub-batch, in padded agent pairs.
        run_cost: usize,
    },
}

impl Passes {
    /// What `train.split_batches` asks for.
    pub fn of(options: &TrainConfig) -> Self {
        match options.split_batches {
            true => Self::Split { run_cost: split::RUN_COST_PAIRS },
            false => Self::One,
        }
    }

    /// The window ranges of a batch with these agent counts that [`train_step`] runs as
    /// separate passes, in order (one range covering the batch for [`Passes::One`]).
    pub fn runs(self, n_agents: &[usize]) -> Vec<Range<usize>> {
        match self {
            Self::One => std::iter::once(0..n_agents.len()).collect(),
            Self::Split { run_cost } => split::plan(n_agents, run_cost, split::PARALLEL_RUNS),
        }
    }
}

/// One optimisation step of `model` on `batch` with the branches of `variant`;
/// returns the updated model and the step's losses. With [`Passes::Split`] each
/// sub-batch's loss is scaled by its share of the batch's real agents, so the
/// summed losses and gradients are the whole batch's (the loss divides sums over
/// windows by the batch's real agents, [`loss`]).
pub fn train_step(
    model: RelationalPredictor,
    optimizer: &mut burn::optim::ModuleOptimizer,
    batch: &Batch,
    variant: &ModelConfig,
    lr: f64,
    noise: &mut Noise,
    passes: Passes,
) -> Result<(RelationalPredictor, StepLosses), PredictError> {
    // Replicas (below) must copy drawn parameters, not each draw their own.
    let model = crate::tensor::init::materialised(model);
    let all_agents = batch.n_agents.iter().sum::<usize>().max(1) as f64;
    let pass = |model: &RelationalPredictor, run: Range<usize>, noise: &mut Noise| {
        let part = match run.len() == batch.batch_size {
            true => Cow::Borrowed(batch),
            false => Cow::Owned(batch.select(run)),
        };
        let share = part.n_agents.iter().sum::<usize>().max(1) as f64 / all_agents;
        let (total, losses) = forward(model, &part, variant, noise)?;
        let grads = GradientsParams::from_grads(total.mul_scalar(share).backward(), model);
        Ok::<_, PredictError>((grads, losses.scaled(share)))
    };
    let passes = match passes {
        Passes::One => vec![pass(&model, 0..batch.batch_size, noise)],
        Passes::Split { .. } => {
            // Each run draws from its own stream, forked in run order: the same draws on any thread count.
            let runs: Vec<_> = passes.runs(&batch.n_agents).into_iter().map(|run| (run, noise.fork())).collect();
            // Each run differentiates its own replica of the parameters (the same ParamIds,
            // so the gradients add up on the model): burn-autodiff 0.22 deadlocks when threads
            // run backward on graphs that share leaves (a lock-order inversion between its
            // global graph locator and a graph's own lock).
            runs.into_par_iter().map(|(run, mut noise)| pass(&model.valid().train(), run, &mut noise)).collect()
        }
    };
    let mut accumulator = GradientsAccumulator::<RelationalPredictor>::new();
    let mut losses = StepLosses::default();
    for result in passes {
        let (grads, part) = result?;
        accumulator.accumulate(&model, grads);
        losses.add(&part);
    }
    let grads = accumulator.grads();
    losses.membership_grad_norm = squared_norm(&model.encoder.incidence, &grads).sqrt();
    losses.hyperedge_type_grad_norm = squared_norm(&model.encoder.hyper_edge2, &grads).sqrt();
    let model = optimizer.step(lr, model, grads);
    Ok((model, losses))
}

/// The loss of `model` on `batch` (one soft sample per window): its weighted total,
/// to differentiate, and its terms as numbers.
fn forward(
    model: &RelationalPredictor,
    batch: &Batch,
    variant: &ModelConfig,
    noise: &mut Noise,
) -> Result<(burn::tensor::Tensor<1>, StepLosses), PredictError> {
    let device = training_device();
    let (observed, future, mask) = batch_tensors(batch, &device);
    let input = RolloutInput { observed, mask: mask.clone(), output_sigma: None, kernels: Kernels::Burn };
    let rollout = model.rollout(&input, variant, 1, false, noise);
    let terms = loss(&rollout, future, mask, variant);
    let scalar = |t: &burn::tensor::Tensor<1>| f64::from(t.clone().into_scalar::<f32>());
    let losses = StepLosses {
        total: scalar(&terms.total),
        reconstruction: scalar(&terms.reconstruction),
        kl: scalar(&terms.kl),
        smoothness: scalar(&terms.smoothness),
        sharpness: scalar(&terms.sharpness),
        sparsity: scalar(&terms.sparsity),
        membership_information: scalar(&terms.membership_information),
        ..StepLosses::default()
    };
    if !losses.total.is_finite() {
        return Err(PredictError::Diverged(format!("loss {losses:?}")));
    }
    Ok((terms.total, losses))
}

/// How validation windows of `dataset` are scored: `eval`'s samples and batches, at
/// most `train.max_val_batches` of them (or the dataset's budget), with no difficult subset.
pub fn validation_options(eval: &EvalConfig, train: &TrainConfig, dataset: DatasetName) -> EvalOptions {
    EvalOptions {
        samples: eval.samples,
        batch_size: eval.batch_size,
        max_batches: dataset.eval_batches(Part::Val, train.max_val_batches, eval.batch_size),
        difficult: None,
        output_sigma: eval.output_sigma,
    }
}

/// The random streams of one epoch, drawn by the caller from the run's seed
/// (`streams::SHUFFLE + e`, `TRAIN_NOISE + e`, `VAL_NOISE + e`), so that a resumed run
/// repeats every epoch exactly.
pub struct EpochStreams {
    /// Shuffling and rotation of the training windows.
    pub shuffle: ChaCha8Rng,
    /// Gumbel noise of the training batches.
    pub train_noise: ChaCha8Rng,
    /// Gumbel noise of the validation scoring.
    pub val_noise: ChaCha8Rng,
}

/// What one epoch did.
pub struct EpochReport {
    /// The epoch, 1-based (the step its metrics are logged at).
    pub epoch: usize,
    /// The mean loss terms over its training batches.
    pub means: StepLosses,
    /// Its learning rate.
    pub lr: f64,
    /// Whether it trained the warm-up's reduced model.
    pub warm_up: bool,
    /// The validation scores after it.
    pub scores: Evaluation,
    /// Whether its model is the best so far (see [`PredictorTrainer::best_checkpoint`]).
    pub best: bool,
    /// Seconds it took, validation included.
    pub seconds: f64,
}

/// The predictor's trainer: a model of one config, its optimizer and how far training
/// has come, epoch by epoch, on a training and a validation set. It knows no job: the
/// caller draws each epoch's random streams, counts progress, stores the checkpoints it
/// encodes and logs its reports, so the same loop runs under a worker or in a test.
pub struct PredictorTrainer<'d> {
    options: TrainConfig,
    validation: EvalOptions,
    train: &'d WindowSet,
    val: &'d WindowSet,
    /// The model being trained; taken out only while an epoch trains it, so the
    /// optimizer's steps own its parameters (and may update them in place).
    model: Option<RelationalPredictor>,
    optimizer: ModuleOptimizer,
    header: CheckpointHeader,
    warmup: usize,
    batches: usize,
    eval_device: Device,
    started: Instant,
    seconds_before: f64,
}

impl<'d> PredictorTrainer<'d> {
    /// A fresh model of `config` (parameters drawn with `init_seed`) to be trained on
    /// `train` and selected on `val`, scored as `validation` says ([`validation_options`]).
    /// Run it on the job's pool, so that burn's kernels use the job's threads.
    pub fn new(
        config: &ModelConfig,
        options: &TrainConfig,
        validation: &EvalOptions,
        (train, val): (&'d WindowSet, &'d WindowSet),
        init_seed: u64,
    ) -> Result<Self, PredictError> {
        let device = training_device();
        let model = crate::tensor::init::seeded(&device, init_seed, || RelationalPredictor::new(config, &device));
        let header = CheckpointHeader {
            model: config.clone(),
            epochs_done: 0,
            best_val: None,
            val_curve: Vec::new(),
            train_seconds: 0.0,
        };
        Self::assemble(options, validation, (train, val), model, new_optimizer(options.grad_clip), header)
    }

    /// The trainer a `checkpoint.last.bpk` was written from, refused if it was written for
    /// another model config.
    pub fn resume(
        config: &ModelConfig,
        options: &TrainConfig,
        validation: &EvalOptions,
        (train, val): (&'d WindowSet, &'d WindowSet),
        last_checkpoint: &[u8],
    ) -> Result<Self, PredictError> {
        let restored = checkpoint::decode::<RelationalPredictor>(last_checkpoint, &training_device())?;
        if restored.header.model != *config {
            return Err(PredictError::Resume(
                "the stored checkpoint.last.bpk was written for another model config".into(),
            ));
        }
        let optimizer = match restored.optimizer {
            Some(record) => restore_optimizer::<RelationalPredictor>(new_optimizer(options.grad_clip), record)?,
            None => new_optimizer(options.grad_clip),
        };
        Self::assemble(options, validation, (train, val), restored.model, optimizer, restored.header)
    }

    fn assemble(
        options: &TrainConfig,
        validation: &EvalOptions,
        (train, val): (&'d WindowSet, &'d WindowSet),
        model: RelationalPredictor,
        optimizer: ModuleOptimizer,
        header: CheckpointHeader,
    ) -> Result<Self, PredictError> {
        if train.is_empty() {
            return Err(PredictError::Empty("the training split has no windows".into()));
        }
        if val.is_empty() {
            return Err(PredictError::Empty("the validation split has no windows".into()));
        }
        let warmup = match header.model.has_warm_up() {
            true => options.warmup(),
            false => 0,
        };
        Ok(Self {
            options: options.clone(),
            validation: validation.clone(),
            train,
            val,
            model: Some(model),
            optimizer,
            warmup,
            batches: batch_count(train.len(), options.batch_size, options.max_batches_per_epoch),
            eval_device: training_device().inner(),
            started: Instant::now(),
            seconds_before: header.train_seconds,
            header,
        })
    }

    /// Epochs completed, over all attempts.
    pub fn epochs_done(&self) -> usize {
        self.header.epochs_done
    }

    /// Whether training is over: every epoch of the config done, or stopped early.
    pub fn is_done(&self) -> bool {
        self.options.epochs <= self.header.epochs_done || self.stopped_early()
    }

    /// Whether `patience` epochs have passed since the best validation epoch, so that
    /// training stops before its last epoch.
    pub fn stopped_early(&self) -> bool {
        patience_ran_out(self.options.patience, self.header.best_val, self.header.epochs_done)
    }

    /// Progress units of one epoch: its training batches and its validation batches.
    pub fn units_per_epoch(&self) -> usize {
        self.batches + self.validation.batches(self.val.len())
    }

    /// The header as it stands: epochs done, the best validation score, the curve.
    pub fn header(&self) -> &CheckpointHeader {
        &self.header
    }

    /// The model as trained so far.
    fn model(&self) -> &RelationalPredictor {
        self.model.as_ref().expect("the model is back in place after every epoch")
    }

    /// Trains the next epoch and scores it on the validation set, telling `watch` of
    /// every batch. An error from `watch` (a cancellation) stops the epoch and leaves the
    /// trainer unusable: resume from the last checkpoint.
    pub fn epoch(&mut self, streams: EpochStreams, watch: &mut dyn EpochWatch) -> Result<EpochReport, PredictError> {
        let started = Instant::now();
        let number = self.header.epochs_done;
        let warm_up = number < self.warmup;
        let variant = match warm_up {
            true => self.header.model.warm_up(),
            false => self.header.model.clone(),
        };
        let lr = self.options.lr_at(number);
        let EpochStreams { mut shuffle, train_noise, val_noise } = streams;
        let plan = Epoch { batches: self.batches, variant: &variant, lr };
        let model = self.model.take().expect("the model is back in place after every epoch");
        let streams = (&mut shuffle, train_noise);
        let (model, means) = train_epoch(model, &mut self.optimizer, self.train, &self.options, &plan, streams, watch)?;
        let valid = model.valid();
        self.model = Some(model);
        let mut noise = Noise::new(val_noise);
        let scores =
            evaluate(&valid, self.val, &self.validation, &self.eval_device, &mut noise, &mut || watch.unit_done());
        self.header.epochs_done = number + 1;
        self.header.val_curve.push((scores.overall.min_ade, scores.overall.min_fde));
        self.header.train_seconds = self.seconds_before + self.started.elapsed().as_secs_f64();
        // Warm-up epochs train a reduced model; only the full model competes for "best".
        let eligible = !warm_up || self.options.epochs <= self.warmup;
        let ade = scores.overall.min_ade;
        let best = eligible && ade.is_finite() && self.header.best_val.is_none_or(|(best, _)| ade < best);
        if best {
            self.header.best_val = Some((ade, number + 1));
        }
        let seconds = started.elapsed().as_secs_f64();
        Ok(EpochReport { epoch: number + 1, means, lr, warm_up, scores, best, seconds })
    }

    /// The latest epoch's model in validation mode under the current header, without its
    /// optimizer: `checkpoint.best.bpk` when that epoch's report says `best`.
    pub fn best_checkpoint(&self) -> Result<Vec<u8>, PredictError> {
        Ok(checkpoint::encode(&self.header, &self.model().valid(), None)?)
    }

    /// The model with its optimizer under the current header: `checkpoint.last.bpk`,
    /// which [`PredictorTrainer::resume`] continues from.
    pub fn last_checkpoint(&self) -> Result<Vec<u8>, PredictError> {
        Ok(checkpoint::encode(&self.header, self.model(), Some(&self.optimizer))?)
    }
}

/// What one epoch trains: its batches, the model variant (reduced in warm-up) and
/// learning rate.
struct Epoch<'a> {
    batches: usize,
    variant: &'a ModelConfig,
    lr: f64,
}

/// What a caller learns of an epoch as it runs.
pub trait EpochWatch {
    /// Before each training batch: an error (a cancellation) stops the epoch.
    fn check(&mut self) -> Result<(), PredictError>;
    /// After each training batch and each validation batch.
    fn unit_done(&mut self);
}

/// Watching nothing: every batch goes ahead.
impl EpochWatch for () {
    fn check(&mut self) -> Result<(), PredictError> {
        Ok(())
    }

    fn unit_done(&mut self) {}
}

/// One epoch's training batches, shuffled (and rotated) with the epoch's own random
/// streams (`shuffle`, and the Gumbel noise's). Returns the trained model and the mean
/// loss terms.
fn train_epoch(
    mut model: RelationalPredictor,
    optimizer: &mut ModuleOptimizer,
    train: &WindowSet,
    options: &TrainConfig,
    epoch: &Epoch<'_>,
    (shuffle, noise): (&mut ChaCha8Rng, ChaCha8Rng),
    watch: &mut dyn EpochWatch,
) -> Result<(RelationalPredictor, StepLosses), PredictError> {
    let mut noise = Noise::new(noise);
    let batches = bucketed_batches(train, &epoch_order(train.len(), shuffle), options.batch_size, shuffle);
    let passes = Passes::of(options);
    let (mut batch, mut sums) = (Batch::default(), StepLosses::default());
    for indices in batches.iter().take(epoch.batches) {
        watch.check()?;
        match options.rotate {
            true => batch.fill_rotated(train, indices, shuffle),
            false => batch.fill(train, indices),
        }
        let losses;
        (model, losses) = train_step(model, optimizer, &batch, epoch.variant, epoch.lr, &mut noise, passes)?;
        sums.add(&losses);
        watch.unit_done();
    }
    Ok((model, sums.scaled(1.0 / epoch.batches as f64)))
}

/// Whether `patience` epochs have passed since the best validation epoch (1-based) with
/// `epochs_done` epochs trained; never without a patience or before any epoch was best.
fn patience_ran_out(patience: Option<usize>, best_val: Option<(f64, usize)>, epochs_done: usize) -> bool {
    match (patience, best_val) {
        (Some(patience), Some((_, best_epoch))) => best_epoch + patience <= epochs_done,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::data::Part;
    use crate::predict::fixtures;
    use crate::tensor::init::seeded;

    #[test]
    fn split_batches_train_as_the_whole_batch() {
        // Without noise the runs of a split batch must give the whole batch's losses
        // and gradient: the same model after two Adam steps, for every branch kind.
        let root = fixtures::dataset_root("split-batches");
        let set = fixtures::load(&root, Part::Train);
        let mut indices: Vec<usize> = (0..set.len().min(12)).collect();
        indices.sort_by_key(|&index| set.window(index).n_agents());
        let batch = Batch::assemble(&set, &indices);
        assert!(1 < split::plan(&batch.n_agents, 0, 1).len(), "fixtures have windows of several sizes");
        for preset in [Preset::Full, Preset::Scg, Preset::ScgShg] {
            let config = fixtures::model_config(preset);
            let run = |passes: Passes| {
                let device = training_device();
                // Drawn under the seeding lock: tests beside this one seed burn's one RNG too.
                let mut model = seeded(&device, 11, || RelationalPredictor::new(&config, &device));
                let mut optimizer = new_optimizer(1.0);
                let mut losses = Vec::new();
                for _ in 0..2 {
                    let (next, step) =
                        train_step(model, &mut optimizer, &batch, &config, 5e-3, &mut Noise::silent(), passes)
                            .expect("finite");
                    (model, losses) =
                        (next, [losses, vec![step.total, step.reconstruction, step.kl, step.sparsity]].concat());
                }
                let valid = model.valid();
                let (observed, _, mask) = batch_tensors(&batch, &valid.devices()[0]);
                let input = RolloutInput { observed, mask, output_sigma: None, kernels: Kernels::Burn };
                let means = valid.rollout(&input, &config, 1, true, &mut Noise::silent()).means;
                (losses, means.into_data().try_to_vec::<f32>().expect("f32"))
            };
            let (whole, split) = (run(Passes::One), run(Passes::Split { run_cost: 0 }));
            for (a, b) in whole.0.iter().zip(&split.0) {
                assert!(
                    (a - b).abs() <= 1e-5 * a.abs().max(1.0),
                    "{preset:?}: losses {:?} whole, {:?} split",
                    whole.0,
                    split.0
                );
            }
            let worst = whole.1.iter().zip(&split.1).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            assert!(worst < 1e-4, "{preset:?}: predictions after training differ by {worst}");
            assert!(whole.1.iter().any(|&v| v != 0.0));
        }
    }

    /// Trains `steps` steps of `preset` on one fixed batch and returns the total losses.
    fn losses(preset: Preset, steps: usize) -> Vec<f64> {
        let config = fixtures::model_config(preset);
        step_losses(&config, &format!("falls-{preset:?}"), steps).iter().map(|step| step.total).collect()
    }

    /// Trains `steps` steps of `config` on one fixed batch (the same initial model and
    /// noise for every config) and returns each step's losses.
    fn step_losses(config: &ModelConfig, tag: &str, steps: usize) -> Vec<StepLosses> {
        let root = fixtures::dataset_root(tag);
        let set = fixtures::load(&root, Part::Train);
        let config = config.clone();
        let device = training_device();
        let mut model = seeded(&device, 7, || RelationalPredictor::new(&config, &device));
        let mut optimizer = new_optimizer(1.0);
        let mut noise = Noise::new(ChaCha8Rng::seed_from_u64(3));
        let batch = Batch::assemble(&set, &(0..8).collect::<Vec<_>>());
        let mut out = Vec::new();
        for _ in 0..steps {
            let (next, step) =
                train_step(model, &mut optimizer, &batch, &config, 5e-3, &mut noise, Passes::One).expect("finite");
            model = next;
            out.push(step);
        }
        std::fs::remove_dir_all(&root).expect("clean up");
        out
    }

    /// The memberships learn only when the group branch is on: the warm-up's reduced
    /// model (no hypergraph) sends f_PIM no gradient, the full model does.
    #[test]
    fn the_membership_gradient_is_measured_and_zero_without_the_group_branch() {
        let full = fixtures::model_config(Preset::Full);
        let on = step_losses(&full, "train-grad-on", 1)[0];
        assert!(on.membership_grad_norm > 0.0 && on.hyperedge_type_grad_norm > 0.0, "{on:?}");
        let off = step_losses(&full.warm_up(), "train-grad-off", 1)[0];
        assert_eq!((off.membership_grad_norm, off.hyperedge_type_grad_norm), (0.0, 0.0), "{off:?}");
    }

    /// One term of a step's losses.
    type Term = fn(&StepLosses) -> f64;

    /// The mean of `term` over the last three steps.
    fn tail(steps: &[StepLosses], term: Term) -> f64 {
        steps[steps.len() - 3..].iter().map(term).sum::<f64>() / 3.0
    }

    #[test]
    fn each_regularizer_moves_the_relations_the_way_its_name_says() {
        // The dynamic model without regularizers, then with one at a time, weighed so
        // that 30 steps show the direction its gradient pushes (1; 100 for SM, whose term
        // is a thousandth of the others here); the paper's 0.001 is the presets' default. SM: consecutive relational steps agree more (smaller KL);
        // SH: sharper relations (less entropy); SP: more "no relation" (smaller -log q0);
        // L_IM (beyond the paper): more node-hyperedge mutual information (a lower L_IM).
        let off = ModelConfig {
            smoothness_weight: 0.0,
            sharpness_weight: 0.0,
            sparsity_weight: 0.0,
            membership_information_weight: 0.0,
            ..fixtures::model_config(Preset::DcgDhg)
        };
        let steps = 30;
        let without = step_losses(&off, "regularizers-off", steps);
        let cases: [(&str, ModelConfig, Term); 4] = [
            ("SM", ModelConfig { smoothness_weight: 100.0, ..off.clone() }, |l| l.smoothness),
            ("SH", ModelConfig { sharpness_weight: 1.0, ..off.clone() }, |l| l.sharpness),
            ("SP", ModelConfig { sparsity_weight: 1.0, ..off.clone() }, |l| l.sparsity),
            ("IM", ModelConfig { membership_information_weight: 1.0, ..off.clone() }, |l| l.membership_information),
        ];
        for (name, on, term) in cases {
            let with = step_losses(&on, &format!("regularizers-{name}"), steps);
            let (a, b) = (tail(&with, term), tail(&without, term));
            assert!(a < b, "{name} on: its term ends at {a}, off: {b}");
        }
    }

    fn check_falls(preset: Preset) {
        let losses = losses(preset, 20);
        let first = losses[..3].iter().sum::<f64>() / 3.0;
        let last = losses[losses.len() - 3..].iter().sum::<f64>() / 3.0;
        assert!(last < 0.6 * first, "{preset:?}: loss {first} -> {last} ({losses:?})");
    }

    #[test]
    fn bucketed_batches_cover_the_epoch_once_with_similar_agent_counts() {
        let root = fixtures::dataset_root("buckets");
        let set = fixtures::load(&root, Part::Train);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let order = epoch_order(set.len(), &mut rng);
        let batches = bucketed_batches(&set, &order, 4, &mut rng);
        let mut seen: Vec<usize> = batches.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..set.len()).collect::<Vec<_>>());
        assert_eq!(batches.len(), set.len().div_ceil(4));
        // One bucket holds the whole (small) epoch: batches partition it by agent count.
        let spans: Vec<(usize, usize)> = batches
            .iter()
            .map(|batch| {
                let counts = batch.iter().map(|&i| set.window(i).n_agents());
                (counts.clone().min().expect("non-empty"), counts.max().expect("non-empty"))
            })
            .collect();
        for (a, b) in spans.iter().flat_map(|a| spans.iter().map(move |b| (a, b))) {
            assert!(a.1 <= b.0 || b.1 <= a.0 || a == b, "batches {a:?} and {b:?} overlap in agent counts");
        }
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    #[test]
    fn patience_counts_the_epochs_after_the_best_one() {
        assert!(!patience_ran_out(None, Some((0.5, 1)), 100), "no patience: every epoch");
        assert!(!patience_ran_out(Some(1), None, 100), "no epoch was best yet: go on");
        assert!(!patience_ran_out(Some(3), Some((0.5, 4)), 6), "two epochs since the best");
        assert!(patience_ran_out(Some(3), Some((0.5, 4)), 7), "three epochs since the best");
        assert!(!patience_ran_out(Some(1), Some((0.5, 7)), 7), "the latest epoch was the best");
    }

    #[test]
    fn scg_loss_falls() {
        check_falls(Preset::Scg);
    }

    #[test]
    fn shg_loss_falls() {
        check_falls(Preset::Shg);
    }

    #[test]
    fn scg_shg_loss_falls() {
        check_falls(Preset::ScgShg);
    }

    #[test]
    fn dcg_dhg_loss_falls() {
        check_falls(Preset::DcgDhg);
    }

    #[test]
    fn dcg_dhg_sm_loss_falls() {
        check_falls(Preset::DcgDhgSm);
    }

    #[test]
    fn dcg_dhg_sm_sh_loss_falls() {
        check_falls(Preset::DcgDhgSmSh);
    }

    #[test]
    fn equal_attention_loss_falls() {
        check_falls(Preset::EqualAttention);
    }

    #[test]
    fn full_loss_falls() {
        check_falls(Preset::Full);
    }
}
