//! Plane geometry shared by the simulator: the vector type and convex hulls over
//! points sampled on group members' discs (the paper's Section V, group reward; GI).
//!
//! Hulls are Andrew's monotone chain into reused buffers (the step must not allocate),
//! checked against parry2d's `transformation::convex_hull`; the signed distance is ours.

/// The simulator's 2-D vector (glam's `DVec2`, as parry2d-f64 uses it).
pub type Vec2 = parry2d_f64::math::Vector;

/// The convex hull of a set of discs, as the paper's group geometry: the hull of
/// points sampled on each member's circle.
#[derive(Debug, Clone, Default)]
pub struct DiscHull {
    /// Hull vertices, counter-clockwise.
    pub vertices: Vec<Vec2>,
    /// Enclosed area, square metres.
    pub area: f64,
}

impl DiscHull {
    /// The hull of discs `(centre, radius)`, each sampled at `samples_per_disc`
    /// points on its circle. `scratch` is reused for the sampled points.
    pub fn new(discs: impl Iterator<Item = (Vec2, f64)>, samples_per_disc: usize, scratch: &mut Vec<Vec2>) -> Self {
        let mut hull = Self::default();
        hull.rebuild(discs, samples_per_disc, scratch);
        hull
    }

    /// Recomputes the hull in place, reusing its vertex buffer: no allocation once
    /// the buffers have grown (the environment's step calls this every step).
    pub fn rebuild(
        &mut self,
        discs: impl Iterator<Item = (Vec2, f64)>,
        samples_per_disc: usize,
        scratch: &mut Vec<Vec2>,
    ) {
        scratch.clear();
        let samples = samples_per_disc.max(3);
        for (center, radius) in discs {
            for k in 0..samples {
                let angle = std::f64::consts::TAU * k as f64 / samples as f64;
                scratch.push(center + radius * Vec2::new(angle.cos(), angle.sin()));
            }
        }
        monotone_chain(scratch, &mut self.vertices);
        self.area = polygon_area(&self.vertices);
    }

    /// Signed distance from `point` to the hull's boundary: negative inside,
    /// positive outside. An empty hull is infinitely far.
    pub fn signed_distance(&self, point: Vec2) -> f64 {
        let n = self.vertices.len();
        if n < 3 {
            return f64::INFINITY;
        }
        let mut inside = true;
        let mut nearest_sq = f64::INFINITY;
        for i in 0..n {
            let a = self.vertices[i];
            let edge = self.vertices[(i + 1) % n] - a;
            let to_point = point - a;
            // Counter-clockwise: inside lies to the left of every edge.
            if edge.perp_dot(to_point) < 0.0 {
                inside = false;
            }
            let t = (to_point.dot(edge) / edge.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
            nearest_sq = nearest_sq.min((to_point - t * edge).length_squared());
        }
        match inside {
            true => -nearest_sq.sqrt(),
            false => nearest_sq.sqrt(),
        }
    }

    /// Whether `point` lies inside the hull (boundary included).
    pub fn contains(&self, point: Vec2) -> bool {
        self.signed_distance(point) <= 0.0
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

    fn hull(discs: &[(f64, f64, f64)]) -> DiscHull {
        let mut scratch = Vec::new();
        DiscHull::new(discs.iter().map(|&(x, y, r)| (Vec2::new(x, y), r)), 64, &mut scratch)
    }

    #[test]
    fn hull_of_two_discs_is_a_stadium() {
        let h = hull(&[(0.0, 0.0, 0.5), (2.0, 0.0, 0.5)]);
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
            let n = rng.random_range(1..=5);
            let discs: Vec<(Vec2, f64)> = (0..n)
                .map(|_| {
                    (Vec2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)), rng.random_range(0.3..0.5))
                })
                .collect();
            let ours = DiscHull::new(discs.iter().copied(), 12, &mut scratch);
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
    fn empty_hull_is_far() {
        assert_eq!(hull(&[]).signed_distance(Vec2::ZERO), f64::INFINITY);
    }

    #[test]
    fn shoelace_area_of_unit_square() {
        let square = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        assert_eq!(polygon_area(&square), 1.0);
    }
}
