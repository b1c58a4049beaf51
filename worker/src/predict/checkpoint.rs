//! Checkpoints: the model's burnpack record with its config, plus the optimizer and progress for resuming.
//! Stores the trained predictor of Section IV so that `predict.eval` and a resumed `predict.train` can rebuild it.
//!
//! Layout (little-endian): the magic `RELNAVCKPT1\n`, then three length-prefixed
//! (u64) blocks: a JSON [`CheckpointHeader`] (the resolved [`ModelConfig`], epochs
//! done, the best validation score and the curve so far), the model's burnpack
//! record (burn's own format, `Module::into_record`), and the optimizer's
//! burnpack record (empty in a best-model checkpoint). Loading rebuilds the
//! module from the header's config and applies the record, so a checkpoint is
//! self-describing.

use burn::module::Module;
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use serde::{Deserialize, Serialize};

use super::PredictError;
use super::config::ModelConfig;
use super::model::RelationalPredictor;

const MAGIC: &[u8] = b"RELNAVCKPT1\n";

/// What a checkpoint says about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointHeader {
    /// The model's resolved config.
    pub model: ModelConfig,
    /// Epochs completed when it was written.
    pub epochs_done: usize,
    /// The best validation minADE so far, and the epoch (1-based) that reached it.
    pub best_val: Option<(f64, usize)>,
    /// Validation (minADE, minFDE) after each completed epoch.
    pub val_curve: Vec<(f64, f64)>,
    /// Training seconds spent so far, over all attempts.
    pub train_seconds: f64,
}

/// A decoded checkpoint.
pub struct Checkpoint {
    /// Its header.
    pub header: CheckpointHeader,
    /// The model, on the device it was loaded to.
    pub model: RelationalPredictor,
    /// The optimizer's burnpack record, when the checkpoint has one (see [`restore_optimizer`]).
    pub optimizer: Option<Vec<u8>>,
}

/// Encodes `model` (and `optimizer`, for resuming) under `header`.
pub fn encode(
    header: &CheckpointHeader,
    model: &RelationalPredictor,
    optimizer: Option<&ModuleOptimizer>,
) -> Result<Vec<u8>, PredictError> {
    let json = serde_json::to_vec(header).map_err(|err| PredictError::Checkpoint(err.to_string()))?;
    let record = model.clone().into_record().into_bytes().map_err(|err| PredictError::Record(err.to_string()))?;
    let optim = match optimizer {
        Some(optimizer) => optimizer.into_bytes().map_err(|err| PredictError::Record(err.to_string()))?.to_vec(),
        None => Vec::new(),
    };
    Ok(crate::framing::encode(MAGIC, &[json.as_slice(), &record[..], optim.as_slice()]))
}

/// Decodes a checkpoint onto `device` (an autodiff device to continue training).
pub fn decode(bytes: &[u8], device: &Device) -> Result<Checkpoint, PredictError> {
    let (blocks, rest) = split_blocks(bytes, 3)?;
    if !rest.is_empty() {
        return Err(PredictError::Checkpoint("trailing bytes after the optimizer record".into()));
    }
    let header = parse_header(blocks[0])?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(blocks[1].to_vec()))
        .map_err(|err| PredictError::Record(err.to_string()))?;
    let model = RelationalPredictor::new(&header.model, device)
        .try_load_record(record)
        .map_err(|err| PredictError::Record(err.to_string()))?;
    let optimizer = (!blocks[2].is_empty()).then(|| blocks[2].to_vec());
    Ok(Checkpoint { header, model, optimizer })
}

/// Reads only a checkpoint's header (what the model is and how it was trained),
/// without decoding its records.
pub fn header(bytes: &[u8]) -> Result<CheckpointHeader, PredictError> {
    let (blocks, _) = split_blocks(bytes, 1)?;
    parse_header(blocks[0])
}

/// The first `count` length-prefixed blocks after the magic, and what follows them.
fn split_blocks(bytes: &[u8], count: usize) -> Result<(Vec<&[u8]>, &[u8]), PredictError> {
    let names = ["header", "model record", "optimizer record"];
    crate::framing::split(bytes, MAGIC, "relnav checkpoint", &names[..count])
        .map_err(|err| PredictError::Checkpoint(err.0))
}

/// The JSON header block, its model config validated.
fn parse_header(block: &[u8]) -> Result<CheckpointHeader, PredictError> {
    let header: CheckpointHeader =
        serde_json::from_slice(block).map_err(|err| PredictError::Checkpoint(format!("header: {err}")))?;
    header.model.validate().map_err(|err| PredictError::Checkpoint(format!("model config: {err}")))?;
    Ok(header)
}

/// The trainer's optimizer: Adam, with per-parameter gradient-norm clipping when `clip > 0`.
pub fn new_optimizer(clip: f64) -> ModuleOptimizer {
    let config = AdamConfig::new();
    let config = match 0.0 < clip {
        true => config.with_grad_clipping(Some(burn::optim::grad_clipping::GradientClippingConfig::Norm(clip as f32))),
        false => config,
    };
    config.init()
}

/// The trainer's optimizer with the state of a checkpoint's optimizer record.
pub fn restore_optimizer(record: Vec<u8>, clip: f64) -> Result<ModuleOptimizer, PredictError> {
    new_optimizer(clip).from_bytes(Bytes::from_bytes_vec(record)).map_err(|err| PredictError::Record(err.to_string()))
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Distribution, Tensor};

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::fixtures;

    fn header() -> CheckpointHeader {
        CheckpointHeader {
            model: fixtures::model_config(Preset::Full),
            epochs_done: 3,
            best_val: Some((0.5, 2)),
            val_curve: vec![(0.7, 1.2), (0.5, 1.0), (0.6, 1.1)],
            train_seconds: 12.5,
        }
    }

    #[test]
    fn a_checkpoint_round_trips_model_config_and_optimizer() {
        let device = Device::flex().autodiff();
        let model = RelationalPredictor::new(&header().model, &device);
        let optimizer = new_optimizer(1.0);
        let bytes = encode(&header(), &model, Some(&optimizer)).expect("encodes");
        let restored = decode(&bytes, &device).expect("decodes");
        assert_eq!(restored.header, header());
        assert!(restored.optimizer.is_some());
        restore_optimizer(restored.optimizer.expect("present"), 1.0).expect("optimizer record applies");
        // Same parameters: the same encoder output on the same input.
        let window = Tensor::<4>::random([2, 3, 4, 2], Distribution::Default, &device);
        let mask = Tensor::<2>::ones([2, 3], &device);
        let a = model.encoder.pairwise(window.clone(), mask.clone()).edge_logits;
        let b = restored.model.encoder.pairwise(window, mask).edge_logits;
        let diff: f32 = (a - b).abs().max().into_scalar();
        assert_eq!(diff, 0.0);
        let best = encode(&header(), &model.valid(), None).expect("encodes");
        assert!(decode(&best, &device.inner()).expect("decodes").optimizer.is_none());
    }

    #[test]
    fn damaged_checkpoints_are_errors_not_panics() {
        let device = Device::flex();
        let model = RelationalPredictor::new(&header().model, &device);
        let bytes = encode(&header(), &model, None).expect("encodes");
        let check = |bytes: &[u8], needle: &str| match decode(bytes, &device) {
            Ok(_) => panic!("decoded damaged bytes ({needle})"),
            Err(err) => assert!(err.to_string().contains(needle), "{err}"),
        };
        check(b"hello", "bad magic");
        check(&bytes[..bytes.len() - 3], "truncated");
        let mut longer = bytes.clone();
        longer.push(0);
        check(&longer, "trailing bytes");
        // A header for a wider model does not fit the record.
        let mut wide = header();
        wide.model.hidden = 32;
        let json = serde_json::to_vec(&wide).expect("json");
        let old_len = u64::from_le_bytes(bytes[MAGIC.len()..MAGIC.len() + 8].try_into().expect("8 bytes")) as usize;
        let mut swapped = MAGIC.to_vec();
        swapped.extend_from_slice(&(json.len() as u64).to_le_bytes());
        swapped.extend_from_slice(&json);
        swapped.extend_from_slice(&bytes[MAGIC.len() + 8 + old_len..]);
        check(&swapped, "model record");
    }
}
