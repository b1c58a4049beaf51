//! Group behaviour: members share a destination and a walking speed and keep a walking
//! formation around their centroid, catching up when they fall behind (paper Section VI-A).
//!
//! The paper only says groups move together. Our reading follows Moussaïd et al. 2010
//! ("The walking behaviour of pedestrian social groups", PLoS ONE): at low density pairs
//! and triples walk abreast and larger groups in rows, a group slows for a member who
//! lags, and a member outside the formation walks faster to regain it. Each member has a
//! slot (an offset in the group's frame, x along the heading); its preferred velocity is
//! the group's velocity plus a relaxation toward the slot, `u + (c + R(theta) o_i - x_i) / tau`,
//! capped at its own v_max. Since the slots average to zero, the centroid's preferred
//! velocity is `u`: cohesion moves members within the group, never the group. ORCA
//! stays the collision layer.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::geometry::Vec2;
use crate::job::ConfigError;

/// How group members choose their preferred velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupBehaviour {
    /// tau: seconds in which a member closes the gap to its slot, and in which the
    /// group slows to its goal (0.5 s: the social-force relaxation time of Helbing and
    /// Molnár 1995).
    #[serde(default = "GroupBehaviour::default_relaxation_time")]
    pub relaxation_time: f64,
    /// A member's own v_max as a multiple of the group's speed: how fast a straggler may
    /// walk to catch up (our choice: 1.3, a brisk walk for the paper's 0.5-1.5 m/s).
    #[serde(default = "GroupBehaviour::default_catch_up_ratio")]
    pub catch_up_ratio: f64,
    /// Within this distance of its goal (metres) a group stops turning toward it, so
    /// its formation settles around the goal instead of spinning (our choice: 1 m).
    #[serde(default = "GroupBehaviour::default_arrival_distance")]
    pub arrival_distance: f64,
    /// Whether arrived groups get a new goal on the neighbouring or opposite boundary
    /// (false, the paper's one destination per group: they stop at their goal).
    #[serde(default)]
    pub regoal: bool,
    /// A group whose centroid comes this near its goal (metres) is given a new one
    /// when `regoal` is on.
    #[serde(default = "GroupBehaviour::default_regoal_distance")]
    pub regoal_distance: f64,
}

impl GroupBehaviour {
    fn default_relaxation_time() -> f64 {
        0.5
    }
    fn default_catch_up_ratio() -> f64 {
        1.3
    }
    fn default_arrival_distance() -> f64 {
        1.0
    }
    fn default_regoal_distance() -> f64 {
        1.0
    }

    /// Checks ranges serde cannot; fields are named relative to this section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |v: f64| v > 0.0 && v <= 1000.0;
        let checks: [(&str, bool, &str); 4] = [
            ("relaxation_time", positive(self.relaxation_time), "must be positive, at most 1000 s"),
            (
                "catch_up_ratio",
                (1.0..=10.0).contains(&self.catch_up_ratio),
                "must be in 1..=10 (members never walk slower than their group)",
            ),
            ("arrival_distance", (0.0..=1000.0).contains(&self.arrival_distance), "must be in 0..=1000 m"),
            ("regoal_distance", positive(self.regoal_distance), "must be positive, at most 1000 m"),
        ];
        match checks.into_iter().find(|check| !check.1) {
            Some((field, _, message)) => Err(ConfigError::field(field, message)),
            None => Ok(()),
        }
    }
}

impl Default for GroupBehaviour {
    fn default() -> Self {
        serde_json::from_value(serde_json::json!({})).expect("every group field has a default")
    }
}

/// A group's shared state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Group {
    /// The shared destination.
    pub goal: Vec2,
    /// The boundary the goal lies on: 0 = bottom (y = -h), 1 = right, 2 = top, 3 = left.
    pub goal_side: u8,
    /// The shared walking speed, m/s (the paper's v_max of the group).
    pub speed: f64,
    /// Unit direction of the formation's x axis: toward the goal, frozen on arrival.
    pub heading: Vec2,
    /// How far beyond its boundary point the group's goal lies, metres: the formation's
    /// radius when groups leave the arena, else 0 (kept for new goals).
    pub exit_margin: f64,
}

impl Group {
    /// A group heading from `centroid` to `goal`, with no exit margin.
    pub fn new(goal: Vec2, goal_side: u8, speed: f64, centroid: Vec2) -> Self {
        let heading = (goal - centroid).try_normalize().unwrap_or(Vec2::X);
        Self { goal, goal_side, speed, heading, exit_margin: 0.0 }
    }
}

impl GroupBehaviour {
    /// Turns the group toward its goal unless it has arrived.
    pub fn update_heading(&self, group: &mut Group, centroid: Vec2) {
        let to_goal = group.goal - centroid;
        if to_goal.length() > self.arrival_distance {
            group.heading = to_goal.normalize();
        }
    }

    /// The group's velocity `u`: toward the goal at its speed, slowing within
    /// `speed * tau` of it.
    pub fn group_velocity(&self, group: &Group, centroid: Vec2) -> Vec2 {
        ((group.goal - centroid) / self.relaxation_time).clamp_length_max(group.speed)
    }

    /// The preferred velocity of a member at `position` with formation `slot` in a
    /// group with `centroid` and velocity `group_velocity` (from [`Self::group_velocity`]).
    pub fn preferred_velocity(
        &self,
        position: Vec2,
        slot: Vec2,
        centroid: Vec2,
        group: &Group,
        group_velocity: Vec2,
    ) -> Vec2 {
        let target = centroid + group.heading.rotate(slot);
        (group_velocity + (target - position) / self.relaxation_time).clamp_length_max(self.max_speed(group))
    }

    /// A member's own v_max.
    pub fn max_speed(&self, group: &Group) -> f64 {
        group.speed * self.catch_up_ratio
    }
}

/// The slots of a formation in rows of at most `row_width` members abreast, front row
/// first (`n = 4` walks as 2 + 2, `n = 5` as 3 + 2), for members of `radii` in order.
/// Neighbours in a row, and consecutive rows, are `r_a + r_b + gap` apart (rows by their
/// widest members); the slots average to zero. x is along the heading, y to its left.
pub fn formation_slots(radii: &[f64], row_width: usize, gap: f64) -> Vec<Vec2> {
    let n = radii.len();
    let width = row_width.max(1);
    let n_rows = n.div_ceil(width);
    let mut slots = Vec::with_capacity(n);
    let (mut member, mut x, mut previous_row_radius) = (0usize, 0.0f64, None::<f64>);
    for row in 0..n_rows {
        // Rows as even as possible, the front ones taking the remainder.
        let in_row = n / n_rows + usize::from(row < n % n_rows);
        let row_radii = &radii[member..member + in_row];
        let row_radius = row_radii.iter().copied().fold(0.0, f64::max);
        if let Some(previous) = previous_row_radius {
            x -= previous + row_radius + gap;
        }
        let mut y = 0.0;
        let first = slots.len();
        for (k, &r) in row_radii.iter().enumerate() {
            if k > 0 {
                y -= row_radii[k - 1] + r + gap;
            }
            slots.push(Vec2::new(x, y));
        }
        // Centre the row on the heading.
        let mid = 0.5 * (slots[first].y + y);
        for slot in &mut slots[first..] {
            slot.y -= mid;
        }
        member += in_row;
        previous_row_radius = Some(row_radius);
    }
    let mean = slots.iter().fold(Vec2::ZERO, |s, &p| s + p) / n.max(1) as f64;
    for slot in &mut slots {
        *slot -= mean;
    }
    slots
}

/// How far from the formation's centre its members' discs reach: the largest
/// `|slot| + radius`, metres (0 for no member).
pub fn formation_extent(slots: &[Vec2], radii: &[f64]) -> f64 {
    slots.iter().zip(radii).map(|(slot, r)| slot.length() + r).fold(0.0, f64::max)
}

/// The mean distance of `positions` to their centroid: a group's spread, metres.
pub fn spread(positions: impl Iterator<Item = Vec2> + Clone) -> f64 {
    let (sum, count) = positions.clone().fold((Vec2::ZERO, 0usize), |(s, c), p| (s + p, c + 1));
    if count == 0 {
        return 0.0;
    }
    let centroid = sum / count as f64;
    positions.map(|p| (p - centroid).length()).sum::<f64>() / count as f64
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

/// A goal for a group leaving through side `side`: a uniformly random point on it, kept
/// 1 m from the corners, moved `exit_margin` metres outward.
pub fn exit_goal(side: u8, half: f64, exit_margin: f64, rng: &mut impl Rng) -> Vec2 {
    point_on_side(side, half, 1.0, rng) + exit_margin * outward_normal(side)
}

/// The unit normal of boundary `side` pointing out of the square.
pub fn outward_normal(side: u8) -> Vec2 {
    match side % 4 {
        0 => Vec2::new(0.0, -1.0),
        1 => Vec2::new(1.0, 0.0),
        2 => Vec2::new(0.0, 1.0),
        _ => Vec2::new(-1.0, 0.0),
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
        Group::new(Vec2::new(10.0, 0.0), 1, 1.0, Vec2::ZERO)
    }

    fn preferred(position: Vec2, slot: Vec2, centroid: Vec2) -> Vec2 {
        let behaviour = GroupBehaviour::default();
        let g = group();
        behaviour.preferred_velocity(position, slot, centroid, &g, behaviour.group_velocity(&g, centroid))
    }

    #[test]
    fn member_in_its_slot_walks_at_the_group_velocity() {
        let v = preferred(Vec2::new(0.0, 0.5), Vec2::new(0.0, 0.5), Vec2::ZERO);
        assert!((v - Vec2::new(1.0, 0.0)).length() < 1e-12, "{v}");
    }

    #[test]
    fn straggler_walks_faster_than_the_group_up_to_its_own_v_max() {
        // 0.2 m behind its slot: 1 + 0.2 / 0.5 = 1.4 m/s wanted, capped at 1.3.
        let v = preferred(Vec2::new(-0.2, 0.0), Vec2::ZERO, Vec2::ZERO);
        assert!((v - Vec2::new(1.3, 0.0)).length() < 1e-12, "{v}");
        // 0.1 m behind: 1.2 m/s, under the cap.
        let v = preferred(Vec2::new(-0.1, 0.0), Vec2::ZERO, Vec2::ZERO);
        assert!((v - Vec2::new(1.2, 0.0)).length() < 1e-12, "{v}");
    }

    #[test]
    fn leader_ahead_of_its_slot_waits() {
        let v = preferred(Vec2::new(0.3, 0.0), Vec2::ZERO, Vec2::ZERO);
        assert!((v - Vec2::new(0.4, 0.0)).length() < 1e-12, "{v}");
    }

    #[test]
    fn slots_turn_with_the_heading() {
        let behaviour = GroupBehaviour::default();
        let mut g = group();
        // Heading +y: the slot on the left (+y in the group frame) lies at -x in the world.
        behaviour.update_heading(&mut g, Vec2::new(10.0, -5.0));
        assert!((g.heading - Vec2::Y).length() < 1e-12);
        let u = behaviour.group_velocity(&g, Vec2::new(10.0, -5.0));
        let v = behaviour.preferred_velocity(Vec2::new(9.5, -5.0), Vec2::new(0.0, 0.5), Vec2::new(10.0, -5.0), &g, u);
        assert!((v - Vec2::new(0.0, 1.0)).length() < 1e-12, "{v}");
    }

    #[test]
    fn arrived_group_keeps_its_heading_and_slows_to_its_goal() {
        let behaviour = GroupBehaviour::default();
        let mut g = group();
        behaviour.update_heading(&mut g, Vec2::new(9.9, 0.5));
        assert_eq!(g.heading, Vec2::X);
        let u = behaviour.group_velocity(&g, Vec2::new(9.9, 0.0));
        assert!((u - Vec2::new(0.2, 0.0)).length() < 1e-12, "{u}");
    }

    #[test]
    fn formations_walk_abreast_in_rows_and_average_to_zero() {
        // (radii, row width, gap) -> slots.
        let check = |radii: &[f64], expect: &[(f64, f64)]| {
            let slots = formation_slots(radii, 3, 0.1);
            assert_eq!(slots.len(), expect.len());
            for (slot, &(x, y)) in slots.iter().zip(expect) {
                assert!((*slot - Vec2::new(x, y)).length() < 1e-12, "{slots:?}");
            }
        };
        check(&[0.3], &[(0.0, 0.0)]);
        // A pair abreast, 0.3 + 0.5 + 0.1 apart.
        check(&[0.3, 0.5], &[(0.0, 0.45), (0.0, -0.45)]);
        check(&[0.4, 0.4, 0.4], &[(0.0, 0.9), (0.0, 0.0), (0.0, -0.9)]);
        // Four as 2 + 2: rows 0.9 apart.
        check(&[0.4; 4], &[(0.45, 0.45), (0.45, -0.45), (-0.45, 0.45), (-0.45, -0.45)]);
        // Five as 3 + 2: front row at x = 0.36 so that the mean is zero.
        check(&[0.4; 5], &[(0.36, 0.9), (0.36, 0.0), (0.36, -0.9), (-0.54, 0.45), (-0.54, -0.45)]);
    }

    #[test]
    fn spread_is_the_mean_distance_to_the_centroid() {
        let points = [Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0)];
        assert_eq!(spread(points.iter().copied()), 1.0);
        assert_eq!(spread(std::iter::empty()), 0.0);
    }

    #[test]
    fn bad_settings_name_their_field() {
        assert!(GroupBehaviour::default().validate().is_ok());
        let bad = GroupBehaviour { catch_up_ratio: 0.9, ..GroupBehaviour::default() };
        assert_eq!(bad.validate().unwrap_err().field.as_deref(), Some("catch_up_ratio"));
        let bad = GroupBehaviour { relaxation_time: 0.0, ..GroupBehaviour::default() };
        assert_eq!(bad.validate().unwrap_err().field.as_deref(), Some("relaxation_time"));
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
