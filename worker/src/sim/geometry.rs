//! Plane geometry shared by the simulator: the vector type and group hulls, the convex
//! hull H(G) of the paper's Section V (group reward) that GI (Section VI-B) is measured on.
//!
//! Hulls are Andrew's monotone chain into reused buffers (the step must not allocate),
//! checked against parry2d's `transformation::convex_hull`; the signed distance is ours.

use serde::{Deserialize, Serialize};

use crate::job::ConfigError;

/// The simulator's 2-D vector (glam's `DVec2`, as parry2d-f64 uses it).
pub type Vec2 = parry2d_f64::math::Vector;

/// Which hull stands for a group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum HullShape {
    /// The paper's H(G), the hull of the members' positions, grown by `buffer` metres
    /// (a Minkowski sum with a disc). A pair's hull is a segment with no inside, so a
    /// buffer is what lets a pair count at all; applying it to every group keeps the
    /// shape continuous when three members line up. The default, 0.3 m (the robot's
    /// radius), counts the robot as intruding when its body overlaps H(G).
    Positions {
        /// Growth of the hull, metres (0: the literal hull; pairs then never count).
        #[serde(default = "HullShape::default_buffer")]
        buffer: f64,
    },
    /// The hull of points sampled on each member's circle (Katyal et al. 2022's
    /// group-aware baseline; relnav's first GI reading).
    MemberDiscs {
        /// Points sampled on each circle (at least 3).
        #[serde(default = "HullShape::default_samples")]
        samples: usize,
    },
}

impl HullShape {
    fn default_buffer() -> f64 {
        0.3
    }
    fn default_samples() -> usize {
        12
    }

    /// Checks the shape's parameters; fields are named relative to this shape.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match *self {
            Self::Positions { buffer } if !(0.0..=100.0).contains(&buffer) => {
                Err(ConfigError::field("buffer", "must be a distance in 0..=100 m"))
            }
            Self::MemberDiscs { samples } if !(3..=1000).contains(&samples) => {
                Err(ConfigError::field("samples", "must be in 3..=1000"))
            }
            _ => Ok(()),
        }
    }
}

impl Default for HullShape {
    fn default() -> Self {
        Self::Positions { buffer: Self::default_buffer() }
    }
}

/// A group's convex region: the hull `vertices` grown by `buffer`. Groups of fewer
/// than two members have no hull (a lone person is no group): it is empty.
#[derive(Debug, Clone, Default)]
pub struct GroupHull {
    /// Hull vertices, counter-clockwise (one or two for a point or a segment).
    pub vertices: Vec<Vec2>,
    /// Growth of the hull around `vertices`, metres.
    pub buffer: f64,
    /// Enclosed area of the grown hull, square metres: A + perimeter * buffer + pi * buffer^2.
    pub area: f64,
}

impl GroupHull {
    /// The hull of members `(centre, radius)` in `shape`; `scratch` is reused.
    pub fn new(shape: HullShape, members: impl Iterator<Item = (Vec2, f64)>, scratch: &mut Vec<Vec2>) -> Self {
        let mut hull = Self::default();
        hull.rebuild(shape, members, scratch);
        hull
    }

    /// Recomputes the hull in place, reusing its vertex buffer: no allocation once
    /// the buffers have grown (the environment's step calls this every step).
    pub fn rebuild(&mut self, shape: HullShape, members: impl Iterator<Item = (Vec2, f64)>, scratch: &mut Vec<Vec2>) {
        scratch.clear();
        let mut n_members = 0usize;
        match shape {
            HullShape::Positions { buffer } => {
                self.buffer = buffer;
                for (center, _) in members {
                    scratch.push(center);
                    n_members += 1;
                }
            }
            HullShape::MemberDiscs { samples } => {
                self.buffer = 0.0;
                let samples = samples.max(3);
                for (center, radius) in members {
                    n_members += 1;
                    for k in 0..samples {
                        let angle = std::f64::consts::TAU * k as f64 / samples as f64;
                        scratch.push(center + radius * Vec2::new(angle.cos(), angle.sin()));
                    }
                }
            }
        }
        if n_members < 2 {
            scratch.clear();
        }
        monotone_chain(scratch, &mut self.vertices);
        self.area = match self.vertices.is_empty() {
            true => 0.0,
            false => {
                let b = self.buffer;
                polygon_area(&self.vertices) + perimeter(&self.vertices) * b + std::f64::consts::PI * b * b
            }
        };
    }

    /// Whether the hull is empty (a group of fewer than two members).
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// Signed distance from `point` to the grown hull's boundary: negative inside,
    /// positive outside. An empty hull is infinitely far.
    pub fn signed_distance(&self, point: Vec2) -> f64 {
        match self.vertices.len() {
            0 => f64::INFINITY,
            1 => (point - self.vertices[0]).length() - self.buffer,
            2 => segment_distance(point, self.vertices[0], self.vertices[1]) - self.buffer,
            _ => polygon_signed_distance(&self.vertices, point) - self.buffer,
        }
    }

    /// Whether `point` lies inside the grown hull (boundary included).
    pub fn contains(&self, point: Vec2) -> bool {
        self.signed_distance(point) <= 0.0
    }
}

fn segment_distance(point: Vec2, a: Vec2, b: Vec2) -> f64 {
    let edge = b - a;
    let to_point = point - a;
    let t = (to_point.dot(edge) / edge.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    (to_point - t * edge).length()
}

/// Signed distance to a counter-clockwise convex polygon of at least three vertices.
fn polygon_signed_distance(vertices: &[Vec2], point: Vec2) -> f64 {
    let n = vertices.len();
    let mut inside = true;
    let mut nearest = f64::INFINITY;
    for i in 0..n {
        let (a, b) = (vertices[i], vertices[(i + 1) % n]);
        // Counter-clockwise: inside lies to the left of every edge.
        if (b - a).perp_dot(point - a) < 0.0 {
            inside = false;
        }
        nearest = nearest.min(segment_distance(point, a, b));
    }
    match inside {
        true => -nearest,
        false => nearest,
    }
}

/// The perimeter of a closed polygon (twice the length of a segment).
pub fn perimeter(vertices: &[Vec2]) -> f64 {
    let n = vertices.len();
    match n {
        0 | 1 => 0.0,
        _ => (0..n).map(|i| (vertices[(i + 1) % n] - vertices[i]).length()).sum(),
    }
}

/// Andrew's monotone chain: the convex hull of `points` (sorted in place) written to
/// `hull` counter-clockwise from the lowest-leftmost point, collinear points dropped.
/// Gives the vertex set of parry2d's `transformation::convex_hull` (checked in tests)
/// without its allocations.
pub fn monotone_chain(points: &mut [Vec2], hull: &mut Vec<Vec2>) {
    hull.clear();
    points.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    if points.len() < 3 {
        hull.extend_from_slice(points);
        return;
    }
    let turn = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
    for &p in points.iter() {
        while hull.len() >= 2 && turn(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower_len = hull.len() + 1;
    for &p in points.iter().rev().skip(1) {
        while hull.len() >= lower_len && turn(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    // The last point repeats the first.
    hull.pop();
}

/// The area of a simple polygon by the shoelace formula (absolute value).
pub fn polygon_area(vertices: &[Vec2]) -> f64 {
    let n = vertices.len();
    if n < 3 {
        return 0.0;
    }
    let twice: f64 = (0..n).map(|i| vertices[i].perp_dot(vertices[(i + 1) % n])).sum();
    0.5 * twice.abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    const POSITIONS: HullShape = HullShape::Positions { buffer: 0.0 };

    fn hull(shape: HullShape, members: &[(f64, f64, f64)]) -> GroupHull {
        let mut scratch = Vec::new();
        GroupHull::new(shape, members.iter().map(|&(x, y, r)| (Vec2::new(x, y), r)), &mut scratch)
    }

    /// `(point, signed distance)` pairs checked against one hull.
    fn check(h: &GroupHull, expect: &[((f64, f64), f64)]) {
        for &((x, y), d) in expect {
            let got = h.signed_distance(Vec2::new(x, y));
            assert!((got - d).abs() < 1e-9, "at ({x}, {y}): {got}, expected {d}");
            assert_eq!(h.contains(Vec2::new(x, y)), d <= 0.0);
        }
    }

    #[test]
    fn triangle_of_positions_has_the_literal_inside() {
        // Members at (0, 0), (4, 0), (0, 3): the hull is that triangle, radii ignored.
        let h = hull(POSITIONS, &[(0.0, 0.0, 0.5), (4.0, 0.0, 0.5), (0.0, 3.0, 0.5)]);
        assert_eq!(h.area, 6.0);
        check(&h, &[((1.0, 1.0), -1.0), ((2.0, -1.0), 1.0), ((-0.5, 1.0), 0.5), ((4.0, 0.0), 0.0)]);
    }

    #[test]
    fn buffer_grows_every_hull_by_its_radius() {
        let shape = HullShape::Positions { buffer: 0.3 };
        let triangle = hull(shape, &[(0.0, 0.0, 0.5), (4.0, 0.0, 0.5), (0.0, 3.0, 0.5)]);
        check(&triangle, &[((1.0, 1.0), -1.3), ((2.0, -0.2), -0.1), ((2.0, -1.0), 0.7)]);
        // A + P b + pi b^2 for the 3-4-5 triangle.
        let exact = 6.0 + 12.0 * 0.3 + std::f64::consts::PI * 0.09;
        assert!((triangle.area - exact).abs() < 1e-12);
        // A pair is a segment: with the buffer it is a stadium of width 0.6 m.
        let pair = hull(shape, &[(0.0, 0.0, 0.4), (2.0, 0.0, 0.4)]);
        check(&pair, &[((1.0, 0.0), -0.3), ((1.0, 0.2), -0.1), ((1.0, 0.5), 0.2), ((3.0, 0.0), 0.7)]);
        assert!((pair.area - (2.0 * 2.0 * 0.3 + std::f64::consts::PI * 0.09)).abs() < 1e-12);
    }

    #[test]
    fn pair_without_buffer_has_no_inside_but_its_segment() {
        let pair = hull(POSITIONS, &[(0.0, 0.0, 0.4), (2.0, 0.0, 0.4)]);
        check(&pair, &[((1.0, 0.0), 0.0), ((1.0, 0.1), 0.1)]);
        assert_eq!(pair.area, 0.0);
    }

    #[test]
    fn single_member_is_no_group() {
        for shape in [HullShape::default(), HullShape::MemberDiscs { samples: 12 }] {
            let single = hull(shape, &[(0.0, 0.0, 0.4)]);
            assert!(single.is_empty());
            assert_eq!(single.signed_distance(Vec2::ZERO), f64::INFINITY);
            assert_eq!(single.area, 0.0);
        }
        assert_eq!(hull(HullShape::default(), &[]).signed_distance(Vec2::ZERO), f64::INFINITY);
    }

    #[test]
    fn hull_of_two_discs_is_a_stadium() {
        let h = hull(HullShape::MemberDiscs { samples: 64 }, &[(0.0, 0.0, 0.5), (2.0, 0.0, 0.5)]);
        // Stadium: rectangle 2 x 1 plus a disc of radius 0.5 (sampling shaves a little).
        let exact = 2.0 + std::f64::consts::PI * 0.25;
        assert!((h.area - exact).abs() < 0.01, "{}", h.area);
        assert!((h.signed_distance(Vec2::new(1.0, 0.0)) + 0.5).abs() < 1e-3);
        assert!((h.signed_distance(Vec2::new(1.0, 1.5)) - 1.0).abs() < 1e-3);
        assert!(h.contains(Vec2::new(1.0, 0.4)));
        assert!(!h.contains(Vec2::new(1.0, 0.6)));
    }

    #[test]
    fn monotone_chain_matches_parry_on_random_discs() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut scratch = Vec::new();
        for _ in 0..200 {
            let n = rng.random_range(2..=5);
            let discs: Vec<(Vec2, f64)> = (0..n)
                .map(|_| {
                    (Vec2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)), rng.random_range(0.3..0.5))
                })
                .collect();
            let ours = GroupHull::new(HullShape::MemberDiscs { samples: 12 }, discs.iter().copied(), &mut scratch);
            let theirs = parry2d_f64::transformation::convex_hull(&scratch);
            let key = |v: &Vec2| (v.x.to_bits(), v.y.to_bits());
            let mut a: Vec<_> = ours.vertices.iter().map(key).collect();
            let mut b: Vec<_> = theirs.iter().map(key).collect();
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b);
            assert!((ours.area - polygon_area(&theirs)).abs() < 1e-9);
        }
    }

    #[test]
    fn shape_parameters_are_checked() {
        assert!(HullShape::default().validate().is_ok());
        let refusal = |shape: HullShape| shape.validate().map_err(|e| (e.field, e.message));
        let field = |name: &str, message: &str| Err((Some(name.to_owned()), message.to_owned()));
        let buffer = || field("buffer", "must be a distance in 0..=100 m");
        assert_eq!(refusal(HullShape::Positions { buffer: -0.1 }), buffer());
        assert_eq!(refusal(HullShape::Positions { buffer: f64::NAN }), buffer());
        assert_eq!(refusal(HullShape::Positions { buffer: 1e12 }), buffer());
        assert_eq!(refusal(HullShape::MemberDiscs { samples: 2 }), field("samples", "must be in 3..=1000"));
        assert_eq!(refusal(HullShape::MemberDiscs { samples: usize::MAX }), field("samples", "must be in 3..=1000"));
    }

    #[test]
    fn shoelace_area_of_unit_square() {
        let square = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        assert_eq!(polygon_area(&square), 1.0);
        assert_eq!(perimeter(&square), 4.0);
    }
}
