//! Job kinds: a typed config plus a run function, and the registry that names them.
//!
//! The registry is the one place where kinds are listed, so the coordinator's
//! validation and the worker's execution can never disagree about a kind's schema.

mod context;
mod error;
mod inputs;
mod progress;
mod registry;
/// Test-only kinds: used by the queue's tests, never offered to users.
pub mod testing;

pub use context::{
    ArtifactStore, CancelFlag, ContextParts, DirArtifacts, JobContext, MemoryArtifacts, MemoryMetrics, MetricSink,
    StopReason, TsvMetrics,
};
pub use error::{ConfigError, JobError};
pub use inputs::{ArtifactInput, ArtifactRef, NamedPath};
pub use progress::{Phase, Progress, Tally, Watcher};
pub use registry::{ErasedKind, Prepared, Registry, canonical_text};

use std::collections::BTreeMap;

use serde::{Serialize, de::DeserializeOwned};

/// Resources a run needs from the worker that claims it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Requires {
    /// Compute threads the run expects; a worker with fewer never claims it.
    #[serde(default = "Requires::default_cpus")]
    pub cpus: u32,
}

impl Requires {
    fn default_cpus() -> u32 {
        1
    }
}

impl Default for Requires {
    fn default() -> Self {
        Self { cpus: Self::default_cpus() }
    }
}

/// What a finished job returns: named scalar figures (what result tables show)
/// and free-form details (per-episode values, curves, paths of artifacts).
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct JobOutput {
    /// Final scalar figures by name, e.g. `"sr": 0.92`; names carry units where they have one.
    pub metrics: BTreeMap<String, f64>,
    /// Anything else worth keeping with the result.
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub details: serde_json::Value,
}

/// A kind of job: a config type with its checks, and the function that runs it.
///
/// Implementations must be deterministic given the config, the context's seed and
/// the machine: all randomness comes from [`JobContext::rng`].
pub trait JobKind: Send + Sync + 'static {
    /// The registry name, dotted by area, e.g. `nav.eval`.
    const NAME: &'static str;
    /// One line for listings.
    const DESCRIPTION: &'static str;
    /// What a config computes, as of which change: bumped when a change alters the
    /// result of an unchanged config (a default, an equation), so that runs made
    /// before it are not reused for it. Part of the deduplication key.
    const REVISION: u32 = 1;
    /// The typed config. It should use `#[serde(deny_unknown_fields)]` and give
    /// every field a default where the paper or its lineage gives one.
    type Config: Serialize + DeserializeOwned + Send + Sync;

    /// Checks what serde cannot (ranges, combinations). The default accepts all.
    fn validate(_config: &Self::Config) -> Result<(), ConfigError> {
        Ok(())
    }

    /// The other runs' artifacts (or files) the config names, for the coordinator to
    /// check and depend on. The default is none.
    fn inputs(_config: &Self::Config) -> Vec<ArtifactInput> {
        Vec::new()
    }

    /// The directories on the worker's host the config names, read in place (a synthetic
    /// dataset's folder), for the coordinator to confine. The default is none.
    fn paths(_config: &Self::Config) -> Vec<NamedPath> {
        Vec::new()
    }

    /// The resources a run with this config needs. The default is one thread.
    fn requires(_config: &Self::Config) -> Requires {
        Requires::default()
    }

    /// Runs the job. It should poll [`JobContext::check_cancelled`] between units
    /// of work and report progress and metrics through the context.
    fn run(config: Self::Config, ctx: &JobContext) -> Result<JobOutput, JobError>;
}
