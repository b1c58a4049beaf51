//! Navigator checkpoints: the policy network's burnpack record with the training config,
//! plus Adam's state and the trainer's progress for resuming (Section V's PPO learner).
//!
//! Container ([`crate::framing`]): the magic `RELNAVPOLICY1\n`, then a JSON
//! [`PolicyHeader`] (the whole `nav.train` config, so a checkpoint says what network,
//! environment and forecaster it was trained with, and the progress so far), the network's
//! record (burn's `Module::into_record`), and the optimizer's record (empty in a final
//! policy). Loading rebuilds the network from the header's `policy` sizes.

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use serde::{Deserialize, Serialize};

use super::config::{NavTrainConfig, TrainProgress};
use super::network::PolicyNet;

const MAGIC: &[u8] = b"RELNAVPOLICY1\n";
const BLOCKS: [&str; 3] = ["header", "network record", "optimizer record"];

/// Why a checkpoint could not be written or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// The bytes are not a navigator checkpoint.
    #[error("navigator checkpoint: {0}")]
    Format(String),
    /// A burn record did not encode or did not fit the network.
    #[error("navigator checkpoint record: {0}")]
    Record(String),
}

/// What a checkpoint says about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyHeader {
    /// The training config (network sizes, environment, forecast, PPO, budget).
    pub config: NavTrainConfig,
    /// How far training had come.
    pub progress: TrainProgress,
}

/// A decoded checkpoint.
pub struct PolicyCheckpoint {
    /// Its header.
    pub header: PolicyHeader,
    /// The network, on the device it was loaded to.
    pub net: PolicyNet,
    /// The optimizer's record, when the checkpoint has one (see [`restore_optimizer`]).
    pub optimizer: Option<Vec<u8>>,
}

/// Encodes `net` (and `optimizer`, for resuming) under `header`.
pub fn encode(
    header: &PolicyHeader,
    net: &PolicyNet,
    optimizer: Option<&ModuleOptimizer>,
) -> Result<Vec<u8>, CheckpointError> {
    let json = serde_json::to_vec(header).map_err(|err| CheckpointError::Format(err.to_string()))?;
    let record = net.clone().into_record().into_bytes().map_err(|err| CheckpointError::Record(err.to_string()))?;
    let optim = match optimizer {
        Some(optimizer) => optimizer.into_bytes().map_err(|err| CheckpointError::Record(err.to_string()))?.to_vec(),
        None => Vec::new(),
    };
    Ok(crate::framing::encode(MAGIC, &[json.as_slice(), &record[..], optim.as_slice()]))
}

/// Decodes a checkpoint onto `device` (an autodiff device to continue training).
pub fn decode(bytes: &[u8], device: &Device) -> Result<PolicyCheckpoint, CheckpointError> {
    let (blocks, rest) = crate::framing::split(bytes, MAGIC, "navigator checkpoint", &BLOCKS)
        .map_err(|err| CheckpointError::Format(err.0))?;
    if !rest.is_empty() {
        return Err(CheckpointError::Format("trailing bytes after the optimizer record".into()));
    }
    let header = parse_header(blocks[0])?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(blocks[1].to_vec()))
        .map_err(|err| CheckpointError::Record(err.to_string()))?;
    let net = PolicyNet::new(&header.config.policy, device)
        .try_load_record(record)
        .map_err(|err| CheckpointError::Record(err.to_string()))?;
    let optimizer = (!blocks[2].is_empty()).then(|| blocks[2].to_vec());
    Ok(PolicyCheckpoint { header, net, optimizer })
}

/// The header block, its config validated (so the network can be built from it).
fn parse_header(block: &[u8]) -> Result<PolicyHeader, CheckpointError> {
    let header: PolicyHeader =
        serde_json::from_slice(block).map_err(|err| CheckpointError::Format(format!("header: {err}")))?;
    header.config.validate().map_err(|err| CheckpointError::Format(format!("config: {err}")))?;
    Ok(header)
}

/// `optimizer` with the state of a checkpoint's optimizer record.
pub fn restore_optimizer(optimizer: ModuleOptimizer, record: Vec<u8>) -> Result<ModuleOptimizer, CheckpointError> {
    optimizer.from_bytes(Bytes::from_bytes_vec(record)).map_err(|err| CheckpointError::Record(err.to_string()))
}
