//! The reinforcement-learning navigator of the paper's Section V: observation features,
//! recurrent PPO (GAE, rollout storage) and, beside them, the policy network.

/// Observation features and attention masks, for one environment and in batches.
pub mod features;
/// Generalised advantage estimation, returns and advantage normalisation.
pub mod gae;
/// Rollout storage and minibatches of whole environment sequences.
pub mod rollout;
