//! The paper's overall reward (Section V, Eq. "overall reward"): success, human and
//! obstacle collisions, the potential goal term, prediction proximity, obstacle distance, groups.
//!
//! Weights the paper omits come from CrowdNav++ (NOTES.md section 3); where the paper's
//! form is vague the lineage reading is used, each choice commented and configurable.

use serde::{Deserialize, Serialize};

use super::geometry::{GroupHull, HullShape, Vec2};
use super::world::Obstacle;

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
    /// alpha of r_goal; applied as potential shaping alpha * (d_{t-1} - d_t) (CrowdNav++: 2).
    #[serde(default = "RewardConfig::default_goal_factor")]
    pub goal_factor: f64,
    /// Whether r_pred_h is used (the paper's RL without prediction drops it).
    #[serde(default = "RewardConfig::default_true")]
    pub use_prediction: bool,
    /// CrowdNav++'s reading of r_pred_h: a prediction k steps ahead within
    /// `prediction_radius` of the robot costs `prediction_penalty / 2^(k+1)`; the most negative applies.
    #[serde(default = "RewardConfig::default_human_collision")]
    pub prediction_penalty: f64,
    /// Centre distance under which a predicted position counts as intruded, metres (0.6).
    #[serde(default = "RewardConfig::default_prediction_radius")]
    pub prediction_radius: f64,
    /// Future steps the prediction term looks at (5).
    #[serde(default = "RewardConfig::default_prediction_steps")]
    pub prediction_steps: usize,
    /// beta_2 of r_dist_o, read like CrowdNav's discomfort term: `factor * dt * (d - d_min)`
    /// while the gap d to the nearest obstacle is under `obstacle_discomfort_dist`.
    /// Half of CrowdNav's human factor 10, since the paper weights obstacles lower.
    #[serde(default = "RewardConfig::default_obstacle_distance_factor")]
    pub obstacle_distance_factor: f64,
    /// d_min of r_dist_o: surface gap, metres (CrowdNav's discomfort distance 0.25).
    #[serde(default = "RewardConfig::default_obstacle_discomfort_dist")]
    pub obstacle_discomfort_dist: f64,
    /// Whether r_group is used.
    #[serde(default = "RewardConfig::default_true")]
    pub use_group: bool,
    /// gamma of r_group = gamma * c * d / Area(H), c = +1 outside, -1 inside (no value in the paper).
    #[serde(default = "RewardConfig::default_group_weight")]
    pub group_weight: f64,
    /// Distances to the nearest hull beyond this count as this much, metres, so the
    /// outside bonus stays bounded (the paper's form grows without limit).
    #[serde(default = "RewardConfig::default_group_distance_cap")]
    pub group_distance_cap: f64,
    /// Only groups with a member in sensor range count (the robot cannot see others).
    #[serde(default = "RewardConfig::default_true")]
    pub group_visible_only: bool,
    /// The hull H(G) of r_group (the paper's: the members' positions, grown by the
    /// robot's radius so that pairs have an inside; see [`HullShape`]).
    #[serde(default)]
    pub group_hull: HullShape,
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
    fn default_goal_factor() -> f64 {
        2.0
    }
    fn default_true() -> bool {
        true
    }
    fn default_prediction_radius() -> f64 {
        0.6
    }
    fn default_prediction_steps() -> usize {
        5
    }
    fn default_obstacle_distance_factor() -> f64 {
        5.0
    }
    fn default_obstacle_discomfort_dist() -> f64 {
        0.25
    }
    fn default_group_weight() -> f64 {
        0.5
    }
    fn default_group_distance_cap() -> f64 {
        1.0
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        serde_json::from_value(serde_json::json!({})).expect("every reward field has a default")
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
    /// r_goal (potential difference).
    pub goal: f64,
    /// r_pred_h.
    pub prediction: f64,
    /// r_dist_o.
    pub obstacle_distance: f64,
    /// r_group.
    pub group: f64,
}

impl RewardTerms {
    /// The step's reward: the sum of its terms.
    pub fn total(&self) -> f64 {
        self.success
            + self.human_collision
            + self.obstacle_collision
            + self.timeout
            + self.goal
            + self.prediction
            + self.obstacle_distance
            + self.group
    }
}

/// r_goal as potential shaping: `alpha * (d_{t-1} - d_t)`.
pub fn goal_term(config: &RewardConfig, previous_distance: f64, distance: f64) -> f64 {
    config.goal_factor * (previous_distance - distance)
}

/// r_pred_h: `predicted` is `[horizon, n_humans]`, `visible` masks the slots.
pub fn prediction_term(config: &RewardConfig, robot: Vec2, predicted: &[Vec2], visible: &[bool]) -> f64 {
    let n = visible.len();
    if n == 0 || !config.use_prediction {
        return 0.0;
    }
    let horizon = (predicted.len() / n).min(config.prediction_steps);
    let mut worst: f64 = 0.0;
    for k in 0..horizon {
        let intruded = (0..n).any(|i| visible[i] && (predicted[k * n + i] - robot).length() < config.prediction_radius);
        if intruded {
            // Step k + 1 ahead costs penalty / 2^(k + 2).
            worst = worst.min(config.prediction_penalty / 2f64.powi(k as i32 + 2));
        }
    }
    worst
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
    match gap < config.obstacle_discomfort_dist {
        true => config.obstacle_distance_factor * dt * (gap - config.obstacle_discomfort_dist),
        false => 0.0,
    }
}

/// r_group against the nearest of `hulls` (those that count): positive outside,
/// negative inside, each normalised by the hull's area. Zero when no hull counts.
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
        Some((signed, area)) => {
            // c = 1 outside (signed > 0) and -1 inside; |signed| is the distance to the hull.
            let c = if signed > 0.0 { 1.0 } else { -1.0 };
            config.group_weight * c * signed.abs().min(config.group_distance_cap) / area
        }
    }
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

    #[test]
    fn group_term_is_positive_outside_and_negative_inside_normalised_by_area() {
        let mut scratch = Vec::new();
        let hull =
            GroupHull::new(DISCS, [(Vec2::new(0.0, 0.0), 0.5), (Vec2::new(2.0, 0.0), 0.5)].into_iter(), &mut scratch);
        let area = hull.area;
        // Outside, 0.5 m above the stadium's flat side.
        let outside = group_term(&config(), Vec2::new(1.0, 1.0), &[&hull]);
        assert!((outside - 0.5 * 0.5 / area).abs() < 1e-3, "{outside}");
        // Inside, 0.3 m from the boundary: negative.
        let inside = group_term(&config(), Vec2::new(1.0, 0.2), &[&hull]);
        assert!((inside + 0.5 * 0.3 / area).abs() < 1e-3, "{inside}");
        // Far away: capped at 1 m.
        let far = group_term(&config(), Vec2::new(1.0, 10.0), &[&hull]);
        assert!((far - 0.5 * 1.0 / area).abs() < 1e-9, "{far}");
        assert_eq!(group_term(&config(), Vec2::ZERO, &[]), 0.0);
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
        let r = group_term(&config(), Vec2::new(6.5, 0.0), &[&small, &big]);
        assert!(r < 0.0);
        assert!((r + 0.5 * 0.5 / big.area).abs() < 1e-3, "{r}");
    }
}
