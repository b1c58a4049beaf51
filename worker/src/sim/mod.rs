//! The group crowd simulator, the navigation environment, its metrics and the
//! baseline policies (the paper's Sections V and VI-A).
//!
//! Reading order: [`geometry`](crate::sim::geometry), [`orca`](crate::sim::orca) (how humans move), [`groups`](crate::sim::groups), [`world`](crate::sim::world)
//! (one step of everything), [`scenario`](crate::sim::scenario) (the paper's random cases), [`dataset`](crate::sim::dataset)
//! (`crowd.dataset`), [`forecast`](crate::sim::forecast) and [`reward`](crate::sim::reward), [`env`](crate::sim::env) (reset/step, [`VecEnv`](crate::sim::env::VecEnv)),
//! [`metrics`](crate::sim::metrics), [`policy`](crate::sim::policy) (ORCA, DSOA), [`eval`](crate::sim::eval) (`nav.eval`), [`scripted`](crate::sim::scripted) (reward audits), [`render`](crate::sim::render), [`bench`](crate::sim::bench).
//!
//! Everything is deterministic given its seed: cases come from `ChaCha8Rng` streams
//! ([`CaseSplit::stream`](crate::sim::dataset::CaseSplit::stream)), ORCA breaks no tie at random, and parallel work is
//! gathered in index order.

/// The steps-per-second benchmark.
pub mod bench;
/// The `crowd.dataset` job kind and its file format.
pub mod dataset;
/// The navigation environment and its vectorised wrapper.
pub mod env;
/// The `nav.eval` job kind.
pub mod eval;
/// Forecasts of the humans for observations and the prediction reward (none, constant velocity, oracle, pluggable).
pub mod forecast;
/// Vectors, discs and convex hulls over discs.
pub mod geometry;
/// Group behaviour: shared goals and speeds, the pull to the centroid.
pub mod groups;
/// The eight navigation metrics.
pub mod metrics;
/// ORCA with RVO2's semantics.
pub mod orca;
/// The `Policy` trait and the ORCA and DSOA baselines.
pub mod policy;
/// Episode pictures: a PNG of the paths and an animated GIF.
pub mod render;
/// The paper's overall reward and its terms.
pub mod reward;
/// The paper's seeded distribution of cases.
pub mod scenario;
/// Scripted robots that check a reward ranks reaching the goal first.
pub mod scripted;
/// Humans, obstacles and the robot, and one step of all of them.
pub mod world;
