//! relnav's compute library: everything a worker runs, and nothing of the queue.
//!
//! A *job kind* ([`job::JobKind`]) pairs a typed, validated config with a run
//! function. The [`job::Registry`] is shared by the coordinator, which validates
//! every config of a sweep before storing it, and by the worker runtime, which
//! executes claimed runs through it. The simulator (the paper's Section V and
//! VI-A) and the relational trajectory predictor (Section IV) are registered here
//! as kinds as they land. The worker process ([`runtime`]) is here too: it claims runs
//! from a coordinator over gRPC (`relnav-proto`) and never depends on the coordinator's
//! crate. Nothing here knows HTTP routes or SQL.
//!
//! ```
//! use relnav_worker::job::{JobContext, Registry};
//! let registry = Registry::with_test_kinds();
//! let kind = registry.get("test.sleep").expect("test kind is registered");
//! let prepared = kind.prepare(&serde_json::json!({ "value": 2.0 })).unwrap();
//! let ctx = JobContext::local(7);
//! let output = kind.run(&prepared.canonical, &ctx).unwrap();
//! assert_eq!(output.metrics["value"], 2.0);
//! ```
#![deny(missing_docs)]

/// The kind contract: job kinds, their registry, and the context a running job sees.
pub mod job;
/// The kinds this build offers ([`job::Registry::standard`]).
pub mod kinds;
/// The worker process: registers with a coordinator, claims runs and executes them.
pub mod runtime;

/// Figures as PNG and SVG: charts, heat maps, scenes, with one palette and one font.
pub mod figure;
/// The learned navigator (Section V): features, attention network, Gaussian actions, recurrent PPO.
pub mod nav;
/// The relational trajectory predictor's data loaders and metrics (Section VI-B).
pub mod predict;
/// The group crowd simulator, navigation environment, metrics and baselines.
pub mod sim;
/// Tensor tools shared by the predictor and the navigator: device, init, fused ops, kernels, gradients, checkpoints.
pub mod tensor;
