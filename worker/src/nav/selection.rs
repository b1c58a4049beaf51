//! The periodic validation of a `nav.train` run that picks its final policy: the best
//! success rate on validation cases (Table VI's SR, CR, TR) over the run, not the last.
//!
//! Ours: the paper and CrowdNav++ keep the last update's policy. PPO at a constant step
//! size can lose late in a run what it reached halfway (BENCHMARKS, stage 9), and a
//! policy chosen on validation cases is scored on the test cases all the same.

use std::sync::Arc;

use super::config::{NavTrainConfig, Selection, ValScore};
use super::navigator;
use super::network::PolicyNet;
use crate::job::{JobContext, JobError};
use crate::sim::env::Outcome;
use crate::sim::eval::{EvalCases, NavEvalConfig, play};
use crate::sim::forecast::Forecaster;
use crate::sim::metrics::{collision_rate_pct, success_rate_pct, timeout_rate_pct};
use crate::sim::policy::PolicyName;

/// Where a run stands when it is validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct At {
    /// The 1-based update just done.
    pub update: u64,
    /// Env steps taken by then.
    pub env_steps: u64,
}

/// Scores `net` (inference mode) with mean actions on `select.episodes` validation
/// cases from [`Selection::FIRST_CASE`] on, in the run's environment and forecasts.
pub fn score(
    config: &NavTrainConfig,
    select: &Selection,
    net: PolicyNet,
    forecaster: Arc<dyn Forecaster>,
    at: At,
    ctx: &JobContext,
) -> Result<ValScore, JobError> {
    let eval = NavEvalConfig {
        policy: PolicyName::Rl,
        episodes: select.episodes,
        cases: EvalCases::Val,
        env: config.env.clone(),
        forecast: config.forecast.clone(),
        ..NavEvalConfig::default()
    };
    let navigator = navigator::learned(net, &eval.env, forecaster)?;
    let cases = Selection::FIRST_CASE..Selection::FIRST_CASE + select.episodes;
    let played = play(&eval, &navigator, ctx, cases, &mut |_| {})?;
    let outcomes: Vec<Outcome> = played.records.iter().map(|record| record.outcome).collect();
    Ok(ValScore {
        update: at.update,
        env_steps: at.env_steps,
        sr_pct: success_rate_pct(&outcomes),
        cr_pct: collision_rate_pct(&outcomes),
        tr_pct: timeout_rate_pct(&outcomes),
        mean_return: played.returns.iter().sum::<f64>() / played.returns.len().max(1) as f64,
    })
}
