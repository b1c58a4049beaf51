//! The `nav.eval` job kind: runs a robot policy on seeded test cases and reports the
//! paper's eight navigation metrics overall and per episode (Table VI; metrics of Section VI-B).
//!
//! Episode i draws its case from `ctx.rng(CaseSplit::NavTest.stream(i))`; episodes run in
//! parallel on `ctx.pool()` and are gathered in index order, so threads never change results.

use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::dataset::CaseSplit;
use super::env::{EnvConfig, NavEnv, Outcome};
use super::metrics::{
    EpisodeRecord, IntrusionRule, collision_rate_pct, group_intrusion_pct, intrusion_metrics, intrusions,
    mean_path_length_m, navigation_time_s, obstacle_collision_rate_pct, path_length_m, success_rate_pct,
    timeout_rate_pct,
};
use super::orca::OrcaParams;
use super::policy::{DsoaConfig, DsoaPolicy, OrcaPolicy, Policy, PolicyName};
use super::predictor::ConstantVelocity;
use crate::job::{ConfigError, JobContext, JobError, JobKind, JobOutput};

/// The config of `nav.eval`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavEvalConfig {
    /// The baseline to run.
    #[serde(default = "NavEvalConfig::default_policy")]
    pub policy: PolicyName,
    /// Test episodes (the paper: 500).
    #[serde(default = "NavEvalConfig::default_episodes")]
    pub episodes: u64,
    /// The robot's ORCA settings (policy `orca`).
    #[serde(default)]
    pub orca: OrcaParams,
    /// DSOA settings (policy `dsoa`).
    #[serde(default)]
    pub dsoa: DsoaConfig,
    /// Scenario, world, reward and episode settings.
    #[serde(default)]
    pub env: EnvConfig,
    /// Intrusion horizon for ITR and SD, steps (5).
    #[serde(default = "NavEvalConfig::default_intrusion_horizon")]
    pub intrusion_horizon: usize,
    /// Intrusion distance for ITR and SD, metres (0.6).
    #[serde(default = "NavEvalConfig::default_intrusion_radius")]
    pub intrusion_radius: f64,
}

impl NavEvalConfig {
    fn default_policy() -> PolicyName {
        PolicyName::Orca
    }
    fn default_episodes() -> u64 {
        500
    }
    fn default_intrusion_horizon() -> usize {
        5
    }
    fn default_intrusion_radius() -> f64 {
        0.6
    }

    /// A fresh policy of the configured kind.
    pub fn make_policy(&self) -> Box<dyn Policy> {
        match self.policy {
            PolicyName::Orca => Box::new(OrcaPolicy::new(self.orca, self.env.world.dt)),
            PolicyName::Dsoa => Box::new(DsoaPolicy::new(self.dsoa, self.env.world.dt)),
        }
    }
}

/// `nav.eval`: evaluates a baseline policy on the seeded test cases.
pub struct NavEvalKind;

impl JobKind for NavEvalKind {
    const NAME: &'static str = "nav.eval";
    const DESCRIPTION: &'static str =
        "evaluate a robot policy (orca | dsoa) on seeded test cases: SR CR TR NT PL ITR SD GI";
    type Config = NavEvalConfig;

    fn validate(config: &NavEvalConfig) -> Result<(), ConfigError> {
        config.env.validate().map_err(|err| err.within("env"))?;
        if config.episodes == 0 {
            return Err(ConfigError::field("episodes", "must be at least 1"));
        }
        Ok(())
    }

    fn run(config: NavEvalConfig, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let mut records = Vec::with_capacity(config.episodes as usize);
        let mut returns = Vec::with_capacity(config.episodes as usize);
        let batch = 32u64;
        let mut start = 0;
        while start < config.episodes {
            ctx.check_cancelled()?;
            let end = (start + batch).min(config.episodes);
            let results: Vec<Result<(EpisodeRecord, f64), JobError>> =
                ctx.pool().install(|| (start..end).into_par_iter().map(|i| run_episode(&config, ctx, i)).collect());
            for result in results {
                let (record, ret) = result?;
                records.push(record);
                returns.push(ret);
            }
            ctx.set_progress(end, config.episodes);
            start = end;
        }
        Ok(summarise(&config, &records, &returns, ctx))
    }
}

/// Runs test episode `index` and returns its record and undiscounted return.
pub fn run_episode(config: &NavEvalConfig, ctx: &JobContext, index: u64) -> Result<(EpisodeRecord, f64), JobError> {
    let mut env =
        NavEnv::new(config.env.clone(), Arc::new(ConstantVelocity)).map_err(|err| JobError::Input(err.to_string()))?;
    let mut policy = config.make_policy();
    let mut rng = ctx.rng(CaseSplit::NavTest.stream(index));
    let observation = env.reset_with(&mut rng).map_err(|err| JobError::Input(err.to_string()))?;
    record_episode(&mut env, policy.as_mut(), observation).map_err(|err| JobError::Failed(err.to_string()))
}

/// Plays one episode from `observation` to its end, recording what the metrics need.
pub fn record_episode(
    env: &mut NavEnv,
    policy: &mut dyn Policy,
    observation: super::env::Observation,
) -> Result<(EpisodeRecord, f64), super::env::EnvError> {
    policy.reset();
    let world = env.world().ok_or(super::env::EnvError::NotReset)?;
    let n_humans = world.humans.len();
    let mut robot_positions = vec![world.robot.position];
    let mut human_positions: Vec<_> = world.humans.iter().map(|h| h.position).collect();
    let mut entered = false;
    let mut outcome = super::env::StepOutcome { observation, ..Default::default() };
    let mut ret = 0.0;
    loop {
        let action = policy.act(&outcome.observation);
        env.step_into(action, &mut outcome)?;
        ret += outcome.reward;
        let world = env.world().ok_or(super::env::EnvError::NotReset)?;
        robot_positions.push(world.robot.position);
        human_positions.extend(world.humans.iter().map(|h| h.position));
        entered |= outcome.info.in_group_hull;
        if outcome.done {
            break;
        }
    }
    let record = EpisodeRecord {
        outcome: outcome.info.outcome,
        time: outcome.info.time,
        robot_positions,
        n_humans,
        human_positions,
        entered_group_hull: entered,
    };
    Ok((record, ret))
}

fn summarise(config: &NavEvalConfig, records: &[EpisodeRecord], returns: &[f64], ctx: &JobContext) -> JobOutput {
    let rule = IntrusionRule { horizon: config.intrusion_horizon, radius: config.intrusion_radius };
    let outcomes: Vec<Outcome> = records.iter().map(|r| r.outcome).collect();
    let timed: Vec<(Outcome, f64)> = records.iter().map(|r| (r.outcome, r.time)).collect();
    let paths: Vec<&[super::geometry::Vec2]> = records.iter().map(|r| r.robot_positions.as_slice()).collect();
    let entered: Vec<bool> = records.iter().map(|r| r.entered_group_hull).collect();
    let (itr, sd) = intrusion_metrics(records, rule);
    let mut output = JobOutput::default();
    let metrics = &mut output.metrics;
    metrics.insert("episodes".into(), records.len() as f64);
    metrics.insert("sr_pct".into(), success_rate_pct(&outcomes));
    metrics.insert("cr_pct".into(), collision_rate_pct(&outcomes));
    metrics.insert("obstacle_cr_pct".into(), obstacle_collision_rate_pct(&outcomes));
    metrics.insert("tr_pct".into(), timeout_rate_pct(&outcomes));
    if let Some(nt) = navigation_time_s(&timed) {
        metrics.insert("nt_s".into(), nt);
    }
    metrics.insert("pl_m".into(), mean_path_length_m(&paths));
    metrics.insert("itr_pct".into(), itr);
    if let Some(sd) = sd {
        metrics.insert("sd_m".into(), sd);
    }
    metrics.insert("gi_pct".into(), group_intrusion_pct(&entered));
    metrics.insert("mean_return".into(), returns.iter().sum::<f64>() / returns.len().max(1) as f64);
    for (name, value) in output.metrics.iter() {
        ctx.metric(records.len() as u64, name, *value);
    }
    let episodes: Vec<serde_json::Value> = records
        .iter()
        .zip(returns)
        .enumerate()
        .map(|(i, (r, ret))| {
            let (distances, steps) = intrusions(&r.robot_positions, &r.human_positions, r.n_humans, rule);
            let sd = match distances.len() {
                0 => serde_json::Value::Null,
                n => json!(distances.iter().sum::<f64>() / n as f64),
            };
            json!({
                "episode": i,
                "outcome": r.outcome,
                "time_s": r.time,
                "path_m": path_length_m(&r.robot_positions),
                "itr_pct": 100.0 * distances.len() as f64 / steps.max(1) as f64,
                "sd_m": sd,
                "group_intrusion": r.entered_group_hull,
                "return": ret,
            })
        })
        .collect();
    output.details = json!({ "policy": config.policy, "episodes": episodes });
    output
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::Registry;

    fn run(config: serde_json::Value, threads: usize) -> JobOutput {
        let registry = Registry::standard();
        let kind = registry.get("nav.eval").expect("registered");
        let prepared = kind.prepare(&config).expect("valid config");
        kind.run(&prepared.canonical, &JobContext::local_with_threads(11, threads)).expect("runs")
    }

    #[test]
    fn eval_reports_every_metric_and_does_not_depend_on_threads() {
        let one = run(json!({ "policy": "dsoa", "episodes": 6 }), 1);
        let two = run(json!({ "policy": "dsoa", "episodes": 6 }), 2);
        assert_eq!(one, two);
        for name in ["sr_pct", "cr_pct", "obstacle_cr_pct", "tr_pct", "pl_m", "itr_pct", "gi_pct", "episodes"] {
            assert!(one.metrics.contains_key(name), "{name} missing: {:?}", one.metrics);
        }
        let rates =
            one.metrics["sr_pct"] + one.metrics["cr_pct"] + one.metrics["obstacle_cr_pct"] + one.metrics["tr_pct"];
        assert!((rates - 100.0).abs() < 1e-9);
        assert_eq!(one.details["episodes"].as_array().map(Vec::len), Some(6));
    }

    #[test]
    fn default_config_is_the_paper_setting() {
        let registry = Registry::standard();
        let prepared = registry.get("nav.eval").unwrap().prepare(&json!({})).unwrap();
        assert_eq!(prepared.canonical["episodes"], 500);
        assert_eq!(prepared.canonical["policy"], "orca");
        assert_eq!(prepared.canonical["env"]["time_limit"], 50.0);
        let err = registry.get("nav.eval").unwrap().prepare(&json!({ "policy": "rrt" })).unwrap_err();
        assert_eq!(err.field.as_deref(), Some("policy"));
    }
}
