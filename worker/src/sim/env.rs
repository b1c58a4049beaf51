//! The navigation environment for reinforcement learning: `reset`, `step` with the
//! paper's reward, and a vectorised wrapper over the worker's threads (paper Section V).
//!
//! Observations keep one slot per human (fixed for the episode) with a visibility mask
//! (sensor range 5 m), a history buffer for the forecaster and its forecasts; for an oracle,
//! a copy of the world kept `predict_steps` ahead (the humans never see the robot).
//! [`NavEnv::step_into`](crate::sim::env::NavEnv::step_into) reuses the caller's outcome and allocates nothing for the crowd.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::forecast::{ForecastSource, Forecaster, HistoryView};
use super::geometry::{GroupHull, HullShape, Vec2};
use super::reward::{
    RewardConfig, RewardTerms, goal_term, group_term, inside_penalty_term, obstacle_distance_term, prediction_term,
};
use super::scenario::{ScenarioConfig, ScenarioError, generate};
use super::world::{Obstacle, World, WorldConfig};
use crate::job::ConfigError;

/// Everything about an episode that is not the policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// The distribution of cases.
    #[serde(default)]
    pub scenario: ScenarioConfig,
    /// The world's dynamics.
    #[serde(default)]
    pub world: WorldConfig,
    /// The reward's weights.
    #[serde(default)]
    pub reward: RewardConfig,
    /// Episode limit, seconds (CrowdNav++: 50).
    #[serde(default = "EnvConfig::default_time_limit")]
    pub time_limit: f64,
    /// Humans whose centre is within this distance of the robot are observed, metres (5).
    #[serde(default = "EnvConfig::default_sensor_range")]
    pub sensor_range: f64,
    /// Steps of observed history kept for the forecaster (including the current one).
    #[serde(default = "EnvConfig::default_history_len")]
    pub history_len: usize,
    /// Steps the forecaster looks ahead (5, as CrowdNav++).
    #[serde(default = "EnvConfig::default_predict_steps")]
    pub predict_steps: usize,
    /// The hull GI is measured on ([`StepInfo::in_group_hull`]): the paper's H(G) of the
    /// members' positions, grown by the robot's radius by default (see [`HullShape`]).
    #[serde(default)]
    pub gi_hull: HullShape,
}

impl EnvConfig {
    fn default_time_limit() -> f64 {
        50.0
    }
    fn default_sensor_range() -> f64 {
        5.0
    }
    fn default_history_len() -> usize {
        5
    }
    fn default_predict_steps() -> usize {
        5
    }

    /// This environment as episodes with `forecast` run it: without a forecast, no
    /// prediction reward.
    pub fn with_forecast(&self, forecast: &ForecastSource) -> EnvConfig {
        let mut env = self.clone();
        env.reward.use_prediction &= forecast.predicts();
        env
    }

    /// Whether this environment can give `forecast`'s forecasts: the oracle needs humans
    /// that ignore the robot (field `forecast`, as configs name it).
    pub fn check_forecast(&self, forecast: &ForecastSource) -> Result<(), ConfigError> {
        match *forecast == ForecastSource::Oracle && self.world.robot_visible {
            true => Err(ConfigError::field(
                "forecast",
                "the oracle needs humans that ignore the robot (world.robot_visible false)",
            )),
            false => Ok(()),
        }
    }

    /// Checks what serde cannot.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.scenario.validate().map_err(|err| err.within("scenario"))?;
        self.reward.validate().map_err(|err| err.within("reward"))?;
        self.world.validate().map_err(|err| err.within("world"))?;
        ConfigError::check_positive("time_limit", self.time_limit, 100_000.0)?;
        ConfigError::check_positive("sensor_range", self.sensor_range, 1000.0)?;
        ConfigError::check_range("predict_steps", self.predict_steps, 1..=1000)?;
        self.gi_hull.validate().map_err(|err| err.within("gi_hull"))?;
        if !(2..=1000).contains(&self.history_len) {
            return Err(ConfigError::field("history_len", "must be in 2..=1000 (a velocity needs two positions)"));
        }
        Ok(())
    }
}

impl Default for EnvConfig {
    fn default() -> Self {
        serde_json::from_value(serde_json::json!({})).expect("every env field has a default")
    }
}

/// The robot's own state in an observation (the paper's w_t).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RobotState {
    /// Position, metres.
    pub position: Vec2,
    /// Goal, metres.
    pub goal: Vec2,
    /// Velocity, m/s.
    pub velocity: Vec2,
    /// Maximum speed, m/s.
    pub v_max: f64,
    /// Radius, metres.
    pub radius: f64,
}

/// What the robot observes after a reset or a step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observation {
    /// The robot.
    pub robot: RobotState,
    /// Seconds since the episode started.
    pub time: f64,
    /// Human slots (the case's humans, visible or not).
    pub n_humans: usize,
    /// Current positions by slot (meaningful where `visible`).
    pub human_positions: Vec<Vec2>,
    /// Current velocities by slot.
    pub human_velocities: Vec<Vec2>,
    /// Radii by slot.
    pub human_radii: Vec<f64>,
    /// Whether each slot is within sensor range now.
    pub visible: Vec<bool>,
    /// Positions over the last `history_len` steps, `[history_len, n_humans]`, oldest first.
    pub history: Vec<Vec2>,
    /// Visibility over the same steps and shape.
    pub history_visible: Vec<bool>,
    /// The forecaster's positions 1..=`predict_steps` ahead, `[predict_steps, n_humans]`.
    pub predicted: Vec<Vec2>,
    /// The static obstacles (global state, always known).
    pub obstacles: Vec<Obstacle>,
}

/// How an episode stands after a step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Still going.
    #[default]
    Running,
    /// Reached the goal.
    Success,
    /// Touched a human.
    HumanCollision,
    /// Touched a static obstacle.
    ObstacleCollision,
    /// Hit the time limit.
    Timeout,
}

/// Facts about a step beyond the reward.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    /// The episode's state after the step.
    pub outcome: Outcome,
    /// Seconds since the start.
    pub time: f64,
    /// Distance to the goal, metres.
    pub goal_distance: f64,
    /// Smallest gap between the robot's disc and a human's, metres (negative: overlap).
    pub min_human_gap: f64,
    /// Whether the robot's centre is inside any group's hull (all groups).
    pub in_group_hull: bool,
}

/// The result of one step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepOutcome {
    /// The observation after the step.
    pub observation: Observation,
    /// The reward, the sum of `reward_terms`.
    pub reward: f64,
    /// The reward by term.
    pub reward_terms: RewardTerms,
    /// Whether the episode ended.
    pub done: bool,
    /// More about the step.
    pub info: StepInfo,
}

/// Errors of the environment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// The config is invalid.
    #[error("invalid environment config: {0}")]
    Config(#[from] ConfigError),
    /// No case could be drawn.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// `step` before `reset`.
    #[error("step called before reset")]
    NotReset,
}

/// One navigation environment.
pub struct NavEnv {
    config: EnvConfig,
    forecaster: Arc<dyn Forecaster>,
    world: Option<World>,
    lookahead: Option<Lookahead>,
    previous_goal_distance: f64,
    done: bool,
    hull_scratch: Vec<Vec2>,
    hulls: Vec<GroupHull>,
    reward_hulls: Vec<GroupHull>,
    hull_counts: Vec<bool>,
    history: Vec<Vec2>,
    history_visible: Vec<bool>,
    predicted: Vec<Vec2>,
}

impl NavEnv {
    /// An environment; call [`NavEnv::reset`] before stepping.
    pub fn new(config: EnvConfig, forecaster: Arc<dyn Forecaster>) -> Result<Self, EnvError> {
        config.validate()?;
        if forecaster.needs_future() && config.world.robot_visible {
            let message = "the true future is unknown when humans react to the robot (the oracle needs it false)";
            return Err(EnvError::Config(ConfigError::field("world.robot_visible", message)));
        }
        Ok(Self {
            config,
            forecaster,
            world: None,
            lookahead: None,
            previous_goal_distance: 0.0,
            done: true,
            hull_scratch: Vec::new(),
            hulls: Vec::new(),
            reward_hulls: Vec::new(),
            hull_counts: Vec::new(),
            history: Vec::new(),
            history_visible: Vec::new(),
            predicted: Vec::new(),
        })
    }

    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The world, once reset.
    pub fn world(&self) -> Option<&World> {
        self.world.as_ref()
    }

    /// Starts the episode of case `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<Observation, EnvError> {
        self.reset_with(&mut ChaCha8Rng::seed_from_u64(seed))
    }

    /// Starts an episode drawn from `rng` (e.g. a job's `ctx.rng(stream)`).
    pub fn reset_with(&mut self, rng: &mut ChaCha8Rng) -> Result<Observation, EnvError> {
        let scenario = generate(&self.config.scenario, rng)?;
        let world_seed: u64 = rng.random();
        self.reset_world(scenario.into_world(self.config.world, world_seed));
        let mut observation = Observation::default();
        let world = self.world.as_ref().expect("reset_world stores the world");
        self.fill_observation(world, &mut observation);
        Ok(observation)
    }

    /// Starts an episode from a hand-built world (tests, replays).
    pub fn reset_world(&mut self, world: World) {
        let n = world.humans.len();
        self.previous_goal_distance = (world.robot.goal - world.robot.position).length();
        self.done = false;
        self.history.clear();
        self.history_visible.clear();
        for _ in 0..self.config.history_len {
            for human in &world.humans {
                self.history.push(human.position);
                self.history_visible.push((human.position - world.robot.position).length() <= self.config.sensor_range);
            }
        }
        self.predicted.clear();
        self.predicted.resize(self.config.predict_steps * n, Vec2::ZERO);
        self.lookahead = match self.forecaster.needs_future() {
            true => Some(Lookahead::new(&world, self.config.predict_steps)),
            false => None,
        };
        self.predict(&world);
        self.world = Some(world);
    }

    /// Steps with `action` (the robot's velocity command, clipped to v_max).
    pub fn step(&mut self, action: Vec2) -> Result<StepOutcome, EnvError> {
        let mut outcome = StepOutcome::default();
        self.step_into(action, &mut outcome)?;
        Ok(outcome)
    }

    /// [`NavEnv::step`] writing into `out`, reusing its buffers.
    pub fn step_into(&mut self, action: Vec2, out: &mut StepOutcome) -> Result<(), EnvError> {
        if self.done {
            return Err(EnvError::NotReset);
        }
        let mut world = self.world.take().ok_or(EnvError::NotReset)?;
        world.step(action);
        if let Some(lookahead) = &mut self.lookahead {
            lookahead.advance();
        }
        let dt = world.config.dt;
        let robot = world.robot;
        let sensor_range = self.config.sensor_range;

        // History: shift one step and append the current positions.
        let n = world.humans.len();
        if n > 0 {
            self.history.copy_within(n.., 0);
            self.history_visible.copy_within(n.., 0);
            let last = self.history.len() - n;
            for (i, human) in world.humans.iter().enumerate() {
                self.history[last + i] = human.position;
                self.history_visible[last + i] = (human.position - robot.position).length() <= sensor_range;
            }
        }

        let min_human_gap = world
            .humans
            .iter()
            .map(|h| (h.position - robot.position).length() - h.radius - robot.radius)
            .fold(f64::INFINITY, f64::min);
        let hit_obstacle =
            world.obstacles.iter().any(|o| (o.position - robot.position).length() < o.radius + robot.radius);
        let goal_distance = (robot.goal - robot.position).length();
        let time = world.time();

        // Group hulls (for GI and, if shaped otherwise, for r_group), and which groups the robot can see.
        let n_groups = world.groups.len();
        self.hull_counts.clear();
        self.hull_counts.resize(n_groups, !self.config.reward.group_visible_only);
        let last = self.history_visible.len().saturating_sub(n);
        for (i, human) in world.humans.iter().enumerate() {
            if self.history_visible[last + i] {
                self.hull_counts[human.group] = true;
            }
        }
        rebuild_hulls(&mut self.hulls, self.config.gi_hull, &world, &mut self.hull_scratch);
        let in_group_hull = self.hulls.iter().any(|h| h.contains(robot.position));
        let separate_reward_hulls = self.config.reward.group_hull != self.config.gi_hull;
        if separate_reward_hulls {
            rebuild_hulls(&mut self.reward_hulls, self.config.reward.group_hull, &world, &mut self.hull_scratch);
        }

        self.predict(&world);
        let reward_config = &self.config.reward;
        let mut terms = RewardTerms::default();
        // The paper's case split; collisions are checked before success, as in CrowdNav++.
        let outcome = if min_human_gap < 0.0 {
            terms.human_collision = reward_config.human_collision;
            Outcome::HumanCollision
        } else if hit_obstacle {
            terms.obstacle_collision = reward_config.obstacle_collision;
            Outcome::ObstacleCollision
        } else if goal_distance < robot.radius {
            // CrowdNav++: the goal is reached when within one robot radius.
            terms.success = reward_config.success;
            Outcome::Success
        } else if time >= self.config.time_limit - 1e-9 {
            terms.timeout = reward_config.timeout;
            Outcome::Timeout
        } else {
            terms.goal = goal_term(reward_config, self.previous_goal_distance, goal_distance);
            let last_visible = &self.history_visible[self.history_visible.len() - n..];
            terms.prediction = prediction_term(reward_config, robot.position, &self.predicted, last_visible);
            terms.obstacle_distance =
                obstacle_distance_term(reward_config, robot.position, robot.radius, &world.obstacles, dt);
            let reward_hulls = if separate_reward_hulls { &self.reward_hulls } else { &self.hulls };
            terms.group = group_term_counted(reward_config, robot.position, reward_hulls, &self.hull_counts);
            terms.group_inside = inside_penalty_term(reward_config, robot.position, reward_hulls, &self.hull_counts);
            Outcome::Running
        };
        self.previous_goal_distance = goal_distance;
        self.done = outcome != Outcome::Running;

        out.reward_terms = terms;
        out.reward = terms.total();
        out.done = self.done;
        out.info = StepInfo { outcome, time, goal_distance, min_human_gap, in_group_hull };
        self.fill_observation(&world, &mut out.observation);
        self.world = Some(world);
        Ok(())
    }

    fn predict(&mut self, world: &World) {
        let n = world.humans.len();
        let view = HistoryView {
            positions: &self.history,
            visible: &self.history_visible,
            n_humans: n,
            history_len: self.config.history_len,
            dt: world.config.dt,
            future: self.lookahead.as_ref().map_or(&[], |l| l.future.as_slice()),
        };
        self.forecaster.forecast(&view, self.config.predict_steps, &mut self.predicted);
    }

    fn fill_observation(&self, world: &World, obs: &mut Observation) {
        let n = world.humans.len();
        let r = &world.robot;
        obs.robot =
            RobotState { position: r.position, goal: r.goal, velocity: r.velocity, v_max: r.v_max, radius: r.radius };
        obs.time = world.time();
        obs.n_humans = n;
        obs.human_positions.clear();
        obs.human_positions.extend(world.humans.iter().map(|h| h.position));
        obs.human_velocities.clear();
        obs.human_velocities.extend(world.humans.iter().map(|h| h.velocity));
        obs.human_radii.clear();
        obs.human_radii.extend(world.humans.iter().map(|h| h.radius));
        obs.visible.clear();
        obs.visible.extend_from_slice(&self.history_visible[self.history_visible.len() - n..]);
        obs.history.clear();
        obs.history.extend_from_slice(&self.history);
        obs.history_visible.clear();
        obs.history_visible.extend_from_slice(&self.history_visible);
        obs.predicted.clear();
        obs.predicted.extend_from_slice(&self.predicted);
        obs.obstacles.clear();
        obs.obstacles.extend_from_slice(&world.obstacles);
    }
}

/// A copy of the crowd `horizon` steps ahead of the episode and the positions it passed
/// through: the true future, since the humans' motion does not depend on the robot.
struct Lookahead {
    world: World,
    /// Positions 1..=horizon steps ahead of the episode, `[horizon, n_humans]`.
    future: Vec<Vec2>,
}

impl Lookahead {
    fn new(world: &World, horizon: usize) -> Self {
        let mut ahead = world.clone();
        let mut future = Vec::with_capacity(horizon * world.humans.len());
        for _ in 0..horizon {
            ahead.step(Vec2::ZERO);
            future.extend(ahead.humans.iter().map(|h| h.position));
        }
        Self { world: ahead, future }
    }

    /// One step: the rows move up and the copy walks one step further.
    fn advance(&mut self) {
        let n = self.world.humans.len();
        if n == 0 || self.future.is_empty() {
            return;
        }
        self.future.copy_within(n.., 0);
        self.world.step(Vec2::ZERO);
        let last = self.future.len() - n;
        for (slot, human) in self.future[last..].iter_mut().zip(&self.world.humans) {
            *slot = human.position;
        }
    }
}

/// Rebuilds one hull per group of `world` in `shape`, reusing the buffers.
fn rebuild_hulls(hulls: &mut Vec<GroupHull>, shape: HullShape, world: &World, scratch: &mut Vec<Vec2>) {
    hulls.resize_with(world.groups.len(), GroupHull::default);
    for (g, hull) in hulls.iter_mut().enumerate() {
        let members = world.humans.iter().filter(|h| h.group == g).map(|h| (h.position, h.radius));
        hull.rebuild(shape, members, scratch);
    }
}

/// [`group_term`] over the hulls whose flag in `counts` is set, without collecting them.
fn group_term_counted(config: &RewardConfig, robot: Vec2, hulls: &[GroupHull], counts: &[bool]) -> f64 {
    let mut best: Option<&GroupHull> = None;
    let mut best_distance = f64::INFINITY;
    for (hull, &counts) in hulls.iter().zip(counts) {
        let d = hull.signed_distance(robot).abs();
        if counts && hull.area > 0.0 && d < best_distance {
            best_distance = d;
            best = Some(hull);
        }
    }
    match best {
        Some(hull) => group_term(config, robot, &[hull]),
        None => 0.0,
    }
}

/// `n_envs` environments stepped together on a rayon pool. Finished episodes restart
/// at once with the next case seed (`base_seed`, `base_seed + 1`, ... in env order), and
/// the outcome of such a step carries the new episode's first observation.
pub struct VecEnv {
    envs: Vec<NavEnv>,
    outcomes: Vec<StepOutcome>,
    /// The observation each environment's last step timed out on, if it did.
    timed_out: Vec<Option<Observation>>,
    next_seed: u64,
}

impl VecEnv {
    /// `n_envs` environments sharing one forecaster, each reset to its first case.
    pub fn new(
        config: EnvConfig,
        forecaster: Arc<dyn Forecaster>,
        n_envs: usize,
        base_seed: u64,
    ) -> Result<Self, EnvError> {
        let mut envs = Vec::with_capacity(n_envs);
        let mut outcomes = Vec::with_capacity(n_envs);
        for k in 0..n_envs {
            let mut env = NavEnv::new(config.clone(), forecaster.clone())?;
            let observation = env.reset(base_seed + k as u64)?;
            envs.push(env);
            outcomes.push(StepOutcome { observation, ..StepOutcome::default() });
        }
        Ok(Self { envs, outcomes, timed_out: vec![None; n_envs], next_seed: base_seed + n_envs as u64 })
    }

    /// The latest outcome of every environment.
    pub fn outcomes(&self) -> &[StepOutcome] {
        &self.outcomes
    }

    /// For each environment whose last step hit the time limit, the observation it ended
    /// on (the outcome's observation is already the next episode's first).
    pub fn timed_out(&self) -> &[Option<Observation>] {
        &self.timed_out
    }

    /// The environments.
    pub fn envs(&self) -> &[NavEnv] {
        &self.envs
    }

    /// Steps every environment with its action in parallel on `pool`, then restarts
    /// finished ones in env order (so results do not depend on the thread count).
    ///
    /// # Panics
    /// If `actions.len()` differs from the number of environments.
    pub fn step(&mut self, actions: &[Vec2], pool: &rayon::ThreadPool) -> Result<&[StepOutcome], EnvError> {
        use rayon::prelude::*;
        assert_eq!(actions.len(), self.envs.len(), "one action per environment");
        pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.outcomes.par_iter_mut())
                .zip(actions.par_iter())
                .try_for_each(|((env, out), action)| env.step_into(*action, out))
        })?;
        for ((env, out), timed_out) in self.envs.iter_mut().zip(&mut self.outcomes).zip(&mut self.timed_out) {
            *timed_out = None;
            if out.done {
                let last = std::mem::replace(&mut out.observation, env.reset(self.next_seed)?);
                if out.info.outcome == Outcome::Timeout {
                    *timed_out = Some(last);
                }
                self.next_seed += 1;
            }
        }
        Ok(&self.outcomes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::forecast::ConstantVelocity;
    use crate::sim::groups::Group;
    use crate::sim::reward::{GoalReward, PredictionReward};
    use crate::sim::world::{Human, Robot};

    fn env() -> NavEnv {
        NavEnv::new(EnvConfig::default(), Arc::new(ConstantVelocity)).expect("default config is valid")
    }

    /// A world with the robot at `robot`, heading for `goal`, humans `(x, y, vx, group)`, and obstacles.
    fn world(robot: Vec2, goal: Vec2, humans: &[(f64, f64, f64, usize)], obstacles: &[(f64, f64, f64)]) -> World {
        let n_groups = humans.iter().map(|h| h.3 + 1).max().unwrap_or(0);
        // Groups standing still: speed 0 and their goal at the origin.
        let groups = (0..n_groups).map(|_| Group::new(Vec2::ZERO, 0, 0.0, Vec2::ZERO)).collect();
        let humans = humans
            .iter()
            .map(|&(x, y, vx, group)| Human {
                position: Vec2::new(x, y),
                velocity: Vec2::new(vx, 0.0),
                radius: 0.3,
                slot: Vec2::ZERO,
                goal: Vec2::new(x, y),
                group,
            })
            .collect();
        let obstacles = obstacles.iter().map(|&(x, y, r)| Obstacle { position: Vec2::new(x, y), radius: r }).collect();
        let robot = Robot { position: robot, velocity: Vec2::ZERO, radius: 0.3, v_max: 1.0, goal };
        let config = WorldConfig {
            groups: crate::sim::groups::GroupBehaviour { regoal: false, ..Default::default() },
            ..WorldConfig::default()
        };
        World::new(config, 6.0, humans, groups, obstacles, robot, 0)
    }

    #[test]
    fn step_toward_the_goal_earns_the_potential_term() {
        let mut env = env();
        env.reset_world(world(Vec2::ZERO, Vec2::new(5.0, 0.0), &[], &[]));
        let out = env.step(Vec2::new(1.0, 0.0)).unwrap();
        assert!(!out.done);
        assert!((out.reward_terms.goal - 0.5).abs() < 1e-12);
        assert_eq!(out.reward, out.reward_terms.total());
    }

    #[test]
    fn paper_goal_form_costs_alpha_times_the_distance_each_step() {
        let mut config = EnvConfig::default();
        config.reward.goal = GoalReward::Distance { factor: 0.1 };
        let mut env = NavEnv::new(config, Arc::new(ConstantVelocity)).expect("valid");
        env.reset_world(world(Vec2::ZERO, Vec2::new(5.0, 0.0), &[], &[]));
        // 0.25 m closer: -0.1 * 4.75, whatever the progress.
        let out = env.step(Vec2::new(1.0, 0.0)).unwrap();
        assert!((out.reward_terms.goal + 0.475).abs() < 1e-12, "{:?}", out.reward_terms);
        // Standing still costs the same again.
        let out = env.step(Vec2::ZERO).unwrap();
        assert!((out.reward_terms.goal + 0.475).abs() < 1e-12, "{:?}", out.reward_terms);
        assert_eq!(out.reward, out.reward_terms.total());
    }

    #[test]
    fn invalid_reward_is_rejected_naming_the_field() {
        let mut config = EnvConfig::default();
        config.reward.prediction = PredictionReward::Distance { weight: 2.5, cap: -1.0, steps: 5 };
        let Err(EnvError::Config(err)) = NavEnv::new(config, Arc::new(ConstantVelocity)) else {
            panic!("a negative cap is accepted");
        };
        assert_eq!(err.field.as_deref(), Some("reward.prediction.cap"));
    }

    #[test]
    fn touching_a_human_ends_with_the_collision_reward_only() {
        let mut env = env();
        env.reset_world(world(Vec2::ZERO, Vec2::new(5.0, 0.0), &[(0.7, 0.0, 0.0, 0), (0.7, 3.0, 0.0, 0)], &[]));
        let out = env.step(Vec2::new(1.0, 0.0)).unwrap();
        assert_eq!(out.info.outcome, Outcome::HumanCollision);
        assert!(out.done);
        assert_eq!(out.reward, -20.0);
        assert_eq!(out.reward_terms.goal, 0.0);
        assert_eq!(env.step(Vec2::ZERO).unwrap_err(), EnvError::NotReset);
    }

    #[test]
    fn touching_an_obstacle_ends_with_the_obstacle_reward() {
        let mut env = env();
        env.reset_world(world(Vec2::ZERO, Vec2::new(5.0, 0.0), &[], &[(1.2, 0.0, 0.7)]));
        let out = env.step(Vec2::new(1.0, 0.0)).unwrap();
        assert_eq!(out.info.outcome, Outcome::ObstacleCollision);
        assert_eq!(out.reward, -10.0);
    }

    #[test]
    fn reaching_the_goal_ends_with_success() {
        let mut env = env();
        env.reset_world(world(Vec2::ZERO, Vec2::new(0.3, 0.0), &[], &[]));
        let out = env.step(Vec2::new(1.0, 0.0)).unwrap();
        assert_eq!(out.info.outcome, Outcome::Success);
        assert_eq!(out.reward, 10.0);
    }

    #[test]
    fn standing_still_times_out_at_fifty_seconds() {
        let mut env = env();
        env.reset_world(world(Vec2::ZERO, Vec2::new(5.0, 0.0), &[], &[]));
        let mut steps = 0;
        loop {
            let out = env.step(Vec2::ZERO).unwrap();
            steps += 1;
            if out.done {
                assert_eq!(out.info.outcome, Outcome::Timeout);
                break;
            }
        }
        assert_eq!(steps, 200);
    }

    #[test]
    fn approaching_walker_triggers_the_prediction_penalty() {
        let mut env = env();
        // A human 2 m ahead walking toward the robot at 1 m/s (0.25 m per step); the robot stands.
        let mut w = world(Vec2::ZERO, Vec2::new(0.0, 5.0), &[(2.0, 0.0, -1.0, 0)], &[]);
        w.groups[0] = Group::new(Vec2::new(-6.0, 0.0), 3, 1.0, Vec2::new(2.0, 0.0));
        env.reset_world(w);
        // After step 1 the human is at 1.75 (history: 2.0 -> 1.75): predictions 1.5, 1.25, 1.0, 0.75, 0.5.
        let out = env.step(Vec2::ZERO).unwrap();
        let x = out.observation.human_positions[0].x;
        assert!((x - 1.75).abs() < 1e-9, "{x}");
        // Only k = 5 (0.5 m) is within 0.6 m: -20 / 2^6.
        assert!((out.reward_terms.prediction + 20.0 / 64.0).abs() < 1e-9, "{:?}", out.reward_terms);
    }

    #[test]
    fn robot_inside_a_group_hull_is_flagged_and_penalised() {
        let mut env = env();
        // A pair 1.6 m apart with the robot's goal straight through them.
        env.reset_world(world(
            Vec2::new(0.0, -0.25),
            Vec2::new(0.0, 5.0),
            &[(-0.8, 0.0, 0.0, 0), (0.8, 0.0, 0.0, 0)],
            &[],
        ));
        let out = env.step(Vec2::new(0.0, 1.0)).unwrap();
        assert!(out.info.in_group_hull);
        assert!(out.reward_terms.group < 0.0, "{:?}", out.reward_terms);
    }

    /// The Group-Aware baseline's term alone: the constant penalty inside a hull, nothing outside.
    #[test]
    fn group_aware_penalty_is_constant_inside_a_hull_and_zero_outside() {
        let mut config = EnvConfig::default();
        config.reward.use_group = false;
        config.reward.group_inside_penalty = 0.15;
        config.reward.group_hull = HullShape::MemberDiscs { samples: 10 };
        let mut env = NavEnv::new(config, Arc::new(ConstantVelocity)).expect("valid");
        let pair = [(-0.8, 0.0, 0.0, 0), (0.8, 0.0, 0.0, 0)];
        env.reset_world(world(Vec2::new(0.0, -0.25), Vec2::new(0.0, 5.0), &pair, &[]));
        let inside = env.step(Vec2::new(0.0, 1.0)).unwrap();
        assert!((inside.reward_terms.group_inside + 0.15).abs() < 1e-12, "{:?}", inside.reward_terms);
        assert_eq!(inside.reward_terms.group, 0.0, "{:?}", inside.reward_terms);
        env.reset_world(world(Vec2::new(0.0, -3.0), Vec2::new(0.0, -5.0), &pair, &[]));
        let outside = env.step(Vec2::new(0.0, -1.0)).unwrap();
        assert_eq!(outside.reward_terms.group_inside, 0.0, "{:?}", outside.reward_terms);
    }

    #[test]
    fn observation_masks_humans_beyond_sensor_range() {
        let mut env = env();
        env.reset_world(world(Vec2::ZERO, Vec2::new(5.0, 0.0), &[(3.0, 3.0, 0.0, 0), (5.0, 3.0, 0.0, 1)], &[]));
        let out = env.step(Vec2::ZERO).unwrap();
        assert_eq!(out.observation.visible, vec![true, false]);
        assert_eq!(out.observation.history.len(), 5 * 2);
        assert_eq!(out.observation.predicted.len(), 5 * 2);
    }

    #[test]
    fn seeded_reset_is_deterministic_and_vec_env_does_not_depend_on_threads() {
        let mut a = env();
        let mut b = env();
        assert_eq!(a.reset(5).unwrap(), b.reset(5).unwrap());
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut vec_env = VecEnv::new(EnvConfig::default(), Arc::new(ConstantVelocity), 4, 100).unwrap();
            let mut rewards = Vec::new();
            for _ in 0..30 {
                let actions: Vec<Vec2> = vec_env
                    .outcomes()
                    .iter()
                    .map(|o| (o.observation.robot.goal - o.observation.robot.position).normalize_or_zero())
                    .collect();
                let outs = vec_env.step(&actions, &pool).unwrap();
                rewards.extend(outs.iter().map(|o| o.reward));
            }
            rewards
        };
        assert_eq!(run(1), run(2));
    }

    /// The oracle's forecast k steps ahead is where each human really is k steps later,
    /// whatever the robot does (the humans never see it), and needs an invisible robot.
    #[test]
    fn oracle_forecasts_are_the_positions_the_humans_reach() {
        use crate::sim::forecast::Oracle;
        let config = EnvConfig::default();
        let horizon = config.predict_steps;
        let mut env = NavEnv::new(config.clone(), Arc::new(Oracle)).expect("valid");
        let first = env.reset(3).expect("resets");
        let n = first.n_humans;
        assert!(0 < n, "the case has humans");
        let mut forecasts = vec![first.predicted.clone()];
        let mut positions = vec![first.human_positions.clone()];
        for t in 0..20 {
            // A robot that wanders about: it must not change the humans' future.
            let out = env.step(Vec2::new((t as f64).cos(), (t as f64 * 0.7).sin())).expect("steps");
            forecasts.push(out.observation.predicted.clone());
            positions.push(out.observation.human_positions.clone());
            if out.done {
                break;
            }
        }
        let mut checked = 0;
        for (t, forecast) in forecasts.iter().enumerate() {
            for k in 1..=horizon {
                let Some(truth) = positions.get(t + k) else { continue };
                assert_eq!(&forecast[(k - 1) * n..k * n], truth.as_slice(), "step {t}, {k} ahead");
                checked += 1;
            }
        }
        assert!(checked >= 10 * horizon, "only {checked} forecasts checked");

        let mut visible = config;
        visible.world.robot_visible = true;
        let Err(EnvError::Config(err)) = NavEnv::new(visible, Arc::new(Oracle)) else {
            panic!("an oracle with a visible robot was accepted")
        };
        assert_eq!(err.field.as_deref(), Some("world.robot_visible"));
    }
}

#[cfg(test)]
mod allocation_tests {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    use super::*;
    use crate::sim::forecast::ConstantVelocity;

    /// Counts allocations made by the current thread (other tests' threads are not counted).
    struct CountingAllocator;

    thread_local! {
        static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    }

    // SAFETY: every call is forwarded unchanged to the system allocator.
    unsafe impl GlobalAlloc for CountingAllocator {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = ALLOCATIONS.try_with(|count| count.set(count.get() + 1));
            // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract.
            unsafe { System.alloc(layout) }
        }

        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: the caller upholds `GlobalAlloc::dealloc`'s contract.
            unsafe { System.dealloc(ptr, layout) }
        }

        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            let _ = ALLOCATIONS.try_with(|count| count.set(count.get() + 1));
            // SAFETY: the caller upholds `GlobalAlloc::realloc`'s contract.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    #[global_allocator]
    static GLOBAL: CountingAllocator = CountingAllocator;

    #[test]
    fn step_into_does_not_allocate_once_warm() {
        let mut config = EnvConfig::default();
        config.scenario.group_size_min = 5;
        config.scenario.obstacles_min = 5;
        let mut env = NavEnv::new(config, Arc::new(ConstantVelocity)).expect("valid");
        let mut out = StepOutcome { observation: env.reset(3).expect("resets"), ..StepOutcome::default() };
        // Standing still never ends the episode before the 200-step limit.
        for _ in 0..60 {
            env.step_into(Vec2::ZERO, &mut out).expect("steps");
        }
        let before = ALLOCATIONS.with(Cell::get);
        for _ in 0..100 {
            env.step_into(Vec2::ZERO, &mut out).expect("steps");
        }
        assert!(!out.done);
        assert_eq!(ALLOCATIONS.with(Cell::get) - before, 0);
    }
}
