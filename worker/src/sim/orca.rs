//! Optimal reciprocal collision avoidance with RVO2's semantics: ORCA half-planes
//! from neighbours and the linear programs 1-3 (van den Berg et al. 2011; paper Section VI-A).
//!
//! A port of RVO2's agent ORCA-line construction (reciprocity 0.5) and its
//! incremental linear programs, written for discs. Deterministic: no random tie-breaks.

use serde::{Deserialize, Serialize};

use super::geometry::Vec2;
use crate::job::ConfigError;

/// RVO2's tolerance for parallel lines.
const RVO_EPSILON: f64 = 1e-5;

/// ORCA settings: CrowdNav++'s (NOTES.md section 3) as defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrcaParams {
    /// Agents nearer than this (centre distance, metres) are neighbours.
    #[serde(default = "OrcaParams::default_neighbor_dist")]
    pub neighbor_dist: f64,
    /// At most this many nearest agents are considered.
    #[serde(default = "OrcaParams::default_max_neighbors")]
    pub max_neighbors: usize,
    /// Time horizon for other agents, seconds.
    #[serde(default = "OrcaParams::default_time_horizon")]
    pub time_horizon: f64,
    /// Time horizon for static obstacles, seconds.
    #[serde(default = "OrcaParams::default_time_horizon")]
    pub time_horizon_obst: f64,
    /// Added to every agent's radius (not to obstacles'), metres.
    #[serde(default = "OrcaParams::default_safety_space")]
    pub safety_space: f64,
    /// Share of the avoidance an agent takes on against another agent (RVO2: 0.5).
    #[serde(default = "OrcaParams::default_reciprocity")]
    pub reciprocity: f64,
    /// Time horizon between members of one group, seconds. Our choice, 1 s: members
    /// coordinate and walk side by side, so they close gaps that ORCA's 5 s horizon
    /// would let shrink only with a time constant of about 5 s (a split group then
    /// takes over 10 s to re-form). Strangers keep `time_horizon`.
    #[serde(default = "OrcaParams::default_group_time_horizon")]
    pub group_time_horizon: f64,
}

impl OrcaParams {
    /// Checks every setting is one a simulation can use: positive horizons (ORCA
    /// divides by them), distances and shares in range. Fields are named relative to
    /// this section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check_positive("neighbor_dist", self.neighbor_dist, 1000.0)?;
        ConfigError::check_range("max_neighbors", self.max_neighbors, 0..=1000)?;
        ConfigError::check_positive("time_horizon", self.time_horizon, 1000.0)?;
        ConfigError::check_positive("time_horizon_obst", self.time_horizon_obst, 1000.0)?;
        ConfigError::check_range("safety_space", self.safety_space, 0.0..=10.0)?;
        ConfigError::check_range("reciprocity", self.reciprocity, 0.0..=1.0)?;
        ConfigError::check_positive("group_time_horizon", self.group_time_horizon, 1000.0)
    }

    fn default_neighbor_dist() -> f64 {
        10.0
    }
    fn default_max_neighbors() -> usize {
        10
    }
    fn default_time_horizon() -> f64 {
        5.0
    }
    fn default_safety_space() -> f64 {
        0.15
    }
    fn default_reciprocity() -> f64 {
        0.5
    }
    fn default_group_time_horizon() -> f64 {
        1.0
    }
}

impl Default for OrcaParams {
    fn default() -> Self {
        Self {
            neighbor_dist: Self::default_neighbor_dist(),
            max_neighbors: Self::default_max_neighbors(),
            time_horizon: Self::default_time_horizon(),
            time_horizon_obst: Self::default_time_horizon(),
            safety_space: Self::default_safety_space(),
            reciprocity: Self::default_reciprocity(),
            group_time_horizon: Self::default_group_time_horizon(),
        }
    }
}

/// A moving disc as ORCA sees it (radius without the safety space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrcaAgent {
    /// Position, metres.
    pub position: Vec2,
    /// Current velocity, m/s.
    pub velocity: Vec2,
    /// Radius, metres.
    pub radius: f64,
    /// The agent's group, if any: agents of one group use `group_time_horizon` between them.
    pub group: Option<usize>,
}

/// A directed line; the permitted half-plane lies to its left (RVO2's `Line`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// A point on the line.
    pub point: Vec2,
    /// Unit direction.
    pub direction: Vec2,
}

/// Reusable buffers for ORCA queries: no allocation once warmed up.
#[derive(Debug, Default, Clone)]
pub struct OrcaSolver {
    lines: Vec<Line>,
    proj_lines: Vec<Line>,
    neighbours: Vec<(f64, usize)>,
}

impl OrcaSolver {
    /// The new velocity of `me` (RVO2's `computeNeighbors` + `computeNewVelocity`).
    ///
    /// `others` are the agents it may react to (`skip` is `me`'s own index among
    /// them, if present); `obstacles` are static discs `(centre, radius)`.
    #[allow(clippy::too_many_arguments)]
    pub fn compute_velocity(
        &mut self,
        params: &OrcaParams,
        me: &OrcaAgent,
        max_speed: f64,
        pref_velocity: Vec2,
        others: &[OrcaAgent],
        skip: Option<usize>,
        obstacles: &[(Vec2, f64)],
        time_step: f64,
    ) -> Vec2 {
        self.lines.clear();
        let radius = me.radius + params.safety_space;

        // Static discs are non-reciprocal zero-velocity agents (responsibility 1),
        // listed first so that linear program 3 keeps them as hard constraints, like RVO2's obstacle lines.
        let obstacle_range = params.time_horizon_obst * max_speed + radius;
        for &(center, obstacle_radius) in obstacles {
            let surface_distance = (center - me.position).length() - obstacle_radius;
            if surface_distance >= obstacle_range {
                continue;
            }
            let other = OrcaAgent { position: center, velocity: Vec2::ZERO, radius: obstacle_radius, group: None };
            let line = agent_line(me, radius, &other, obstacle_radius, params.time_horizon_obst, time_step, 1.0);
            self.lines.push(line);
        }
        let n_obstacle_lines = self.lines.len();

        // RVO2's neighbour search: the `max_neighbors` nearest within `neighbor_dist`,
        // sorted by distance (insertion sort, stable, so ties keep index order).
        self.neighbours.clear();
        let mut range_sq = params.neighbor_dist * params.neighbor_dist;
        if params.max_neighbors > 0 {
            for (index, other) in others.iter().enumerate() {
                if Some(index) == skip {
                    continue;
                }
                let dist_sq = (me.position - other.position).length_squared();
                if dist_sq >= range_sq {
                    continue;
                }
                if self.neighbours.len() < params.max_neighbors {
                    self.neighbours.push((dist_sq, index));
                }
                let mut i = self.neighbours.len() - 1;
                while i != 0 && dist_sq < self.neighbours[i - 1].0 {
                    self.neighbours[i] = self.neighbours[i - 1];
                    i -= 1;
                }
                self.neighbours[i] = (dist_sq, index);
                if self.neighbours.len() == params.max_neighbors {
                    range_sq = self.neighbours[self.neighbours.len() - 1].0;
                }
            }
        }
        for &(_, index) in &self.neighbours {
            let other = &others[index];
            let time_horizon = match me.group.is_some() && me.group == other.group {
                true => params.group_time_horizon,
                false => params.time_horizon,
            };
            let line = agent_line(
                me,
                radius,
                other,
                other.radius + params.safety_space,
                time_horizon,
                time_step,
                params.reciprocity,
            );
            self.lines.push(line);
        }

        let mut result = Vec2::ZERO;
        let line_fail = linear_program2(&self.lines, max_speed, pref_velocity, false, &mut result);
        if line_fail < self.lines.len() {
            let mut proj_lines = std::mem::take(&mut self.proj_lines);
            linear_program3(&self.lines, n_obstacle_lines, line_fail, max_speed, &mut result, &mut proj_lines);
            self.proj_lines = proj_lines;
        }
        result
    }
}

/// RVO2's ORCA line of `me` (inflated radius `radius`) against `other` (inflated
/// radius `other_radius`); `responsibility` is 0.5 in RVO2, 1 against static discs.
fn agent_line(
    me: &OrcaAgent,
    radius: f64,
    other: &OrcaAgent,
    other_radius: f64,
    time_horizon: f64,
    time_step: f64,
    responsibility: f64,
) -> Line {
    let inv_time_horizon = 1.0 / time_horizon;
    let relative_position = other.position - me.position;
    let relative_velocity = me.velocity - other.velocity;
    let dist_sq = relative_position.length_squared();
    let combined_radius = radius + other_radius;
    let combined_radius_sq = combined_radius * combined_radius;

    let direction;
    let u;
    if dist_sq > combined_radius_sq {
        // No collision. Vector from cutoff centre to relative velocity.
        let w = relative_velocity - inv_time_horizon * relative_position;
        let w_length_sq = w.length_squared();
        let dot_product1 = w.dot(relative_position);
        if dot_product1 < 0.0 && dot_product1 * dot_product1 > combined_radius_sq * w_length_sq {
            // Project on cut-off circle.
            let w_length = w_length_sq.sqrt();
            let unit_w = w / w_length;
            direction = Vec2::new(unit_w.y, -unit_w.x);
            u = (combined_radius * inv_time_horizon - w_length) * unit_w;
        } else {
            // Project on legs.
            let leg = (dist_sq - combined_radius_sq).sqrt();
            let (x, y) = (relative_position.x, relative_position.y);
            direction = match relative_position.perp_dot(w) > 0.0 {
                // Left leg.
                true => Vec2::new(x * leg - y * combined_radius, x * combined_radius + y * leg) / dist_sq,
                // Right leg.
                false => -Vec2::new(x * leg + y * combined_radius, -x * combined_radius + y * leg) / dist_sq,
            };
            let dot_product2 = relative_velocity.dot(direction);
            u = dot_product2 * direction - relative_velocity;
        }
    } else {
        // Collision: project on the cut-off circle of time `time_step`.
        let inv_time_step = 1.0 / time_step;
        let w = relative_velocity - inv_time_step * relative_position;
        let w_length = w.length();
        // RVO2 divides by |w| unguarded; |w| = 0 only for coincident centres at equal
        // velocities, where any fixed direction is as good as another.
        let unit_w = match w_length > 0.0 {
            true => w / w_length,
            false => Vec2::X,
        };
        direction = Vec2::new(unit_w.y, -unit_w.x);
        u = (combined_radius * inv_time_step - w_length) * unit_w;
    }
    Line { point: me.velocity + responsibility * u, direction }
}

/// RVO2's `linearProgram1`: optimum on line `line_no` subject to lines before it
/// and the speed circle; false when infeasible.
fn linear_program1(
    lines: &[Line],
    line_no: usize,
    radius: f64,
    opt_velocity: Vec2,
    direction_opt: bool,
    result: &mut Vec2,
) -> bool {
    let line = lines[line_no];
    let dot_product = line.point.dot(line.direction);
    let discriminant = dot_product * dot_product + radius * radius - line.point.length_squared();
    if discriminant < 0.0 {
        // The max-speed circle fully invalidates this line.
        return false;
    }
    let sqrt_discriminant = discriminant.sqrt();
    let mut t_left = -dot_product - sqrt_discriminant;
    let mut t_right = -dot_product + sqrt_discriminant;
    for other in &lines[..line_no] {
        let denominator = line.direction.perp_dot(other.direction);
        let numerator = other.direction.perp_dot(line.point - other.point);
        if denominator.abs() <= RVO_EPSILON {
            // Lines are (almost) parallel.
            if numerator < 0.0 {
                return false;
            }
            continue;
        }
        let t = numerator / denominator;
        if denominator >= 0.0 {
            // The other line bounds this one on the right.
            t_right = t_right.min(t);
        } else {
            // The other line bounds this one on the left.
            t_left = t_left.max(t);
        }
        if t_left > t_right {
            return false;
        }
    }
    *result = match direction_opt {
        true => match opt_velocity.dot(line.direction) > 0.0 {
            true => line.point + t_right * line.direction,
            false => line.point + t_left * line.direction,
        },
        false => {
            let t = line.direction.dot(opt_velocity - line.point);
            line.point + t.clamp(t_left, t_right) * line.direction
        }
    };
    true
}

/// RVO2's `linearProgram2`: the velocity nearest `opt_velocity` (or furthest along
/// it, with `direction_opt`) satisfying every line; returns the first failing line
/// or `lines.len()`.
fn linear_program2(lines: &[Line], radius: f64, opt_velocity: Vec2, direction_opt: bool, result: &mut Vec2) -> usize {
    *result = match (direction_opt, opt_velocity.length_squared() > radius * radius) {
        (true, _) => opt_velocity * radius,
        (false, true) => opt_velocity.normalize() * radius,
        (false, false) => opt_velocity,
    };
    for i in 0..lines.len() {
        if lines[i].direction.perp_dot(lines[i].point - *result) > 0.0 {
            // The result violates constraint i: compute a new optimum.
            let temp_result = *result;
            if !linear_program1(lines, i, radius, opt_velocity, direction_opt, result) {
                *result = temp_result;
                return i;
            }
        }
    }
    lines.len()
}

/// RVO2's `linearProgram3`: the velocity that least violates the agent lines from
/// `begin_line` on, keeping the first `n_obstacle_lines` lines hard.
fn linear_program3(
    lines: &[Line],
    n_obstacle_lines: usize,
    begin_line: usize,
    radius: f64,
    result: &mut Vec2,
    proj_lines: &mut Vec<Line>,
) {
    let mut distance = 0.0;
    for i in begin_line..lines.len() {
        if lines[i].direction.perp_dot(lines[i].point - *result) <= distance {
            continue;
        }
        // The result violates line i by more than the current worst distance.
        proj_lines.clear();
        proj_lines.extend_from_slice(&lines[..n_obstacle_lines]);
        for j in n_obstacle_lines..i {
            let determinant = lines[i].direction.perp_dot(lines[j].direction);
            let point = match determinant.abs() <= RVO_EPSILON {
                // Parallel lines pointing the same way add nothing.
                true if lines[i].direction.dot(lines[j].direction) > 0.0 => continue,
                true => 0.5 * (lines[i].point + lines[j].point),
                false => {
                    lines[i].point
                        + (lines[j].direction.perp_dot(lines[i].point - lines[j].point) / determinant)
                            * lines[i].direction
                }
            };
            let direction = (lines[j].direction - lines[i].direction).normalize();
            proj_lines.push(Line { point, direction });
        }
        let temp_result = *result;
        let opt = Vec2::new(-lines[i].direction.y, lines[i].direction.x);
        if linear_program2(proj_lines, radius, opt, true, result) < proj_lines.len() {
            // In principle impossible (the result is feasible by construction):
            // floating-point error, so keep the current result, as RVO2 does.
            *result = temp_result;
        }
        distance = lines[i].direction.perp_dot(lines[i].point - *result);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs agents toward their goals with ORCA for `steps` steps and returns the
    /// trajectories and the smallest gap between discs seen (gap < 0 is contact).
    fn simulate(starts: &[Vec2], goals: &[Vec2], radius: f64, speed: f64, steps: usize) -> (Vec<Vec<Vec2>>, f64) {
        let params = OrcaParams::default();
        let dt = 0.25;
        // Agents are already walking at their preferred speed toward their goals.
        let mut agents: Vec<OrcaAgent> = starts
            .iter()
            .zip(goals)
            .map(|(&position, &goal)| OrcaAgent {
                position,
                velocity: (goal - position).normalize() * speed,
                radius,
                group: None,
            })
            .collect();
        let mut paths: Vec<Vec<Vec2>> = starts.iter().map(|&p| vec![p]).collect();
        let mut solver = OrcaSolver::default();
        let mut min_gap = f64::INFINITY;
        for _ in 0..steps {
            let new: Vec<Vec2> = (0..agents.len())
                .map(|i| {
                    let to_goal = goals[i] - agents[i].position;
                    let pref = match to_goal.length() > speed * dt {
                        true => to_goal.normalize() * speed,
                        false => to_goal / dt,
                    };
                    solver.compute_velocity(&params, &agents[i], speed, pref, &agents, Some(i), &[], dt)
                })
                .collect();
            for (agent, velocity) in agents.iter_mut().zip(&new) {
                agent.velocity = *velocity;
                agent.position += *velocity * dt;
            }
            for (i, a) in agents.iter().enumerate() {
                paths[i].push(a.position);
                for b in &agents[i + 1..] {
                    min_gap = min_gap.min((a.position - b.position).length() - 2.0 * radius);
                }
            }
        }
        (paths, min_gap)
    }

    #[test]
    fn head_on_pair_passes_without_contact_and_symmetrically() {
        // Nearly head-on (0.1 m lateral offset): exactly collinear agents slow to a
        // standstill in RVO2 too, since nothing breaks the tie.
        let starts = [Vec2::new(-4.0, 0.05), Vec2::new(4.0, -0.05)];
        let goals = [Vec2::new(4.0, 0.05), Vec2::new(-4.0, -0.05)];
        let (paths, min_gap) = simulate(&starts, &goals, 0.3, 1.0, 80);
        assert!(min_gap > 0.0, "contact: gap {min_gap}");
        // Point symmetry about the origin, as RVO2 gives for mirrored agents.
        for (a, b) in paths[0].iter().zip(&paths[1]) {
            assert!((*a + *b).length() < 1e-9, "{a} vs {b}");
        }
        // They actually swapped sides.
        assert!((paths[0].last().unwrap() - goals[0]).length() < 0.05);
        assert!((paths[1].last().unwrap() - goals[1]).length() < 0.05);
        // And someone deviated laterally (the pair did avoid, not pass through).
        assert!(paths[0].iter().any(|p| p.y.abs() > 0.2));
    }

    #[test]
    fn four_agent_crossing_resolves_without_contact_and_symmetrically() {
        let starts = [Vec2::new(-4.0, 0.2), Vec2::new(-0.2, -4.0), Vec2::new(4.0, -0.2), Vec2::new(0.2, 4.0)];
        let goals = starts.map(|p| -p);
        let (paths, min_gap) = simulate(&starts, &goals, 0.3, 1.0, 120);
        assert!(min_gap > 0.0, "contact: gap {min_gap}");
        // Fourfold rotational symmetry: agent k+1 is agent k rotated by 90 degrees.
        let rotate = |p: Vec2| Vec2::new(-p.y, p.x);
        for k in 0..4 {
            for (a, b) in paths[k].iter().zip(&paths[(k + 1) % 4]) {
                assert!((rotate(*a) - *b).length() < 1e-6, "agent {k}: {a} vs {b}");
            }
        }
        for (path, goal) in paths.iter().zip(&goals) {
            assert!((*path.last().unwrap() - *goal).length() < 0.05);
        }
    }

    #[test]
    fn static_disc_is_avoided_with_full_responsibility() {
        let params = OrcaParams::default();
        let mut solver = OrcaSolver::default();
        let mut me = OrcaAgent { position: Vec2::new(-4.0, 0.05), velocity: Vec2::ZERO, radius: 0.3, group: None };
        let obstacle = [(Vec2::ZERO, 1.0)];
        let mut min_gap = f64::INFINITY;
        for _ in 0..60 {
            let pref = (Vec2::new(4.0, 0.0) - me.position).normalize();
            let v = solver.compute_velocity(&params, &me, 1.0, pref, &[], None, &obstacle, 0.25);
            me.velocity = v;
            me.position += v * 0.25;
            min_gap = min_gap.min(me.position.length() - 1.3);
        }
        assert!(min_gap > 0.0, "gap {min_gap}");
        assert!(me.position.x > 2.0, "stuck at {}", me.position);
    }

    #[test]
    fn neighbour_search_keeps_the_nearest() {
        let params = OrcaParams { max_neighbors: 2, ..OrcaParams::default() };
        let mut solver = OrcaSolver::default();
        let me = OrcaAgent { position: Vec2::ZERO, velocity: Vec2::ZERO, radius: 0.3, group: None };
        let others: Vec<OrcaAgent> = [5.0, 2.0, 9.0, 3.0, 11.0]
            .iter()
            .map(|&x| OrcaAgent { position: Vec2::new(x, 0.0), velocity: Vec2::ZERO, radius: 0.3, group: None })
            .collect();
        solver.compute_velocity(&params, &me, 1.0, Vec2::X, &others, None, &[], 0.25);
        let picked: Vec<usize> = solver.neighbours.iter().map(|&(_, i)| i).collect();
        assert_eq!(picked, vec![1, 3]);
    }
}
