//! The paper's overall reward (Section V, Eq. "overall reward"): success, human and
//! obstacle collisions, the goal term, prediction proximity, obstacle distance, groups.
//!
//! Weights the paper omits come from CrowdNav++ (NOTES.md section 3); where the paper's
//! form is vague the lineage reading is used, each choice commented and configurable.
//!
//! Three dense terms come in two forms each, chosen by `form` in the config:
//!
//! | term | default (CrowdNav++) | the paper as written |
//! |---|---|---|
//! | r_goal | `potential_difference`: `alpha * (d_{t-1} - d_t)` | `distance`: `-alpha * d_t` |
//! | r_pred_h | `stepwise`: `penalty / 2^(k+1)` within `radius` | `distance`: `beta_1 * (min(d, cap) - cap)` |
//! | r_dist_o | `discomfort`: `factor * dt * (d - d_min)` under `d_min` | `distance`: `beta_2 * (min(d, cap) - cap)` |
//!
//! The paper writes r_pred_h and r_dist_o as `beta * min d`, a reward growing without
//! bound with the distance (it would pay the robot to flee); its text calls them
//! penalties for proximity, so the `distance` forms read them as one: zero beyond
//! `cap`, linearly more negative as the robot gets closer, with the paper's slope `beta`.
//! The paper gives no values for alpha, beta_1, beta_2 or the caps; the defaults of the
//! `distance` forms are our choice (documented at each).

use serde::{Deserialize, Serialize};

use super::geometry::{GroupHull, HullShape, Vec2};
use super::world::Obstacle;
use crate::job::ConfigError;

/// The form of r_goal, with its alpha.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "form", rename_all = "snake_case", deny_unknown_fields)]
pub enum GoalReward {
    /// CrowdNav++'s potential shaping `factor * (d_{t-1} - d_t)` (the default).
    PotentialDifference {
        /// alpha (CrowdNav++: 2).
        #[serde(default = "GoalReward::default_potential_factor")]
        factor: f64,
    },
    /// The paper's formula as written: `-factor * d_t`, a per-step penalty proportional
    /// to the distance to the goal (the literal "potential").
    Distance {
        /// alpha, per metre and step; 0.01 is our choice: standing still for the whole
        /// 200-step episode 10 m away (the shortest start-goal distance) costs -20, no
        /// more than a human collision, so the term never makes crashing pay over waiting.
        #[serde(default = "GoalReward::default_distance_factor")]
        factor: f64,
    },
}

impl GoalReward {
    fn default_potential_factor() -> f64 {
        2.0
    }
    fn default_distance_factor() -> f64 {
        0.01
    }
}

impl Default for GoalReward {
    fn default() -> Self {
        Self::PotentialDifference { factor: Self::default_potential_factor() }
    }
}

/// The form of r_pred_h. Both look at the visible humans' predicted positions
/// 1..=`steps` ahead and measure centre distances from the robot's current position
/// (the paper's `||x_R - p||`; CrowdNav++ does the same).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "form", rename_all = "snake_case", deny_unknown_fields)]
pub enum PredictionReward {
    /// CrowdNav++'s reading (the default): a prediction k = 1..=`steps` steps ahead
    /// within `radius` of the robot costs `penalty / 2^(k+1)`; the most negative applies.
    Stepwise {
        /// The penalty before halving, <= 0 (CrowdNav++: the collision reward, -20).
        #[serde(default = "PredictionReward::default_penalty")]
        penalty: f64,
        /// Centre distance under which a predicted position counts as intruded, metres (0.6).
        #[serde(default = "PredictionReward::default_radius")]
        radius: f64,
        /// Future steps looked at (5; at most the environment's `predict_steps` exist).
        #[serde(default = "PredictionReward::default_steps")]
        steps: usize,
    },
    /// The paper's `beta_1 * min_p ||x_R - p||` read as a proximity penalty:
    /// `weight * (min(d, cap) - cap)` with d the smallest centre distance.
    Distance {
        /// beta_1, per metre, >= 0; 2.5 is our choice: the slope of CrowdNav's human
        /// discomfort term (10 * dt at dt = 0.25 s).
        #[serde(default = "PredictionReward::default_weight")]
        weight: f64,
        /// Centre distance beyond which the term is zero, metres; 1.0 is our choice: the
        /// intrusion radius 0.6 m plus a margin, so the slope starts before an intrusion.
        #[serde(default = "PredictionReward::default_cap")]
        cap: f64,
        /// Future steps looked at (5; at most the environment's `predict_steps` exist).
        #[serde(default = "PredictionReward::default_steps")]
        steps: usize,
    },
}

impl PredictionReward {
    fn default_penalty() -> f64 {
        -20.0
    }
    fn default_radius() -> f64 {
        0.6
    }
    fn default_steps() -> usize {
        5
    }
    fn default_weight() -> f64 {
        2.5
    }
    fn default_cap() -> f64 {
        1.0
    }
}

impl Default for PredictionReward {
    fn default() -> Self {
        Self::Stepwise {
            penalty: Self::default_penalty(),
            radius: Self::default_radius(),
            steps: Self::default_steps(),
        }
    }
}

/// The form of r_dist_o. Both measure d as the surface gap between the robot's disc and
/// the nearest obstacle's (`||x_R - o_k|| - r_o - r_R`; the paper's `o_k` has a radius,
/// and the gap is 0 at contact).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "form", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleDistanceReward {
    /// CrowdNav's discomfort term (the default): `factor * dt * (d - discomfort_dist)`
    /// while d is under `discomfort_dist`.
    Discomfort {
        /// Per metre and second, >= 0; half of CrowdNav's human factor 10, since the
        /// paper weights obstacles lower.
        #[serde(default = "ObstacleDistanceReward::default_factor")]
        factor: f64,
        /// d_min, metres (CrowdNav's discomfort distance 0.25).
        #[serde(default = "ObstacleDistanceReward::default_discomfort_dist")]
        discomfort_dist: f64,
    },
    /// The paper's `beta_2 * min_k ||x_R - o_k||` read as a proximity penalty:
    /// `weight * (min(d, cap) - cap)`.
    Distance {
        /// beta_2, per metre, >= 0; 1.0 is our choice, lower than the prediction
        /// form's 2.5 as the paper weights obstacles below humans.
        #[serde(default = "ObstacleDistanceReward::default_weight")]
        weight: f64,
        /// Gap beyond which the term is zero, metres; 0.5 is our choice (twice
        /// CrowdNav's discomfort distance).
        #[serde(default = "ObstacleDistanceReward::default_cap")]
        cap: f64,
    },
}

impl ObstacleDistanceReward {
    fn default_factor() -> f64 {
        5.0
    }
    fn default_discomfort_dist() -> f64 {
        0.25
    }
    fn default_weight() -> f64 {
        1.0
    }
    fn default_cap() -> f64 {
        0.5
    }
}

impl Default for ObstacleDistanceReward {
    fn default() -> Self {
        Self::Discomfort { factor: Self::default_factor(), discomfort_dist: Self::default_discomfort_dist() }
    }
}

/// The form of r_group, with its gamma and distance cap. Both take the nearest counted
/// hull H (distance d = `|signed distance|`, capped at `cap`) and divide by Area(H).
///
/// The paper: c = 1 outside, and "-1 to incentivize the robot to move out from the
/// group". Taken literally, c = 1 pays up to `gamma * cap / Area` for every step spent
/// outside a visible group, so a robot that parks near its goal earns more than one that
/// arrives (the +10 of success is worth about 20 such steps). The term is meant to steer,
/// so the default subtracts its largest value: the paper's slope on both sides of the
/// hull, never positive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "form", rename_all = "snake_case", deny_unknown_fields)]
pub enum GroupReward {
    /// `gamma * (c * min(d, cap) - cap) / Area` (the default): zero from `cap` outside
    /// on, `-gamma * cap / Area` on the hull, down to twice that `cap` deep inside.
    Penalty {
        /// gamma, per metre, >= 0 (no value in the paper; 0.5 is our choice).
        #[serde(default = "GroupReward::default_weight")]
        weight: f64,
        /// Distances beyond this count as this much, metres (1.0, our choice).
        #[serde(default = "GroupReward::default_cap")]
        cap: f64,
    },
    /// The paper as written: `gamma * c * min(d, cap) / Area`, c = +1 outside, -1
    /// inside (capped, as the paper's form grows without limit).
    Signed {
        /// gamma, per metre, >= 0.
        #[serde(default = "GroupReward::default_weight")]
        weight: f64,
        /// Distances beyond this count as this much, metres.
        #[serde(default = "GroupReward::default_cap")]
        cap: f64,
    },
}

impl GroupReward {
    fn default_weight() -> f64 {
        0.5
    }
    fn default_cap() -> f64 {
        1.0
    }

    /// The term for a signed distance to the hull (positive outside) and its area.
    fn value(self, signed: f64, area: f64) -> f64 {
        // c = 1 outside (signed > 0) and -1 inside; |signed| is the distance to the hull.
        let c = if signed > 0.0 { 1.0 } else { -1.0 };
        match self {
            Self::Penalty { weight, cap } => weight * (c * signed.abs().min(cap) - cap) / area,
            Self::Signed { weight, cap } => weight * c * signed.abs().min(cap) / area,
        }
    }
}

impl Default for GroupReward {
    fn default() -> Self {
        Self::Penalty { weight: Self::default_weight(), cap: Self::default_cap() }
    }
}

/// Every weight of the reward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// r_success, on reaching the goal (CrowdNav++: 10).
    #[serde(default = "RewardConfig::default_success")]
    pub success: f64,
    /// r_coll_h, on touching a human (CrowdNav++: -20).
    #[serde(default = "RewardConfig::default_human_collision")]
    pub human_collision: f64,
    /// r_coll_o, on touching an obstacle; the paper wants it milder than r_coll_h and
    /// gives no value, so half of it is our choice.
    #[serde(default = "RewardConfig::default_obstacle_collision")]
    pub obstacle_collision: f64,
    /// Reward of the step that hits the time limit (CrowdNav++: 0).
    #[serde(default)]
    pub timeout: f64,
    /// r_goal: `{"form": "potential_difference", "factor": 2}` (default) or
    /// `{"form": "distance", "factor": 0.01}` (the paper as written); given an object,
    /// `form` is required and the other fields default per form.
    #[serde(default)]
    pub goal: GoalReward,
    /// Whether r_pred_h is used (the paper's RL without prediction drops it).
    #[serde(default = "RewardConfig::default_true")]
    pub use_prediction: bool,
    /// r_pred_h: `{"form": "stepwise", "penalty": -20, "radius": 0.6, "steps": 5}`
    /// (default) or `{"form": "distance", "weight": 2.5, "cap": 1.0, "steps": 5}`.
    #[serde(default)]
    pub prediction: PredictionReward,
    /// r_dist_o: `{"form": "discomfort", "factor": 5, "discomfort_dist": 0.25}`
    /// (default) or `{"form": "distance", "weight": 1.0, "cap": 0.5}`.
    #[serde(default)]
    pub obstacle_distance: ObstacleDistanceReward,
    /// Whether r_group is used.
    #[serde(default = "RewardConfig::default_true")]
    pub use_group: bool,
    /// r_group: `{"form": "penalty", "weight": 0.5, "cap": 1.0}` (default, never positive)
    /// or `{"form": "signed", ...}` (the paper as written).
    #[serde(default)]
    pub group: GroupReward,
    /// Only groups with a member in sensor range count (the robot cannot see others).
    #[serde(default = "RewardConfig::default_true")]
    pub group_visible_only: bool,
    /// The hull H(G) of r_group (the paper's: the members' positions, grown by the
    /// robot's radius so that pairs have an inside; see [`HullShape`]).
    #[serde(default)]
    pub group_hull: HullShape,
    /// The Group-Aware baseline's term (SocialGroupNav, RL.md): this much is taken per
    /// step for every counted group whose hull holds the robot's centre (its configs:
    /// 0.15, hulls of 10 points per member circle); 0 (default) turns it off. Its own
    /// term (`group_inside`), independent of `use_group`.
    #[serde(default)]
    pub group_inside_penalty: f64,
}

impl RewardConfig {
    fn default_success() -> f64 {
        10.0
    }
    fn default_human_collision() -> f64 {
        -20.0
    }
    fn default_obstacle_collision() -> f64 {
        -10.0
    }
    fn default_true() -> bool {
        true
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        serde_json::from_value(serde_json::json!({})).expect("every reward field has a default")
    }
}

impl RewardConfig {
    /// Checks what serde cannot: finite terminal rewards, non-negative finite weights
    /// and distances, a non-positive prediction penalty. Fields are named as in the
    /// JSON, e.g. `prediction.cap`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, value) in [
            ("success", self.success),
            ("human_collision", self.human_collision),
            ("obstacle_collision", self.obstacle_collision),
            ("timeout", self.timeout),
        ] {
            finite(name, value)?;
        }
        match self.goal {
            GoalReward::PotentialDifference { factor } | GoalReward::Distance { factor } => {
                non_negative("goal.factor", factor)?
            }
        }
        match self.prediction {
            PredictionReward::Stepwise { penalty, radius, steps, .. } => {
                ConfigError::check_range("prediction.steps", steps, 1..=1000)?;
                finite("prediction.penalty", penalty)?;
                if penalty > 0.0 {
                    return Err(ConfigError::field("prediction.penalty", "must not be positive (it is a penalty)"));
                }
                non_negative("prediction.radius", radius)?;
            }
            PredictionReward::Distance { weight, cap, steps, .. } => {
                ConfigError::check_range("prediction.steps", steps, 1..=1000)?;
                non_negative("prediction.weight", weight)?;
                non_negative("prediction.cap", cap)?;
            }
        }
        match self.obstacle_distance {
            ObstacleDistanceReward::Discomfort { factor, discomfort_dist } => {
                non_negative("obstacle_distance.factor", factor)?;
                non_negative("obstacle_distance.discomfort_dist", discomfort_dist)?;
            }
            ObstacleDistanceReward::Distance { weight, cap } => {
                non_negative("obstacle_distance.weight", weight)?;
                non_negative("obstacle_distance.cap", cap)?;
            }
        }
        match self.group {
            GroupReward::Penalty { weight, cap } | GroupReward::Signed { weight, cap } => {
                non_negative("group.weight", weight)?;
                non_negative("group.cap", cap)?;
            }
        }
        non_negative("group_inside_penalty", self.group_inside_penalty)?;
        self.group_hull.validate().map_err(|err| err.within("group_hull"))
    }
}

/// The largest magnitude of a reward term, weight or distance: beyond it returns
/// and values swamp every other term (and PPO's value loss overflows f32).
const MAX_MAGNITUDE: f64 = 1e6;

fn finite(name: &str, value: f64) -> Result<(), ConfigError> {
    match value.abs() <= MAX_MAGNITUDE {
        true => Ok(()),
        false => Err(ConfigError::field(name, "must be a finite number of magnitude at most 1e6")),
    }
}

fn non_negative(name: &str, value: f64) -> Result<(), ConfigError> {
    match (0.0..=MAX_MAGNITUDE).contains(&value) {
        true => Ok(()),
        false => Err(ConfigError::field(name, "must be finite and non-negative, at most 1e6")),
    }
}

/// The terms of one step's reward; at most one terminal term is non-zero, and then
/// the dense terms are zero (the paper's case split).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RewardTerms {
    /// r_success.
    pub success: f64,
    /// r_coll_h.
    pub human_collision: f64,
    /// r_coll_o.
    pub obstacle_collision: f64,
    /// The timeout reward.
    pub timeout: f64,
    /// r_goal (in the configured form).
    pub goal: f64,
    /// r_pred_h.
    pub prediction: f64,
    /// r_dist_o.
    pub obstacle_distance: f64,
    /// r_group.
    pub group: f64,
    /// The Group-Aware baseline's inside penalty ([`RewardConfig::group_inside_penalty`]).
    #[serde(default)]
    pub group_inside: f64,
}

impl RewardTerms {
    /// The terms as reported (a trainer's update and `nav.eval` give their episode means):
    /// the four dense ones, the Group-Aware term and the terminal reward, in that order.
    pub fn reported(&self) -> [(&'static str, f64); 6] {
        [
            ("goal", self.goal),
            ("prediction", self.prediction),
            ("obstacle_distance", self.obstacle_distance),
            ("group", self.group),
            ("group_inside", self.group_inside),
            ("terminal", self.terminal()),
        ]
    }

    /// The terminal reward: success, a collision or the timeout (at most one is non-zero).
    pub fn terminal(&self) -> f64 {
        self.success + self.human_collision + self.obstacle_collision + self.timeout
    }

    /// Adds `other` term by term (an episode's sums, step by step).
    pub fn add(&mut self, other: &RewardTerms) {
        for (mine, theirs) in self.values_mut().into_iter().zip(other.values()) {
            *mine += theirs;
        }
    }

    /// The term-by-term mean of `terms` (zero for none).
    pub fn mean<'a>(terms: impl IntoIterator<Item = &'a RewardTerms>) -> RewardTerms {
        let (mut mean, mut n) = (RewardTerms::default(), 0usize);
        for t in terms {
            mean.add(t);
            n += 1;
        }
        for value in mean.values_mut() {
            *value /= n.max(1) as f64;
        }
        mean
    }

    /// The step's reward: the sum of its terms.
    pub fn total(&self) -> f64 {
        self.values().into_iter().sum()
    }

    fn values(&self) -> [f64; 9] {
        let t = self;
        [
            t.success,
            t.human_collision,
            t.obstacle_collision,
            t.timeout,
            t.goal,
            t.prediction,
            t.obstacle_distance,
            t.group,
            t.group_inside,
        ]
    }

    fn values_mut(&mut self) -> [&mut f64; 9] {
        let t = self;
        [
            &mut t.success,
            &mut t.human_collision,
            &mut t.obstacle_collision,
            &mut t.timeout,
            &mut t.goal,
            &mut t.prediction,
            &mut t.obstacle_distance,
            &mut t.group,
            &mut t.group_inside,
        ]
    }
}

/// r_goal: `alpha * (d_{t-1} - d_t)` or, in the paper's form, `-alpha * d_t`.
pub fn goal_term(config: &RewardConfig, previous_distance: f64, distance: f64) -> f64 {
    match config.goal {
        GoalReward::PotentialDifference { factor } => factor * (previous_distance - distance),
        GoalReward::Distance { factor } => -factor * distance,
    }
}

/// r_pred_h: `predicted` is `[horizon, n_humans]`, `visible` masks the slots.
pub fn prediction_term(config: &RewardConfig, robot: Vec2, predicted: &[Vec2], visible: &[bool]) -> f64 {
    let n = visible.len();
    if n == 0 || !config.use_prediction {
        return 0.0;
    }
    let steps = match config.prediction {
        PredictionReward::Stepwise { steps, .. } | PredictionReward::Distance { steps, .. } => steps,
    };
    let horizon = (predicted.len() / n).min(steps);
    let distance_at = |k: usize, i: usize| (predicted[k * n + i] - robot).length();
    match config.prediction {
        PredictionReward::Stepwise { penalty, radius, .. } => {
            let mut worst: f64 = 0.0;
            for k in 0..horizon {
                if (0..n).any(|i| visible[i] && distance_at(k, i) < radius) {
                    // Step k + 1 ahead costs penalty / 2^(k + 2).
                    worst = worst.min(penalty / 2f64.powi(k as i32 + 2));
                }
            }
            worst
        }
        PredictionReward::Distance { weight, cap, .. } => {
            let nearest = (0..horizon)
                .flat_map(|k| (0..n).filter(|&i| visible[i]).map(move |i| (k, i)))
                .map(|(k, i)| distance_at(k, i))
                .fold(f64::INFINITY, f64::min);
            proximity_penalty(weight, cap, nearest)
        }
    }
}

/// r_dist_o from the robot disc `(centre, radius)` to the nearest obstacle's surface.
pub fn obstacle_distance_term(
    config: &RewardConfig,
    robot: Vec2,
    robot_radius: f64,
    obstacles: &[Obstacle],
    dt: f64,
) -> f64 {
    let gap =
        obstacles.iter().map(|o| (o.position - robot).length() - o.radius - robot_radius).fold(f64::INFINITY, f64::min);
    match config.obstacle_distance {
        ObstacleDistanceReward::Discomfort { factor, discomfort_dist } => match gap < discomfort_dist {
            true => factor * dt * (gap - discomfort_dist),
            false => 0.0,
        },
        ObstacleDistanceReward::Distance { weight, cap } => proximity_penalty(weight, cap, gap),
    }
}

/// The paper's `beta * d` read as a proximity penalty: `beta * (min(d, cap) - cap)`,
/// zero from `cap` on (and for no neighbour, d = inf), the paper's slope below it.
fn proximity_penalty(weight: f64, cap: f64, distance: f64) -> f64 {
    weight * (distance.min(cap) - cap)
}

/// r_group against the nearest of `hulls` (those that count), in the configured form,
/// normalised by the hull's area. Zero when no hull counts.
pub fn group_term(config: &RewardConfig, robot: Vec2, hulls: &[&GroupHull]) -> f64 {
    if !config.use_group {
        return 0.0;
    }
    let nearest = hulls
        .iter()
        .filter(|h| h.area > 0.0)
        .map(|h| (h.signed_distance(robot), h.area))
        .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
    match nearest {
        None => 0.0,
        Some((signed, area)) => config.group.value(signed, area),
    }
}

/// The Group-Aware baseline's term: `-group_inside_penalty` for every hull whose flag in
/// `counts` is set and that holds `robot`.
pub fn inside_penalty_term(config: &RewardConfig, robot: Vec2, hulls: &[GroupHull], counts: &[bool]) -> f64 {
    if config.group_inside_penalty == 0.0 {
        return 0.0;
    }
    let inside = hulls.iter().zip(counts).filter(|&(hull, &counts)| counts && hull.contains(robot)).count();
    -config.group_inside_penalty * inside as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    const DISCS: HullShape = HullShape::MemberDiscs { samples: 64 };

    fn config() -> RewardConfig {
        RewardConfig::default()
    }

    #[test]
    fn goal_term_rewards_progress_and_punishes_retreat() {
        assert_eq!(goal_term(&config(), 5.0, 4.75), 0.5);
        assert_eq!(goal_term(&config(), 5.0, 5.25), -0.5);
    }

    #[test]
    fn prediction_term_takes_the_most_negative_intrusion() {
        let robot = Vec2::ZERO;
        // One human: 1.0 m away at k = 1, 0.5 m at k = 2 (intrudes: -20/8), 0.1 m at k = 3 (-20/16).
        let predicted = [Vec2::new(1.0, 0.0), Vec2::new(0.5, 0.0), Vec2::new(0.1, 0.0)];
        assert_eq!(prediction_term(&config(), robot, &predicted, &[true]), -2.5);
        // Intrusion at the first step costs -20/4.
        let near = [Vec2::new(0.59, 0.0), Vec2::new(3.0, 0.0), Vec2::new(3.0, 0.0)];
        assert_eq!(prediction_term(&config(), robot, &near, &[true]), -5.0);
        // 0.6 m exactly does not intrude; invisible humans never do.
        let edge = [Vec2::new(0.6, 0.0), Vec2::new(3.0, 0.0), Vec2::new(3.0, 0.0)];
        assert_eq!(prediction_term(&config(), robot, &edge, &[true]), 0.0);
        assert_eq!(prediction_term(&config(), robot, &near, &[false]), 0.0);
        let off = RewardConfig { use_prediction: false, ..config() };
        assert_eq!(prediction_term(&off, robot, &near, &[true]), 0.0);
    }

    #[test]
    fn obstacle_distance_term_starts_inside_the_discomfort_distance() {
        let obstacle = [Obstacle { position: Vec2::new(2.0, 0.0), radius: 1.0 }];
        // Gap 2 - 1 - 0.3 = 0.7: no penalty.
        assert_eq!(obstacle_distance_term(&config(), Vec2::ZERO, 0.3, &obstacle, 0.25), 0.0);
        // Gap 0.1: 5 * 0.25 * (0.1 - 0.25) = -0.1875.
        let r = obstacle_distance_term(&config(), Vec2::new(0.6, 0.0), 0.3, &obstacle, 0.25);
        assert!((r + 0.1875).abs() < 1e-12, "{r}");
    }

    fn with(json: serde_json::Value) -> RewardConfig {
        serde_json::from_value(json).expect("a valid reward config")
    }

    fn close(actual: f64, expected: f64) -> bool {
        (actual - expected).abs() < 1e-12
    }

    #[test]
    fn goal_term_in_either_form() {
        // (goal config, d_{t-1}, d_t, r_goal)
        let cases = [
            (serde_json::json!({ "form": "potential_difference" }), 5.0, 4.75, 0.5),
            (serde_json::json!({ "form": "potential_difference", "factor": 4.0 }), 5.0, 5.25, -1.0),
            // The paper's form: -alpha * d_t whatever the previous distance; alpha 0.01 by default.
            (serde_json::json!({ "form": "distance" }), 5.0, 4.75, -0.0475),
            (serde_json::json!({ "form": "distance", "factor": 0.2 }), 3.0, 4.0, -0.8),
            (serde_json::json!({ "form": "distance", "factor": 0.2 }), 0.5, 0.0, 0.0),
        ];
        for (goal, previous, distance, expected) in cases {
            let config = with(serde_json::json!({ "goal": goal }));
            let r = goal_term(&config, previous, distance);
            assert!(close(r, expected), "{goal}: {r} != {expected}");
        }
    }

    #[test]
    fn prediction_distance_form_penalises_the_nearest_visible_prediction_under_the_cap() {
        let config =
            with(serde_json::json!({ "prediction": { "form": "distance", "weight": 2.0, "cap": 1.0, "steps": 2 } }));
        let robot = Vec2::new(1.0, 1.0);
        let at = |x: f64, y: f64| robot + Vec2::new(x, y);
        // (predicted `[steps, 2 humans]`, visible, r_pred_h); centre distances from the robot.
        let cases = [
            // Nearest 0.4 m (human 1 at k = 2): 2 * (0.4 - 1).
            (vec![at(3.0, 0.0), at(0.0, 0.8), at(2.0, 0.0), at(0.0, 0.4)], [true, true], -1.2),
            // Human 1 hidden: its 0.4 m does not count, human 0's nearest is 0.5 m.
            (vec![at(0.5, 0.0), at(0.0, 0.2), at(2.0, 0.0), at(0.0, 0.4)], [true, false], -1.0),
            // Everything at or beyond the cap: zero.
            (vec![at(1.0, 0.0), at(0.0, 3.0), at(0.0, -1.5), at(4.0, 0.0)], [true, true], 0.0),
            // Only the first `steps` (2) of a longer prediction count: k = 3's 0.1 m is ignored.
            (
                vec![at(3.0, 0.0), at(3.0, 0.0), at(0.0, 0.7), at(3.0, 0.0), at(0.1, 0.0), at(0.0, 0.0)],
                [true, true],
                -0.6,
            ),
            // Nobody visible: zero.
            (vec![at(0.1, 0.0), at(0.0, 0.1), at(0.1, 0.0), at(0.0, 0.1)], [false, false], 0.0),
            // Touching a prediction: the whole cap, -2 * 1.
            (vec![at(0.0, 0.0), at(3.0, 0.0), at(3.0, 0.0), at(3.0, 0.0)], [true, true], -2.0),
        ];
        for (predicted, visible, expected) in &cases {
            let r = prediction_term(&config, robot, predicted, visible);
            assert!(close(r, *expected), "{predicted:?} {visible:?}: {r} != {expected}");
        }
        let off = RewardConfig { use_prediction: false, ..config };
        assert_eq!(prediction_term(&off, robot, &cases[0].0, &cases[0].1), 0.0);
        // The distance form's defaults: weight 2.5, cap 1 m, 5 steps.
        let defaults = with(serde_json::json!({ "prediction": { "form": "distance" } }));
        assert_eq!(defaults.prediction, PredictionReward::Distance { weight: 2.5, cap: 1.0, steps: 5 });
        assert!(close(prediction_term(&defaults, robot, &[at(0.0, 0.6)], &[true]), -1.0));
    }

    #[test]
    fn obstacle_distance_forms_use_the_gap_to_the_nearest_obstacle() {
        // Robot radius 0.3 at the origin; gaps 2 - 1 - 0.3 = 0.7, 0.8 - 0.4 - 0.3 = 0.1 and 3 - 0.5 - 0.3 = 2.2.
        let obstacles = [
            Obstacle { position: Vec2::new(2.0, 0.0), radius: 1.0 },
            Obstacle { position: Vec2::new(0.0, -0.8), radius: 0.4 },
            Obstacle { position: Vec2::new(-3.0, 0.0), radius: 0.5 },
        ];
        let discomfort = serde_json::json!({ "form": "discomfort" });
        let paper = serde_json::json!({ "form": "distance", "weight": 2.0, "cap": 0.5 });
        // (form, obstacles, r_dist_o) at dt = 0.25.
        let cases = [
            // The nearest gap 0.1: 5 * 0.25 * (0.1 - 0.25), and 2 * (0.1 - 0.5).
            (&discomfort, &obstacles[..], -0.1875),
            (&paper, &obstacles[..], -0.8),
            // Without the near one, the nearest gap is 0.7: beyond both.
            (&discomfort, &obstacles[..1], 0.0),
            (&paper, &obstacles[..1], 0.0),
            (&paper, &obstacles[2..], 0.0),
            (&paper, &[][..], 0.0),
        ];
        for (form, obstacles, expected) in cases {
            let config = with(serde_json::json!({ "obstacle_distance": form }));
            let r = obstacle_distance_term(&config, Vec2::ZERO, 0.3, obstacles, 0.25);
            assert!(close(r, expected), "{form} {obstacles:?}: {r} != {expected}");
        }
        // The distance form's defaults (weight 1, cap 0.5 m), below the prediction form's 2.5.
        let defaults = with(serde_json::json!({ "obstacle_distance": { "form": "distance" } }));
        assert_eq!(defaults.obstacle_distance, ObstacleDistanceReward::Distance { weight: 1.0, cap: 0.5 });
        assert!(close(obstacle_distance_term(&defaults, Vec2::ZERO, 0.3, &obstacles, 0.25), -0.4));
    }

    #[test]
    fn default_config_is_crowdnav_and_serialises_with_its_forms() {
        let config = config();
        assert_eq!(config.goal, GoalReward::PotentialDifference { factor: 2.0 });
        assert_eq!(config.prediction, PredictionReward::Stepwise { penalty: -20.0, radius: 0.6, steps: 5 });
        assert_eq!(config.obstacle_distance, ObstacleDistanceReward::Discomfort { factor: 5.0, discomfort_dist: 0.25 });
        let json = serde_json::to_value(config).unwrap();
        assert_eq!(json["goal"], serde_json::json!({ "form": "potential_difference", "factor": 2.0 }));
        assert_eq!(
            json["prediction"],
            serde_json::json!({ "form": "stepwise", "penalty": -20.0, "radius": 0.6, "steps": 5 })
        );
        assert_eq!(
            json["obstacle_distance"],
            serde_json::json!({ "form": "discomfort", "factor": 5.0, "discomfort_dist": 0.25 })
        );
        assert_eq!(json["group"], serde_json::json!({ "form": "penalty", "weight": 0.5, "cap": 1.0 }));
        assert_eq!(serde_json::from_value::<RewardConfig>(json).unwrap(), config);
        assert!(config.validate().is_ok());
    }

    #[test]
    fn parameters_of_another_form_and_unknown_forms_are_rejected() {
        for json in [
            serde_json::json!({ "goal": { "form": "distance", "radius": 1.0 } }),
            serde_json::json!({ "prediction": { "form": "distance", "penalty": -20.0 } }),
            // The form is required.
            serde_json::json!({ "prediction": { "cap": 1.0 } }),
            serde_json::json!({ "obstacle_distance": { "form": "discomfort", "cap": 0.5 } }),
            serde_json::json!({ "obstacle_distance": { "form": "potential" } }),
            // The flat fields before the forms.
            serde_json::json!({ "goal_factor": 2.0 }),
            serde_json::json!({ "group_weight": 0.5 }),
            serde_json::json!({ "group": { "form": "signed", "radius": 1.0 } }),
            serde_json::json!({ "group": { "weight": 1.0 } }),
        ] {
            assert!(serde_json::from_value::<RewardConfig>(json.clone()).is_err(), "{json} parsed");
        }
    }

    #[test]
    fn validate_names_the_offending_field() {
        let cases = [
            (serde_json::json!({ "goal": { "form": "potential_difference", "factor": -1.0 } }), "goal.factor"),
            (serde_json::json!({ "goal": { "form": "distance", "factor": -0.01 } }), "goal.factor"),
            (serde_json::json!({ "prediction": { "form": "stepwise", "penalty": 20.0 } }), "prediction.penalty"),
            (serde_json::json!({ "prediction": { "form": "stepwise", "radius": -0.6 } }), "prediction.radius"),
            (serde_json::json!({ "prediction": { "form": "distance", "weight": -2.5 } }), "prediction.weight"),
            (serde_json::json!({ "prediction": { "form": "distance", "cap": -1.0 } }), "prediction.cap"),
            (
                serde_json::json!({ "obstacle_distance": { "form": "discomfort", "factor": -5.0 } }),
                "obstacle_distance.factor",
            ),
            (
                serde_json::json!({ "obstacle_distance": { "form": "discomfort", "discomfort_dist": -0.25 } }),
                "obstacle_distance.discomfort_dist",
            ),
            (
                serde_json::json!({ "obstacle_distance": { "form": "distance", "weight": -1.0 } }),
                "obstacle_distance.weight",
            ),
            (serde_json::json!({ "obstacle_distance": { "form": "distance", "cap": -0.5 } }), "obstacle_distance.cap"),
            (serde_json::json!({ "group": { "form": "penalty", "weight": -0.5 } }), "group.weight"),
            (serde_json::json!({ "group": { "form": "signed", "cap": -1.0 } }), "group.cap"),
        ];
        for (json, field) in cases {
            let err = with(json.clone()).validate().expect_err("invalid");
            assert_eq!(err.field.as_deref(), Some(field), "{json}");
        }
        // NaN and infinities cannot come through JSON; set them directly.
        for (config, field) in [
            (RewardConfig { goal: GoalReward::Distance { factor: f64::NAN }, ..config() }, "goal.factor"),
            (
                RewardConfig {
                    prediction: PredictionReward::Distance { weight: 1.0, cap: f64::NAN, steps: 5 },
                    ..config()
                },
                "prediction.cap",
            ),
            (
                RewardConfig {
                    obstacle_distance: ObstacleDistanceReward::Distance { weight: f64::NAN, cap: 0.5 },
                    ..config()
                },
                "obstacle_distance.weight",
            ),
            (RewardConfig { timeout: f64::NAN, ..config() }, "timeout"),
            (RewardConfig { success: f64::INFINITY, ..config() }, "success"),
        ] {
            assert_eq!(config.validate().expect_err("NaN").field.as_deref(), Some(field));
        }
    }

    #[test]
    fn signed_group_term_is_the_papers_positive_outside_and_negative_inside() {
        let mut scratch = Vec::new();
        let hull =
            GroupHull::new(DISCS, [(Vec2::new(0.0, 0.0), 0.5), (Vec2::new(2.0, 0.0), 0.5)].into_iter(), &mut scratch);
        let area = hull.area;
        let signed = with(serde_json::json!({ "group": { "form": "signed" } }));
        // Outside, 0.5 m above the stadium's flat side.
        let outside = group_term(&signed, Vec2::new(1.0, 1.0), &[&hull]);
        assert!((outside - 0.5 * 0.5 / area).abs() < 1e-3, "{outside}");
        // Inside, 0.3 m from the boundary: negative.
        let inside = group_term(&signed, Vec2::new(1.0, 0.2), &[&hull]);
        assert!((inside + 0.5 * 0.3 / area).abs() < 1e-3, "{inside}");
        // Far away: capped at 1 m.
        let far = group_term(&signed, Vec2::new(1.0, 10.0), &[&hull]);
        assert!((far - 0.5 * 1.0 / area).abs() < 1e-9, "{far}");
        assert_eq!(group_term(&signed, Vec2::ZERO, &[]), 0.0);
    }

    #[test]
    fn penalty_group_term_is_never_positive_and_keeps_the_papers_slope() {
        let mut scratch = Vec::new();
        let hull =
            GroupHull::new(DISCS, [(Vec2::new(0.0, 0.0), 0.5), (Vec2::new(2.0, 0.0), 0.5)].into_iter(), &mut scratch);
        let area = hull.area;
        let penalty = config();
        assert_eq!(penalty.group, GroupReward::Penalty { weight: 0.5, cap: 1.0 });
        // (robot, r_group): 0.5 m outside, 0.3 m inside, beyond the cap, on the boundary.
        let cases = [
            (Vec2::new(1.0, 1.0), 0.5 * (0.5 - 1.0) / area),
            (Vec2::new(1.0, 0.2), 0.5 * (-0.3 - 1.0) / area),
            (Vec2::new(1.0, 10.0), 0.0),
            (Vec2::new(1.0, 0.5), -0.5 / area),
        ];
        for (robot, expected) in cases {
            let r = group_term(&penalty, robot, &[&hull]);
            assert!((r - expected).abs() < 1e-3, "{robot:?}: {r} != {expected}");
        }
        // The signed form minus its largest value, wherever the robot stands.
        let signed = RewardConfig { group: GroupReward::Signed { weight: 0.5, cap: 1.0 }, ..config() };
        for step in 0..60 {
            let robot = Vec2::new(1.0, -1.5 + 0.05 * step as f64);
            let (p, s) = (group_term(&penalty, robot, &[&hull]), group_term(&signed, robot, &[&hull]));
            assert!(p <= 0.0, "{robot:?}: {p}");
            assert!((p - (s - 0.5 / area)).abs() < 1e-9, "{robot:?}: {p} vs {s}");
        }
        assert_eq!(group_term(&penalty, Vec2::ZERO, &[]), 0.0);
    }

    #[test]
    fn nearest_hull_decides_the_group_term() {
        let mut scratch = Vec::new();
        let small =
            GroupHull::new(DISCS, [(Vec2::new(0.0, 0.0), 0.3), (Vec2::new(0.6, 0.0), 0.3)].into_iter(), &mut scratch);
        let big =
            GroupHull::new(DISCS, [(Vec2::new(5.0, 0.0), 0.5), (Vec2::new(8.0, 0.0), 0.5)].into_iter(), &mut scratch);
        // The robot sits inside the big hull: the inside (negative) term wins even though
        // the small hull's area is smaller.
        let signed = with(serde_json::json!({ "group": { "form": "signed" } }));
        let r = group_term(&signed, Vec2::new(6.5, 0.0), &[&small, &big]);
        assert!(r < 0.0);
        assert!((r + 0.5 * 0.5 / big.area).abs() < 1e-3, "{r}");
    }
}
