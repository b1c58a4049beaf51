//! The predictor's error type: data, checkpoint and model-record failures.
//! Used by the training, evaluation and benchmark entry points of Section IV / VI-B.
//!
//! [`PredictError`] converts into the job layer's [`JobError`], keeping the
//! distinction between bad input (not retryable) and failures a retry may fix.

use crate::job::JobError;
use crate::predict::data::DataError;
use crate::predict::inference::{InferenceError, RequestError};
use crate::tensor::checkpoint::CheckpointError;

/// Why training, evaluation or a benchmark could not proceed.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// The dataset could not be loaded.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A checkpoint could not be written, or its bytes do not form a predictor checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// A stored checkpoint cannot be resumed with this config.
    #[error("cannot resume: {0}")]
    Resume(String),
    /// A split has no windows where some are needed.
    #[error("{0}")]
    Empty(String),
    /// The loss became NaN or infinite.
    #[error("training diverged: {0}")]
    Diverged(String),
    /// A prediction request was refused by the model's limits.
    #[error("prediction request: {0}")]
    Request(#[from] RequestError),
    /// A model failed while predicting.
    #[error(transparent)]
    Inference(#[from] InferenceError),
    /// The job layer refused (cancellation, artifact storage).
    #[error(transparent)]
    Job(#[from] JobError),
}

impl From<PredictError> for JobError {
    fn from(err: PredictError) -> Self {
        match err {
            PredictError::Job(inner) => inner,
            PredictError::Data(DataError::Io { .. }) => JobError::Failed(err.to_string()),
            PredictError::Data(_)
            | PredictError::Checkpoint(CheckpointError::Format { .. })
            | PredictError::Resume(_)
            | PredictError::Empty(_)
            | PredictError::Request(_) => JobError::Input(err.to_string()),
            PredictError::Checkpoint(CheckpointError::Record { .. })
            | PredictError::Diverged(_)
            | PredictError::Inference(_) => JobError::Failed(err.to_string()),
        }
    }
}
