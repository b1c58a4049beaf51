//! The one checkpoint codec of every trained module: the predictor of Section IV and the
//! navigator of Section V, each a JSON header, burn's record of the module and the optimizer's.
//!
//! Layout ([`framing`]): a magic line naming the format and its version, then three
//! length-prefixed blocks: the JSON header (the config the module is rebuilt from, and the
//! training's progress), the module's burnpack record (burn's `Module::into_record`), and the
//! optimizer's record (empty in a checkpoint written for inference). Loading validates the
//! header, builds a fresh module of its shape and applies the record, so a checkpoint is
//! self-describing.

mod framing;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use serde::Serialize;
use serde::de::DeserializeOwned;

const BLOCKS: [&str; 3] = ["header", "model record", "optimizer record"];

/// Why a checkpoint could not be written or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// The bytes are not a checkpoint of this format, or its header is not valid.
    #[error("{what}: {message}")]
    Format {
        /// Which format (`predictor checkpoint`, `navigator checkpoint`).
        what: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A burn record did not encode, or does not fit the module the header describes.
    #[error("{what}'s model record: {message}")]
    Record {
        /// Which format.
        what: &'static str,
        /// burn's error.
        message: String,
    },
}

/// A module that is stored in checkpoints: its header type and how to rebuild it.
pub trait Checkpointed: Module + Clone + Sized {
    /// What a checkpoint says about the module: the config it is built from, and progress.
    type Header: Serialize + DeserializeOwned;
    /// The first bytes of every checkpoint of this format.
    const MAGIC: &'static [u8];
    /// The format's name in errors.
    const WHAT: &'static str;
    /// Refuses a header whose config could not build a module, naming what is wrong.
    fn check(header: &Self::Header) -> Result<(), String>;
    /// A fresh module of the header's shape on `device`.
    fn fresh(header: &Self::Header, device: &Device) -> Self;
}

/// A decoded checkpoint.
pub struct Decoded<M: Checkpointed> {
    /// Its header.
    pub header: M::Header,
    /// The module, on the device it was loaded to.
    pub model: M,
    /// The optimizer's record, when the checkpoint has one (see [`restore_optimizer`]).
    pub optimizer: Option<Vec<u8>>,
}

/// Encodes `model` (and `optimizer`, for resuming) under `header`.
pub fn encode<M: Checkpointed>(
    header: &M::Header,
    model: &M,
    optimizer: Option<&ModuleOptimizer>,
) -> Result<Vec<u8>, CheckpointError> {
    let json = serde_json::to_vec(header).map_err(|err| format_error::<M>(err.to_string()))?;
    let record = model.clone().into_record().into_bytes().map_err(|err| record_error::<M>(err.to_string()))?;
    let optim = match optimizer {
        Some(optimizer) => optimizer.into_bytes().map_err(|err| record_error::<M>(err.to_string()))?.to_vec(),
        None => Vec::new(),
    };
    Ok(framing::encode(M::MAGIC, &[json.as_slice(), &record[..], optim.as_slice()]))
}

/// Decodes a checkpoint onto `device` (an autodiff device to continue training).
pub fn decode<M: Checkpointed>(bytes: &[u8], device: &Device) -> Result<Decoded<M>, CheckpointError> {
    let (blocks, rest) = split::<M>(bytes, BLOCKS.len())?;
    if !rest.is_empty() {
        return Err(format_error::<M>("trailing bytes after the optimizer record".into()));
    }
    let header = parse_header::<M>(blocks[0])?;
    let stored = ModuleRecord::from_bytes(Bytes::from_bytes_vec(blocks[1].to_vec()))
        .map_err(|err| record_error::<M>(err.to_string()))?;
    let model = M::fresh(&header, device).try_load_record(stored).map_err(|err| record_error::<M>(err.to_string()))?;
    let optimizer = (!blocks[2].is_empty()).then(|| blocks[2].to_vec());
    Ok(Decoded { header, model, optimizer })
}

/// Reads only a checkpoint's header, without decoding its records.
pub fn header<M: Checkpointed>(bytes: &[u8]) -> Result<M::Header, CheckpointError> {
    let (blocks, _) = split::<M>(bytes, 1)?;
    parse_header::<M>(blocks[0])
}

/// `optimizer` (fresh, configured as the trainer configures it) with the state of a
/// checkpoint's optimizer record.
pub fn restore_optimizer<M: Checkpointed>(
    optimizer: ModuleOptimizer,
    stored: Vec<u8>,
) -> Result<ModuleOptimizer, CheckpointError> {
    optimizer.from_bytes(Bytes::from_bytes_vec(stored)).map_err(|err| record_error::<M>(err.to_string()))
}

/// The first `count` blocks after `M`'s magic, and what follows them.
fn split<M: Checkpointed>(bytes: &[u8], count: usize) -> Result<(Vec<&[u8]>, &[u8]), CheckpointError> {
    framing::split(bytes, M::MAGIC, M::WHAT, &BLOCKS[..count]).map_err(|err| format_error::<M>(err.0))
}

/// The JSON header block, checked to describe a module that can be built.
fn parse_header<M: Checkpointed>(block: &[u8]) -> Result<M::Header, CheckpointError> {
    let header = serde_json::from_slice(block).map_err(|err| format_error::<M>(format!("header: {err}")))?;
    M::check(&header).map_err(|err| format_error::<M>(format!("config: {err}")))?;
    Ok(header)
}

fn format_error<M: Checkpointed>(message: String) -> CheckpointError {
    CheckpointError::Format { what: M::WHAT, message }
}

fn record_error<M: Checkpointed>(message: String) -> CheckpointError {
    CheckpointError::Record { what: M::WHAT, message }
}
