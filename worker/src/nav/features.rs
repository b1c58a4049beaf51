//! Observation features for the policy network: an observation as fixed-size f32 rows and the
//! masks of the paper's human-human/obstacle and robot-human/obstacle attention (Section V).
//!
//! The input is a [`sim::env::Observation`](crate::sim::env::Observation).
//!
//! * Robot row, [`ROBOT_FEATURES`](crate::nav::features::ROBOT_FEATURES) = 7:
//!   `[gx - px, gy - py, vx, vy, v_max, radius, |g - p|]`, goal-relative in world axes (the
//!   paper's w_t; CrowdNav++ feeds world-frame positions and the heading).
//! * Entity rows, the visible humans (in slot order) then the obstacles, then absent rows,
//!   [`FeatureLayout::entity_features`](crate::nav::features::FeatureLayout::entity_features) =
//!   `2 * (1 + P) + 2` (14 for P = 5): the current position and the P predicted positions, each
//!   minus the robot's current position (as CrowdNav++'s `spatial_edges`), then radius, then
//!   is_obstacle (0/1). Obstacles are static and repeat their position for every predicted step.
//!   With [`EntityFeatures::Clearance`] the offsets are followed by `1 + P` clearances, each
//!   position's distance to the robot minus both radii (CrowdNav's SARL feeds the distance
//!   and the radius sum beside the offsets), so a row is `3 * (1 + P) + 2` wide (20 for P = 5).
//!   Rows are not sorted by distance (CrowdNav++ sorts): attention does not depend on row order.
//!   Present rows come first so that a batch can drop the absent rows after the last present one
//!   ([`FeatureBatch::used_entities`]): they are masked everywhere and change no output.
//! * Robot mask, `[max_entities]` (true = attend): visible humans (sensor range) and every
//!   obstacle. Invisible humans and padding rows are all zeros and masked.
//! * Pair mask, `[max_entities, max_entities]`, row = query, column = key: a present entity
//!   attends to every present entity except that obstacle-obstacle pairs are 0 (the paper:
//!   "attention weights between static obstacles are set to 0").
//!
//! No attention row is ever fully masked (a softmax over nothing is NaN):
//! * the diagonal of the pair mask is always true, so an obstacle attends to itself (its only
//!   key when no human is visible) and an absent row attends to itself alone, which no present
//!   row ever sees;
//! * when nothing is present (no visible human, no obstacle), row 0 stays all zeros and is
//!   marked attendable in the robot mask, as CrowdNav++ forces `detected_human_num >= 1` with a
//!   padding row.

use serde::{Deserialize, Serialize};

use crate::sim::env::Observation;
use crate::sim::geometry::Vec2;

/// Features of the robot's row.
pub const ROBOT_FEATURES: usize = 7;

/// Why an observation does not fit the layout.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FeatureError {
    /// A layout without rows.
    #[error("max_entities must be at least 1")]
    NoRows,
    /// More humans and obstacles than rows.
    #[error(
        "{humans} humans + {obstacles} obstacles = {} entities exceed max_entities = {max_entities}",
        humans + obstacles
    )]
    TooManyEntities {
        /// Human slots in the observation.
        humans: usize,
        /// Obstacles in the observation.
        obstacles: usize,
        /// Rows of the layout.
        max_entities: usize,
    },
    /// A per-human array of the observation has the wrong length.
    #[error("observation field {field} has {len} entries, expected {expected}")]
    Shape {
        /// The observation's field.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The length `n_humans` (and `predict_steps`) imply.
        expected: usize,
    },
    /// Rows copied between different layouts.
    #[error("cannot copy rows of layout {from:?} into layout {into:?}")]
    Layout {
        /// The source's layout.
        from: FeatureLayout,
        /// The destination's layout.
        into: FeatureLayout,
    },
    /// An environment index past the batch.
    #[error("environment {index} is out of a batch of {len}")]
    Index {
        /// The index asked for.
        index: usize,
        /// The batch's size.
        len: usize,
    },
}

/// What an entity row holds besides its radius and obstacle flag.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EntityFeatures {
    /// The current and predicted positions minus the robot's (CrowdNav++'s spatial edges).
    Offsets,
    /// The offsets, then each position's clearance: its distance to the robot minus the
    /// entity's and the robot's radii (negative when they overlap). Ours and the default:
    /// a collision is a sign change of one feature rather than a circle in the offsets'
    /// plane (validation SR 64 % against 57 %, BENCHMARKS stage 6).
    #[default]
    Clearance,
}

impl EntityFeatures {
    /// Features per entity row with `predict_steps` forecasts.
    pub fn width(self, predict_steps: usize) -> usize {
        let positions = 1 + predict_steps;
        match self {
            Self::Offsets => 2 * positions + 2,
            Self::Clearance => 3 * positions + 2,
        }
    }
}

/// The fixed sizes every observation is written into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FeatureLayout {
    max_entities: usize,
    predict_steps: usize,
    entity: EntityFeatures,
}

impl FeatureLayout {
    /// Rows for `max_entities` humans and obstacles with `predict_steps` predicted positions
    /// (the environment's `predict_steps`), each holding `entity`'s features.
    pub fn new(max_entities: usize, predict_steps: usize, entity: EntityFeatures) -> Result<Self, FeatureError> {
        if max_entities == 0 {
            return Err(FeatureError::NoRows);
        }
        Ok(Self { max_entities, predict_steps, entity })
    }

    /// Entity rows per environment.
    pub fn max_entities(&self) -> usize {
        self.max_entities
    }

    /// Predicted positions per entity.
    pub fn predict_steps(&self) -> usize {
        self.predict_steps
    }

    /// What each entity row holds.
    pub fn entity(&self) -> EntityFeatures {
        self.entity
    }

    /// Features per entity row ([`EntityFeatures::width`]).
    pub fn entity_features(&self) -> usize {
        self.entity.width(self.predict_steps)
    }

    fn entity_len(&self) -> usize {
        self.max_entities * self.entity_features()
    }

    fn pair_len(&self) -> usize {
        self.max_entities * self.max_entities
    }
}

/// One environment's rows, borrowed from a [`Features`] or a [`FeatureBatch`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvFeatures<'a> {
    /// `[ROBOT_FEATURES]`.
    pub robot: &'a [f32],
    /// `[max_entities, entity_features]`.
    pub entities: &'a [f32],
    /// `[max_entities]`, true = the robot attends.
    pub mask: &'a [bool],
    /// `[max_entities, max_entities]`, query-major, true = attend.
    pub pair_mask: &'a [bool],
}

/// One environment's rows, to write into.
struct EnvFeaturesMut<'a> {
    robot: &'a mut [f32],
    entities: &'a mut [f32],
    mask: &'a mut [bool],
    pair_mask: &'a mut [bool],
}

/// A reusable buffer for one environment's features at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    layout: FeatureLayout,
    robot: Vec<f32>,
    entities: Vec<f32>,
    mask: Vec<bool>,
    pair_mask: Vec<bool>,
    is_obstacle: Vec<bool>,
}

impl Features {
    /// A zeroed buffer for `layout`.
    pub fn new(layout: FeatureLayout) -> Self {
        Self {
            layout,
            robot: vec![0.0; ROBOT_FEATURES],
            entities: vec![0.0; layout.entity_len()],
            mask: vec![false; layout.max_entities],
            pair_mask: vec![false; layout.pair_len()],
            is_obstacle: vec![false; layout.max_entities],
        }
    }

    /// The layout.
    pub fn layout(&self) -> FeatureLayout {
        self.layout
    }

    /// Writes `obs` into the buffer.
    pub fn fill(&mut self, obs: &Observation) -> Result<(), FeatureError> {
        let rows = EnvFeaturesMut {
            robot: &mut self.robot,
            entities: &mut self.entities,
            mask: &mut self.mask,
            pair_mask: &mut self.pair_mask,
        };
        write_env(self.layout, obs, rows, &mut self.is_obstacle)
    }

    /// The rows last written.
    pub fn view(&self) -> EnvFeatures<'_> {
        EnvFeatures { robot: &self.robot, entities: &self.entities, mask: &self.mask, pair_mask: &self.pair_mask }
    }
}

/// Features of `n` environments (or `n` steps x environments), flat and row-major:
/// robot `[n, 7]`, entities `[n, max_entities, entity_features]`, mask `[n, max_entities]`,
/// pair mask `[n, max_entities, max_entities]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureBatch {
    layout: FeatureLayout,
    n: usize,
    robot: Vec<f32>,
    entities: Vec<f32>,
    mask: Vec<bool>,
    pair_mask: Vec<bool>,
    is_obstacle: Vec<bool>,
}

impl FeatureBatch {
    /// A zeroed batch of `n` environments.
    pub fn new(layout: FeatureLayout, n: usize) -> Self {
        let mut batch = Self {
            layout,
            n: 0,
            robot: Vec::new(),
            entities: Vec::new(),
            mask: Vec::new(),
            pair_mask: Vec::new(),
            is_obstacle: vec![false; layout.max_entities],
        };
        batch.resize(n);
        batch
    }

    /// The layout.
    pub fn layout(&self) -> FeatureLayout {
        self.layout
    }

    /// Environments in the batch.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the batch holds no environment.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Sets the batch to `n` environments; allocates only when it grows past its capacity.
    pub fn resize(&mut self, n: usize) {
        self.n = n;
        self.robot.resize(n * ROBOT_FEATURES, 0.0);
        self.entities.resize(n * self.layout.entity_len(), 0.0);
        self.mask.resize(n * self.layout.max_entities, false);
        self.pair_mask.resize(n * self.layout.pair_len(), false);
    }

    /// Writes one row per observation, resizing the batch to `observations.len()`.
    pub fn fill(&mut self, observations: &[Observation]) -> Result<(), FeatureError> {
        self.resize(observations.len());
        for (index, obs) in observations.iter().enumerate() {
            self.set(index, obs)?;
        }
        Ok(())
    }

    /// Writes `obs` into environment `index`.
    pub fn set(&mut self, index: usize, obs: &Observation) -> Result<(), FeatureError> {
        self.check_index(index)?;
        let layout = self.layout;
        let rows = EnvFeaturesMut {
            robot: &mut self.robot[index * ROBOT_FEATURES..][..ROBOT_FEATURES],
            entities: &mut self.entities[index * layout.entity_len()..][..layout.entity_len()],
            mask: &mut self.mask[index * layout.max_entities..][..layout.max_entities],
            pair_mask: &mut self.pair_mask[index * layout.pair_len()..][..layout.pair_len()],
        };
        write_env(layout, obs, rows, &mut self.is_obstacle)
    }

    /// Copies environment `from` of `source` (same layout) into environment `index`.
    pub fn copy_env(&mut self, index: usize, source: &FeatureBatch, from: usize) -> Result<(), FeatureError> {
        self.check_index(index)?;
        self.check_layout(source.layout)?;
        let rows = source.env(from)?;
        self.copy_rows(index, rows);
        Ok(())
    }

    /// Copies a single environment's [`Features`] into environment `index`.
    #[cfg(test)]
    pub fn set_features(&mut self, index: usize, features: &Features) -> Result<(), FeatureError> {
        self.check_index(index)?;
        self.check_layout(features.layout)?;
        self.copy_rows(index, features.view());
        Ok(())
    }

    /// Environment `index`'s rows.
    pub fn env(&self, index: usize) -> Result<EnvFeatures<'_>, FeatureError> {
        self.check_index(index)?;
        let layout = self.layout;
        Ok(EnvFeatures {
            robot: &self.robot[index * ROBOT_FEATURES..][..ROBOT_FEATURES],
            entities: &self.entities[index * layout.entity_len()..][..layout.entity_len()],
            mask: &self.mask[index * layout.max_entities..][..layout.max_entities],
            pair_mask: &self.pair_mask[index * layout.pair_len()..][..layout.pair_len()],
        })
    }

    /// Robot features, `[n, ROBOT_FEATURES]`.
    pub fn robot(&self) -> &[f32] {
        &self.robot
    }

    /// Entity features, `[n, max_entities, entity_features]`.
    pub fn entities(&self) -> &[f32] {
        &self.entities
    }

    /// Robot-human/obstacle mask, `[n, max_entities]`.
    pub fn mask(&self) -> &[bool] {
        &self.mask
    }

    /// Human-human/obstacle mask, `[n, max_entities (query), max_entities (key)]`.
    pub fn pair_mask(&self) -> &[bool] {
        &self.pair_mask
    }

    /// `[n, ROBOT_FEATURES]`.
    pub fn robot_shape(&self) -> [usize; 2] {
        [self.n, ROBOT_FEATURES]
    }

    /// `[n, max_entities, entity_features]`.
    pub fn entity_shape(&self) -> [usize; 3] {
        [self.n, self.layout.max_entities, self.layout.entity_features()]
    }

    /// `[n, max_entities]`.
    #[cfg(test)]
    pub fn mask_shape(&self) -> [usize; 2] {
        [self.n, self.layout.max_entities]
    }

    /// Entity rows in use: one past the last present row of any environment (at least 1).
    /// Rows after it are absent in every environment, masked everywhere, and change no
    /// output, so the network may be given only the first `used_entities()` rows.
    pub fn used_entities(&self) -> usize {
        let m = self.layout.max_entities;
        let last_present = |env: &[bool]| env.iter().rposition(|&present| present).map_or(0, |i| i + 1);
        self.mask.chunks(m).map(last_present).max().unwrap_or(0).max(1)
    }

    /// `[n, max_entities, max_entities]`.
    #[cfg(test)]
    pub fn pair_mask_shape(&self) -> [usize; 3] {
        [self.n, self.layout.max_entities, self.layout.max_entities]
    }

    fn check_index(&self, index: usize) -> Result<(), FeatureError> {
        if index < self.n { Ok(()) } else { Err(FeatureError::Index { index, len: self.n }) }
    }

    fn check_layout(&self, from: FeatureLayout) -> Result<(), FeatureError> {
        if from == self.layout { Ok(()) } else { Err(FeatureError::Layout { from, into: self.layout }) }
    }

    fn copy_rows(&mut self, index: usize, rows: EnvFeatures<'_>) {
        let layout = self.layout;
        self.robot[index * ROBOT_FEATURES..][..ROBOT_FEATURES].copy_from_slice(rows.robot);
        self.entities[index * layout.entity_len()..][..layout.entity_len()].copy_from_slice(rows.entities);
        self.mask[index * layout.max_entities..][..layout.max_entities].copy_from_slice(rows.mask);
        self.pair_mask[index * layout.pair_len()..][..layout.pair_len()].copy_from_slice(rows.pair_mask);
    }
}

/// Checks that `obs`'s per-human arrays agree with `n_humans` and `layout`, and that it fits.
fn check_observation(layout: FeatureLayout, obs: &Observation) -> Result<(), FeatureError> {
    let n = obs.n_humans;
    let fields: [(&'static str, usize, usize); 4] = [
        ("human_positions", obs.human_positions.len(), n),
        ("human_radii", obs.human_radii.len(), n),
        ("visible", obs.visible.len(), n),
        ("predicted", obs.predicted.len(), layout.predict_steps * n),
    ];
    for (field, len, expected) in fields {
        if len != expected {
            return Err(FeatureError::Shape { field, len, expected });
        }
    }
    let obstacles = obs.obstacles.len();
    if n + obstacles > layout.max_entities {
        return Err(FeatureError::TooManyEntities { humans: n, obstacles, max_entities: layout.max_entities });
    }
    Ok(())
}

/// Writes one environment's rows; `is_obstacle` is scratch of `max_entities`.
fn write_env(
    layout: FeatureLayout,
    obs: &Observation,
    rows: EnvFeaturesMut<'_>,
    is_obstacle: &mut [bool],
) -> Result<(), FeatureError> {
    check_observation(layout, obs)?;
    write_robot(obs, rows.robot);
    rows.entities.fill(0.0);
    rows.mask.fill(false);
    is_obstacle.fill(false);
    let visible = write_humans(layout, obs, rows.entities, rows.mask);
    write_obstacles(layout, obs, visible, (rows.entities, rows.mask, is_obstacle));
    // Nothing to attend to: row 0 (zeros) stands in, as CrowdNav++'s padding human.
    if !rows.mask.contains(&true) {
        rows.mask[0] = true;
    }
    write_pair_mask(rows.mask, is_obstacle, rows.pair_mask);
    Ok(())
}

fn write_robot(obs: &Observation, robot: &mut [f32]) {
    let r = &obs.robot;
    let to_goal = r.goal - r.position;
    let values = [to_goal.x, to_goal.y, r.velocity.x, r.velocity.y, r.v_max, r.radius, to_goal.length()];
    for (out, value) in robot.iter_mut().zip(values) {
        *out = value as f32;
    }
}

/// Visible humans' rows, from row 0 in slot order: current and predicted positions relative
/// to the robot, radius, 0. Returns how many were written.
fn write_humans(layout: FeatureLayout, obs: &Observation, entities: &mut [f32], mask: &mut [bool]) -> usize {
    let n = obs.n_humans;
    let width = layout.entity_features();
    let origin = obs.robot.position;
    let mut index = 0;
    for slot in (0..n).filter(|&slot| obs.visible[slot]) {
        let row = &mut entities[index * width..][..width];
        let radii = obs.human_radii[slot] + obs.robot.radius;
        put_position(layout, row, 0, obs.human_positions[slot] - origin, radii);
        for step in 0..layout.predict_steps {
            put_position(layout, row, step + 1, obs.predicted[step * n + slot] - origin, radii);
        }
        row[width - 2] = obs.human_radii[slot] as f32;
        mask[index] = true;
        index += 1;
    }
    index
}

/// Obstacles' rows from row `first` (after the visible humans'): the position repeated for
/// every step, radius, 1.
fn write_obstacles(
    layout: FeatureLayout,
    obs: &Observation,
    first: usize,
    rows: (&mut [f32], &mut [bool], &mut [bool]),
) {
    let (entities, mask, is_obstacle) = rows;
    let width = layout.entity_features();
    for (k, obstacle) in obs.obstacles.iter().enumerate() {
        let index = first + k;
        let row = &mut entities[index * width..][..width];
        let radii = obstacle.radius + obs.robot.radius;
        for step in 0..=layout.predict_steps {
            put_position(layout, row, step, obstacle.position - obs.robot.position, radii);
        }
        row[width - 2] = obstacle.radius as f32;
        row[width - 1] = 1.0;
        mask[index] = true;
        is_obstacle[index] = true;
    }
}

/// Query `i` attends key `j` when both are present and not both obstacles; `i` always attends itself.
fn write_pair_mask(mask: &[bool], is_obstacle: &[bool], pair_mask: &mut [bool]) {
    let m = mask.len();
    for i in 0..m {
        for j in 0..m {
            let both_present = mask[i] && mask[j];
            pair_mask[i * m + j] = i == j || (both_present && !(is_obstacle[i] && is_obstacle[j]));
        }
    }
}

/// Writes the `position`-th offset `v` (entity minus robot) as an (x, y) pair of `row` and,
/// with clearances, its distance minus `radii` (both radii) after the offsets.
fn put_position(layout: FeatureLayout, row: &mut [f32], position: usize, v: Vec2, radii: f64) {
    row[2 * position] = v.x as f32;
    row[2 * position + 1] = v.y as f32;
    if layout.entity == EntityFeatures::Clearance {
        let offsets = 2 * (1 + layout.predict_steps);
        row[offsets + position] = (v.length() - radii) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::env::RobotState;
    use crate::sim::world::Obstacle;

    const P: usize = 2;

    fn layout(max_entities: usize) -> FeatureLayout {
        FeatureLayout::new(max_entities, P, EntityFeatures::Offsets).unwrap()
    }

    /// Robot at (1, 1) heading for (4, 5); humans `(x, y, visible)` moving +0.5 m in x per
    /// predicted step; obstacles `(x, y, r)`.
    fn observation(humans: &[(f64, f64, bool)], obstacles: &[(f64, f64, f64)]) -> Observation {
        let n = humans.len();
        let mut predicted = vec![Vec2::ZERO; P * n];
        for step in 0..P {
            for (slot, &(x, y, _)) in humans.iter().enumerate() {
                predicted[step * n + slot] = Vec2::new(x + 0.5 * (step + 1) as f64, y);
            }
        }
        Observation {
            robot: RobotState {
                position: Vec2::new(1.0, 1.0),
                goal: Vec2::new(4.0, 5.0),
                velocity: Vec2::new(0.5, -0.25),
                v_max: 1.0,
                radius: 0.3,
            },
            n_humans: n,
            human_positions: humans.iter().map(|h| Vec2::new(h.0, h.1)).collect(),
            human_velocities: vec![Vec2::ZERO; n],
            human_radii: vec![0.25; n],
            visible: humans.iter().map(|h| h.2).collect(),
            predicted,
            obstacles: obstacles.iter().map(|&(x, y, r)| Obstacle { position: Vec2::new(x, y), radius: r }).collect(),
            ..Observation::default()
        }
    }

    fn filled(obs: &Observation, max_entities: usize) -> Features {
        let mut features = Features::new(layout(max_entities));
        features.fill(obs).unwrap();
        features
    }

    /// Row `index` of a view of `P` forecasts, `width` wide.
    fn row_of(view: &EnvFeatures<'_>, index: usize, width: usize) -> Vec<f32> {
        view.entities[index * width..][..width].to_vec()
    }

    fn row(view: &EnvFeatures<'_>, index: usize) -> Vec<f32> {
        row_of(view, index, EntityFeatures::Offsets.width(P))
    }

    #[test]
    fn entity_width_is_fourteen_for_five_predicted_steps_and_twenty_with_clearances() {
        assert_eq!(FeatureLayout::new(30, 5, EntityFeatures::Offsets).unwrap().entity_features(), 14);
        assert_eq!(FeatureLayout::new(30, 5, EntityFeatures::Clearance).unwrap().entity_features(), 20);
        assert_eq!(FeatureLayout::new(0, 5, EntityFeatures::Offsets), Err(FeatureError::NoRows));
    }

    #[test]
    fn robot_row_is_goal_relative() {
        let features = filled(&observation(&[], &[(0.0, 0.0, 1.0)]), 4);
        assert_eq!(features.view().robot, &[3.0, 4.0, 0.5, -0.25, 1.0, 0.3, 5.0]);
    }

    #[test]
    fn human_and_obstacle_rows_are_relative_to_the_robot() {
        let obs = observation(&[(2.0, 3.0, true)], &[(-1.0, 1.5, 0.75)]);
        let features = filled(&obs, 4);
        let view = features.view();
        assert_eq!(row(&view, 0), vec![1.0, 2.0, 1.5, 2.0, 2.0, 2.0, 0.25, 0.0]);
        assert_eq!(row(&view, 1), vec![-2.0, 0.5, -2.0, 0.5, -2.0, 0.5, 0.75, 1.0]);
        assert_eq!(row(&view, 2), vec![0.0; 8]);
        assert_eq!(view.mask, &[true, true, false, false]);
    }

    /// Each position's clearance is its distance to the robot minus both radii: the human
    /// (r 0.25) 5 m away at (4, 5) then moving off in x, the obstacle (r 0.75) touching.
    #[test]
    fn clearance_rows_add_distance_minus_both_radii_after_the_offsets() {
        let layout = FeatureLayout::new(3, P, EntityFeatures::Clearance).unwrap();
        let obs = observation(&[(4.0, 5.0, true)], &[(1.0, 2.05, 0.75)]);
        let mut features = Features::new(layout);
        features.fill(&obs).unwrap();
        let view = features.view();
        let width = EntityFeatures::Clearance.width(P);
        let human = row_of(&view, 0, width);
        let expected_human = [3.0, 4.0, 3.5, 4.0, 4.0, 4.0];
        assert_eq!(human[..6], expected_human.map(|v| v as f32));
        let clearances: Vec<f64> =
            [(3.0f64, 4.0f64), (3.5, 4.0), (4.0, 4.0)].iter().map(|&(x, y)| x.hypot(y) - 0.25 - 0.3).collect();
        for (got, want) in human[6..9].iter().zip(&clearances) {
            assert!((f64::from(*got) - want).abs() < 1e-6, "{human:?}");
        }
        assert_eq!(human[9..], [0.25, 0.0]);
        let obstacle = row_of(&view, 1, width);
        for clearance in &obstacle[6..9] {
            assert!(clearance.abs() < 1e-6, "touching gives a zero clearance: {obstacle:?}");
        }
        assert_eq!(obstacle[9..], [0.75, 1.0]);
    }

    #[test]
    fn an_invisible_human_has_no_row_and_present_rows_come_first() {
        let obs = observation(&[(2.0, 3.0, false), (1.5, 1.0, true)], &[(6.0, 6.0, 1.0)]);
        let features = filled(&obs, 4);
        let view = features.view();
        assert_eq!(row(&view, 0)[..2], [0.5, 0.0], "the visible human");
        assert_eq!(row(&view, 1)[7], 1.0, "the obstacle");
        assert_eq!(row(&view, 2), vec![0.0; 8]);
        assert_eq!(view.mask, &[true, true, false, false]);
        // The absent rows attend themselves alone, and no present query sees them.
        for i in 0..4 {
            assert_eq!(view.pair_mask[i * 4 + 2], i == 2, "query {i}");
        }
        assert_eq!(&view.pair_mask[2 * 4..][..4], &[false, false, true, false]);
    }

    #[test]
    fn a_batch_uses_the_rows_up_to_its_last_present_one() {
        let observations = vec![
            observation(&[(2.0, 3.0, false), (1.5, 1.0, true)], &[]),
            observation(&[(2.0, 3.0, true)], &[(6.0, 6.0, 1.0), (-3.0, 0.0, 1.0)]),
        ];
        let mut batch = FeatureBatch::new(layout(5), 0);
        batch.fill(&observations).unwrap();
        assert_eq!(batch.used_entities(), 3, "one human and two obstacles");
        batch.fill(&observations[..1]).unwrap();
        assert_eq!(batch.used_entities(), 1);
        batch.fill(&[observation(&[(9.0, 9.0, false)], &[])]).unwrap();
        assert_eq!(batch.used_entities(), 1, "the stand-in row 0");
    }

    #[test]
    fn obstacle_obstacle_pairs_are_masked_but_obstacles_attend_themselves() {
        let obs = observation(&[(2.0, 3.0, true)], &[(6.0, 6.0, 1.0), (-3.0, 0.0, 1.0)]);
        let features = filled(&obs, 4);
        let pair = features.view().pair_mask;
        let expect = [
            [true, true, true, false],   // human: every present entity
            [true, true, false, false],  // obstacle 1: the human and itself
            [true, false, true, false],  // obstacle 2: the human and itself
            [false, false, false, true], // padding: itself
        ];
        for (i, want) in expect.iter().enumerate() {
            assert_eq!(&pair[i * 4..][..4], want, "query {i}");
        }
    }

    #[test]
    fn no_attention_row_is_fully_masked() {
        let cases = [
            observation(&[(9.0, 9.0, false)], &[(6.0, 6.0, 1.0), (-3.0, 0.0, 1.0)]),
            observation(&[(9.0, 9.0, false), (9.0, 8.0, false)], &[]),
            observation(&[], &[]),
        ];
        for obs in &cases {
            let features = filled(obs, 3);
            let view = features.view();
            assert!(view.mask.contains(&true), "robot row fully masked: {:?}", view.mask);
            assert!(view.pair_mask.chunks(3).all(|r| r.contains(&true)), "{:?}", view.pair_mask);
        }
        // Only invisible humans: row 0 stands in, all zeros.
        let features = filled(&cases[1], 3);
        assert_eq!(features.view().mask, &[true, false, false]);
        assert_eq!(row(&features.view(), 0), vec![0.0; 8]);
    }

    #[test]
    fn too_many_entities_names_max_entities() {
        let obs = observation(&[(2.0, 3.0, true), (2.0, 4.0, false)], &[(6.0, 6.0, 1.0), (-3.0, 0.0, 1.0)]);
        let err = Features::new(layout(3)).fill(&obs).unwrap_err();
        assert_eq!(err, FeatureError::TooManyEntities { humans: 2, obstacles: 2, max_entities: 3 });
        assert!(err.to_string().contains("max_entities = 3"), "{err}");
    }

    #[test]
    fn predictions_of_the_wrong_length_are_an_error() {
        let obs = observation(&[(2.0, 3.0, true)], &[]);
        let err = Features::new(FeatureLayout::new(3, 5, EntityFeatures::Offsets).unwrap()).fill(&obs).unwrap_err();
        assert_eq!(err, FeatureError::Shape { field: "predicted", len: 2, expected: 5 });
    }

    #[test]
    fn batch_rows_match_single_features_and_reuse_the_buffers() {
        let observations = vec![
            observation(&[(2.0, 3.0, true)], &[(6.0, 6.0, 1.0)]),
            observation(&[(2.0, 3.0, false)], &[]),
            observation(&[], &[(-3.0, 0.0, 1.0), (6.0, 6.0, 1.0)]),
        ];
        let mut batch = FeatureBatch::new(layout(4), 0);
        batch.fill(&observations).unwrap();
        assert_eq!(batch.robot_shape(), [3, 7]);
        assert_eq!(batch.entity_shape(), [3, 4, 8]);
        assert_eq!(batch.mask_shape(), [3, 4]);
        assert_eq!(batch.pair_mask_shape(), [3, 4, 4]);
        assert_eq!(batch.entities().len(), 3 * 4 * 8);
        assert_eq!(batch.pair_mask().len(), 3 * 16);
        for (i, obs) in observations.iter().enumerate() {
            assert_eq!(batch.env(i).unwrap(), filled(obs, 4).view(), "env {i}");
        }
        let pointers = (batch.robot().as_ptr(), batch.entities().as_ptr(), batch.pair_mask().as_ptr());
        let mut reversed = observations.clone();
        reversed.reverse();
        batch.fill(&reversed).unwrap();
        assert_eq!(pointers, (batch.robot().as_ptr(), batch.entities().as_ptr(), batch.pair_mask().as_ptr()));
        assert_eq!(batch.env(0).unwrap(), filled(&observations[2], 4).view());
        assert_eq!(batch.env(3).unwrap_err(), FeatureError::Index { index: 3, len: 3 });
    }

    #[test]
    fn copying_between_batches_and_from_features() {
        let obs = observation(&[(2.0, 3.0, true)], &[(6.0, 6.0, 1.0)]);
        let single = filled(&obs, 4);
        let mut source = FeatureBatch::new(layout(4), 2);
        source.set_features(1, &single).unwrap();
        let mut target = FeatureBatch::new(layout(4), 1);
        target.copy_env(0, &source, 1).unwrap();
        assert_eq!(target.env(0).unwrap(), single.view());
        assert!(target.copy_env(0, &source, 2).is_err());
        let other = FeatureBatch::new(layout(5), 1);
        assert!(matches!(target.copy_env(0, &other, 0), Err(FeatureError::Layout { .. })));
    }

    #[test]
    fn features_of_a_stepped_environment() {
        use crate::sim::env::{EnvConfig, NavEnv};
        use crate::sim::forecast::ConstantVelocity;
        use crate::sim::world::{Human, Robot, World, WorldConfig};
        use std::sync::Arc;
        let human = |x: f64, y: f64| Human {
            position: Vec2::new(x, y),
            velocity: Vec2::ZERO,
            radius: 0.3,
            slot: Vec2::ZERO,
            goal: Vec2::new(x, y),
            group: 0,
        };
        let groups = vec![crate::sim::groups::Group::new(Vec2::ZERO, 0, 0.0, Vec2::ZERO)];
        let robot =
            Robot { position: Vec2::ZERO, velocity: Vec2::ZERO, radius: 0.3, v_max: 1.0, goal: Vec2::new(0.0, 8.0) };
        let obstacles = vec![Obstacle { position: Vec2::new(-2.0, 0.0), radius: 0.5 }];
        let config = WorldConfig {
            groups: crate::sim::groups::GroupBehaviour { regoal: false, ..Default::default() },
            ..WorldConfig::default()
        };
        let world = World::new(config, 6.0, vec![human(3.0, 0.0), human(7.0, 0.0)], groups, obstacles, robot, 0);
        let mut env = NavEnv::new(EnvConfig::default(), Arc::new(ConstantVelocity)).unwrap();
        env.reset_world(world);
        let obs = env.step(Vec2::ZERO).unwrap().observation;
        let mut features = Features::new(FeatureLayout::new(5, 5, EntityFeatures::Offsets).unwrap());
        features.fill(&obs).unwrap();
        let view = features.view();
        assert_eq!(view.robot, &[0.0, 8.0, 0.0, 0.0, 1.0, 0.3, 8.0]);
        // The human 7 m away is out of sensor range: the obstacle follows the near human.
        assert_eq!(view.mask, &[true, true, false, false, false]);
        let width = 14;
        // The standing human: every predicted position is its current one.
        let mut standing = [3.0, 0.0].repeat(6);
        standing.extend([0.3, 0.0]);
        assert_eq!(&view.entities[..width], standing.as_slice());
        assert_eq!(&view.entities[width + 12..2 * width], &[0.5, 1.0]);
        assert_eq!(&view.entities[2 * width..3 * width], &[0.0; 14]);
    }
}
