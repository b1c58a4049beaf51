//! What a `nav.train` run is asked to do (the environment, forecasts, network, PPO, the
//! schedule and the warm start of Section V's learner) and how far it has come.
//!
//! The trainer, the checkpoint codec and the warm start all read these types; keeping
//! them here lets each of those depend on the config without depending on each other.

use serde::{Deserialize, Serialize};

use super::network::{PREDICTED_POSITIONS, PolicyConfig};
use super::ppo::PpoConfig;
use crate::job::ConfigError;
use crate::sim::env::{EnvConfig, Outcome};
use crate::sim::eval::EvalCases;
use crate::sim::forecast::ForecastSource;
use crate::sim::policy::PolicyName;
use crate::sim::reward::RewardTerms;
use crate::sim::scenario::ScenarioConfig;

/// Finished episodes the rates and the mean return are taken over (CrowdNav++: 100).
pub const RECENT_EPISODES: usize = 100;

/// What to train: the environment and its forecasts, the network's sizes, PPO, and the
/// schedule. The reward is `env.reward` (one place, so the two cannot disagree).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavTrainConfig {
    /// The environment.
    #[serde(default)]
    pub env: EnvConfig,
    /// What the observation's forecasts are (constant velocity, a trained predictor or the oracle).
    #[serde(default)]
    pub forecast: ForecastSource,
    /// The network's sizes.
    #[serde(default)]
    pub policy: PolicyConfig,
    /// PPO's hyperparameters.
    #[serde(default)]
    pub ppo: PpoConfig,
    /// Budget, checkpoints, logging and the final evaluation.
    #[serde(default)]
    pub train: TrainSchedule,
    /// Behaviour cloning of a rule-based policy before PPO (ours, on by default;
    /// `warm_start: null` starts from a random network, as CrowdNav++).
    #[serde(default = "NavTrainConfig::default_warm_start")]
    pub warm_start: Option<WarmStart>,
}

impl Default for NavTrainConfig {
    fn default() -> Self {
        Self {
            env: EnvConfig::default(),
            forecast: ForecastSource::default(),
            policy: PolicyConfig::default(),
            ppo: PpoConfig::default(),
            train: TrainSchedule::default(),
            warm_start: Self::default_warm_start(),
        }
    }
}

/// How long to train, how often to checkpoint and log, and how to evaluate at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSchedule {
    /// Env steps to train for, rounded up to whole updates (2e6; CrowdNav++: 2e7).
    pub total_env_steps: u64,
    /// Updates between checkpoints, which are also segment boundaries (50 = 24,000 env steps).
    pub checkpoint_every: u64,
    /// Updates between metric points (1 = every update).
    pub log_every: u64,
    /// Test episodes the final policy is scored on with mean actions (the paper: 500; 0: none).
    pub eval_episodes: u64,
    /// Which cases the final evaluation plays: `test` (reported) or `val` (for choosing
    /// settings, never reported).
    pub eval_cases: EvalCases,
    /// Periodic validation that picks the final policy (ours, on by default; `select:
    /// null` keeps the last update's policy, as CrowdNav++).
    pub select: Option<Selection>,
}

/// Every `every` updates (and after the last) the policy plays `episodes` validation
/// cases with mean actions; the best one seen is the run's final policy. Its cases are
/// validation cases from index [`Selection::FIRST_CASE`] on, never those a final
/// evaluation with `eval_cases: val` plays, so a screen's figures are not the ones chosen on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Selection {
    /// Updates between two validations (400 = 192,000 env steps of the default PPO).
    pub every: u64,
    /// Validation episodes each time (100).
    pub episodes: u64,
}

impl Default for Selection {
    fn default() -> Self {
        Self { every: 400, episodes: 100 }
    }
}

impl Selection {
    /// The first validation case index selection plays: above any final evaluation's.
    pub const FIRST_CASE: u64 = 1 << 20;

    /// Whether 1-based update `update` of `updates` is validated.
    pub fn due(&self, update: u64, updates: u64) -> bool {
        update.is_multiple_of(self.every) || update == updates
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check_range("every", self.every, 1..=1_000_000)?;
        ConfigError::check_range("episodes", self.episodes, 1..=100_000)
    }
}

/// A policy's score on the selection's validation cases at an update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValScore {
    /// The 1-based update after which it was scored.
    pub update: u64,
    /// Env steps taken by then.
    pub env_steps: u64,
    /// Success rate, %.
    pub sr_pct: f64,
    /// Collision rate (humans and obstacles), %.
    pub cr_pct: f64,
    /// Timeout rate, %.
    pub tr_pct: f64,
    /// Mean undiscounted return.
    pub mean_return: f64,
}

impl ValScore {
    /// Whether this score is better than `other`: a higher success rate, then fewer
    /// collisions, then a higher return (the targets rank success first, collisions next);
    /// an equal score is not better, so the earliest of equals is kept.
    pub fn beats(&self, other: &ValScore) -> bool {
        let key = |s: &ValScore| (s.sr_pct, -s.cr_pct, s.mean_return);
        key(self).partial_cmp(&key(other)) == Some(std::cmp::Ordering::Greater)
    }
}

impl Default for TrainSchedule {
    fn default() -> Self {
        Self {
            total_env_steps: 2_000_000,
            checkpoint_every: 50,
            log_every: 1,
            eval_episodes: 500,
            eval_cases: EvalCases::Test,
            select: Some(Selection::default()),
        }
    }
}

impl TrainSchedule {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let limits = [
            ("total_env_steps", self.total_env_steps, 1, 10_000_000_000),
            ("checkpoint_every", self.checkpoint_every, 1, 1_000_000),
            ("log_every", self.log_every, 1, 1_000_000),
            ("eval_episodes", self.eval_episodes, 0, 1_000_000),
        ];
        for (name, value, min, max) in limits {
            if !(min..=max).contains(&value) {
                return Err(ConfigError::field(name, format!("must be in [{min}, {max}]")));
            }
        }
        match &self.select {
            Some(select) => select.validate().map_err(|err| err.within("select")),
            None => Ok(()),
        }
    }
}

impl NavTrainConfig {
    /// The warm start a config gets unless it says `warm_start: null`.
    fn default_warm_start() -> Option<WarmStart> {
        Some(WarmStart::default())
    }

    /// Checks every section, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.env.validate().map_err(|err| err.within("env"))?;
        self.policy.validate().map_err(|err| err.within("policy"))?;
        self.ppo.validate().map_err(|err| err.within("ppo"))?;
        self.train.validate().map_err(|err| err.within("train"))?;
        if let Some(warm) = &self.warm_start {
            warm.validate().map_err(|err| err.within("warm_start"))?;
        }
        if self.env.predict_steps != PREDICTED_POSITIONS {
            let message = format!("must be {PREDICTED_POSITIONS}: the network's entity rows hold that many forecasts");
            return Err(ConfigError::field("env.predict_steps", message));
        }
        self.env.check_forecast(&self.forecast)
    }

    /// The environment episodes run in: without a forecast, no prediction reward.
    pub fn effective_env(&self) -> EnvConfig {
        self.env.with_forecast(&self.forecast)
    }

    /// Env steps per update, `n_envs * n_steps`.
    pub fn steps_per_update(&self) -> u64 {
        (self.ppo.n_envs * self.ppo.n_steps) as u64
    }

    /// Updates the budget buys, `ceil(total_env_steps / steps_per_update)`.
    pub fn updates(&self) -> u64 {
        self.train.total_env_steps.div_ceil(self.steps_per_update())
    }
}

/// How far a trainer has come: what a checkpoint stores besides the network and Adam.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainProgress {
    /// Updates done.
    pub updates: u64,
    /// Env steps taken (all environments).
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// The last [`RECENT_EPISODES`] finished episodes, oldest first.
    pub recent: Vec<EpisodeEnd>,
    /// Seconds spent training, over all attempts.
    pub train_seconds: f64,
    /// What the warm start did, if the config asks for one.
    #[serde(default)]
    pub warm_start: Option<WarmStartReport>,
    /// The best validation score so far, if the schedule selects (its policy is the
    /// run's `policy.best.bpk`).
    #[serde(default)]
    pub selected: Option<ValScore>,
}

/// Entity rows the features need: every human a case can have plus every obstacle.
pub fn max_entities(scenario: &ScenarioConfig) -> usize {
    (scenario.n_groups * scenario.group_size_max + scenario.obstacles_max).max(1)
}

/// A finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEnd {
    /// Its undiscounted return.
    pub ret: f64,
    /// How it ended.
    pub outcome: Outcome,
    /// Its reward summed term by term.
    #[serde(default)]
    pub terms: RewardTerms,
}

/// How the network is warm-started before PPO.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WarmStart {
    /// The rule-based policy imitated, with `nav.eval`'s default settings: `dsoa` or `orca`.
    pub teacher: PolicyName,
    /// Demonstrated env steps over all `ppo.n_envs` environments, rounded up to whole
    /// chunks of `n_envs x time_limit / dt` steps (8,000: 3 chunks of the default env).
    pub demo_env_steps: u64,
    /// Passes over the demonstrations at each fit (16: at 4 the clone is under-fitted,
    /// 32 fit closer without a better policy after PPO; BENCHMARKS stages 7-8).
    pub epochs: usize,
    /// Adam's learning rate for the cloning, its own optimizer (1e-3).
    pub lr: f64,
    /// DAgger rounds after the first fit (0: plain cloning): each round the fitted network
    /// drives (mean actions) on `demo_env_steps` more env steps while the teacher labels
    /// every observation it meets, and the network is fitted again on everything so far
    /// (Ross et al. 2011, with the teacher's share beta = 0 after the first round; 2:
    /// one round leaves the student in states the teacher labels too late, stage 10).
    pub dagger_rounds: usize,
    /// Weight of the critic's squared error, divided by the demonstrated returns' variance
    /// (so 1 - explained variance), against the actor's squared error in m^2/s^2 (0.5).
    pub value_coef: f64,
}

impl Default for WarmStart {
    fn default() -> Self {
        Self {
            teacher: PolicyName::Dsoa,
            demo_env_steps: 8_000,
            dagger_rounds: 2,
            epochs: 16,
            lr: 1e-3,
            value_coef: 0.5,
        }
    }
}

impl WarmStart {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.teacher == PolicyName::Rl {
            return Err(ConfigError::field("teacher", "must be a rule-based policy: dsoa or orca"));
        }
        ConfigError::check_range("demo_env_steps", self.demo_env_steps, 1..=10_000_000)?;
        ConfigError::check_range("dagger_rounds", self.dagger_rounds, 0..=20)?;
        ConfigError::check_range("epochs", self.epochs, 1..=1000)?;
        ConfigError::check_positive("lr", self.lr, 1.0)?;
        ConfigError::check_range("value_coef", self.value_coef, 0.0..=100.0)
    }
}

/// What the warm start did, kept with the trainer's progress.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WarmStartReport {
    /// Env steps demonstrated.
    pub demo_env_steps: u64,
    /// The teacher's success rate over the demonstrated episodes that ended, percent.
    pub teacher_sr_pct: f64,
    /// The network's success rate (mean actions) over the episodes it drove in the last
    /// DAgger round, percent; `None` without DAgger.
    pub student_sr_pct: Option<f64>,
    /// Mean squared action error (m^2/s^2, summed over both axes) over the first epoch.
    pub first_action_mse: f64,
    /// The same over the last epoch.
    pub last_action_mse: f64,
    /// The critic's mean squared error over the last epoch.
    pub last_value_mse: f64,
}
