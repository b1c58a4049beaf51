//! Group behaviour: members share a destination and a speed, and their preferred
//! velocity blends the goal direction with a pull to the group centroid (paper Section VI-A).
//!
//! The paper only says groups "move" together; the blend below is our reading, every
//! weight configurable. Arrived groups get a new boundary goal, so they keep meeting others.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::geometry::Vec2;

/// How group members choose their preferred velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupBehaviour {
    /// Weight of the unit direction to the group's goal.
    #[serde(default = "GroupBehaviour::default_goal_weight")]
    pub goal_weight: f64,
    /// Weight of the pull toward the group's centroid.
    #[serde(default = "GroupBehaviour::default_cohesion_weight")]
    pub cohesion_weight: f64,
    /// The pull is `(centroid - position) * cohesion_gain`, clamped to length 1 (per metre).
    #[serde(default = "GroupBehaviour::default_cohesion_gain")]
    pub cohesion_gain: f64,
    /// A group whose centroid comes this near its goal (metres) is given a new one.
    #[serde(default = "GroupBehaviour::default_regoal_distance")]
    pub regoal_distance: f64,
    /// Whether arrived groups get a new goal on the neighbouring or opposite boundary
    /// (false: they stop at their goal).
    #[serde(default = "GroupBehaviour::default_regoal")]
    pub regoal: bool,
}

impl GroupBehaviour {
    fn default_goal_weight() -> f64 {
        1.0
    }
    fn default_cohesion_weight() -> f64 {
        0.6
    }
    fn default_cohesion_gain() -> f64 {
        0.5
    }
    fn default_regoal_distance() -> f64 {
        1.0
    }
    fn default_regoal() -> bool {
        true
    }
}

impl Default for GroupBehaviour {
    fn default() -> Self {
        Self {
            goal_weight: Self::default_goal_weight(),
            cohesion_weight: Self::default_cohesion_weight(),
            cohesion_gain: Self::default_cohesion_gain(),
            regoal_distance: Self::default_regoal_distance(),
            regoal: Self::default_regoal(),
        }
    }
}

/// A group's shared state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Group {
    /// The shared destination.
    pub goal: Vec2,
    /// The boundary the goal lies on: 0 = bottom (y = -h), 1 = right, 2 = top, 3 = left.
    pub goal_side: u8,
    /// The shared maximum (and preferred) speed, m/s.
    pub speed: f64,
}

impl GroupBehaviour {
    /// The preferred velocity of a member at `position` of a group with `centroid`.
    pub fn preferred_velocity(&self, position: Vec2, centroid: Vec2, group: &Group, dt: f64) -> Vec2 {
        let to_goal = group.goal - position;
        let goal_distance = to_goal.length();
        if goal_distance <= group.speed * dt {
            // Arrive exactly rather than overshoot.
            return to_goal / dt;
        }
        let pull = ((centroid - position) * self.cohesion_gain).clamp_length_max(1.0);
        let blend = self.goal_weight * to_goal / goal_distance + self.cohesion_weight * pull;
        blend.clamp_length_max(1.0) * group.speed
    }
}

/// A uniformly random point on boundary `side` of the square `[-half, half]^2`,
/// kept `inset` metres from the corners.
pub fn point_on_side(side: u8, half: f64, inset: f64, rng: &mut impl Rng) -> Vec2 {
    let along = rng.random_range(-half + inset..=half - inset);
    match side % 4 {
        0 => Vec2::new(along, -half),
        1 => Vec2::new(half, along),
        2 => Vec2::new(along, half),
        _ => Vec2::new(-half, along),
    }
}

/// A side neighbouring or opposite `side`, uniformly among the three.
pub fn next_side(side: u8, rng: &mut impl Rng) -> u8 {
    (side + rng.random_range(1..=3u8)) % 4
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn group() -> Group {
        Group { goal: Vec2::new(10.0, 0.0), goal_side: 1, speed: 1.0 }
    }

    #[test]
    fn member_at_centroid_heads_for_the_goal_at_group_speed() {
        let v = GroupBehaviour::default().preferred_velocity(Vec2::ZERO, Vec2::ZERO, &group(), 0.25);
        assert!((v - Vec2::new(1.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn straggler_is_pulled_toward_the_centroid() {
        let behaviour = GroupBehaviour::default();
        let v = behaviour.preferred_velocity(Vec2::new(0.0, -2.0), Vec2::ZERO, &group(), 0.25);
        // Goal direction (10, 2) / |(10, 2)| plus pull (0, 2) * 0.5 * 0.6, clamped to unit length.
        let blend = Vec2::new(10.0, 2.0).normalize() + Vec2::new(0.0, 0.6);
        assert!((v - blend.normalize()).length() < 1e-12, "{v}");
        assert!((v.length() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn member_close_to_the_goal_arrives_exactly() {
        let v = GroupBehaviour::default().preferred_velocity(Vec2::new(9.9, 0.0), Vec2::ZERO, &group(), 0.25);
        assert!((v * 0.25 - Vec2::new(0.1, 0.0)).length() < 1e-12);
    }

    #[test]
    fn next_side_is_never_the_same_side() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut seen = [0usize; 4];
        for _ in 0..300 {
            let side = next_side(0, &mut rng);
            assert_ne!(side, 0);
            seen[side as usize] += 1;
        }
        assert!(seen[1] > 60 && seen[2] > 60 && seen[3] > 60, "{seen:?}");
    }
}
