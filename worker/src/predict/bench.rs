//! The training-throughput benchmark behind `relnav bench predict`: samples/s of one training step.
//! Times the full model of Section IV (DCG + DHG + SM + SH + SP) on ETH-UCY eth, batch 32, with the pool's threads.
//!
//! [`bench_train`] loads the eth training split, builds the model for it, runs
//! `warmup_steps` untimed steps and then `steps` timed ones on the trainer's
//! agent-count-bucketed batches (each: batch
//! assembly with rotation, forward, loss, backward, Adam), and reports the median
//! and spread of the step time. A sample is one window (scene) of the batch; the
//! mean agent count per window is reported with it because cost grows with N^2.
//!
//! With [`PredictBenchOptions::record_batches`] it also keeps a [`BatchDump`]: every batch it
//! trained, warm-up ones marked, as [`Batch::fill_rotated`] produced it, with the model's
//! config and parameter shapes, so that another implementation of the same model can
//! train on exactly these batches (`relnav bench predict --dump-batches PATH`, read by
//! `experiments/anchors/torch_scg.py`). The copy is taken after each step's clock has
//! stopped, and not at all when the option is off.

use std::path::Path;
use std::time::Instant;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::PredictError;
use super::config::{ModelConfig, ModelSection, Preset, TrainConfig};
use super::data::{Batch, DatasetConfig, DatasetName, Part, WindowSet, epoch_order};
use super::model::RelationalPredictor;
use super::nn::Noise;
use super::train::new_optimizer;
use super::train::{Passes, bucketed_batches, train_step};
use crate::tensor::device::training_device;

/// What to time.
#[derive(Debug, Clone)]
pub struct PredictBenchOptions {
    /// The variant (default: the full model).
    pub preset: Preset,
    /// Windows per step (32).
    pub batch_size: usize,
    /// Untimed steps first (3).
    pub warmup_steps: usize,
    /// Timed steps (20).
    pub steps: usize,
    /// Seed of initialisation, shuffling and noise.
    pub seed: u64,
    /// One pass per batch, or crowded batches split (the trainer's default).
    pub passes: Passes,
    /// Keep a copy of every batch trained, warm-up included, in [`TrainBench::batches`]
    /// (off: nothing is copied).
    pub record_batches: bool,
}

impl Default for PredictBenchOptions {
    fn default() -> Self {
        Self {
            preset: Preset::Full,
            batch_size: 32,
            warmup_steps: 3,
            steps: 20,
            seed: 0,
            passes: Passes::of(&TrainConfig::default()),
            record_batches: false,
        }
    }
}

/// The benchmark's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrainBench {
    /// Training windows per second over all timed steps (total windows / total time).
    pub samples_per_second: f64,
    /// Training windows per second at the median step time (large-N batches are rarer but slower).
    pub samples_per_second_at_median: f64,
    /// Median step time, milliseconds.
    pub ms_per_step_median: f64,
    /// 10th percentile of the step time, milliseconds.
    pub ms_per_step_p10: f64,
    /// 90th percentile of the step time, milliseconds.
    pub ms_per_step_p90: f64,
    /// Compute threads (the pool's).
    pub threads: usize,
    /// Windows per step.
    pub batch_size: usize,
    /// Mean agents per window over the timed batches.
    pub mean_agents: f64,
    /// Mean padded agent rows per batch over the timed batches.
    pub mean_max_agents: f64,
    /// Timed steps.
    pub steps: usize,
    /// The variant timed.
    pub preset: Preset,
    /// Whether crowded batches were split ([`Passes::Split`]).
    pub split_batches: bool,
    /// Learnable scalars in the model.
    pub parameters: usize,
    /// Each timed step, in order (not in the JSON figures).
    #[serde(skip)]
    pub per_step: Vec<StepTime>,
    /// The batches trained, with [`PredictBenchOptions::record_batches`] (not in the JSON figures).
    #[serde(skip)]
    pub batches: Option<BatchDump>,
}

/// Every batch one [`bench_train`] trained, in order, and the model it trained: what
/// `relnav bench predict --dump-batches` writes as JSON.
///
/// Buffers are flat and row-major, as in [`Batch`]: `positions` is `[batch_size,
/// max_agents, n_frames, 2]` (the first `obs_len` frames observed, the rest the future
/// the loss compares with), normalised and rotated, zero on padded agents; `mask` is
/// `[batch_size, max_agents]`, 1 for a real agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchDump {
    /// [`BatchDump::FORMAT`].
    pub format: String,
    /// The variant trained.
    pub preset: Preset,
    /// Its resolved config (widths, types, tau, period, horizon, loss weights).
    pub model: ModelConfig,
    /// The windows' source, in words.
    pub dataset: String,
    /// Windows per batch.
    pub batch_size: usize,
    /// Observed frames per track.
    pub obs_len: usize,
    /// Predicted frames per track.
    pub pred_len: usize,
    /// `obs_len + pred_len`.
    pub n_frames: usize,
    /// Untimed steps first.
    pub warmup_steps: usize,
    /// Timed steps after them.
    pub steps: usize,
    /// The benchmark's seed.
    pub seed: u64,
    /// Adam's learning rate.
    pub lr: f64,
    /// burn's per-parameter gradient-norm clip (each tensor's gradient scaled to norm at most this).
    pub grad_clip: f64,
    /// Whether relnav trained each batch in sub-batches ([`DumpedBatch::runs`]).
    pub split_batches: bool,
    /// Learnable scalars in the model.
    pub parameters: usize,
    /// Each parameter tensor, in the model's field order.
    pub parameter_tensors: Vec<ParameterShape>,
    /// The batches, warm-up first.
    pub batches: Vec<DumpedBatch>,
}

impl BatchDump {
    /// The value of [`BatchDump::format`]: bumped when a field changes meaning.
    pub const FORMAT: &'static str = "relnav-bench-batches v1";
}

/// One parameter tensor of the model.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParameterShape {
    /// Its path of field names, `encoder.history.layers.0.weight` (burn's Linear
    /// weights are `[d_input, d_output]`).
    pub name: String,
    /// Its shape.
    pub shape: Vec<usize>,
}

/// One batch of a [`BatchDump`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DumpedBatch {
    /// 0-based step, warm-up steps included.
    pub step: usize,
    /// Whether the step was untimed.
    pub warmup: bool,
    /// Agent rows per window (the largest window's agents).
    pub max_agents: usize,
    /// Real agents per window, `[batch_size]`.
    pub n_agents: Vec<usize>,
    /// The window ranges `[start, end)` relnav trained as separate passes (one range
    /// covering the batch without splitting).
    pub runs: Vec<[usize; 2]>,
    /// Index of each window in the training split, `[batch_size]`.
    pub window_indices: Vec<usize>,
    /// The augmentation angle of each window, radians, `[batch_size]`.
    pub rotations: Vec<f32>,
    /// `[batch_size, max_agents, n_frames, 2]`.
    pub positions: Vec<f32>,
    /// `[batch_size, max_agents]`.
    pub mask: Vec<f32>,
}

impl DumpedBatch {
    fn of(batch: &Batch, step: usize, warmup: bool, passes: Passes) -> Self {
        let runs = passes.runs(&batch.n_agents).into_iter().map(|run| [run.start, run.end]).collect();
        Self {
            step,
            warmup,
            max_agents: batch.max_agents,
            n_agents: batch.n_agents.clone(),
            runs,
            window_indices: batch.window_indices.clone(),
            rotations: batch.rotations.clone(),
            positions: batch.positions.clone(),
            mask: batch.mask.clone(),
        }
    }
}

/// One timed step of [`bench_train`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTime {
    /// Agent rows of the batch (its largest window).
    pub rows: usize,
    /// Sum over windows of n^2 (real agent pairs, self-pairs included).
    pub real_pairs: usize,
    /// windows x rows^2: the pairs of the padded batch.
    pub padded_pairs: usize,
    /// Milliseconds.
    pub ms: f64,
}

/// Times training steps of `options.preset` on ETH-UCY eth under `data_root`,
/// with burn's kernels on `pool`'s threads.
pub fn bench_train(
    data_root: &Path,
    pool: &rayon::ThreadPool,
    options: &PredictBenchOptions,
) -> Result<TrainBench, PredictError> {
    let dataset = DatasetConfig { name: DatasetName::EthUcy, ..DatasetConfig::default() };
    let set = dataset.load(data_root, Part::Train)?;
    let config = ModelSection::preset(options.preset).resolve(DatasetName::EthUcy, 8, 12);
    bench_train_on(&set, "ETH-UCY eth train", &config, pool, options)
}

/// [`bench_train`] on the windows of `set` (named `dataset` in a dump) with a model of `config`.
fn bench_train_on(
    set: &WindowSet,
    dataset: &str,
    config: &ModelConfig,
    pool: &rayon::ThreadPool,
    options: &PredictBenchOptions,
) -> Result<TrainBench, PredictError> {
    if set.len() < options.batch_size {
        return Err(PredictError::Empty(format!("{dataset} has {} windows, fewer than a batch", set.len())));
    }
    pool.install(|| {
        let device = training_device();
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        device.seed(rng.next_u64());
        let mut model = RelationalPredictor::new(config, &device);
        let parameters = model.num_params();
        // The trainer's defaults: its first epoch's learning rate and its gradient clip.
        let TrainConfig { lr, grad_clip, .. } = TrainConfig::default();
        let split_batches = options.passes != Passes::One;
        let mut dump = options.record_batches.then(|| {
            let protocol = set.protocol();
            BatchDump {
                format: BatchDump::FORMAT.to_owned(),
                preset: options.preset,
                model: config.clone(),
                dataset: dataset.to_owned(),
                batch_size: options.batch_size,
                obs_len: protocol.obs_len,
                pred_len: protocol.pred_len,
                n_frames: protocol.n_frames(),
                warmup_steps: options.warmup_steps,
                steps: options.steps,
                seed: options.seed,
                lr,
                grad_clip,
                split_batches,
                parameters,
                parameter_tensors: parameter_shapes(&model),
                batches: Vec::new(),
            }
        });
        let mut optimizer = new_optimizer(grad_clip);
        let mut noise = Noise::new(ChaCha8Rng::seed_from_u64(options.seed + 1));
        let order = epoch_order(set.len(), &mut rng);
        let all = bucketed_batches(set, &order, options.batch_size, &mut rng);
        let mut batches = all.iter().filter(|batch| batch.len() == options.batch_size).cycle();
        let mut batch = Batch::default();
        let (mut times, mut timed, mut agents, mut rows) = (Vec::new(), Vec::new(), 0usize, 0usize);
        for step in 0..options.warmup_steps + options.steps {
            let indices = batches.next().expect("a cycle over at least one batch never ends");
            let started = Instant::now();
            batch.fill_rotated(set, indices, &mut rng);
            let (next, _) = train_step(model, &mut optimizer, &batch, config, lr, &mut noise, options.passes)?;
            model = next;
            let warmup = step < options.warmup_steps;
            if !warmup {
                let ms = started.elapsed().as_secs_f64() * 1e3;
                timed.push(StepTime {
                    rows: batch.max_agents,
                    real_pairs: batch.n_agents.iter().map(|n| n * n).sum(),
                    padded_pairs: batch.batch_size * batch.max_agents * batch.max_agents,
                    ms,
                });
                times.push(ms);
                agents += batch.n_agents.iter().sum::<usize>();
                rows += batch.max_agents;
            }
            // After the clock: the copy is not timed.
            if let Some(dump) = &mut dump {
                dump.batches.push(DumpedBatch::of(&batch, step, warmup, options.passes));
            }
        }
        times.sort_by(f64::total_cmp);
        let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
        let median = at(0.5);
        let steps = times.len().max(1) as f64;
        Ok(TrainBench {
            samples_per_second: steps * options.batch_size as f64 / (times.iter().sum::<f64>() / 1e3),
            samples_per_second_at_median: options.batch_size as f64 / (median / 1e3),
            ms_per_step_median: median,
            ms_per_step_p10: at(0.1),
            ms_per_step_p90: at(0.9),
            threads: rayon::current_num_threads(),
            batch_size: options.batch_size,
            mean_agents: agents as f64 / (steps * options.batch_size as f64),
            mean_max_agents: rows as f64 / steps,
            steps: times.len(),
            preset: options.preset,
            split_batches,
            parameters,
            per_step: timed,
            batches: dump,
        })
    })
}

/// The name and shape of each parameter tensor of `model`, in field order (shapes are
/// read without drawing lazily initialised values).
fn parameter_shapes(model: &RelationalPredictor) -> Vec<ParameterShape> {
    struct Shapes {
        path: Vec<String>,
        tensors: Vec<ParameterShape>,
    }
    impl ModuleVisitor for Shapes {
        fn enter_module(&mut self, name: &str, _container_type: &str) {
            self.path.push(name.to_owned());
        }

        fn exit_module(&mut self, _name: &str, _container_type: &str) {
            self.path.pop();
        }

        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.tensors.push(ParameterShape { name: self.path.join("."), shape: param.lazy_shape().to_vec() });
        }
    }
    let mut shapes = Shapes { path: Vec::new(), tensors: Vec::new() };
    model.visit(&mut shapes);
    shapes.tensors
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::fixtures;

    fn options(record_batches: bool) -> PredictBenchOptions {
        PredictBenchOptions {
            preset: Preset::Scg,
            batch_size: 2,
            warmup_steps: 1,
            steps: 2,
            record_batches,
            ..Default::default()
        }
    }

    #[test]
    fn a_dump_holds_every_batch_trained_and_round_trips_through_json() {
        let root = fixtures::dataset_root("bench-dump");
        let set = fixtures::load(&root, Part::Train);
        let config = fixtures::model_config(Preset::Scg);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a pool");
        let figures = bench_train_on(&set, "fixtures", &config, &pool, &options(true)).expect("trains");
        let dump = figures.batches.clone().expect("recorded");
        let back: BatchDump = serde_json::from_str(&serde_json::to_string(&dump).expect("serializes")).expect("parses");
        assert_eq!(back, dump);

        assert_eq!((dump.format.as_str(), dump.preset, &dump.model), (BatchDump::FORMAT, Preset::Scg, &config));
        assert_eq!((dump.batch_size, dump.obs_len, dump.pred_len), (2, fixtures::OBS, fixtures::PRED));
        assert_eq!(dump.n_frames, fixtures::OBS + fixtures::PRED);
        let warmups: Vec<bool> = dump.batches.iter().map(|batch| batch.warmup).collect();
        assert_eq!(warmups, [true, false, false]);
        let steps: Vec<usize> = dump.batches.iter().map(|batch| batch.step).collect();
        assert_eq!(steps, [0, 1, 2]);
        for batch in &dump.batches {
            let n = batch.max_agents;
            assert_eq!(batch.n_agents.len(), 2);
            assert_eq!(Some(&n), batch.n_agents.iter().max());
            assert_eq!(batch.positions.len(), 2 * n * dump.n_frames * 2);
            assert_eq!((batch.mask.len(), batch.rotations.len(), batch.window_indices.len()), (2 * n, 2, 2));
            for (b, &agents) in batch.n_agents.iter().enumerate() {
                let rows = &batch.mask[b * n..(b + 1) * n];
                assert!(rows.iter().enumerate().all(|(i, &m)| m == f32::from(u8::from(i < agents))), "{rows:?}");
                assert_eq!(set.window(batch.window_indices[b]).n_agents(), agents);
                // Centred on the real agents at the last observed frame; padding is zero.
                let track = dump.n_frames * 2;
                let block = &batch.positions[b * n * track..(b + 1) * n * track];
                let at = (dump.obs_len - 1) * 2;
                let sum = (0..agents)
                    .fold([0.0f32; 2], |s, a| [s[0] + block[a * track + at], s[1] + block[a * track + at + 1]]);
                assert!(sum.iter().all(|v| v.abs() < 1e-4), "centroid sum {sum:?}");
                assert!(block[agents * track..].iter().all(|&v| v == 0.0));
            }
            let covered: Vec<usize> = batch.runs.iter().flat_map(|[start, end]| *start..*end).collect();
            assert_eq!(covered, [0, 1], "runs {:?}", batch.runs);
        }
        let mut names: Vec<&str> = dump.parameter_tensors.iter().map(|tensor| tensor.name.as_str()).collect();
        let counted: usize = dump.parameter_tensors.iter().map(|tensor| tensor.shape.iter().product::<usize>()).sum();
        assert_eq!((counted, dump.parameters), (figures.parameters, figures.parameters));
        let first = &dump.parameter_tensors[0];
        assert_eq!(
            (first.name.as_str(), first.shape.as_slice()),
            ("encoder.history.layers.0.weight", &[4 * config.encoding_horizon, config.hidden][..])
        );
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), dump.parameter_tensors.len(), "parameter names are unique");

        let plain = bench_train_on(&set, "fixtures", &config, &pool, &options(false)).expect("trains");
        assert!(plain.batches.is_none());
        assert_eq!((plain.parameters, plain.steps), (figures.parameters, 2));
        std::fs::remove_dir_all(&root).expect("clean up");
    }
}
