//! Scripted robots that audit a reward: one that drives to its goal and arrives, four that
//! never arrive; the paper's reward (Section V, Eq. "overall reward") must rank arrival first.
//!
//! A reward whose best policy does not reach the goal trains navigators that wait: every
//! robot below is played on the same cases with the same reward, and [`audit`] reports
//! each one's mean return, undiscounted and discounted at PPO's gamma. The arriving robot
//! runs ORCA toward its goal (it plans around obstacles and the visible humans); the others
//! are kept out of a [`NO_ARRIVAL_RADIUS`] disc around the goal, so none of them can succeed.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::dataset::CaseSplit;
use super::env::{EnvConfig, EnvError, NavEnv, Observation, Outcome};
use super::forecast::Forecaster;
use super::geometry::Vec2;
use super::orca::OrcaParams;
use super::policy::{OrcaPolicy, Policy};

/// The non-arriving robots never come closer to the goal than this, metres (the parking
/// robot stops here: "1 m short").
pub const NO_ARRIVAL_RADIUS: f64 = 1.0;

/// The circling robot's radius around its start, metres.
const CIRCLE_RADIUS: f64 = 1.0;

/// The parking robot has parked once this close to its goal, metres.
const PARKED: f64 = NO_ARRIVAL_RADIUS + 0.25;

/// The drifting (and the parked) robot moves away from visible humans closer than this (centre distance,
/// metres) and stands otherwise: it keeps groups in sight without going near them.
const KEEP_AWAY: f64 = 2.0;

/// One scripted robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Script {
    /// ORCA toward the goal, to the end: the robot every reward must rank first.
    Arrive,
    /// Never moves.
    StandStill,
    /// ORCA toward the goal, stopping [`NO_ARRIVAL_RADIUS`] short of it, then keeping
    /// away from the humans that come near.
    ParkShort,
    /// Circles its start at v_max.
    CircleStart,
    /// Moves away at v_max from the visible humans within [`KEEP_AWAY`], stands otherwise:
    /// what a robot paid for keeping its distance from groups learns to do.
    DriftFromGroups,
}

impl Script {
    /// Every script, the arriving one first.
    pub const ALL: [Script; 5] =
        [Script::Arrive, Script::StandStill, Script::ParkShort, Script::CircleStart, Script::DriftFromGroups];

    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Arrive => "arrive",
            Self::StandStill => "stand_still",
            Self::ParkShort => "park_short",
            Self::CircleStart => "circle_start",
            Self::DriftFromGroups => "drift_from_groups",
        }
    }
}

/// A scripted robot as a [`Policy`].
pub struct ScriptedPolicy {
    script: Script,
    dt: f64,
    orca: OrcaPolicy,
    start: Option<Vec2>,
}

impl ScriptedPolicy {
    /// The robot of `script` for an environment stepping `dt` seconds.
    pub fn new(script: Script, dt: f64) -> Self {
        Self { script, dt, orca: OrcaPolicy::new(OrcaParams::default(), dt), start: None }
    }

    fn wanted(&mut self, observation: &Observation) -> Vec2 {
        let robot = &observation.robot;
        let start = *self.start.get_or_insert(robot.position);
        match self.script {
            Script::Arrive => self.orca.act(observation),
            Script::ParkShort => match (robot.goal - robot.position).length() < PARKED {
                true => keep_away(observation),
                false => self.orca.act(observation),
            },
            Script::StandStill => Vec2::ZERO,
            Script::CircleStart => {
                // Tangent to the circle, with a pull back onto it.
                let from = robot.position - start;
                let radial = if from.length() > 1e-9 { from / from.length() } else { Vec2::new(1.0, 0.0) };
                let tangent = Vec2::new(-radial.y, radial.x);
                (tangent + radial * (CIRCLE_RADIUS - from.length())).clamp_length_max(1.0) * robot.v_max
            }
            Script::DriftFromGroups => keep_away(observation),
        }
    }
}

/// Away at v_max from the visible humans within [`KEEP_AWAY`] (each weighted by its
/// inverse squared distance); zero when none is that close.
fn keep_away(observation: &Observation) -> Vec2 {
    let robot = &observation.robot;
    let away = (0..observation.n_humans).filter(|&i| observation.visible[i]).fold(Vec2::ZERO, |sum, i| {
        let from = robot.position - observation.human_positions[i];
        match from.length() < KEEP_AWAY {
            true => sum + from / from.length().max(0.1).powi(2),
            false => sum,
        }
    });
    match away.length() > 1e-9 {
        true => away / away.length() * robot.v_max,
        false => Vec2::ZERO,
    }
}

impl Policy for ScriptedPolicy {
    fn reset(&mut self) {
        self.start = None;
        self.orca.reset();
    }

    fn act(&mut self, observation: &Observation) -> Vec2 {
        let action = self.wanted(observation).clamp_length_max(observation.robot.v_max);
        let robot = &observation.robot;
        let next = robot.position + action * self.dt;
        match self.script != Script::Arrive && (robot.goal - next).length() < NO_ARRIVAL_RADIUS {
            true => Vec2::ZERO,
            false => action,
        }
    }
}

/// One robot's returns over the audited cases.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScriptReturns {
    /// The robot.
    pub script: Script,
    /// Mean undiscounted return.
    pub mean_return: f64,
    /// Mean return discounted at the audit's gamma.
    pub mean_discounted_return: f64,
    /// Episodes that reached the goal, percent.
    pub success_pct: f64,
}

/// Plays every [`Script`] on validation cases `0..cases` of `env` (the stream `nav.eval`
/// with `cases: val` and seed 0 draws) and returns their mean returns, in
/// [`Script::ALL`]'s order; `gamma` discounts per step.
pub fn audit(
    env: &EnvConfig,
    forecaster: Arc<dyn Forecaster>,
    cases: u64,
    gamma: f64,
) -> Result<Vec<ScriptReturns>, EnvError> {
    Script::ALL.iter().map(|&script| audit_script(env, forecaster.clone(), script, cases, gamma)).collect()
}

fn audit_script(
    env: &EnvConfig,
    forecaster: Arc<dyn Forecaster>,
    script: Script,
    cases: u64,
    gamma: f64,
) -> Result<ScriptReturns, EnvError> {
    let episodes: Vec<(f64, f64, bool)> = (0..cases)
        .into_par_iter()
        .map(|case| play(env, forecaster.clone(), script, case, gamma))
        .collect::<Result<_, _>>()?;
    let n = episodes.len().max(1) as f64;
    Ok(ScriptReturns {
        script,
        mean_return: episodes.iter().map(|e| e.0).sum::<f64>() / n,
        mean_discounted_return: episodes.iter().map(|e| e.1).sum::<f64>() / n,
        success_pct: 100.0 * episodes.iter().filter(|e| e.2).count() as f64 / n,
    })
}

/// One episode: (return, discounted return, reached the goal).
fn play(
    config: &EnvConfig,
    forecaster: Arc<dyn Forecaster>,
    script: Script,
    case: u64,
    gamma: f64,
) -> Result<(f64, f64, bool), EnvError> {
    let mut env = NavEnv::new(config.clone(), forecaster)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    rng.set_stream(CaseSplit::NavVal.stream(case));
    let mut observation = env.reset_with(&mut rng)?;
    let mut policy = ScriptedPolicy::new(script, config.world.dt);
    let (mut ret, mut discounted, mut weight) = (0.0, 0.0, 1.0);
    loop {
        let outcome = env.step(policy.act(&observation))?;
        ret += outcome.reward;
        discounted += weight * outcome.reward;
        weight *= gamma;
        if outcome.done {
            return Ok((ret, discounted, outcome.info.outcome == Outcome::Success));
        }
        observation = outcome.observation;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::forecast::ConstantVelocity;
    use crate::sim::reward::GroupReward;

    const CASES: u64 = 48;
    const GAMMA: f64 = 0.99;

    fn audited(env: &EnvConfig) -> Vec<ScriptReturns> {
        let returns = audit(env, Arc::new(ConstantVelocity), CASES, GAMMA).expect("the audit runs");
        for r in &returns {
            eprintln!(
                "{:18} return {:7.2} discounted {:7.2} SR {:5.1} %",
                r.script.name(),
                r.mean_return,
                r.mean_discounted_return,
                r.success_pct
            );
        }
        returns
    }

    /// The robots that never arrive, each against the arriving one; `None` when the reward
    /// ranks arrival first, undiscounted and discounted.
    fn first_outranking(returns: &[ScriptReturns]) -> Option<ScriptReturns> {
        let arrive = returns[0];
        returns[1..].iter().copied().find(|other| {
            other.mean_return >= arrive.mean_return || other.mean_discounted_return >= arrive.mean_discounted_return
        })
    }

    #[test]
    fn scripted_robots_arrive_only_when_asked_to() {
        let returns = audited(&EnvConfig::default());
        assert!(returns[0].success_pct > 50.0, "ORCA arrives in most cases: {returns:?}");
        assert!(returns[1..].iter().all(|r| r.success_pct == 0.0), "{returns:?}");
    }

    #[test]
    fn the_default_reward_ranks_arrival_first() {
        let returns = audited(&EnvConfig::default());
        assert_eq!(first_outranking(&returns), None, "{returns:?}");
    }

    /// The paper's literal r_group pays for every step spent outside a group's hull, so a
    /// robot that keeps away from groups earns more than one that arrives: the audit sees it.
    #[test]
    fn the_papers_signed_group_term_is_caught_ranking_waiting_first() {
        let mut env = EnvConfig::default();
        env.reward.group = GroupReward::Signed { weight: 0.5, cap: 1.0 };
        let returns = audited(&env);
        assert!(first_outranking(&returns).is_some(), "{returns:?}");
    }
}
