//! The reinforcement-learning navigator of the paper's Section V: observation features,
//! the attention policy network, its Gaussian actions, and recurrent PPO (GAE, rollouts, loss).
//!
//! Reading order: [`features`] (an observation as network inputs and masks),
//! [`network`] (human-human/obstacle and robot-human/obstacle attention, GRU, heads),
//! [`distribution`], [`rollout`] and [`gae`] (what a rollout stores, advantages),
//! [`loss`] (the clipped PPO objective), [`ppo`] (the update), [`config`] (what a run is
//! asked to do), [`train`] (the training loop),
//! [`checkpoint`], [`navigator`] (the trained network as a simulator policy), [`selection`]
//! (the validation that picks the final policy) and [`kinds`]
//! (`nav.train`, `nav.eval`). Where the paper is silent, CrowdNav++ (RL.md).

/// `relnav bench ppo`: env steps per second of whole PPO iterations.
pub mod bench;
/// Navigator checkpoints: the header type of the shared codec, and how the network is rebuilt.
pub mod checkpoint;
/// What a `nav.train` run is asked to do, and how far it has come.
pub mod config;
/// The diagonal Gaussian over velocity actions: log-probability, entropy, samples.
pub mod distribution;
/// Why `nav.train` failed.
pub mod error;
/// Observation features and attention masks, for one environment and in batches.
pub mod features;
/// Learning curves of `nav.train` runs.
pub mod figures;
/// Generalised advantage estimation, returns and advantage normalisation.
pub mod gae;
/// A warm start by behaviour cloning of DSOA or ORCA before PPO.
pub mod imitation;
/// The job kinds `nav.train` and `nav.eval`.
pub mod kinds;
/// The trained relational predictor as the environment's forecaster.
pub mod learned_forecast;
/// The PPO loss: clipped surrogate, clipped value loss, entropy, approx_kl, clip fraction.
pub mod loss;
/// A trained network as a simulator policy (mean actions), and `nav.eval`'s navigators.
pub mod navigator;
/// The policy network: attention over entities, robot-entity attention, GRU, actor and critic.
pub mod network;
/// Recurrent PPO's update: minibatches of sequences, global gradient clipping, Adam.
pub mod ppo;
/// RolloutBuffer storage and minibatches of whole environment sequences.
pub mod rollout;
/// The periodic validation that picks a run's final policy.
pub mod selection;
/// The training loop: rollouts on a VecEnv, GAE, PPO updates, per-update reports.
pub mod train;
