//! Robot policies behind one trait: the ORCA and DSOA baselines of the paper's
//! Table VI (Section VI-C); the trained navigator (`nav::navigator`) implements it too.
//!
//! ORCA: the robot runs RVO2-semantics ORCA toward its goal, seeing visible humans and
//! all obstacles. DSOA: Huber et al.'s (T-RO 2022) dynamical-system modulation around discs.

use serde::{Deserialize, Serialize};

use super::env::Observation;
use super::geometry::Vec2;
use super::orca::{OrcaAgent, OrcaParams, OrcaSolver};
use crate::job::ConfigError;

/// Chooses the robot's velocity command from an observation.
///
/// Implementations must be deterministic given the observations since the last
/// [`Policy::reset`], and must not read anything the observation does not hold.
pub trait Policy: Send {
    /// Called before each episode; the default does nothing.
    fn reset(&mut self) {}
    /// The velocity command; the environment clips it to the robot's v_max.
    fn act(&mut self, observation: &Observation) -> Vec2;
}

/// Which policy `nav.eval` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyName {
    /// [`OrcaPolicy`].
    Orca,
    /// [`DsoaPolicy`].
    Dsoa,
    /// A navigator trained by `nav.train` (Section V), read from a checkpoint.
    Rl,
}

/// The straight-to-goal velocity at v_max, slowing to land on the goal in one step.
pub fn goal_velocity(observation: &Observation, dt: f64) -> Vec2 {
    let robot = &observation.robot;
    let to_goal = robot.goal - robot.position;
    let distance = to_goal.length();
    match distance > robot.v_max * dt {
        true => to_goal / distance * robot.v_max,
        false => to_goal / dt,
    }
}

/// The robot runs ORCA toward its goal (reciprocity 0.5, as RVO2 assumes of everyone).
pub struct OrcaPolicy {
    params: OrcaParams,
    dt: f64,
    solver: OrcaSolver,
    agents: Vec<OrcaAgent>,
    obstacles: Vec<(Vec2, f64)>,
}

impl OrcaPolicy {
    /// A policy with the given ORCA settings and the environment's step `dt`.
    pub fn new(params: OrcaParams, dt: f64) -> Self {
        Self { params, dt, solver: OrcaSolver::default(), agents: Vec::new(), obstacles: Vec::new() }
    }
}

impl Policy for OrcaPolicy {
    fn act(&mut self, observation: &Observation) -> Vec2 {
        let robot = &observation.robot;
        self.agents.clear();
        for i in 0..observation.n_humans {
            if observation.visible[i] {
                self.agents.push(OrcaAgent {
                    position: observation.human_positions[i],
                    velocity: observation.human_velocities[i],
                    radius: observation.human_radii[i],
                    group: None,
                });
            }
        }
        self.obstacles.clear();
        self.obstacles.extend(observation.obstacles.iter().map(|o| (o.position, o.radius)));
        let me = OrcaAgent { position: robot.position, velocity: robot.velocity, radius: robot.radius, group: None };
        let pref = goal_velocity(observation, self.dt);
        self.solver.compute_velocity(&self.params, &me, robot.v_max, pref, &self.agents, None, &self.obstacles, self.dt)
    }
}

/// DSOA settings (Huber, Slotine and Billard 2022; NOTES.md section 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DsoaConfig {
    /// rho: reactivity; delta = 1 / Gamma^(1/rho).
    #[serde(default = "DsoaConfig::default_reactivity")]
    pub reactivity: f64,
    /// p: obstacle weights are (1 / (Gamma - 1))^p, normalised.
    #[serde(default = "DsoaConfig::default_weight_power")]
    pub weight_power: f64,
    /// Margin added to the sum of radii in Gamma, metres (0.3: the best SR of 0.1-0.5 on
    /// the 500 validation cases of `experiments/nav-tuning.yaml`).
    #[serde(default = "DsoaConfig::default_margin")]
    pub margin: f64,
    /// How the modulations of several discs combine.
    #[serde(default)]
    pub combination: DsoaCombination,
}

impl DsoaConfig {
    fn default_reactivity() -> f64 {
        1.0
    }
    fn default_weight_power() -> f64 {
        2.0
    }
    fn default_margin() -> f64 {
        0.3
    }

    /// Checks rho is positive (delta divides by it), p and the margin in range;
    /// fields are named relative to this section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check_positive("reactivity", self.reactivity, 100.0)?;
        ConfigError::check_range("weight_power", self.weight_power, 0.0..=100.0)?;
        ConfigError::check_range("margin", self.margin, 0.0..=10.0)
    }
}

impl Default for DsoaConfig {
    fn default() -> Self {
        Self {
            reactivity: Self::default_reactivity(),
            weight_power: Self::default_weight_power(),
            margin: Self::default_margin(),
            combination: DsoaCombination::default(),
        }
    }
}

/// How DSOA combines several discs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DsoaCombination {
    /// Huber et al.'s code: weights (1 / (Gamma - 1))^p, normalised; directional weighted
    /// sum of the modulated relative velocities and weighted mean of their magnitudes.
    /// In our 0.25 s steps among humans blind to the robot, the nearest disc's weight
    /// swamps the rest and the robot is pinched: SR 40-43 % on the validation cases.
    Weighted,
    /// Khansari-Zadeh and Billard (2012): the modulations applied one after another, the
    /// nearest disc last. The default: SR 85.0 % with margin 0.3 on the validation cases
    /// (BENCHMARKS.md has the sweep and the test figures).
    #[default]
    Product,
}

/// Dynamical-system obstacle avoidance: the goal-directed velocity modulated around
/// every visible human (with its velocity) and obstacle (still), the results blended.
pub struct DsoaPolicy {
    config: DsoaConfig,
    dt: f64,
    discs: Vec<(Vec2, f64, Vec2)>,
    weights: Vec<f64>,
}

impl DsoaPolicy {
    /// A policy with `config` and the environment's step `dt`.
    pub fn new(config: DsoaConfig, dt: f64) -> Self {
        Self { config, dt, discs: Vec::new(), weights: Vec::new() }
    }

    /// xi_dot = E D E^-1 (f - v_obs) + v_obs around one disc; returns the modulated
    /// velocity and Gamma.
    fn modulate(&self, position: Vec2, f: Vec2, center: Vec2, radius: f64, velocity: Vec2) -> (Vec2, f64) {
        let offset = position - center;
        let distance = offset.length();
        let gamma = distance / radius;
        // The reference direction of a disc is its normal; at the centre pick +x (never reached in practice).
        let normal = match distance > 0.0 {
            true => offset / distance,
            false => Vec2::X,
        };
        let tangent = Vec2::new(-normal.y, normal.x);
        let delta = 1.0 / gamma.max(1.0).powf(1.0 / self.config.reactivity);
        let relative = f - velocity;
        let along_normal = relative.dot(normal);
        let along_tangent = relative.dot(tangent);
        // lambda_r = 1 - delta when approaching, 1 when already moving away; lambda_e = 1 + delta.
        let lambda_r = if along_normal < 0.0 { 1.0 - delta } else { 1.0 };
        let lambda_e = 1.0 + delta;
        (lambda_r * along_normal * normal + lambda_e * along_tangent * tangent + velocity, gamma)
    }
}

impl Policy for DsoaPolicy {
    fn act(&mut self, observation: &Observation) -> Vec2 {
        let robot = &observation.robot;
        let f = goal_velocity(observation, self.dt);
        self.discs.clear();
        self.discs.extend(
            (0..observation.n_humans)
                .filter(|&i| observation.visible[i])
                .map(|i| (observation.human_positions[i], observation.human_radii[i], observation.human_velocities[i])),
        );
        self.discs.extend(observation.obstacles.iter().map(|o| (o.position, o.radius, Vec2::ZERO)));
        if self.config.combination == DsoaCombination::Product {
            // The default. Khansari-Zadeh and Billard (2012): modulate by each disc in turn, the
            // farthest first, so that the nearest disc's modulation is applied last.
            let position = robot.position;
            let gamma_of =
                |d: &(Vec2, f64, Vec2)| (position - d.0).length() / (d.1 + robot.radius + self.config.margin);
            self.discs.sort_by(|a, b| gamma_of(b).total_cmp(&gamma_of(a)));
            let mut velocity = f;
            for &(center, radius, disc_velocity) in &self.discs {
                let reach = radius + robot.radius + self.config.margin;
                velocity = self.modulate(position, velocity, center, reach, disc_velocity).0;
            }
            return velocity.clamp_length_max(robot.v_max);
        }
        // Huber's `obs_avoidance_interpolation_moving`: weights from Gamma, one relative
        // velocity against the weighted obstacle velocity, each disc's modulation of it,
        // blended by a directional (angle-space) weighted sum around that relative velocity.
        let reach_of = |d: &(Vec2, f64, Vec2)| d.1 + robot.radius + self.config.margin;
        let gammas = self.discs.iter().map(|d| (robot.position - d.0).length() / reach_of(d));
        self.weights.clear();
        self.weights.extend(gammas);
        huber_weights(&mut self.weights, self.config.weight_power);
        let obstacle_velocity: Vec2 = self.discs.iter().zip(&self.weights).map(|(d, w)| *w * d.2).sum();
        let relative = f - obstacle_velocity;
        let relative_speed = relative.length();
        if relative_speed == 0.0 || self.discs.is_empty() {
            return (relative + obstacle_velocity).clamp_length_max(robot.v_max);
        }
        let null_direction = relative / relative_speed;
        let (mut angle, mut magnitude) = (0.0, 0.0);
        for (disc, weight) in self.discs.iter().zip(&self.weights) {
            let modulated = self.modulate(robot.position, relative, disc.0, reach_of(disc), Vec2::ZERO).0;
            let length = modulated.length();
            if length > 0.0 {
                angle += weight * null_direction.perp_dot(modulated).atan2(null_direction.dot(modulated));
            }
            magnitude += weight * length;
        }
        let direction = Vec2::from_angle(angle).rotate(null_direction);
        (magnitude * direction + obstacle_velocity).clamp_length_max(robot.v_max)
    }
}

/// Huber's `compute_weights` (inverse Gamma): turns Gammas into weights in place. Discs
/// at or inside the margin (Gamma <= 1) share the weight equally and the rest get none;
/// otherwise weights are (1 / (Gamma - 1))^p, normalised to sum to one.
fn huber_weights(gammas: &mut [f64], power: f64) {
    let critical = gammas.iter().filter(|&&g| g <= 1.0).count();
    if critical > 0 {
        for g in gammas.iter_mut() {
            *g = if *g <= 1.0 { 1.0 / critical as f64 } else { 0.0 };
        }
        return;
    }
    for g in gammas.iter_mut() {
        *g = (1.0 / (*g - 1.0)).powf(power);
    }
    let sum: f64 = gammas.iter().sum();
    if sum > 0.0 {
        for g in gammas.iter_mut() {
            *g /= sum;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::env::RobotState;
    use crate::sim::world::Obstacle;

    fn observation(position: Vec2, velocity: Vec2, obstacles: &[(f64, f64, f64)]) -> Observation {
        Observation {
            robot: RobotState { position, goal: Vec2::new(5.0, 0.0), velocity, v_max: 1.0, radius: 0.3 },
            obstacles: obstacles.iter().map(|&(x, y, r)| Obstacle { position: Vec2::new(x, y), radius: r }).collect(),
            ..Observation::default()
        }
    }

    /// Drives `policy` from (-5, 0) to (5, 0) past one disc; returns the smallest gap and the final position.
    fn drive(policy: &mut dyn Policy, disc: (f64, f64, f64)) -> (f64, Vec2) {
        let (mut position, mut velocity) = (Vec2::new(-5.0, 0.0), Vec2::ZERO);
        let mut min_gap = f64::INFINITY;
        for _ in 0..80 {
            let v = policy.act(&observation(position, velocity, &[disc])).clamp_length_max(1.0);
            velocity = v;
            position += v * 0.25;
            min_gap = min_gap.min((position - Vec2::new(disc.0, disc.1)).length() - disc.2 - 0.3);
        }
        (min_gap, position)
    }

    #[test]
    fn dsoa_steers_around_a_single_disc_without_contact() {
        // The disc sits 0.1 m off the straight line (exactly on it, the modulation has a
        // saddle on the centre line, as Huber et al.'s method does).
        let (min_gap, end) = drive(&mut DsoaPolicy::new(DsoaConfig::default(), 0.25), (0.0, 0.1, 1.0));
        assert!(min_gap > 0.0, "contact: gap {min_gap}");
        assert!((end - Vec2::new(5.0, 0.0)).length() < 0.05, "did not arrive: {end}");
    }

    #[test]
    fn orca_robot_steers_around_a_single_disc_without_contact() {
        let (min_gap, end) = drive(&mut OrcaPolicy::new(OrcaParams::default(), 0.25), (0.0, 0.1, 1.0));
        assert!(min_gap > 0.0, "contact: gap {min_gap}");
        assert!((end - Vec2::new(5.0, 0.0)).length() < 0.05, "did not arrive: {end}");
    }

    #[test]
    fn dsoa_modulation_cancels_approach_on_the_surface_and_keeps_tangent_motion() {
        let policy = DsoaPolicy::new(DsoaConfig::default(), 0.25);
        // On the surface (Gamma = 1): delta = 1, so the normal part of an approach vanishes
        // and the tangential part doubles.
        let (v, gamma) = policy.modulate(Vec2::new(-1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::ZERO, 1.0, Vec2::ZERO);
        assert_eq!(gamma, 1.0);
        assert!((v - Vec2::new(0.0, 2.0)).length() < 1e-12, "{v}");
        // Far away (Gamma = 10): delta = 0.1.
        let (v, _) = policy.modulate(Vec2::new(-10.0, 0.0), Vec2::new(1.0, 0.0), Vec2::ZERO, 1.0, Vec2::ZERO);
        assert!((v - Vec2::new(0.9, 0.0)).length() < 1e-12, "{v}");
        // Moving away: the normal part is kept.
        let (v, _) = policy.modulate(Vec2::new(-2.0, 0.0), Vec2::new(-1.0, 0.0), Vec2::ZERO, 1.0, Vec2::ZERO);
        assert!((v - Vec2::new(-1.0, 0.0)).length() < 1e-12, "{v}");
    }

    #[test]
    fn huber_weights_normalise_inverse_gamma_and_let_discs_inside_the_margin_overrule() {
        let mut weights = [2.0, 3.0];
        huber_weights(&mut weights, 2.0);
        // (1/1)^2 : (1/2)^2 = 1 : 0.25, normalised.
        assert!((weights[0] - 0.8).abs() < 1e-12 && (weights[1] - 0.2).abs() < 1e-12, "{weights:?}");
        let mut weights = [0.9, 1.0, 5.0];
        huber_weights(&mut weights, 2.0);
        assert_eq!(weights, [0.5, 0.5, 0.0]);
    }

    #[test]
    fn weighted_dsoa_also_steers_around_a_single_disc_without_contact() {
        let config = DsoaConfig { combination: DsoaCombination::Weighted, ..DsoaConfig::default() };
        let (min_gap, end) = drive(&mut DsoaPolicy::new(config, 0.25), (0.0, 0.1, 1.0));
        assert!(min_gap > 0.0, "contact: gap {min_gap}");
        assert!((end - Vec2::new(5.0, 0.0)).length() < 0.05, "did not arrive: {end}");
    }

    #[test]
    fn goal_velocity_lands_on_the_goal() {
        let obs = observation(Vec2::new(4.9, 0.0), Vec2::ZERO, &[]);
        assert!((goal_velocity(&obs, 0.25) * 0.25 - Vec2::new(0.1, 0.0)).length() < 1e-12);
    }
}
