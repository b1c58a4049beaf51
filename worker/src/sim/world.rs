//! The simulated world: humans in groups moved by ORCA, static discs, and a holonomic
//! robot that reaches its commanded velocity at once (paper Sections V and VI-A).
//!
//! One [`World::step`](crate::sim::world::World::step) advances every agent by `dt` (0.25 s) with velocities chosen
//! from the same state; the step reuses its buffers and does not allocate.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::geometry::Vec2;
use super::groups::{Group, GroupBehaviour, next_side, point_on_side};
use super::orca::{OrcaAgent, OrcaParams, OrcaSolver};

/// Dynamics settings of the world (CrowdNav++ defaults, NOTES.md section 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Simulation step, seconds.
    #[serde(default = "WorldConfig::default_dt")]
    pub dt: f64,
    /// Whether humans see (and avoid) the robot; CrowdNav++ keeps it invisible.
    #[serde(default)]
    pub robot_visible: bool,
    /// The humans' ORCA settings.
    #[serde(default)]
    pub orca: OrcaParams,
    /// How group members move together.
    #[serde(default)]
    pub groups: GroupBehaviour,
}

impl WorldConfig {
    fn default_dt() -> f64 {
        0.25
    }
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            dt: Self::default_dt(),
            robot_visible: false,
            orca: OrcaParams::default(),
            groups: GroupBehaviour::default(),
        }
    }
}

/// A pedestrian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Human {
    /// Position, metres.
    pub position: Vec2,
    /// Velocity, m/s.
    pub velocity: Vec2,
    /// Radius, metres.
    pub radius: f64,
    /// Preferred (and maximum) speed, m/s: the group's shared speed.
    pub preferred_speed: f64,
    /// Current destination: the group's goal.
    pub goal: Vec2,
    /// Index of the human's group in [`World::groups`]: the ground-truth hyperedge.
    pub group: usize,
}

/// A static circular obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre, metres.
    pub position: Vec2,
    /// Radius, metres.
    pub radius: f64,
}

/// The holonomic robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Robot {
    /// Position, metres.
    pub position: Vec2,
    /// Velocity, m/s (the last command, clipped to `v_max`).
    pub velocity: Vec2,
    /// Radius, metres (0.3).
    pub radius: f64,
    /// Maximum speed, m/s (1.0).
    pub v_max: f64,
    /// Goal position.
    pub goal: Vec2,
}

/// Everything that moves or blocks, and the clock.
#[derive(Debug, Clone)]
pub struct World {
    /// The dynamics settings.
    pub config: WorldConfig,
    /// Half the side of the square arena, metres (6 for the paper's 12 m).
    pub half_size: f64,
    /// The pedestrians.
    pub humans: Vec<Human>,
    /// The groups, indexed by [`Human::group`].
    pub groups: Vec<Group>,
    /// The static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// The robot.
    pub robot: Robot,
    /// Steps taken since the start.
    pub step_index: u64,
    rng: ChaCha8Rng,
    agents: Vec<OrcaAgent>,
    obstacle_discs: Vec<(Vec2, f64)>,
    centroids: Vec<(Vec2, usize)>,
    new_velocities: Vec<Vec2>,
    solver: OrcaSolver,
}

impl World {
    /// A world in the given state; `seed` drives later random choices (new group goals).
    pub fn new(
        config: WorldConfig,
        half_size: f64,
        humans: Vec<Human>,
        groups: Vec<Group>,
        obstacles: Vec<Obstacle>,
        robot: Robot,
        seed: u64,
    ) -> Self {
        let obstacle_discs = obstacles.iter().map(|o| (o.position, o.radius)).collect();
        let n_humans = humans.len();
        let n_groups = groups.len();
        Self {
            config,
            half_size,
            humans,
            groups,
            obstacles,
            robot,
            step_index: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
            agents: Vec::with_capacity(n_humans + 1),
            obstacle_discs,
            centroids: Vec::with_capacity(n_groups),
            new_velocities: Vec::with_capacity(n_humans),
            solver: OrcaSolver::default(),
        }
    }

    /// Seconds simulated so far.
    pub fn time(&self) -> f64 {
        self.step_index as f64 * self.config.dt
    }

    /// Advances the world by one step: humans by ORCA toward their group-blended
    /// preferred velocities, the robot by `robot_velocity` (clipped to `v_max`).
    pub fn step(&mut self, robot_velocity: Vec2) {
        let dt = self.config.dt;
        self.compute_centroids();
        self.update_group_goals();

        self.agents.clear();
        self.agents.extend(self.humans.iter().map(|h| OrcaAgent {
            position: h.position,
            velocity: h.velocity,
            radius: h.radius,
        }));
        if self.config.robot_visible {
            self.agents.push(OrcaAgent {
                position: self.robot.position,
                velocity: self.robot.velocity,
                radius: self.robot.radius,
            });
        }

        self.new_velocities.clear();
        for (index, human) in self.humans.iter().enumerate() {
            let group = &self.groups[human.group];
            let centroid = self.centroids[human.group].0;
            let pref = self.config.groups.preferred_velocity(human.position, centroid, group, dt);
            let velocity = self.solver.compute_velocity(
                &self.config.orca,
                &self.agents[index],
                human.preferred_speed,
                pref,
                &self.agents,
                Some(index),
                &self.obstacle_discs,
                dt,
            );
            self.new_velocities.push(velocity);
        }
        for (human, velocity) in self.humans.iter_mut().zip(&self.new_velocities) {
            human.velocity = *velocity;
            human.position += *velocity * dt;
        }
        self.robot.velocity = robot_velocity.clamp_length_max(self.robot.v_max);
        self.robot.position += self.robot.velocity * dt;
        self.step_index += 1;
    }

    /// Each group's member centroid, indexed by group.
    pub fn group_centroids(&self) -> impl Iterator<Item = Vec2> + '_ {
        (0..self.groups.len()).map(|g| {
            let (sum, count) = self
                .humans
                .iter()
                .filter(|h| h.group == g)
                .fold((Vec2::ZERO, 0usize), |(s, c), h| (s + h.position, c + 1));
            match count {
                0 => Vec2::ZERO,
                _ => sum / count as f64,
            }
        })
    }

    fn compute_centroids(&mut self) {
        self.centroids.clear();
        self.centroids.resize(self.groups.len(), (Vec2::ZERO, 0));
        for human in &self.humans {
            let entry = &mut self.centroids[human.group];
            entry.0 += human.position;
            entry.1 += 1;
        }
        for entry in &mut self.centroids {
            if entry.1 > 0 {
                entry.0 /= entry.1 as f64;
            }
        }
    }

    fn update_group_goals(&mut self) {
        if !self.config.groups.regoal {
            return;
        }
        for (g, group) in self.groups.iter_mut().enumerate() {
            let (centroid, count) = self.centroids[g];
            if count == 0 || (centroid - group.goal).length() > self.config.groups.regoal_distance {
                continue;
            }
            group.goal_side = next_side(group.goal_side, &mut self.rng);
            group.goal = point_on_side(group.goal_side, self.half_size, 1.0, &mut self.rng);
        }
        for human in &mut self.humans {
            human.goal = self.groups[human.group].goal;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> Robot {
        Robot {
            position: Vec2::new(-5.0, -5.0),
            velocity: Vec2::ZERO,
            radius: 0.3,
            v_max: 1.0,
            goal: Vec2::new(5.0, 5.0),
        }
    }

    fn pair_world(robot_visible: bool) -> World {
        let group = Group { goal: Vec2::new(6.0, 0.0), goal_side: 1, speed: 1.0 };
        let human = |x: f64, y: f64| Human {
            position: Vec2::new(x, y),
            velocity: Vec2::ZERO,
            radius: 0.3,
            preferred_speed: 1.0,
            goal: group.goal,
            group: 0,
        };
        let config = WorldConfig { robot_visible, ..WorldConfig::default() };
        World::new(config, 6.0, vec![human(-4.0, 0.4), human(-4.0, -0.4)], vec![group], vec![], robot(), 1)
    }

    #[test]
    fn robot_moves_at_its_clipped_command() {
        let mut world = pair_world(false);
        world.step(Vec2::new(3.0, 4.0));
        assert!((world.robot.velocity - Vec2::new(0.6, 0.8)).length() < 1e-12);
        assert!((world.robot.position - Vec2::new(-5.0 + 0.15, -5.0 + 0.2)).length() < 1e-12);
        assert_eq!(world.time(), 0.25);
    }

    #[test]
    fn group_walks_to_its_goal_together() {
        let mut world = pair_world(false);
        for _ in 0..20 {
            world.step(Vec2::ZERO);
        }
        let gap = (world.humans[0].position - world.humans[1].position).length();
        assert!(gap < 1.6, "members drifted apart: {gap}");
        assert!(world.humans.iter().all(|h| h.position.x > -0.5), "{:?}", world.humans);
    }

    #[test]
    fn invisible_robot_is_walked_through_and_visible_one_is_avoided() {
        let run = |visible: bool| {
            let mut world = pair_world(visible);
            world.humans.truncate(1);
            world.humans[0].position = Vec2::new(-4.0, 0.0);
            world.robot.position = Vec2::new(-2.0, 0.0);
            let mut min_gap = f64::INFINITY;
            for _ in 0..16 {
                world.step(Vec2::ZERO);
                min_gap = min_gap.min((world.humans[0].position - world.robot.position).length() - 0.6);
            }
            min_gap
        };
        assert!(run(false) < 0.0);
        assert!(run(true) > 0.0);
    }

    #[test]
    fn arrived_group_gets_a_new_goal_on_another_side() {
        let mut world = pair_world(false);
        world.groups[0].goal = Vec2::new(-4.0, 0.0);
        world.step(Vec2::ZERO);
        assert_ne!(world.groups[0].goal_side, 1);
        assert_eq!(world.humans[0].goal, world.groups[0].goal);
    }
}
#[cfg(test)]
mod crowd_tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::sim::scenario::{ScenarioConfig, generate};

    use super::*;

    #[test]
    fn paper_crowds_keep_humans_apart_and_out_of_obstacles() {
        let (mut worst_pair, mut worst_obstacle) = (f64::INFINITY, f64::INFINITY);
        for seed in 0..20 {
            let scenario = generate(&ScenarioConfig::default(), &mut ChaCha8Rng::seed_from_u64(seed)).expect("places");
            let mut world = scenario.into_world(WorldConfig::default(), seed);
            for _ in 0..120 {
                world.step(Vec2::ZERO);
                for (i, a) in world.humans.iter().enumerate() {
                    for b in &world.humans[i + 1..] {
                        worst_pair = worst_pair.min((a.position - b.position).length() - a.radius - b.radius);
                    }
                    for o in &world.obstacles {
                        worst_obstacle = worst_obstacle.min((a.position - o.position).length() - a.radius - o.radius);
                    }
                }
            }
        }
        // ORCA's safety space (0.15 m per agent) keeps real discs clear.
        assert!(worst_pair > 0.0, "humans overlap by {worst_pair}");
        assert!(worst_obstacle > 0.0, "a human enters an obstacle by {worst_obstacle}");
    }
}

#[cfg(test)]
mod cohesion_tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::sim::scenario::{ScenarioConfig, generate};

    use super::*;

    #[test]
    fn groups_walk_as_groups() {
        let mut spreads = Vec::new();
        for seed in 0..20 {
            let scenario = generate(&ScenarioConfig::default(), &mut ChaCha8Rng::seed_from_u64(seed)).expect("places");
            let mut world = scenario.into_world(WorldConfig::default(), seed);
            for _ in 0..120 {
                world.step(Vec2::ZERO);
                let centroids: Vec<Vec2> = world.group_centroids().collect();
                for h in &world.humans {
                    spreads.push((h.position - centroids[h.group]).length());
                }
            }
        }
        spreads.sort_by(f64::total_cmp);
        let median = spreads[spreads.len() / 2];
        let p95 = spreads[spreads.len() * 95 / 100];
        // Members of 2-5 people of radius 0.3-0.5 stay about a metre from their centroid;
        // they spread when squeezing past others (measured: median 1.10 m, 95 % 2.86 m).
        assert!(median < 1.5, "median distance to the centroid {median}");
        assert!(p95 < 3.5, "95th percentile distance to the centroid {p95}");
    }
}
