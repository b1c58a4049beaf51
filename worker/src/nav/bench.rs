//! The learner's throughput benchmark: env steps per second of whole
//! PPO iterations, rollout with a forecaster (constant velocity, or the full relational
//! predictor untrained) and update, on the paper's crowd.
//!
//! Each preset trains from its initial weights with the default `NavTrainConfig` (16 envs
//! x 30 steps, 5 epochs of 2 minibatches); `warmup` iterations run untimed, then the
//! wall time of `iterations` whole iterations is taken, with the rollout's and the
//! update's shares from the trainer's own clocks.

use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use super::config::NavTrainConfig;
use super::network::PolicyConfig;
use super::train::{TrainError, Trainer};
use crate::sim::forecast::Forecaster;

/// What to time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PpoBenchOptions {
    /// Untimed iterations first.
    pub warmup: u64,
    /// Timed iterations.
    pub iterations: u64,
    /// Compute threads.
    pub threads: usize,
    /// Run seed.
    pub seed: u64,
}

impl Default for PpoBenchOptions {
    fn default() -> Self {
        Self { warmup: 1, iterations: 3, threads: 2, seed: 0 }
    }
}

/// Measured throughput of one preset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PpoBenchFigures {
    /// The network preset.
    pub preset: String,
    /// The predictor inside the environment.
    pub predictor: String,
    /// Env steps per second of whole iterations.
    pub env_steps_per_s: f64,
    /// Mean seconds per iteration spent collecting the rollout.
    pub rollout_s_per_iteration: f64,
    /// Mean seconds per iteration spent in the PPO update.
    pub update_s_per_iteration: f64,
    /// Env steps per iteration.
    pub env_steps_per_iteration: u64,
}

/// The forecaster of the benchmark's learned line: an untrained full relational model
/// reading the environment's 5 steps and forecasting 5 (its speed does not depend on its weights).
pub fn untrained_learned_forecaster() -> Result<Arc<dyn Forecaster>, TrainError> {
    let env = crate::sim::env::EnvConfig::default();
    let model =
        crate::predict::serving::untrained(crate::predict::config::Preset::Full, env.history_len, env.predict_steps)
            .map_err(|err| TrainError::Forecaster(err.to_string()))?;
    let learned = super::learned_forecast::LearnedForecaster::new(model, &env).map_err(TrainError::Forecaster)?;
    Ok(Arc::new(learned))
}

/// Times `options.iterations` whole iterations of `preset`'s network with the forecasts of
/// `forecaster` (named `forecast` in the figures).
pub fn bench_ppo(
    preset: &str,
    policy: PolicyConfig,
    forecast: &str,
    forecaster: Arc<dyn Forecaster>,
    options: &PpoBenchOptions,
) -> Result<PpoBenchFigures, TrainError> {
    // PPO's iterations only: the warm start before them is not what this times.
    let mut config = NavTrainConfig { policy, warm_start: None, ..NavTrainConfig::default() };
    config.train.total_env_steps = (options.warmup + options.iterations) * config.steps_per_update();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.max(1))
        .build()
        .map_err(|err| TrainError::Pool(err.to_string()))?;
    // On the pool, as the nav.train kind runs: `threads` bounds the kernels' threads too.
    let (seconds, rollout, update) = pool.install(|| -> Result<_, TrainError> {
        let mut trainer = Trainer::new(config.clone(), options.seed, forecaster, &pool)?;
        for _ in 0..options.warmup {
            trainer.iterate(&pool)?;
        }
        let (mut rollout, mut update) = (0.0, 0.0);
        let started = Instant::now();
        for _ in 0..options.iterations {
            let report = trainer.iterate(&pool)?;
            rollout += report.rollout_seconds;
            update += report.update_seconds;
        }
        Ok((started.elapsed().as_secs_f64(), rollout, update))
    })?;
    let n = options.iterations.max(1) as f64;
    Ok(PpoBenchFigures {
        preset: preset.to_owned(),
        predictor: forecast.to_owned(),
        env_steps_per_s: (options.iterations * config.steps_per_update()) as f64 / seconds.max(f64::MIN_POSITIVE),
        rollout_s_per_iteration: rollout / n,
        update_s_per_iteration: update / n,
        env_steps_per_iteration: config.steps_per_update(),
    })
}
