//! `nav.eval`'s config and engine: a robot policy on seeded test cases, the paper's eight
//! navigation metrics overall and per episode (Table VI; metrics of Section VI-B).
//!
//! The job kind itself is `nav::kinds::NavEvalKind`, since a trained navigator (`policy:
//! rl`) needs the network; the simulator stays free of burn and sees it as a [`Navigator`].
//! Episode i draws its case from `ctx.rng(CaseSplit::NavTest.stream(i))` (or `NavVal`
//! with `cases: val`, for tuning); episodes run in parallel on `ctx.pool()` and are
//! gathered in index order, so threads never change results.

use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::dataset::CaseSplit;
use super::env::{EnvConfig, NavEnv, Outcome};
use super::forecast::{ForecastSource, Forecaster};
use super::geometry::Vec2;
use super::metrics::{
    EpisodeRecord, IntrusionRule, collision_rate_pct, group_intrusion_pct, human_collision_rate_pct, intrusion_metrics,
    intrusions, mean_path_length_m, navigation_time_s, obstacle_collision_rate_pct, path_length_m, spread_summary,
    success_rate_pct, timeout_rate_pct,
};
use super::orca::OrcaParams;
use super::policy::{DsoaConfig, DsoaPolicy, OrcaPolicy, Policy, PolicyName};
use super::reward::RewardTerms;
use crate::job::{ArtifactRef, ConfigError, JobContext, JobError, JobOutput, Phase};

/// The config of `nav.eval`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavEvalConfig {
    /// The policy to run: a baseline, or `rl` with `checkpoint`.
    #[serde(default = "NavEvalConfig::default_policy")]
    pub policy: PolicyName,
    /// The trained navigator of `policy: rl`: `{run: ID, artifact: policy.final.bpk}` of a
    /// `nav.train` run (or `{alias, artifact}`), or a checkpoint file on the worker.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<ArtifactRef>,
    /// What the observation's forecasts are (`rl` must be given what it was trained with);
    /// the baselines ignore them, but r_pred_h in `mean_return` uses them.
    #[serde(default)]
    pub forecast: ForecastSource,
    /// Which stream of cases: `test` (reported) or `val` (for tuning).
    #[serde(default)]
    pub cases: EvalCases,
    /// Test episodes (the paper: 500).
    #[serde(default = "NavEvalConfig::default_episodes")]
    pub episodes: u64,
    /// The robot's ORCA settings (policy `orca`): the humans' (CrowdNav++'s) but a
    /// safety space of 0.3 m, the best SR of `experiments/nav-tuning.yaml` on the
    /// validation cases (75.6 % against 74.8 % with 0.15 m; see BENCHMARKS.md).
    #[serde(default = "NavEvalConfig::default_robot_orca")]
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
    /// Episodes drawn as artifacts (none by default; left out of the canonical config then).
    #[serde(default, skip_serializing_if = "RenderSpec::is_off")]
    pub render: RenderSpec,
}

impl Default for NavEvalConfig {
    /// What an empty `nav.eval` config means: every field at its serde default.
    fn default() -> Self {
        Self {
            policy: Self::default_policy(),
            checkpoint: None,
            forecast: ForecastSource::default(),
            cases: EvalCases::default(),
            episodes: Self::default_episodes(),
            orca: Self::default_robot_orca(),
            dsoa: DsoaConfig::default(),
            env: EnvConfig::default(),
            intrusion_horizon: Self::default_intrusion_horizon(),
            intrusion_radius: Self::default_intrusion_radius(),
            render: RenderSpec::default(),
        }
    }
}

/// Which episodes `nav.eval` draws: `episode-I.png` (the whole paths, titled with the
/// outcome and metrics) and, with `gif`, `episode-I.gif`, stored as the run's artifacts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderSpec {
    /// Episode indices, each below `episodes`; at most [`RenderSpec::MAX_EPISODES`].
    #[serde(default)]
    pub episodes: Vec<u64>,
    /// Also an animated GIF of each (slower and larger).
    #[serde(default)]
    pub gif: bool,
    /// Picture height in pixels (480).
    #[serde(default = "RenderSpec::default_pixels")]
    pub pixels: u32,
}

impl Default for RenderSpec {
    fn default() -> Self {
        Self { episodes: Vec::new(), gif: false, pixels: Self::default_pixels() }
    }
}

impl RenderSpec {
    /// The most episodes one run draws.
    pub const MAX_EPISODES: usize = 16;

    fn default_pixels() -> u32 {
        480
    }

    /// Nothing to draw.
    pub fn is_off(&self) -> bool {
        self.episodes.is_empty()
    }

    fn validate(&self, episodes: u64) -> Result<(), ConfigError> {
        if Self::MAX_EPISODES < self.episodes.len() {
            return Err(ConfigError::field("episodes", format!("at most {} episodes are drawn", Self::MAX_EPISODES)));
        }
        if let Some(&past) = self.episodes.iter().find(|&&episode| episodes <= episode) {
            return Err(ConfigError::field("episodes", format!("episode {past} is not below `episodes` ({episodes})")));
        }
        ConfigError::check_range("pixels", self.pixels, 64..=2160)
    }
}

impl NavEvalConfig {
    fn default_policy() -> PolicyName {
        PolicyName::Orca
    }
    fn default_robot_orca() -> OrcaParams {
        OrcaParams { safety_space: 0.3, ..OrcaParams::default() }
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

    /// Checks what serde cannot, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.env.validate().map_err(|err| err.within("env"))?;
        ConfigError::check_range("episodes", self.episodes, 1..=1_000_000)?;
        self.orca.validate().map_err(|err| err.within("orca"))?;
        self.dsoa.validate().map_err(|err| err.within("dsoa"))?;
        ConfigError::check_range("intrusion_horizon", self.intrusion_horizon, 1..=1000)?;
        ConfigError::check_positive("intrusion_radius", self.intrusion_radius, 100.0)?;
        self.env.check_forecast(&self.forecast)?;
        self.render.validate(self.episodes).map_err(|err| err.within("render"))?;
        match (self.policy, &self.checkpoint) {
            (PolicyName::Rl, None) => Err(ConfigError::field("checkpoint", "policy rl needs a nav.train checkpoint")),
            (PolicyName::Rl, Some(path)) if path.is_empty() => {
                Err(ConfigError::field("checkpoint", "must name a checkpoint file"))
            }
            (PolicyName::Orca | PolicyName::Dsoa, Some(_)) => {
                Err(ConfigError::field("checkpoint", "only policy rl reads a checkpoint"))
            }
            _ => Ok(()),
        }
    }

    /// The configured baseline as a [`Navigator`] whose observations carry `forecaster`'s
    /// forecasts; `None` for `rl`, which `nav/` builds.
    pub fn baseline(&self, forecaster: Arc<dyn Forecaster>) -> Option<Navigator> {
        let dt = self.env.world.dt;
        let (orca, dsoa) = (self.orca, self.dsoa);
        let make: Box<MakePolicy> = match self.policy {
            PolicyName::Orca => Box::new(move || Box::new(OrcaPolicy::new(orca, dt))),
            PolicyName::Dsoa => Box::new(move || Box::new(DsoaPolicy::new(dsoa, dt))),
            PolicyName::Rl => return None,
        };
        Some(Navigator { make, forecaster })
    }

    /// The environment the episodes run in: without a forecast, no prediction reward.
    pub fn effective_env(&self) -> EnvConfig {
        self.env.with_forecast(&self.forecast)
    }
}

/// Makes a fresh policy for one episode.
pub type MakePolicy = dyn Fn() -> Box<dyn Policy> + Send + Sync;

/// What drives the robot in an evaluation: a policy per episode and the forecaster whose
/// forecasts the observations carry.
pub struct Navigator {
    /// A fresh policy per episode.
    pub make: Box<MakePolicy>,
    /// The observation's forecaster.
    pub forecaster: Arc<dyn Forecaster>,
}

/// The cases `nav.eval` plays.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalCases {
    /// [`CaseSplit::NavTest`]: the cases results are reported on.
    #[default]
    Test,
    /// [`CaseSplit::NavVal`]: the cases settings are chosen on.
    Val,
}

impl EvalCases {
    /// The case stream of episode `index`.
    pub fn stream(self, index: u64) -> u64 {
        match self {
            Self::Test => CaseSplit::NavTest.stream(index),
            Self::Val => CaseSplit::NavVal.stream(index),
        }
    }

    /// The phase a run is in while it plays these cases.
    pub fn phase(self) -> Phase {
        match self {
            Self::Test => Phase::Test,
            Self::Val => Phase::Validate,
        }
    }
}

/// Plays `config.episodes` episodes of `navigator` and summarises them (`nav.eval`'s run).
pub fn evaluate(config: &NavEvalConfig, navigator: &Navigator, ctx: &JobContext) -> Result<JobOutput, JobError> {
    ctx.begin_phase(config.cases.phase());
    let episodes = config.episodes;
    let played = play(config, navigator, ctx, 0..episodes, &mut |done| ctx.set_progress(done, episodes))?;
    Ok(summarise(config, &played.records, &played.returns, ctx))
}

/// Episodes played, in index order.
#[derive(Debug, Clone, Default)]
pub struct Played {
    /// What the metrics need of each.
    pub records: Vec<EpisodeRecord>,
    /// Each one's undiscounted return.
    pub returns: Vec<f64>,
}

/// Plays the episodes of `indices` of `config.cases` with `navigator` on `ctx.pool()`,
/// 32 at a time, telling `done` how many are finished after each batch.
pub fn play(
    config: &NavEvalConfig,
    navigator: &Navigator,
    ctx: &JobContext,
    indices: std::ops::Range<u64>,
    done: &mut dyn FnMut(u64),
) -> Result<Played, JobError> {
    let count = indices.end.saturating_sub(indices.start) as usize;
    let mut played = Played { records: Vec::with_capacity(count), returns: Vec::with_capacity(count) };
    let batch = 32u64;
    let mut start = indices.start;
    while start < indices.end {
        ctx.check_cancelled()?;
        let end = (start + batch).min(indices.end);
        let results: Vec<Result<(EpisodeRecord, f64), JobError>> = ctx
            .pool()
            .install(|| (start..end).into_par_iter().map(|i| run_episode(config, navigator, ctx, i)).collect());
        for result in results {
            let (record, ret) = result?;
            played.records.push(record);
            played.returns.push(ret);
        }
        done(end - indices.start);
        start = end;
    }
    Ok(played)
}

/// Runs test episode `index` and returns its record and undiscounted return.
pub fn run_episode(
    config: &NavEvalConfig,
    navigator: &Navigator,
    ctx: &JobContext,
    index: u64,
) -> Result<(EpisodeRecord, f64), JobError> {
    let mut env = NavEnv::new(config.effective_env(), navigator.forecaster.clone())
        .map_err(|err| JobError::Input(err.to_string()))?;
    let mut policy = (navigator.make)();
    let mut rng = ctx.rng(config.cases.stream(index));
    let observation = env.reset_with(&mut rng).map_err(|err| JobError::Input(err.to_string()))?;
    record_episode(&mut env, policy.as_mut(), observation, None).map_err(|err| JobError::Failed(err.to_string()))
}

/// The forecasts the robot observed at every state of an episode (for drawing them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ForecastLog {
    /// Forecast steps per state.
    pub steps: usize,
    /// Human slots.
    pub n_humans: usize,
    /// Forecast positions, `[states, steps, n_humans]`.
    pub predicted: Vec<Vec2>,
    /// Whether each slot was visible, `[states, n_humans]`.
    pub visible: Vec<bool>,
}

impl ForecastLog {
    fn push(&mut self, observation: &super::env::Observation) {
        self.n_humans = observation.n_humans;
        self.steps = observation.predicted.len() / observation.n_humans.max(1);
        self.predicted.extend_from_slice(&observation.predicted);
        self.visible.extend_from_slice(&observation.visible);
    }

    /// Slot `human`'s forecast at `state`, if it was visible then.
    pub fn at(&self, state: usize, human: usize) -> Option<impl Iterator<Item = Vec2> + '_> {
        let n = self.n_humans;
        let seen = *self.visible.get(state * n + human)?;
        let rows = self.predicted.get(state * self.steps * n..(state + 1) * self.steps * n)?;
        seen.then(|| rows.chunks_exact(n.max(1)).map(move |row| row[human]))
    }
}

/// Plays one episode from `observation` to its end, recording what the metrics need
/// (and, given a log, the forecasts observed at every state).
pub fn record_episode(
    env: &mut NavEnv,
    policy: &mut dyn Policy,
    observation: super::env::Observation,
    mut forecasts: Option<&mut ForecastLog>,
) -> Result<(EpisodeRecord, f64), super::env::EnvError> {
    policy.reset();
    if let Some(log) = forecasts.as_deref_mut() {
        log.push(&observation);
    }
    let world = env.world().ok_or(super::env::EnvError::NotReset)?;
    let n_humans = world.humans.len();
    let mut robot_positions = vec![world.robot.position];
    let mut human_positions: Vec<_> = world.humans.iter().map(|h| h.position).collect();
    let mut entered = false;
    let mut group_spreads = Vec::new();
    let mut outcome = super::env::StepOutcome { observation, ..Default::default() };
    let mut ret = 0.0;
    let mut reward_terms = RewardTerms::default();
    loop {
        let action = policy.act(&outcome.observation);
        env.step_into(action, &mut outcome)?;
        ret += outcome.reward;
        reward_terms.add(&outcome.reward_terms);
        let world = env.world().ok_or(super::env::EnvError::NotReset)?;
        robot_positions.push(world.robot.position);
        human_positions.extend(world.humans.iter().map(|h| h.position));
        world.group_spreads(&mut group_spreads);
        entered |= outcome.info.in_group_hull;
        if let Some(log) = forecasts.as_deref_mut() {
            log.push(&outcome.observation);
        }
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
        group_spreads,
        reward_terms,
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
    metrics.insert("human_cr_pct".into(), human_collision_rate_pct(&outcomes));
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
    for (term, mean) in RewardTerms::mean(records.iter().map(|r| &r.reward_terms)).reported() {
        metrics.insert(format!("reward_{term}"), mean);
    }
    let spread = spread_summary(records.iter().flat_map(|r| r.group_spreads.iter().copied()));
    if let Some((mean, p95)) = spread {
        metrics.insert("group_spread_mean_m".into(), mean);
        metrics.insert("group_spread_p95_m".into(), p95);
    }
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
                "group_spread_mean_m": spread_summary(r.group_spreads.iter().copied()).map(|s| s.0),
                "return": ret,
            })
        })
        .collect();
    output.details = json!({
        "policy": config.policy,
        "forecast": &config.forecast,
        "cases": config.cases,
        "group_spread_m": spread.map(|(mean, p95)| json!({ "mean": mean, "p95": p95 })),
        "episodes": episodes,
    });
    output
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_config_is_the_empty_one() {
        let empty: NavEvalConfig = serde_json::from_value(serde_json::json!({})).expect("every field has a default");
        assert_eq!(NavEvalConfig::default(), empty);
    }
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
        for name in [
            "sr_pct",
            "cr_pct",
            "human_cr_pct",
            "obstacle_cr_pct",
            "tr_pct",
            "pl_m",
            "itr_pct",
            "gi_pct",
            "episodes",
            "group_spread_mean_m",
            "group_spread_p95_m",
        ] {
            assert!(one.metrics.contains_key(name), "{name} missing: {:?}", one.metrics);
        }
        let m = &one.metrics;
        assert!((m["sr_pct"] + m["cr_pct"] + m["tr_pct"] - 100.0).abs() < 1e-9, "SR + CR + TR: {m:?}");
        assert!((m["human_cr_pct"] + m["obstacle_cr_pct"] - m["cr_pct"]).abs() < 1e-9);
        assert!(m["group_spread_mean_m"] <= m["group_spread_p95_m"]);
        assert_eq!(one.details["episodes"].as_array().map(Vec::len), Some(6));
        // The reward's term means add up to the mean return.
        let terms: Vec<String> = RewardTerms::default().reported().iter().map(|(t, _)| format!("reward_{t}")).collect();
        let sum: f64 = terms.iter().map(|t| m[t]).sum();
        assert!((sum - m["mean_return"]).abs() < 1e-9 * (1.0 + sum.abs()), "{sum} vs {m:?}");
        assert!(m["reward_goal"] != 0.0 && m["reward_terminal"] != 0.0, "{m:?}");
    }

    #[test]
    fn bad_crowd_and_metric_settings_are_refused_naming_the_field() {
        let registry = Registry::standard();
        let kind = registry.get("nav.eval").expect("registered");
        let cases = [
            (json!({ "env": { "gi_hull": { "shape": "positions", "buffer": -0.1 } } }), "env.gi_hull.buffer"),
            (json!({ "env": { "gi_hull": { "shape": "member_discs", "samples": 2 } } }), "env.gi_hull.samples"),
            (
                json!({ "env": { "reward": { "group_hull": { "shape": "positions", "buffer": -1.0 } } } }),
                "env.reward.group_hull.buffer",
            ),
            (
                json!({ "env": { "reward": { "group": { "form": "penalty", "weight": -0.5 } } } }),
                "env.reward.group.weight",
            ),
            (json!({ "env": { "world": { "groups": { "catch_up_ratio": 0.8 } } } }), "env.world.groups.catch_up_ratio"),
            (
                json!({ "env": { "world": { "groups": { "relaxation_time": 0.0 } } } }),
                "env.world.groups.relaxation_time",
            ),
            (json!({ "env": { "scenario": { "formation_gap": -0.2 } } }), "env.scenario.formation_gap"),
            (json!({ "env": { "scenario": { "formation_row_width": 0 } } }), "env.scenario.formation_row_width"),
            (json!({ "env": { "scenario": { "group_circle_radius": 0.9 } } }), "env.scenario.group_circle_radius"),
            (json!({ "cases": "train" }), "cases"),
        ];
        for (config, field) in cases {
            let err = kind.prepare(&config).expect_err(field);
            assert_eq!(err.field.as_deref(), Some(field), "{config}: {err:?}");
        }
    }

    #[test]
    fn validation_and_test_cases_never_share_a_case() {
        use crate::sim::scenario::generate;
        let ctx = JobContext::local(0);
        let scenario = crate::sim::scenario::ScenarioConfig::default();
        let draw = |cases: EvalCases, i: u64| {
            let case = generate(&scenario, &mut ctx.rng(cases.stream(i))).expect("places");
            (case.robot.position.x.to_bits(), case.robot.position.y.to_bits(), case.robot.goal.x.to_bits())
        };
        let test: std::collections::HashSet<_> = (0..500).map(|i| draw(EvalCases::Test, i)).collect();
        assert_eq!(test.len(), 500, "test cases repeat");
        let shared = (0..500).filter(|&i| test.contains(&draw(EvalCases::Val, i))).count();
        assert_eq!(shared, 0, "validation cases among the test cases");
        assert_ne!(EvalCases::Val.stream(0), EvalCases::Test.stream(0));
    }

    #[test]
    fn default_config_is_the_paper_setting() {
        let registry = Registry::standard();
        let prepared = registry.get("nav.eval").unwrap().prepare(&json!({})).unwrap();
        assert_eq!(prepared.canonical["episodes"], 500);
        assert_eq!(prepared.canonical["policy"], "orca");
        assert_eq!(prepared.canonical["cases"], "test");
        assert_eq!(prepared.canonical["env"]["time_limit"], 50.0);
        let err = registry.get("nav.eval").unwrap().prepare(&json!({ "policy": "rrt" })).unwrap_err();
        assert_eq!(err.field.as_deref(), Some("policy"));
    }
}
