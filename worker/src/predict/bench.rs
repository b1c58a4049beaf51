//! The training-throughput benchmark behind `relnav bench predict`: samples/s of one training step.
//! Times the full model of Section IV (DCG + DHG + SM + SH + SP) on ETH-UCY eth, batch 32, with the pool's threads.
//!
//! [`bench_train`] loads the eth training split, builds the model for it, runs
//! `warmup_steps` untimed steps and then `steps` timed ones on the trainer's
//! agent-count-bucketed batches (each: batch
//! assembly with rotation, forward, loss, backward, Adam), and reports the median
//! and spread of the step time. A sample is one window (scene) of the batch; the
//! mean agent count per window is reported with it because cost grows with N^2.

use std::path::Path;
use std::time::Instant;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::PredictError;
use super::checkpoint::new_optimizer;
use super::config::{ModelSection, Preset, TrainConfig};
use super::data::{Batch, DatasetConfig, DatasetName, Part, epoch_order};
use super::model::Predictor;
use super::nn::Noise;
use super::train::{Passes, bucketed_batches, train_step, training_device};

/// What to time.
#[derive(Debug, Clone)]
pub struct BenchOptions {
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
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            preset: Preset::Full,
            batch_size: 32,
            warmup_steps: 3,
            steps: 20,
            seed: 0,
            passes: Passes::of(&TrainConfig::default()),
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
    options: &BenchOptions,
) -> Result<TrainBench, PredictError> {
    let dataset = DatasetConfig { name: DatasetName::EthUcy, ..DatasetConfig::default() };
    let set = dataset.load(data_root, Part::Train)?;
    if set.len() < options.batch_size {
        return Err(PredictError::Empty(format!("eth train has {} windows, fewer than a batch", set.len())));
    }
    let config = ModelSection::preset(options.preset).resolve(DatasetName::EthUcy, 8, 12);
    pool.install(|| {
        use burn::module::Module;
        let device = training_device();
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        device.seed(rng.next_u64());
        let mut model = Predictor::new(&config, &device);
        let parameters = model.num_params();
        let mut optimizer = new_optimizer(1.0);
        let mut noise = Noise::new(ChaCha8Rng::seed_from_u64(options.seed + 1));
        let order = epoch_order(set.len(), &mut rng);
        let all = bucketed_batches(&set, &order, options.batch_size, &mut rng);
        let mut batches = all.iter().filter(|batch| batch.len() == options.batch_size).cycle();
        let mut batch = Batch::default();
        let (mut times, mut timed, mut agents, mut rows) = (Vec::new(), Vec::new(), 0usize, 0usize);
        for step in 0..options.warmup_steps + options.steps {
            let indices = batches.next().expect("a cycle over at least one batch never ends");
            let started = Instant::now();
            batch.fill_rotated(&set, indices, &mut rng);
            let (next, _) = train_step(model, &mut optimizer, &batch, &config, 1e-3, &mut noise, options.passes)?;
            model = next;
            if options.warmup_steps <= step {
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
            split_batches: options.passes != Passes::One,
            parameters,
            per_step: timed,
        })
    })
}
