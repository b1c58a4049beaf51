//! The seeded scenario generator with the paper's distribution: 12 m square, five
//! groups of 2-5 in disjoint start circles, 1..5 obstacles, a robot task of >= 10 m (Section VI-A).
//!
//! Groups start in a circle touching one boundary and head for a random point on the
//! neighbouring or opposite boundary (our reading of "along the neighboring or the opposite boundary").
//! Members start in a compact copy of their walking formation ([`formation_slots`]),
//! centred in the circle and facing the goal.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::geometry::Vec2;
use super::groups::{Group, exit_goal, formation_extent, formation_slots, next_side, outward_normal, point_on_side};
use super::world::{Human, Obstacle, Robot, World, WorldConfig};
use crate::job::ConfigError;

/// The distribution of cases (paper Section VI-A defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Side of the square arena, metres.
    #[serde(default = "ScenarioConfig::default_square_size")]
    pub square_size: f64,
    /// Number of groups (0: no humans, for easy test tasks).
    #[serde(default = "ScenarioConfig::default_n_groups")]
    pub n_groups: usize,
    /// Smallest group.
    #[serde(default = "ScenarioConfig::default_group_size_min")]
    pub group_size_min: usize,
    /// Largest group.
    #[serde(default = "ScenarioConfig::default_group_size_max")]
    pub group_size_max: usize,
    /// Radius of each group's start circle, metres (members' discs lie inside it; start
    /// circles are disjoint, so groups start apart).
    #[serde(default = "ScenarioConfig::default_group_circle_radius")]
    pub group_circle_radius: f64,
    /// Gap between neighbouring members' discs in the compact start formation, metres.
    #[serde(default = "ScenarioConfig::default_member_gap")]
    pub member_gap: f64,
    /// Most members walking abreast in one row of a formation (3: Moussaïd et al. 2010
    /// see pairs and triples abreast at low density; larger groups here walk in rows).
    #[serde(default = "ScenarioConfig::default_formation_row_width")]
    pub formation_row_width: usize,
    /// Gap between neighbouring members' discs in the walking formation, metres: ORCA's
    /// safety space on both discs (2 x 0.15 m) plus 0.1 m of our choice, so that keeping
    /// formation never conflicts with collision avoidance.
    #[serde(default = "ScenarioConfig::default_formation_gap")]
    pub formation_gap: f64,
    /// Whether groups leave the arena: a group's goal lies beyond its boundary point by
    /// its formation's radius, so an arrived group stands outside the square, as
    /// pedestrians leave a scene where they reach its edge (true, our reading of a
    /// destination "along the boundary"). False: the centroid stops on the boundary
    /// point, and arrived groups stand inside the square, where they block robot goals.
    #[serde(default = "ScenarioConfig::default_true")]
    pub groups_leave_arena: bool,
    /// Lower bound of a group's speed, m/s.
    #[serde(default = "ScenarioConfig::default_speed_min")]
    pub speed_min: f64,
    /// Upper bound of a group's speed, m/s.
    #[serde(default = "ScenarioConfig::default_speed_max")]
    pub speed_max: f64,
    /// Lower bound of a human's radius, metres.
    #[serde(default = "ScenarioConfig::default_human_radius_min")]
    pub human_radius_min: f64,
    /// Upper bound of a human's radius, metres.
    #[serde(default = "ScenarioConfig::default_human_radius_max")]
    pub human_radius_max: f64,
    /// Fewest obstacles.
    #[serde(default = "ScenarioConfig::default_obstacles_min")]
    pub obstacles_min: usize,
    /// Most obstacles (the paper: the number of groups).
    #[serde(default = "ScenarioConfig::default_n_groups")]
    pub obstacles_max: usize,
    /// Lower bound of an obstacle's radius, metres.
    #[serde(default = "ScenarioConfig::default_obstacle_radius_min")]
    pub obstacle_radius_min: f64,
    /// Upper bound of an obstacle's radius, metres.
    #[serde(default = "ScenarioConfig::default_obstacle_radius_max")]
    pub obstacle_radius_max: f64,
    /// Obstacles lie inside the centred circle of this radius, metres.
    #[serde(default = "ScenarioConfig::default_obstacle_area_radius")]
    pub obstacle_area_radius: f64,
    /// Least distance between the robot's start and goal, metres.
    #[serde(default = "ScenarioConfig::default_robot_min_travel")]
    pub robot_min_travel: f64,
    /// The robot's radius, metres.
    #[serde(default = "ScenarioConfig::default_robot_radius")]
    pub robot_radius: f64,
    /// The robot's maximum speed, m/s.
    #[serde(default = "ScenarioConfig::default_robot_v_max")]
    pub robot_v_max: f64,
    /// Smallest clearance between the robot's start or goal and an obstacle, and
    /// between obstacles and start circles, metres.
    #[serde(default = "ScenarioConfig::default_clearance")]
    pub clearance: f64,
    /// Smallest gap between two obstacles, metres. The paper is silent; 1 m lets the
    /// robot (0.6 m wide, plus ORCA's safety space) pass between any two, so obstacles
    /// never form pockets that trap it.
    #[serde(default = "ScenarioConfig::default_obstacle_gap")]
    pub obstacle_gap: f64,
}

impl ScenarioConfig {
    fn default_square_size() -> f64 {
        12.0
    }
    fn default_n_groups() -> usize {
        5
    }
    fn default_group_size_min() -> usize {
        2
    }
    fn default_group_size_max() -> usize {
        5
    }
    fn default_group_circle_radius() -> f64 {
        1.8
    }
    fn default_member_gap() -> f64 {
        0.05
    }
    fn default_true() -> bool {
        true
    }
    fn default_formation_row_width() -> usize {
        3
    }
    fn default_formation_gap() -> f64 {
        0.4
    }
    fn default_speed_min() -> f64 {
        0.5
    }
    fn default_speed_max() -> f64 {
        1.5
    }
    fn default_human_radius_min() -> f64 {
        0.3
    }
    fn default_human_radius_max() -> f64 {
        0.5
    }
    fn default_obstacles_min() -> usize {
        1
    }
    fn default_obstacle_radius_min() -> f64 {
        0.6
    }
    fn default_obstacle_radius_max() -> f64 {
        1.0
    }
    fn default_obstacle_area_radius() -> f64 {
        6.0
    }
    fn default_robot_min_travel() -> f64 {
        10.0
    }
    fn default_robot_radius() -> f64 {
        0.3
    }
    fn default_robot_v_max() -> f64 {
        1.0
    }
    fn default_obstacle_gap() -> f64 {
        1.0
    }
    fn default_clearance() -> f64 {
        0.2
    }

    /// Checks ranges and that a case can be placed at all.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check_bounds()?;
        let half = self.square_size / 2.0;
        let checks: [(&str, bool, &str); 13] = [
            ("square_size", self.square_size > 0.0, "must be positive"),
            ("n_groups", self.n_groups <= 1000, "must be at most 1000 (0: no humans)"),
            ("group_size_min", self.group_size_min >= 1, "must be at least 1"),
            ("group_size_max", self.group_size_min <= self.group_size_max, "must be >= group_size_min"),
            ("speed_max", 0.0 < self.speed_min && self.speed_min <= self.speed_max, "need 0 < speed_min <= speed_max"),
            (
                "human_radius_max",
                0.0 < self.human_radius_min && self.human_radius_min <= self.human_radius_max,
                "need 0 < human_radius_min <= human_radius_max",
            ),
            ("obstacles_max", self.obstacles_min <= self.obstacles_max, "must be >= obstacles_min"),
            (
                "obstacle_radius_max",
                0.0 < self.obstacle_radius_min && self.obstacle_radius_min <= self.obstacle_radius_max,
                "need 0 < obstacle_radius_min <= obstacle_radius_max",
            ),
            (
                "group_circle_radius",
                self.human_radius_max < self.group_circle_radius && self.group_circle_radius < half,
                "must exceed human_radius_max and fit in the square",
            ),
            ("member_gap", self.member_gap.is_finite() && self.member_gap >= 0.0, "must be >= 0"),
            ("formation_gap", self.formation_gap.is_finite() && self.formation_gap >= 0.0, "must be >= 0"),
            ("formation_row_width", self.formation_row_width >= 1, "must be at least 1"),
            (
                "robot_min_travel",
                self.robot_min_travel < (self.square_size - 2.0 * self.robot_radius) * std::f64::consts::SQRT_2,
                "longer than the square's diagonal",
            ),
        ];
        for (field, ok, message) in checks {
            if !ok {
                return Err(ConfigError::field(field, message));
            }
        }
        if self.largest_start_extent() > self.group_circle_radius + 1e-9 {
            return Err(ConfigError::field(
                "group_circle_radius",
                "too small for the start formation of group_size_max members of human_radius_max",
            ));
        }
        Ok(())
    }

    /// Ranges no case could be drawn or simulated outside of: sizes of a square
    /// of at most 1 km, groups of at most 100, walking speeds, counts.
    fn check_bounds(&self) -> Result<(), ConfigError> {
        ConfigError::check_positive("square_size", self.square_size, 1000.0)?;
        ConfigError::check_range("group_size_max", self.group_size_max, 1..=100)?;
        ConfigError::check_range("formation_row_width", self.formation_row_width, 1..=100)?;
        ConfigError::check_positive("speed_max", self.speed_max, 10.0)?;
        ConfigError::check_positive("human_radius_max", self.human_radius_max, 10.0)?;
        ConfigError::check_range("obstacles_max", self.obstacles_max, 0..=1000)?;
        ConfigError::check_positive("obstacle_radius_max", self.obstacle_radius_max, 100.0)?;
        ConfigError::check_positive("obstacle_area_radius", self.obstacle_area_radius, 1000.0)?;
        ConfigError::check_range("obstacle_gap", self.obstacle_gap, 0.0..=100.0)?;
        ConfigError::check_range("clearance", self.clearance, 0.0..=100.0)?;
        ConfigError::check_range("member_gap", self.member_gap, 0.0..=10.0)?;
        ConfigError::check_range("formation_gap", self.formation_gap, 0.0..=10.0)?;
        ConfigError::check_positive("robot_radius", self.robot_radius, 10.0)?;
        ConfigError::check_positive("robot_v_max", self.robot_v_max, 10.0)?;
        ConfigError::check_range("robot_min_travel", self.robot_min_travel, 0.0..=2000.0)
    }

    /// How far from its centre the largest start formation reaches (members of
    /// `human_radius_max`, `group_size_max` of them), metres.
    pub fn largest_start_extent(&self) -> f64 {
        let radii = vec![self.human_radius_max; self.group_size_max];
        formation_extent(&formation_slots(&radii, self.formation_row_width, self.member_gap), &radii)
    }
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        serde_json::from_value(serde_json::json!({})).expect("every scenario field has a default")
    }
}

/// Why no case could be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// Rejection sampling found no placement in its budget of tries.
    #[error("could not place {what} after {tries} tries; loosen the scenario settings")]
    NoPlacement {
        /// What was being placed.
        what: &'static str,
        /// Tries spent.
        tries: usize,
    },
}

/// One drawn case, before it becomes a [`World`].
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Half the square's side.
    pub half_size: f64,
    /// Humans, grouped by [`Human::group`].
    pub humans: Vec<Human>,
    /// Groups with their goals and speeds.
    pub groups: Vec<Group>,
    /// Each group's start circle `(centre, radius)`.
    pub start_circles: Vec<(Vec2, f64)>,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// The robot at its start, with its goal.
    pub robot: Robot,
}

impl Scenario {
    /// The world of this case; `seed` drives its later random choices.
    pub fn into_world(self, config: WorldConfig, seed: u64) -> World {
        World::new(config, self.half_size, self.humans, self.groups, self.obstacles, self.robot, seed)
    }
}

const CASE_TRIES: usize = 200;
const PLACE_TRIES: usize = 500;

/// Draws one case. Whole cases are redrawn when a placement fails, so the result is
/// a function of the generator's state alone.
pub fn generate(config: &ScenarioConfig, rng: &mut impl Rng) -> Result<Scenario, ScenarioError> {
    for _ in 0..CASE_TRIES {
        if let Some(scenario) = try_generate(config, rng) {
            return Ok(scenario);
        }
    }
    Err(ScenarioError::NoPlacement { what: "a whole case", tries: CASE_TRIES })
}

fn try_generate(config: &ScenarioConfig, rng: &mut impl Rng) -> Option<Scenario> {
    let half = config.square_size / 2.0;
    let circle_r = config.group_circle_radius;

    // Start circles: touching a random side, inside the square, pairwise disjoint.
    let mut start_circles: Vec<(Vec2, f64)> = Vec::with_capacity(config.n_groups);
    let mut start_sides = Vec::with_capacity(config.n_groups);
    for _ in 0..config.n_groups {
        let placed = (0..PLACE_TRIES).find_map(|_| {
            let side: u8 = rng.random_range(0..4);
            let edge_point = point_on_side(side, half, circle_r, rng);
            let center = edge_point - circle_r * outward_normal(side);
            let free = start_circles.iter().all(|&(c, r)| (c - center).length() >= r + circle_r);
            free.then_some((center, side))
        })?;
        start_circles.push((placed.0, circle_r));
        start_sides.push(placed.1);
    }

    // Groups: size, shared speed, goal on a neighbouring or opposite side; members in a
    // compact formation facing the goal, each with its walking slot.
    let mut groups = Vec::with_capacity(config.n_groups);
    let mut humans = Vec::new();
    for (g, (&(center, _), &side)) in start_circles.iter().zip(&start_sides).enumerate() {
        let size = rng.random_range(config.group_size_min..=config.group_size_max);
        let speed = rng.random_range(config.speed_min..=config.speed_max);
        let radii: Vec<f64> =
            (0..size).map(|_| rng.random_range(config.human_radius_min..=config.human_radius_max)).collect();
        let start = formation_slots(&radii, config.formation_row_width, config.member_gap);
        let walking = formation_slots(&radii, config.formation_row_width, config.formation_gap);
        let exit_margin = match config.groups_leave_arena {
            true => formation_extent(&walking, &radii),
            false => 0.0,
        };
        let goal_side = next_side(side, rng);
        let goal = exit_goal(goal_side, half, exit_margin, rng);
        let group = Group { exit_margin, ..Group::new(goal, goal_side, speed, center) };
        for ((&radius, &start), &slot) in radii.iter().zip(&start).zip(&walking) {
            let position = center + group.heading.rotate(start);
            let goal = group.goal + group.heading.rotate(slot);
            humans.push(Human { position, velocity: Vec2::ZERO, radius, slot, goal, group: g });
        }
        groups.push(group);
    }

    // Obstacles: inside the centred circle, clear of start circles and of each other.
    let n_obstacles = rng.random_range(config.obstacles_min..=config.obstacles_max);
    let mut obstacles: Vec<Obstacle> = Vec::with_capacity(n_obstacles);
    for _ in 0..n_obstacles {
        let radius = rng.random_range(config.obstacle_radius_min..=config.obstacle_radius_max);
        let position = (0..PLACE_TRIES).find_map(|_| {
            let p = uniform_in_disc((config.obstacle_area_radius - radius).max(0.0), rng);
            let clear_of_groups = start_circles.iter().all(|&(c, r)| (c - p).length() >= r + radius + config.clearance);
            let clear_of_obstacles =
                obstacles.iter().all(|o| (o.position - p).length() >= o.radius + radius + config.obstacle_gap);
            (clear_of_groups && clear_of_obstacles).then_some(p)
        })?;
        obstacles.push(Obstacle { position, radius });
    }

    // Robot: start clear of start circles and obstacles, goal clear of obstacles, >= min travel apart.
    let inner = half - config.robot_radius;
    let clear_of_obstacles = |p: Vec2| {
        obstacles.iter().all(|o| (o.position - p).length() >= o.radius + config.robot_radius + config.clearance)
    };
    let (start, goal) = (0..PLACE_TRIES * 20).find_map(|_| {
        let start = Vec2::new(rng.random_range(-inner..=inner), rng.random_range(-inner..=inner));
        let goal = Vec2::new(rng.random_range(-inner..=inner), rng.random_range(-inner..=inner));
        let far_enough = (goal - start).length() >= config.robot_min_travel;
        let start_free = start_circles.iter().all(|&(c, r)| (c - start).length() >= r + config.robot_radius);
        (far_enough && start_free && clear_of_obstacles(start) && clear_of_obstacles(goal)).then_some((start, goal))
    })?;
    let robot =
        Robot { position: start, velocity: Vec2::ZERO, radius: config.robot_radius, v_max: config.robot_v_max, goal };
    Some(Scenario { half_size: half, humans, groups, start_circles, obstacles, robot })
}

fn uniform_in_disc(radius: f64, rng: &mut impl Rng) -> Vec2 {
    let r = radius * rng.random::<f64>().sqrt();
    let angle = rng.random_range(0.0..std::f64::consts::TAU);
    Vec2::new(r * angle.cos(), r * angle.sin())
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn a_case_without_groups_has_no_humans_and_steps() {
        use std::sync::Arc;

        let config = ScenarioConfig { n_groups: 0, obstacles_min: 0, obstacles_max: 0, ..ScenarioConfig::default() };
        assert!(config.validate().is_ok(), "n_groups 0 (no humans) is allowed");
        let scenario = generate(&config, &mut ChaCha8Rng::seed_from_u64(1)).expect("places");
        assert!(scenario.humans.is_empty() && scenario.groups.is_empty() && scenario.obstacles.is_empty());
        let env_config = crate::sim::env::EnvConfig { scenario: config, ..Default::default() };
        let mut env =
            crate::sim::env::NavEnv::new(env_config, Arc::new(crate::sim::forecast::ConstantVelocity)).expect("valid");
        let observation = env.reset(3).expect("resets");
        assert_eq!(observation.n_humans, 0);
        let toward_goal = observation.robot.goal - observation.robot.position;
        let outcome = env.step(toward_goal * (1.0 / toward_goal.length())).expect("steps");
        assert!(outcome.reward > 0.0, "progress toward the goal pays: {}", outcome.reward);
    }

    fn draw(seed: u64) -> Scenario {
        generate(&ScenarioConfig::default(), &mut ChaCha8Rng::seed_from_u64(seed)).expect("default cases place")
    }

    #[test]
    fn distribution_over_many_seeds_matches_the_paper() {
        let config = ScenarioConfig::default();
        let mut sizes = [0usize; 6];
        let mut obstacle_counts = [0usize; 6];
        let (mut speed_lo, mut speed_hi) = (f64::INFINITY, 0.0f64);
        let mut goal_relation = [0usize; 4];
        for seed in 0..300 {
            let s = draw(seed);
            assert_eq!(s.groups.len(), 5);
            assert!((10..=25).contains(&s.humans.len()));
            for (g, group) in s.groups.iter().enumerate() {
                let members: Vec<&Human> = s.humans.iter().filter(|h| h.group == g).collect();
                sizes[members.len()] += 1;
                assert!(members.iter().all(|h| (h.goal - group.goal - group.heading.rotate(h.slot)).length() < 1e-9));
                speed_lo = speed_lo.min(group.speed);
                speed_hi = speed_hi.max(group.speed);
                let (center, r) = s.start_circles[g];
                for (i, a) in members.iter().enumerate() {
                    assert!((a.position - center).length() + a.radius <= r + 1e-9, "member outside its circle");
                    assert!((0.3..=0.5).contains(&a.radius));
                    for b in &members[i + 1..] {
                        assert!((a.position - b.position).length() >= a.radius + b.radius, "members overlap");
                    }
                }
                // Goal beyond a boundary point by the formation's radius: the arrived group stands outside.
                let boundary_point = group.goal - group.exit_margin * outward_normal(group.goal_side);
                assert!((boundary_point.x.abs() - 6.0).abs() < 1e-9 || (boundary_point.y.abs() - 6.0).abs() < 1e-9);
                for h in &members {
                    let standing = group.goal + group.heading.rotate(h.slot);
                    assert!(standing.abs().max_element() >= 6.0 + h.radius - 1e-9, "stands inside the square");
                }
                // Start side: where the circle touches; the goal side is never that one.
                let start_side =
                    (0..4u8).find(|&side| (center + r * outward_normal(side)).abs().max_element() >= 6.0 - 1e-9);
                let start_side = start_side.expect("start circle touches a side");
                goal_relation[((group.goal_side + 4 - start_side) % 4) as usize] += 1;
            }
            for (i, &(a, ra)) in s.start_circles.iter().enumerate() {
                assert!(a.abs().max_element() + ra <= 6.0 + 1e-9);
                for &(b, rb) in &s.start_circles[i + 1..] {
                    assert!((a - b).length() >= ra + rb, "start circles overlap");
                }
            }
            obstacle_counts[s.obstacles.len()] += 1;
            for o in &s.obstacles {
                assert!((0.6..=1.0).contains(&o.radius));
                assert!(o.position.length() + o.radius <= 6.0 + 1e-9);
            }
            for (i, a) in s.obstacles.iter().enumerate() {
                for b in &s.obstacles[i + 1..] {
                    assert!((a.position - b.position).length() >= a.radius + b.radius + 1.0, "obstacles too close");
                }
            }
            assert!((s.robot.goal - s.robot.position).length() >= config.robot_min_travel);
            assert!(s.robot.position.abs().max_element() <= 5.7 + 1e-9);
        }
        // Every size 2..5 and count 1..5 occurs, roughly uniformly (1500 groups, 300 cases).
        assert!(sizes[2..=5].iter().all(|&n| n > 300), "{sizes:?}");
        assert!(obstacle_counts[1..=5].iter().all(|&n| n > 30), "{obstacle_counts:?}");
        assert!(speed_lo < 0.55 && speed_hi > 1.45, "{speed_lo} {speed_hi}");
        assert_eq!(goal_relation[0], 0);
        assert!(goal_relation[1..].iter().all(|&n| n > 400), "{goal_relation:?}");
    }

    #[test]
    fn same_seed_gives_the_same_case() {
        let (a, b) = (draw(42), draw(42));
        assert_eq!(a.humans, b.humans);
        assert_eq!(a.obstacles, b.obstacles);
        assert_eq!(a.robot, b.robot);
        assert_ne!(draw(43).robot, a.robot);
    }

    #[test]
    fn impossible_settings_are_rejected() {
        let config = ScenarioConfig { robot_min_travel: 20.0, ..ScenarioConfig::default() };
        assert_eq!(config.validate().unwrap_err().field.as_deref(), Some("robot_min_travel"));
        assert!(ScenarioConfig::default().validate().is_ok());
    }
}
