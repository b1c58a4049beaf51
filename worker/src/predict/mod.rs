//! The relational trajectory predictor (Section IV) and its benchmarks' data and metrics (Section VI-B).
//! It implements the model, its training and evaluation, and the `predict.*` job kinds.
//!
//! [`data`](crate::predict::data) turns ETH-UCY, SDD, NBA and the synthetic crowds into fixed-length
//! multi-agent windows and padded, masked, normalised batches in flat `f32`
//! buffers; [`metrics`](crate::predict::metrics) scores sampled futures with minADE_K / minFDE_K.
//! [`config`] names the paper's variants; [`model`] (with [`encoder`], [`decoder`]
//! and [`nn`]) is the network on burn, generic over the device; [`loss`], [`train`]
//! and [`evaluate`] train and score it; [`kinds`] registers `predict.train` and
//! `predict.eval`; [`bench`] times training steps.

/// Dataset loaders, the window store and the batcher.
pub mod data;
/// Prediction requests and the models the prediction endpoint serves.
pub mod inference;
/// minADE_K / minFDE_K (per agent and Social-GAN joint) and error vs horizon.
pub mod metrics;

/// The adjusted Rand index.
pub mod ari;
/// The training-throughput benchmark.
pub mod bench;
/// Checkpoint encoding with burn's records.
pub mod checkpoint;
/// The `model`, `train` and `eval` config sections and the paper's presets.
pub mod config;
/// Relation-based decoding (Section IV-C).
pub mod decoder;
/// Relational reasoning (Section IV-B).
pub mod encoder;
/// The predictor's error type.
mod error;
/// Evaluation: minADE / minFDE overall, difficult, by horizon; ARI.
pub mod evaluate;
/// The figures of stored runs: curves, incidence heat maps, scenes (Fig. 7-9).
pub mod figures;
/// The argmax memberships' groups scored against the true ones.
pub mod found_groups;
/// Fused CPU kernels for inference (the GRU-CG / GRU-HG step).
pub mod host;
/// The job kinds.
pub mod kinds;
/// The loss terms.
pub mod loss;
/// The whole model and its rollout (Section IV-D).
pub mod model;
/// MLPs, the split pair MLP, Gumbel-softmax, the stacked GRU.
pub mod nn;
/// Serving a trained checkpoint through the prediction endpoint's model trait, and its latency bench.
pub mod serving;
/// Crowded training batches cut into sub-batches with the same loss.
pub mod split;
/// The training loop and checkpoints of a run.
pub mod train;

pub use error::PredictError;

/// Tiny datasets and models for the tests.
#[cfg(test)]
pub(crate) mod fixtures;
