//! The simulated world: humans in groups moved by ORCA, static discs, and a holonomic
//! robot that reaches its commanded velocity at once (paper Sections V and VI-A).
//!
//! One [`World::step`](crate::sim::world::World::step) advances every agent by `dt` (0.25 s) with velocities chosen
//! from the same state; the step reuses its buffers and does not allocate.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::geometry::Vec2;
use super::groups::{Group, GroupBehaviour, exit_goal, next_side, spread};
use super::orca::{OrcaAgent, OrcaParams, OrcaSolver};
use crate::job::ConfigError;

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

    /// Checks the step, the humans' ORCA settings and the group behaviour; fields are
    /// named relative to this section (`dt`, `orca.time_horizon`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check_positive("dt", self.dt, 10.0)?;
        self.orca.validate().map_err(|err| err.within("orca"))?;
        self.groups.validate().map_err(|err| err.within("groups"))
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
    /// The human's slot in its group's walking formation: an offset from the group's
    /// centroid in the group's frame (x along its heading), metres.
    pub slot: Vec2,
    /// The human's own destination: its slot around the group's goal.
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
    mean_slots: Vec<Vec2>,
    group_velocities: Vec<Vec2>,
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
            mean_slots: Vec::with_capacity(n_groups),
            group_velocities: Vec::with_capacity(n_groups),
            new_velocities: Vec::with_capacity(n_humans),
            solver: OrcaSolver::default(),
        }
    }

    /// Seconds simulated so far.
    pub fn time(&self) -> f64 {
        self.step_index as f64 * self.config.dt
    }

    /// Advances the world by one step: humans by ORCA toward their formation-keeping
    /// preferred velocities, the robot by `robot_velocity` (clipped to `v_max`).
    pub fn step(&mut self, robot_velocity: Vec2) {
        let dt = self.config.dt;
        self.compute_centroids();
        self.update_group_goals();
        self.update_group_motion();

        self.agents.clear();
        self.agents.extend(self.humans.iter().map(|h| OrcaAgent {
            position: h.position,
            velocity: h.velocity,
            radius: h.radius,
            group: Some(h.group),
        }));
        if self.config.robot_visible {
            self.agents.push(OrcaAgent {
                position: self.robot.position,
                velocity: self.robot.velocity,
                radius: self.robot.radius,
                group: None,
            });
        }

        self.new_velocities.clear();
        let behaviour = &self.config.groups;
        for (index, human) in self.humans.iter().enumerate() {
            let group = &self.groups[human.group];
            let centroid = self.centroids[human.group].0;
            let group_velocity = self.group_velocities[human.group];
            // Slots are taken relative to their group's mean, so the centroid moves at the
            // group's velocity even in hand-built worlds whose slots do not average to zero.
            let slot = human.slot - self.mean_slots[human.group];
            let pref = behaviour.preferred_velocity(human.position, slot, centroid, group, group_velocity);
            let velocity = self.solver.compute_velocity(
                &self.config.orca,
                &self.agents[index],
                behaviour.max_speed(group),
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

    /// Each group's spread (mean distance of its members to their centroid, metres),
    /// for groups of at least two members, appended to `out` in group order.
    pub fn group_spreads(&self, out: &mut Vec<f64>) {
        for g in 0..self.groups.len() {
            let members = self.humans.iter().filter(move |h| h.group == g).map(|h| h.position);
            if members.clone().nth(1).is_some() {
                out.push(spread(members));
            }
        }
    }

    fn compute_centroids(&mut self) {
        self.centroids.clear();
        self.centroids.resize(self.groups.len(), (Vec2::ZERO, 0));
        self.mean_slots.clear();
        self.mean_slots.resize(self.groups.len(), Vec2::ZERO);
        for human in &self.humans {
            let entry = &mut self.centroids[human.group];
            entry.0 += human.position;
            entry.1 += 1;
            self.mean_slots[human.group] += human.slot;
        }
        for (entry, mean_slot) in self.centroids.iter_mut().zip(&mut self.mean_slots) {
            if entry.1 > 0 {
                entry.0 /= entry.1 as f64;
                *mean_slot /= entry.1 as f64;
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
            group.goal = exit_goal(group.goal_side, self.half_size, group.exit_margin, &mut self.rng);
        }
    }

    /// Headings, group velocities and each member's own goal (its slot around the group's goal).
    fn update_group_motion(&mut self) {
        let behaviour = self.config.groups;
        self.group_velocities.clear();
        for (group, &(centroid, _)) in self.groups.iter_mut().zip(&self.centroids) {
            behaviour.update_heading(group, centroid);
            self.group_velocities.push(behaviour.group_velocity(group, centroid));
        }
        for human in &mut self.humans {
            let group = &self.groups[human.group];
            human.goal = group.goal + group.heading.rotate(human.slot);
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

    /// A pair abreast at x = -4 in its formation (slots 0.5 m either side, ORCA's safety
    /// space and the 0.4 m formation gap), heading for x = 6.
    fn pair_world(robot_visible: bool) -> World {
        let group = Group::new(Vec2::new(6.0, 0.0), 1, 1.0, Vec2::new(-4.0, 0.0));
        let human = |x: f64, y: f64| Human {
            position: Vec2::new(x, y),
            velocity: Vec2::ZERO,
            radius: 0.3,
            slot: Vec2::new(0.0, y),
            goal: group.goal,
            group: 0,
        };
        let config = WorldConfig { robot_visible, ..WorldConfig::default() };
        World::new(config, 6.0, vec![human(-4.0, 0.5), human(-4.0, -0.5)], vec![group], vec![], robot(), 1)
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
        // They keep their slots abreast, 1 m apart.
        let offset = world.humans[0].position - world.humans[1].position;
        assert!((offset - Vec2::new(0.0, 1.0)).length() < 0.05, "members left their slots: {offset}");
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
        world.config.groups.regoal = true;
        world.groups[0].goal = Vec2::new(-4.0, 0.0);
        world.step(Vec2::ZERO);
        assert_ne!(world.groups[0].goal_side, 1);
        let group = world.groups[0];
        assert_eq!(world.humans[0].goal, group.goal + group.heading.rotate(world.humans[0].slot));
    }

    #[test]
    fn arrived_group_stays_by_default_with_members_beside_the_goal() {
        let mut world = pair_world(false);
        for _ in 0..60 {
            world.step(Vec2::ZERO);
        }
        // 15 s at 1 m/s for a 10 m walk: arrived, each on its own goal 0.5 m from the group's.
        assert_eq!(world.groups[0].goal, Vec2::new(6.0, 0.0));
        for human in &world.humans {
            assert!((human.position - human.goal).length() < 0.05, "{human:?}");
            assert!(((human.goal - world.groups[0].goal).length() - 0.5).abs() < 1e-9);
        }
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

    use crate::sim::groups::{formation_slots, spread};
    use crate::sim::metrics::spread_summary;
    use crate::sim::scenario::{ScenarioConfig, generate};

    use super::*;

    /// How far a group's spread may exceed its formation's own: one body width of the
    /// largest human (2 x 0.5 m). When a stranger passes between two members, or a group
    /// is squeezed between an obstacle and another group, the members must open a gap of
    /// about one body; anything wider means the group does not hold together.
    const SQUEEZE_SLACK: f64 = 1.0;

    /// The spread of a group standing in its walking formation.
    fn formation_spread(radii: &[f64], config: &ScenarioConfig) -> f64 {
        spread(formation_slots(radii, config.formation_row_width, config.formation_gap).into_iter())
    }

    #[test]
    fn groups_keep_their_formation_in_paper_crowds() {
        let config = ScenarioConfig::default();
        // (spread beyond the group's own formation, spread) per group and step.
        let mut spreads = Vec::new();
        for seed in 0..20 {
            let scenario = generate(&config, &mut ChaCha8Rng::seed_from_u64(seed)).expect("places");
            let mut world = scenario.into_world(WorldConfig::default(), seed);
            let own: Vec<f64> = (0..world.groups.len())
                .map(|g| {
                    let radii: Vec<f64> = world.humans.iter().filter(|h| h.group == g).map(|h| h.radius).collect();
                    formation_spread(&radii, &config)
                })
                .collect();
            // 30 s: every group crosses the arena and meets others on the way.
            for _ in 0..120 {
                world.step(Vec2::ZERO);
                for (g, &own) in own.iter().enumerate() {
                    let members = world.humans.iter().filter(|h| h.group == g).map(|h| h.position);
                    let value = spread(members);
                    spreads.push((value - own, value));
                }
            }
        }
        // The largest formation (group_size_max members of human_radius_max) bounds
        // every group's own spread; p95 as nav.eval reports group_spread_p95_m.
        let largest = formation_spread(&vec![config.human_radius_max; config.group_size_max], &config);
        let (_, p95_excess) = spread_summary(spreads.iter().map(|s| s.0)).expect("groups of two or more");
        let (_, p95) = spread_summary(spreads.iter().map(|s| s.1)).expect("groups of two or more");
        assert!(p95_excess <= SQUEEZE_SLACK, "95th percentile spread beyond the formation's: {p95_excess} m");
        assert!(p95 <= largest + SQUEEZE_SLACK, "95th percentile spread {p95} m, bound {}", largest + SQUEEZE_SLACK);
    }

    #[test]
    fn group_split_by_an_obstacle_re_forms() {
        // A pair abreast (slots 0.5 m either side) walks at 1 m/s into a disc on its midline.
        let group = Group::new(Vec2::new(6.0, 0.0), 1, 1.0, Vec2::new(-4.0, 0.0));
        let human = |y: f64| Human {
            position: Vec2::new(-4.0, y),
            velocity: Vec2::ZERO,
            radius: 0.3,
            slot: Vec2::new(0.0, y),
            goal: group.goal,
            group: 0,
        };
        let obstacle = Obstacle { position: Vec2::ZERO, radius: 0.8 };
        let robot =
            Robot { position: Vec2::new(0.0, -5.5), velocity: Vec2::ZERO, radius: 0.3, v_max: 1.0, goal: Vec2::ZERO };
        let mut world = World::new(
            WorldConfig::default(),
            6.0,
            vec![human(0.5), human(-0.5)],
            vec![group],
            vec![obstacle],
            robot,
            0,
        );
        let own = 0.5;
        let (mut widest, mut passed_at, mut re_formed_at) = (0.0f64, None, None);
        for _ in 0..60 {
            world.step(Vec2::ZERO);
            let value = spread(world.humans.iter().map(|h| h.position));
            widest = widest.max(value);
            let behind = world.humans.iter().all(|h| h.position.x > obstacle.position.x + obstacle.radius + h.radius);
            if passed_at.is_none() && behind {
                passed_at = Some(world.time());
            }
            if passed_at.is_some() && re_formed_at.is_none() && value <= own + 0.05 {
                re_formed_at = Some(world.time());
            }
        }
        // Each went round its own side (the pair split) ...
        assert!(widest > own + 0.3, "the obstacle never split the pair: widest spread {widest}");
        // ... and it is back within 5 cm of its formation within 3 s (six relaxation
        // times) of both members clearing the disc.
        let passed = passed_at.expect("both members pass the obstacle");
        let re_formed = re_formed_at.expect("the pair re-forms");
        assert!(re_formed - passed <= 3.0, "re-formed {} s after passing", re_formed - passed);
    }
}
