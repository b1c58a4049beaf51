//! Test-only kinds that exercise the queue: sleeping, failing, panicking and
//! producing metrics and artifacts on demand.
//!
//! [`Registry::standard`](crate::job::Registry::standard) never includes them; the
//! binary enables them only behind a hidden flag that the end-to-end tests pass.

use std::time::{Duration, Instant};

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{ConfigError, JobContext, JobError, JobKind, JobOutput};

/// `test.sleep`: waits, optionally fails or panics, and returns `value` plus
/// seeded noise, so result tables have real spread over seeds.
pub struct SleepKind;

/// The config of [`SleepKind`].
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SleepConfig {
    /// Total time to spend, in milliseconds, split over `steps`.
    #[serde(default)]
    pub sleep_ms: u64,
    /// Number of steps; each records the metric `loss`.
    #[serde(default = "SleepConfig::default_steps")]
    pub steps: u32,
    /// The centre of the reported `value`.
    #[serde(default = "SleepConfig::default_value")]
    pub value: f64,
    /// Standard deviation of the seeded noise added to `value`.
    #[serde(default)]
    pub noise: f64,
    /// Attempts up to this number fail with a retryable error.
    #[serde(default)]
    pub fail_attempts: u32,
    /// Every attempt fails with an error that is not retryable.
    #[serde(default)]
    pub fail_permanently: bool,
    /// The first attempt panics.
    #[serde(default)]
    pub panic: bool,
    /// Size of an artifact `blob.bin` to store (0: none).
    #[serde(default)]
    pub artifact_bytes: usize,
    /// Sleeps without looking at cancellation, as a job stuck in a read would.
    #[serde(default)]
    pub ignore_cancel: bool,
}

impl SleepConfig {
    fn default_steps() -> u32 {
        1
    }

    fn default_value() -> f64 {
        1.0
    }
}

impl JobKind for SleepKind {
    const NAME: &'static str = "test.sleep";
    const DESCRIPTION: &'static str = "test only: sleeps, fails on request, reports value + noise";
    type Config = SleepConfig;

    fn validate(config: &SleepConfig) -> Result<(), ConfigError> {
        match config.steps {
            0 => Err(ConfigError::field("steps", "must be at least 1")),
            _ => Ok(()),
        }
    }

    fn run(config: SleepConfig, ctx: &JobContext) -> Result<JobOutput, JobError> {
        if config.panic && ctx.attempt() == 1 {
            panic!("test.sleep was asked to panic");
        }
        if config.fail_permanently {
            return Err(JobError::Input("test.sleep was asked to fail permanently".into()));
        }
        if ctx.attempt() <= config.fail_attempts {
            return Err(JobError::Failed(format!("test.sleep fails attempt {}", ctx.attempt())));
        }
        let step_time = Duration::from_millis(config.sleep_ms / u64::from(config.steps));
        let mut rng = ctx.rng(0);
        for step in 0..config.steps {
            let deadline = Instant::now() + step_time;
            while Instant::now() < deadline {
                if !config.ignore_cancel {
                    ctx.check_cancelled()?;
                }
                std::thread::sleep(Duration::from_millis(5).min(step_time));
            }
            ctx.metric(u64::from(step), "loss", 1.0 / f64::from(step + 1));
            ctx.set_progress(u64::from(step + 1), u64::from(config.steps));
        }
        if config.artifact_bytes > 0 {
            let bytes: Vec<u8> = (0..config.artifact_bytes).map(|i| (i % 251) as u8).collect();
            ctx.put_artifact("blob.bin", &bytes)?;
        }
        // Box-Muller from two uniforms: standard normal noise without another crate.
        let (u1, u2): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random());
        let normal = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        let mut output = JobOutput::default();
        output.metrics.insert("value".into(), config.value + config.noise * normal);
        output.metrics.insert("steps".into(), f64::from(config.steps));
        Ok(output)
    }
}
