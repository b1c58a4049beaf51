//! The relational trajectory predictor's data side: benchmark loaders and metrics.
//! It implements the prediction benchmarks of the paper's Section VI-B (datasets and metrics).
//!
//! [`data`](crate::predict::data) turns ETH-UCY, SDD, NBA and the synthetic crowds into fixed-length
//! multi-agent windows and padded, masked, normalised batches in flat `f32`
//! buffers; [`metrics`](crate::predict::metrics) scores sampled futures with minADE_K / minFDE_K.

/// Dataset loaders, the window store and the batcher.
pub mod data;
/// Prediction requests and the models the prediction endpoint serves.
pub mod inference;
/// minADE_K / minFDE_K (per agent and Social-GAN joint) and error vs horizon.
pub mod metrics;
