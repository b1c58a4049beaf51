//! The predictor's checkpoints (Section IV): the resolved model config and the training's
//! progress in the header of the shared codec ([`crate::tensor::checkpoint`]).
//!
//! The magic is `RELNAVCKPT1\n`; the header a JSON [`CheckpointHeader`] (the resolved
//! [`ModelConfig`], epochs done, the best validation score and the curve so far); the
//! optimizer's record is empty in a best-model checkpoint. `predict.eval` and a resumed
//! `predict.train` rebuild the model from the header.

use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use super::config::ModelConfig;
use super::model::RelationalPredictor;
use crate::tensor::checkpoint::Checkpointed;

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

impl Checkpointed for RelationalPredictor {
    type Header = CheckpointHeader;
    const MAGIC: &'static [u8] = b"RELNAVCKPT1\n";
    const WHAT: &'static str = "predictor checkpoint";

    fn check(header: &CheckpointHeader) -> Result<(), String> {
        header.model.validate().map_err(|err| err.to_string())
    }

    fn fresh(header: &CheckpointHeader, device: &Device) -> Self {
        RelationalPredictor::new(&header.model, device)
    }
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use burn::tensor::{Distribution, Tensor};

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::fixtures;
    use crate::predict::train::new_optimizer;
    use crate::tensor::checkpoint::{decode, encode, restore_optimizer};

    const MAGIC: &[u8] = <RelationalPredictor as Checkpointed>::MAGIC;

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
        let restored = decode::<RelationalPredictor>(&bytes, &device).expect("decodes");
        assert_eq!(restored.header, header());
        assert!(restored.optimizer.is_some());
        restore_optimizer::<RelationalPredictor>(new_optimizer(1.0), restored.optimizer.expect("present"))
            .expect("optimizer record applies");
        // Same parameters: the same encoder output on the same input.
        let window = Tensor::<4>::random([2, 3, 4, 2], Distribution::Default, &device);
        let mask = Tensor::<2>::ones([2, 3], &device);
        let a = model.encoder.pairwise(window.clone(), mask.clone()).edge_logits;
        let b = restored.model.encoder.pairwise(window, mask).edge_logits;
        let diff: f32 = (a - b).abs().max().into_scalar();
        assert_eq!(diff, 0.0);
        let best = encode(&header(), &model.valid(), None).expect("encodes");
        assert!(decode::<RelationalPredictor>(&best, &device.inner()).expect("decodes").optimizer.is_none());
    }

    #[test]
    fn damaged_checkpoints_are_errors_not_panics() {
        let device = Device::flex();
        let model = RelationalPredictor::new(&header().model, &device);
        let bytes = encode(&header(), &model, None).expect("encodes");
        let check = |bytes: &[u8], needle: &str| match decode::<RelationalPredictor>(bytes, &device) {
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
