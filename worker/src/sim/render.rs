//! Pictures of one episode: a PNG of the whole paths (humans coloured by group, group
//! hulls, obstacles, the robot's path and goal) and an animated GIF (paper Section VI-A scenarios).
//!
//! Drawn with plotters' bitmap backend and no text, so no system fonts are needed.

use std::path::Path;

use plotters::prelude::*;

use super::env::{NavEnv, Outcome};
use super::eval::{NavEvalConfig, record_episode};
use super::geometry::{GroupHull, HullShape, Vec2};
use super::predictor::ConstantVelocity;
use super::world::Obstacle;
use crate::job::{JobContext, JobError};

/// Everything needed to draw an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTrace {
    /// Half the arena's side, metres.
    pub half_size: f64,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Group of each human slot.
    pub groups: Vec<usize>,
    /// Radius of each human slot.
    pub human_radii: Vec<f64>,
    /// Human positions at states 0..=T, `[T + 1, n_humans]`.
    pub human_positions: Vec<Vec2>,
    /// Robot positions at states 0..=T.
    pub robot_positions: Vec<Vec2>,
    /// The robot's radius.
    pub robot_radius: f64,
    /// The robot's goal.
    pub goal: Vec2,
    /// How the episode ended.
    pub outcome: Outcome,
}

impl EpisodeTrace {
    /// States recorded (T + 1).
    pub fn n_states(&self) -> usize {
        self.robot_positions.len()
    }

    fn humans_at(&self, state: usize) -> &[Vec2] {
        let n = self.groups.len();
        &self.human_positions[state * n..(state + 1) * n]
    }
}

/// Plays test episode `episode` of `nav.eval` with `config` and run seed `seed`
/// (the same case `nav.eval` scores as that episode) and records it for drawing.
pub fn trace_episode(config: &NavEvalConfig, seed: u64, episode: u64) -> Result<EpisodeTrace, JobError> {
    let ctx = JobContext::local(seed);
    let mut env = NavEnv::new(config.env.clone(), std::sync::Arc::new(ConstantVelocity))
        .map_err(|err| JobError::Input(err.to_string()))?;
    let mut rng = ctx.rng(super::dataset::CaseSplit::NavTest.stream(episode));
    let observation = env.reset_with(&mut rng).map_err(|err| JobError::Input(err.to_string()))?;
    let world = env.world().expect("reset leaves a world").clone();
    let mut policy = config.make_policy();
    let (record, _) =
        record_episode(&mut env, policy.as_mut(), observation).map_err(|err| JobError::Failed(err.to_string()))?;
    Ok(EpisodeTrace {
        half_size: world.half_size,
        obstacles: world.obstacles.clone(),
        groups: world.humans.iter().map(|h| h.group).collect(),
        human_radii: world.humans.iter().map(|h| h.radius).collect(),
        human_positions: record.human_positions,
        robot_positions: record.robot_positions,
        robot_radius: world.robot.radius,
        goal: world.robot.goal,
        outcome: record.outcome,
    })
}

/// Picture settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Width and height of the pictures, pixels.
    pub pixels: u32,
    /// Delay between GIF frames, milliseconds.
    pub frame_delay_ms: u32,
    /// Draw every n-th state as a GIF frame.
    pub frame_stride: usize,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { pixels: 720, frame_delay_ms: 100, frame_stride: 1 }
    }
}

/// Why a picture could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The trace has no states.
    #[error("the episode trace is empty")]
    Empty,
    /// The backend failed (file, encoding).
    #[error("drawing failed: {0}")]
    Draw(String),
}

/// Writes the whole-episode PNG to `png` and, if given, the animated GIF to `gif`.
pub fn render_episode(
    trace: &EpisodeTrace,
    png: &Path,
    gif: Option<&Path>,
    options: &RenderOptions,
) -> Result<(), RenderError> {
    if trace.n_states() == 0 {
        return Err(RenderError::Empty);
    }
    let size = (options.pixels, options.pixels);
    let root = BitMapBackend::new(png, size).into_drawing_area();
    draw_frame(&root, trace, trace.n_states() - 1, true, options).map_err(draw_error)?;
    root.present().map_err(draw_error)?;
    drop(root);
    if let Some(gif) = gif {
        let root = BitMapBackend::gif(gif, size, options.frame_delay_ms).map_err(draw_error)?.into_drawing_area();
        for state in (0..trace.n_states()).step_by(options.frame_stride.max(1)) {
            draw_frame(&root, trace, state, false, options).map_err(draw_error)?;
            root.present().map_err(draw_error)?;
        }
    }
    Ok(())
}

fn draw_error(err: impl std::fmt::Display) -> RenderError {
    RenderError::Draw(err.to_string())
}

fn group_colour(group: usize) -> RGBColor {
    crate::palette::colour(group)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Draws state `state`; with `whole_paths`, every trajectory up to it and the start hulls too.
fn draw_frame(
    root: &Area<'_>,
    trace: &EpisodeTrace,
    state: usize,
    whole_paths: bool,
    options: &RenderOptions,
) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let extent = trace.half_size + 0.5;
    let mut chart = ChartBuilder::on(root).margin(4).build_cartesian_2d(-extent..extent, -extent..extent)?;
    let metres_to_pixels = f64::from(options.pixels) / (2.0 * extent);
    let px = |metres: f64| (metres * metres_to_pixels).round().max(1.0) as i32;
    let xy = |p: Vec2| (p.x, p.y);
    let h = trace.half_size;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(-h, -h), (h, -h), (h, h), (-h, h), (-h, -h)],
        BLACK.stroke_width(1),
    )))?;
    for o in &trace.obstacles {
        chart.draw_series(std::iter::once(Circle::new(
            xy(o.position),
            px(o.radius),
            RGBColor(120, 120, 120).filled(),
        )))?;
    }

    // Group hulls: at this state, and at the start for the whole-path picture.
    let n_groups = trace.groups.iter().copied().max().map_or(0, |g| g + 1);
    let mut scratch = Vec::new();
    let hull_states: &[usize] = if whole_paths { &[0, state] } else { &[state] };
    for &s in hull_states {
        let humans = trace.humans_at(s);
        for g in 0..n_groups {
            let members =
                (0..trace.groups.len()).filter(|&i| trace.groups[i] == g).map(|i| (humans[i], trace.human_radii[i]));
            let hull = GroupHull::new(HullShape::MemberDiscs { samples: 12 }, members, &mut scratch);
            if hull.vertices.len() < 3 {
                continue;
            }
            let points: Vec<(f64, f64)> = hull.vertices.iter().map(|&v| xy(v)).collect();
            chart.draw_series(std::iter::once(Polygon::new(points.clone(), group_colour(g).mix(0.15).filled())))?;
            let mut outline = points;
            outline.push(outline[0]);
            chart.draw_series(std::iter::once(PathElement::new(outline, group_colour(g).mix(0.6).stroke_width(1))))?;
        }
    }

    // Paths so far (the whole episode in the PNG, a trail in the GIF).
    let first = if whole_paths { 0 } else { state.saturating_sub(12) };
    for i in 0..trace.groups.len() {
        let path: Vec<(f64, f64)> = (first..=state).map(|s| xy(trace.humans_at(s)[i])).collect();
        chart.draw_series(std::iter::once(PathElement::new(path, group_colour(trace.groups[i]).stroke_width(2))))?;
    }
    let robot_path: Vec<(f64, f64)> = (0..=state).map(|s| xy(trace.robot_positions[s])).collect();
    chart.draw_series(std::iter::once(PathElement::new(robot_path, BLACK.stroke_width(3))))?;

    // Bodies at this state, the goal as a cross.
    let humans = trace.humans_at(state);
    for ((position, radius), group) in humans.iter().zip(&trace.human_radii).zip(&trace.groups) {
        let colour = group_colour(*group);
        chart.draw_series(std::iter::once(Circle::new(xy(*position), px(*radius), colour.stroke_width(2))))?;
    }
    let robot_colour = match trace.outcome {
        Outcome::HumanCollision | Outcome::ObstacleCollision => RED,
        _ => BLACK,
    };
    chart.draw_series(std::iter::once(Circle::new(
        xy(trace.robot_positions[state]),
        px(trace.robot_radius),
        robot_colour.filled(),
    )))?;
    let g = trace.goal;
    let arm = 0.3;
    chart.draw_series([
        PathElement::new(vec![(g.x - arm, g.y - arm), (g.x + arm, g.y + arm)], RED.stroke_width(3)),
        PathElement::new(vec![(g.x - arm, g.y + arm), (g.x + arm, g.y - arm)], RED.stroke_width(3)),
    ])?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_a_png_and_a_gif_of_a_real_episode() {
        let config: NavEvalConfig = serde_json::from_value(serde_json::json!({ "policy": "dsoa" })).unwrap();
        let trace = trace_episode(&config, 3, 0).expect("episode runs");
        assert!(trace.n_states() > 2);
        let dir = std::env::temp_dir().join(format!("relnav-render-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (png, gif) = (dir.join("episode.png"), dir.join("episode.gif"));
        let options = RenderOptions { pixels: 160, frame_delay_ms: 50, frame_stride: 8 };
        render_episode(&trace, &png, Some(&gif), &options).expect("renders");
        let png_bytes = std::fs::read(&png).unwrap();
        let gif_bytes = std::fs::read(&gif).unwrap();
        assert_eq!(&png_bytes[1..4], b"PNG");
        assert_eq!(&gif_bytes[..3], b"GIF");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
