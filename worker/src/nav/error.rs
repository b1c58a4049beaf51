//! Why `nav.train` (Section V's recurrent PPO learner) failed: every failure of its parts,
//! each kept apart so the kind can tell bad input from a failure a retry may fix.

use super::features::FeatureError;
use super::gae::GaeError;
use super::ppo::PpoError;
use super::rollout::RolloutError;
use crate::job::ConfigError;
use crate::sim::env::EnvError;
use crate::tensor::checkpoint::CheckpointError;

/// Why training failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A config is invalid.
    #[error("invalid nav.train config: {0}")]
    Config(#[from] ConfigError),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// An observation did not fit the features.
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// The rollout refused its input.
    #[error(transparent)]
    RolloutBuffer(#[from] RolloutError),
    /// GAE refused its parameters.
    #[error(transparent)]
    Gae(#[from] GaeError),
    /// The update failed.
    #[error(transparent)]
    Ppo(#[from] PpoError),
    /// The compute pool could not be built.
    #[error("thread pool: {0}")]
    Pool(String),
    /// A checkpoint could not be written or does not fit.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The forecaster could not be built.
    #[error("forecaster: {0}")]
    Forecaster(String),
    /// A checkpoint cannot be resumed with this config.
    #[error("cannot resume: {0}")]
    Resume(String),
}
