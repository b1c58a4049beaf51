//! The simulator's throughput benchmark: environment steps per second for one
//! environment on one thread and for 16 vectorised environments on 2 threads.
//!
//! Cases have 25 humans (5 groups of 5) and 5 obstacles; the robot heads straight for
//! its goal and episodes restart when they end (reset time is included).

use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use super::env::{EnvConfig, EnvError, NavEnv, StepOutcome, VecEnv};
use super::forecast::ConstantVelocity;
use super::geometry::Vec2;

/// What to time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimBenchOptions {
    /// Timed steps of the single environment.
    pub single_steps: u64,
    /// Timed vectorised steps (each steps every environment once).
    pub vec_steps: u64,
    /// Environments in the vectorised run.
    pub n_envs: usize,
    /// Threads of the vectorised run.
    pub threads: usize,
    /// First case seed.
    pub seed: u64,
}

impl Default for SimBenchOptions {
    fn default() -> Self {
        Self { single_steps: 20_000, vec_steps: 2_000, n_envs: 16, threads: 2, seed: 0 }
    }
}

/// Measured throughput.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BenchReport {
    /// Single environment, calling thread: steps per second.
    pub single_env_steps_per_s: f64,
    /// All environments together on the pool: environment steps per second.
    pub vec_env_steps_per_s: f64,
    /// Humans per case.
    pub n_humans: usize,
    /// Obstacles per case.
    pub n_obstacles: usize,
    /// Environments in the vectorised run.
    pub n_envs: usize,
    /// Threads of the vectorised run.
    pub threads: usize,
}

/// The benchmark's environment: the paper's settings with every group of 5 and 5 obstacles.
pub fn bench_config() -> EnvConfig {
    let mut config = EnvConfig::default();
    config.scenario.group_size_min = 5;
    config.scenario.group_size_max = 5;
    config.scenario.obstacles_min = 5;
    config.scenario.obstacles_max = 5;
    config
}

/// Runs both measurements (after a short warm-up each).
///
/// # Panics
/// If the OS refuses threads for the pool.
pub fn bench_env(options: &SimBenchOptions) -> Result<BenchReport, EnvError> {
    let config = bench_config();
    let toward_goal = |o: &StepOutcome| (o.observation.robot.goal - o.observation.robot.position).normalize_or_zero();

    let mut env = NavEnv::new(config.clone(), Arc::new(ConstantVelocity))?;
    let mut outcome = StepOutcome { observation: env.reset(options.seed)?, ..StepOutcome::default() };
    let mut next_seed = options.seed + 1;
    let (n_humans, n_obstacles) = env.world().map(|w| (w.humans.len(), w.obstacles.len())).unwrap_or_default();
    let mut single = |steps: u64| -> Result<(), EnvError> {
        for _ in 0..steps {
            env.step_into(toward_goal(&outcome), &mut outcome)?;
            if outcome.done {
                outcome.observation = env.reset(next_seed)?;
                next_seed += 1;
            }
        }
        Ok(())
    };
    single(options.single_steps / 10)?;
    let started = Instant::now();
    single(options.single_steps)?;
    let single_env_steps_per_s = options.single_steps as f64 / started.elapsed().as_secs_f64();

    let pool = rayon::ThreadPoolBuilder::new().num_threads(options.threads.max(1)).build().expect("threads");
    let mut vec_env = VecEnv::new(config, Arc::new(ConstantVelocity), options.n_envs, options.seed + 1_000_000)?;
    let mut actions: Vec<Vec2> = Vec::with_capacity(options.n_envs);
    let mut vectorised = |steps: u64| -> Result<(), EnvError> {
        for _ in 0..steps {
            actions.clear();
            actions.extend(vec_env.outcomes().iter().map(toward_goal));
            vec_env.step(&actions, &pool)?;
        }
        Ok(())
    };
    vectorised(options.vec_steps / 10)?;
    let started = Instant::now();
    vectorised(options.vec_steps)?;
    let vec_env_steps_per_s = (options.vec_steps * options.n_envs as u64) as f64 / started.elapsed().as_secs_f64();

    Ok(BenchReport {
        single_env_steps_per_s,
        vec_env_steps_per_s,
        n_humans,
        n_obstacles,
        n_envs: options.n_envs,
        threads: options.threads,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_runs_on_full_cases() {
        let options = SimBenchOptions { single_steps: 50, vec_steps: 5, n_envs: 3, threads: 2, seed: 1 };
        let report = bench_env(&options).expect("bench runs");
        assert_eq!((report.n_humans, report.n_obstacles), (25, 5));
        assert!(report.single_env_steps_per_s > 0.0 && report.vec_env_steps_per_s > 0.0);
    }
}
