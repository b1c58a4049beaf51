//! Navigator checkpoints (Section V's PPO learner): the whole `nav.train` config and the
//! trainer's progress in the header of the shared codec ([`crate::tensor::checkpoint`]).
//!
//! The magic is `RELNAVPOLICY1\n`; the header a JSON [`PolicyHeader`] (so a checkpoint says
//! what network, environment and forecaster it was trained with, and the progress so far);
//! the optimizer's record is empty in a final policy. Loading rebuilds the network from the
//! header's `policy` sizes.

use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use super::config::{NavTrainConfig, TrainProgress};
use super::network::PolicyNet;
use crate::tensor::checkpoint::Checkpointed;

/// What a checkpoint says about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyHeader {
    /// The training config (network sizes, environment, forecast, PPO, budget).
    pub config: NavTrainConfig,
    /// How far training had come.
    pub progress: TrainProgress,
}

impl Checkpointed for PolicyNet {
    type Header = PolicyHeader;
    const MAGIC: &'static [u8] = b"RELNAVPOLICY1\n";
    const WHAT: &'static str = "navigator checkpoint";

    fn check(header: &PolicyHeader) -> Result<(), String> {
        header.config.validate().map_err(|err| err.to_string())
    }

    fn fresh(header: &PolicyHeader, device: &Device) -> Self {
        PolicyNet::new(&header.config.policy, device)
    }
}
