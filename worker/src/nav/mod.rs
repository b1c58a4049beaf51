//! The learned navigation policy of Section V: the attention network, its action distribution and the PPO loss.
//! Section V "Attention Modules" and "Policy and Value Estimation"; where the paper is silent, CrowdNav++ (RL.md).

pub mod distribution;
pub mod loss;
pub mod network;
