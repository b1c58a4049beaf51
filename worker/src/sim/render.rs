//! Pictures of one episode (paper Section VI-A scenarios): a PNG of the whole paths and an
//! animated GIF, each with a title (policy, outcome, metrics), a legend and time ticks.
//!
//! Drawing is a pure function of an [`EpisodeTrace`]; [`trace_episode`] records one from
//! `nav.eval`'s test cases. Text is DejaVu Sans compiled in ([`crate::fonts`]).

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::env::{NavEnv, Outcome};
use super::eval::{ForecastLog, NavEvalConfig, Navigator, record_episode};
use super::geometry::{GroupHull, HullShape, Vec2};
use super::metrics::{IntrusionRule, intrusions, path_length_m};
use super::policy::PolicyName;
use super::world::Obstacle;
use crate::figure::fonts::{FONT, register_font};
use crate::figure::palette::{self, OBSTACLE, ROBOT};
use crate::job::{JobContext, JobError};

/// Seconds between the time ticks drawn along every path.
pub const TICK_S: f64 = 5.0;
/// States of each human's trail in a GIF frame.
const TRAIL_STATES: usize = 12;

/// Everything needed to draw an episode, its title included.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTrace {
    /// The policy that drove the robot.
    pub policy: PolicyName,
    /// The run seed the case was drawn with.
    pub seed: u64,
    /// The test episode (case) index.
    pub episode: u64,
    /// Seconds per step.
    pub dt: f64,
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
    /// The intrusion rule of ITR and SD (the `nav.eval` config's).
    pub intrusion: IntrusionRule,
    /// Whether the robot entered some group's hull (GI), as `nav.eval` records it.
    pub entered_group_hull: bool,
    /// The hull GI is measured on (the env config's `gi_hull`); drawn for each group.
    pub gi_hull: HullShape,
    /// The forecasts the robot observed, drawn ahead of each visible human for a
    /// trained navigator (`policy: rl`); `None` for the baselines, which ignore them.
    pub forecasts: Option<ForecastLog>,
}

/// One episode's metrics as `nav.eval` reports them per episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeMetrics {
    /// Duration, seconds.
    pub time_s: f64,
    /// The robot's path length, metres.
    pub path_m: f64,
    /// Percent of steps with an intrusion.
    pub itr_pct: f64,
    /// Mean smallest distance over intrusion steps, metres; `None` without an intrusion.
    pub sd_m: Option<f64>,
    /// Whether the robot entered a group's hull.
    pub entered_group_hull: bool,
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

    fn n_groups(&self) -> usize {
        self.groups.iter().copied().max().map_or(0, |g| g + 1)
    }

    /// The episode's metrics, computed with [`super::metrics`] as `nav.eval` does.
    pub fn metrics(&self) -> EpisodeMetrics {
        let (distances, steps) =
            intrusions(&self.robot_positions, &self.human_positions, self.groups.len(), self.intrusion);
        let sd_m = match distances.len() {
            0 => None,
            n => Some(distances.iter().sum::<f64>() / n as f64),
        };
        EpisodeMetrics {
            time_s: steps as f64 * self.dt,
            path_m: path_length_m(&self.robot_positions),
            itr_pct: 100.0 * distances.len() as f64 / steps.max(1) as f64,
            sd_m,
            entered_group_hull: self.entered_group_hull,
        }
    }
}

/// Plays test episode `episode` of `nav.eval` with `config`, `navigator` and run seed
/// `seed` (the same case `nav.eval` scores as that episode) and records it for drawing.
pub fn trace_episode(
    config: &NavEvalConfig,
    navigator: &Navigator,
    seed: u64,
    episode: u64,
) -> Result<EpisodeTrace, JobError> {
    let ctx = JobContext::local(seed);
    let mut env = NavEnv::new(config.effective_env(), navigator.forecaster.clone())
        .map_err(|err| JobError::Input(err.to_string()))?;
    let mut rng = ctx.rng(config.cases.stream(episode));
    let observation = env.reset_with(&mut rng).map_err(|err| JobError::Input(err.to_string()))?;
    let world = env.world().ok_or_else(|| JobError::Failed("reset left no world".into()))?.clone();
    let mut policy = (navigator.make)();
    let mut log = (config.policy == PolicyName::Rl).then(ForecastLog::default);
    let (record, _) = record_episode(&mut env, policy.as_mut(), observation, log.as_mut())
        .map_err(|err| JobError::Failed(err.to_string()))?;
    Ok(EpisodeTrace {
        policy: config.policy,
        seed,
        episode,
        dt: config.env.world.dt,
        half_size: world.half_size,
        obstacles: world.obstacles.clone(),
        groups: world.humans.iter().map(|h| h.group).collect(),
        human_radii: world.humans.iter().map(|h| h.radius).collect(),
        human_positions: record.human_positions,
        robot_positions: record.robot_positions,
        robot_radius: world.robot.radius,
        goal: world.robot.goal,
        outcome: record.outcome,
        intrusion: IntrusionRule { horizon: config.intrusion_horizon, radius: config.intrusion_radius },
        entered_group_hull: record.entered_group_hull,
        gi_hull: config.env.gi_hull,
        forecasts: log,
    })
}

/// How an outcome reads in a title.
pub fn outcome_label(outcome: Outcome) -> &'static str {
    match outcome {
        Outcome::Running => "unfinished",
        Outcome::Success => "success",
        Outcome::HumanCollision => "human collision",
        Outcome::ObstacleCollision => "obstacle collision",
        Outcome::Timeout => "timeout",
    }
}

fn policy_label(policy: PolicyName) -> &'static str {
    match policy {
        PolicyName::Orca => "ORCA",
        PolicyName::Dsoa => "DSOA",
        PolicyName::Rl => "RL",
    }
}

/// The picture's two-line title: policy, episode and outcome, then the episode's metrics.
pub fn episode_title(trace: &EpisodeTrace) -> String {
    let m = trace.metrics();
    let sd = m.sd_m.map_or_else(|| "SD – (no intrusion)".to_owned(), |sd| format!("SD {sd:.2} m"));
    let gi = if m.entered_group_hull { "yes" } else { "no" };
    format!(
        "{}, episode {} (seed {}): {}\ntime {:.2} s · path {:.2} m · ITR {:.1} % · {sd} · entered a group hull (GI): {gi}",
        policy_label(trace.policy),
        trace.episode,
        trace.seed,
        outcome_label(trace.outcome),
        m.time_s,
        m.path_m,
        m.itr_pct,
    )
}

/// A GIF frame's title: [`episode_title`] with the time of state `state` on its first line.
pub fn frame_title(trace: &EpisodeTrace, state: usize) -> String {
    let title = episode_title(trace);
    let (head, tail) = title.split_once('\n').unwrap_or((&title, ""));
    format!("{head} · t = {:.2} s\n{tail}", state as f64 * trace.dt)
}

/// Picture settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Height of the pictures, pixels; the width adds a legend column beside the arena.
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
    /// The backend failed (file, encoding, font).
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
    register_font().map_err(RenderError::Draw)?;
    let layout = Layout::new(options.pixels);
    let size = (layout.width, layout.height);
    let root = BitMapBackend::new(png, size).into_drawing_area();
    draw_frame(&root, trace, trace.n_states() - 1, true, &layout).map_err(draw_error)?;
    root.present().map_err(draw_error)?;
    drop(root);
    if let Some(gif) = gif {
        let root = BitMapBackend::gif(gif, size, options.frame_delay_ms).map_err(draw_error)?.into_drawing_area();
        for state in (0..trace.n_states()).step_by(options.frame_stride.max(1)) {
            draw_frame(&root, trace, state, false, &layout).map_err(draw_error)?;
            root.present().map_err(draw_error)?;
        }
    }
    Ok(())
}

/// The pictures `config.render` asks for, as (artifact name, bytes): `episode-I.png` and,
/// with `gif`, `episode-I.gif`, each of the episode `nav.eval` scores as episode I.
pub fn render_artifacts(
    config: &NavEvalConfig,
    navigator: &Navigator,
    seed: u64,
) -> Result<Vec<(String, Vec<u8>)>, JobError> {
    let spec = &config.render;
    let options = RenderOptions { pixels: spec.pixels, ..RenderOptions::default() };
    let dir = tempfile::tempdir().map_err(|err| JobError::Failed(format!("a folder for the pictures: {err}")))?;
    let mut artifacts = Vec::new();
    for &episode in &spec.episodes {
        let trace = trace_episode(config, navigator, seed, episode)?;
        let png = dir.path().join(format!("episode-{episode}.png"));
        let gif = spec.gif.then(|| dir.path().join(format!("episode-{episode}.gif")));
        render_episode(&trace, &png, gif.as_deref(), &options).map_err(|err| JobError::Failed(err.to_string()))?;
        for path in std::iter::once(png).chain(gif) {
            let bytes = std::fs::read(&path).map_err(|err| JobError::Failed(format!("{}: {err}", path.display())))?;
            let name = path.file_name().map(|name| name.to_string_lossy().into_owned()).unwrap_or_default();
            artifacts.push((name, bytes));
        }
    }
    Ok(artifacts)
}

fn draw_error(err: impl std::fmt::Display) -> RenderError {
    RenderError::Draw(err.to_string())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Chart<'c, 'a> = ChartContext<'c, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type Drawn = Result<(), Box<dyn std::error::Error>>;

/// Where things go: a title band on top, the square arena below it, the legend to its right.
struct Layout {
    width: u32,
    height: u32,
    title: u32,
    side: u32,
}

impl Layout {
    fn new(pixels: u32) -> Self {
        let height = pixels.max(64);
        let title = height * 11 / 100;
        let side = height - title;
        Self { width: side + height * 2 / 5, height, title, side }
    }

    /// A font size of about `height / divisor` pixels, readable at any size.
    fn font(&self, divisor: u32) -> u32 {
        (self.height / divisor).max(7)
    }
}

/// Draws state `state`; with `whole_paths`, every trajectory up to it and the start hulls too.
fn draw_frame(root: &Area<'_>, trace: &EpisodeTrace, state: usize, whole_paths: bool, layout: &Layout) -> Drawn {
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(layout.title);
    let (arena, legend) = body.split_horizontally(layout.side);
    let title = if whole_paths { episode_title(trace) } else { frame_title(trace, state) };
    draw_title(&top, &title, layout)?;
    draw_scene(&arena, trace, state, whole_paths, layout)?;
    draw_legend(&legend, trace, whole_paths, layout)
}

fn text_style(size: u32, h: HPos) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).color(&ROBOT).pos(Pos::new(h, VPos::Center))
}

fn draw_title(area: &Area<'_>, title: &str, layout: &Layout) -> Drawn {
    let centre = layout.width as i32 / 2;
    let rows = [(layout.font(30), 0.33), (layout.font(40), 0.76)];
    for (line, (size, at)) in title.lines().zip(rows) {
        let y = (f64::from(layout.title) * at) as i32;
        area.draw(&Text::new(line.to_owned(), (centre, y), text_style(size, HPos::Center)))?;
    }
    Ok(())
}

/// The half-width of the drawn square: the arena and everything that left it.
fn extent(trace: &EpisodeTrace) -> f64 {
    let reach = |p: &Vec2| p.x.abs().max(p.y.abs());
    let agents = trace.robot_positions.iter().chain(&trace.human_positions).map(reach).fold(0.0, f64::max);
    trace.half_size.max(agents + 0.4) + 0.3
}

fn draw_scene(area: &Area<'_>, trace: &EpisodeTrace, state: usize, whole_paths: bool, layout: &Layout) -> Drawn {
    let e = extent(trace);
    let labels = layout.height / 13;
    let mut chart = ChartBuilder::on(area)
        .margin(layout.height / 60)
        .x_label_area_size(labels)
        .y_label_area_size(labels)
        .build_cartesian_2d(-e..e, -e..e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT, layout.font(46)))
        .draw()?;
    let scale = f64::from(chart.plotting_area().dim_in_pixel().0) / (2.0 * e);
    let pen = Pen { scale, font: layout.font(48) };
    draw_arena(&mut chart, trace, &pen)?;
    let hull_states: &[usize] = if whole_paths { &[0, state] } else { &[state] };
    for &s in hull_states {
        draw_hulls(&mut chart, trace, s)?;
    }
    let first = if whole_paths { 0 } else { state.saturating_sub(TRAIL_STATES) };
    draw_human_paths(&mut chart, trace, first, state, &pen)?;
    draw_robot_path(&mut chart, trace, state, &pen)?;
    draw_forecasts(&mut chart, trace, state, &pen)?;
    draw_bodies(&mut chart, trace, state, &pen)
}

/// Each visible human's observed forecast at `state`: a thin line from its position
/// through the forecast positions, a dot at each.
fn draw_forecasts(chart: &mut Chart<'_, '_>, trace: &EpisodeTrace, state: usize, pen: &Pen) -> Drawn {
    let Some(log) = &trace.forecasts else { return Ok(()) };
    for (human, (&position, &group)) in trace.humans_at(state).iter().zip(&trace.groups).enumerate() {
        let Some(ahead) = log.at(state, human) else { continue };
        let points: Vec<(f64, f64)> = std::iter::once(position).chain(ahead).map(xy).collect();
        let colour = palette::colour(group);
        chart.draw_series(std::iter::once(PathElement::new(points.clone(), colour.stroke_width(1))))?;
        chart.draw_series(points[1..].iter().map(|&p| Circle::new(p, (pen.dot() / 2).max(1), colour.filled())))?;
    }
    Ok(())
}

/// Metres to pixels and the size of tick labels.
struct Pen {
    scale: f64,
    font: u32,
}

impl Pen {
    fn px(&self, metres: f64) -> i32 {
        (metres * self.scale).round().max(1.0) as i32
    }

    fn dot(&self) -> i32 {
        (self.font as i32 / 4).max(2)
    }
}

fn xy(p: Vec2) -> (f64, f64) {
    (p.x, p.y)
}

fn draw_arena(chart: &mut Chart<'_, '_>, trace: &EpisodeTrace, pen: &Pen) -> Drawn {
    let h = trace.half_size;
    let square = vec![(-h, -h), (h, -h), (h, h), (-h, h), (-h, -h)];
    chart.draw_series(std::iter::once(PathElement::new(square, ROBOT.stroke_width(2))))?;
    let discs = trace.obstacles.iter().map(|o| Circle::new(xy(o.position), pen.px(o.radius), OBSTACLE.filled()));
    chart.draw_series(discs)?;
    Ok(())
}

/// A polygon for drawing `shape`: a hull of positions grown by a buffer is drawn as the
/// hull of circles of that radius around the members (24 points each).
fn drawable_hull(shape: HullShape, members: impl Iterator<Item = (Vec2, f64)>, scratch: &mut Vec<Vec2>) -> GroupHull {
    match shape {
        HullShape::Positions { buffer } if buffer > 0.0 => {
            GroupHull::new(HullShape::MemberDiscs { samples: 24 }, members.map(|(p, _)| (p, buffer)), scratch)
        }
        _ => GroupHull::new(shape, members, scratch),
    }
}

/// Each group's hull at state `state`, in the group's colour.
fn draw_hulls(chart: &mut Chart<'_, '_>, trace: &EpisodeTrace, state: usize) -> Drawn {
    let humans = trace.humans_at(state);
    let mut scratch = Vec::new();
    for g in 0..trace.n_groups() {
        let members =
            (0..trace.groups.len()).filter(|&i| trace.groups[i] == g).map(|i| (humans[i], trace.human_radii[i]));
        let hull = drawable_hull(trace.gi_hull, members, &mut scratch);
        if hull.vertices.len() < 3 {
            continue;
        }
        let colour = palette::colour(g);
        let mut outline: Vec<(f64, f64)> = hull.vertices.iter().map(|&v| xy(v)).collect();
        chart.draw_series(std::iter::once(Polygon::new(outline.clone(), colour.mix(0.15).filled())))?;
        outline.push(outline[0]);
        chart.draw_series(std::iter::once(PathElement::new(outline, colour.mix(0.6).stroke_width(1))))?;
    }
    Ok(())
}

/// The states in `first..=last` that fall on a multiple of [`TICK_S`].
fn tick_states(trace: &EpisodeTrace, first: usize, last: usize) -> impl Iterator<Item = usize> {
    let stride = ((TICK_S / trace.dt).round() as usize).max(1);
    (first.div_ceil(stride) * stride..=last).step_by(stride)
}

fn draw_human_paths(chart: &mut Chart<'_, '_>, trace: &EpisodeTrace, first: usize, last: usize, pen: &Pen) -> Drawn {
    for (i, &group) in trace.groups.iter().enumerate() {
        let colour = palette::colour(group);
        let path: Vec<(f64, f64)> = (first..=last).map(|s| xy(trace.humans_at(s)[i])).collect();
        chart.draw_series(std::iter::once(PathElement::new(path, colour.stroke_width(2))))?;
        let ticks =
            tick_states(trace, first, last).map(|s| Circle::new(xy(trace.humans_at(s)[i]), pen.dot(), colour.filled()));
        chart.draw_series(ticks)?;
    }
    Ok(())
}

/// The robot's path up to `last` with a labelled tick every [`TICK_S`], labels beside the path.
fn draw_robot_path(chart: &mut Chart<'_, '_>, trace: &EpisodeTrace, last: usize, pen: &Pen) -> Drawn {
    let path: Vec<(f64, f64)> = trace.robot_positions[..=last].iter().map(|&p| xy(p)).collect();
    chart.draw_series(std::iter::once(PathElement::new(path, ROBOT.stroke_width(3))))?;
    for s in tick_states(trace, 0, last) {
        let at = trace.robot_positions[s];
        chart.draw_series([
            Circle::new(xy(at), pen.dot() + 1, WHITE.filled()),
            Circle::new(xy(at), pen.dot() + 1, ROBOT.stroke_width(2)),
        ])?;
        let label = format!("{} s", (s as f64 * trace.dt).round());
        let beside = at + label_offset(&trace.robot_positions, s) * (1.6 * f64::from(pen.font) / pen.scale);
        chart.draw_series(std::iter::once(Text::new(label, xy(beside), text_style(pen.font, HPos::Center))))?;
    }
    Ok(())
}

/// A unit vector across the path at state `s` (to its left), for placing a label.
fn label_offset(path: &[Vec2], s: usize) -> Vec2 {
    let along = path[(s + 1).min(path.len() - 1)] - path[s.saturating_sub(1)];
    match along.length() {
        l if l > 1e-9 => Vec2::new(-along.y / l, along.x / l),
        _ => Vec2::new(0.0, 1.0),
    }
}

/// Humans as rings and the robot as a disc at state `state`, and the goal as a cross.
fn draw_bodies(chart: &mut Chart<'_, '_>, trace: &EpisodeTrace, state: usize, pen: &Pen) -> Drawn {
    let humans = trace.humans_at(state).iter().zip(&trace.human_radii).zip(&trace.groups);
    chart
        .draw_series(humans.map(|((&p, &r), &g)| Circle::new(xy(p), pen.px(r), palette::colour(g).stroke_width(2))))?;
    let robot = trace.robot_positions[state];
    chart.draw_series(std::iter::once(Circle::new(xy(robot), pen.px(trace.robot_radius), ROBOT.filled())))?;
    let (g, arm) = (trace.goal, 0.3);
    chart.draw_series([
        PathElement::new(vec![(g.x - arm, g.y - arm), (g.x + arm, g.y + arm)], ROBOT.stroke_width(3)),
        PathElement::new(vec![(g.x - arm, g.y + arm), (g.x + arm, g.y - arm)], ROBOT.stroke_width(3)),
    ])?;
    chart.draw_series(std::iter::once(Circle::new(xy(g), pen.px(arm * 1.4), ROBOT.stroke_width(2))))?;
    Ok(())
}

/// What a legend row shows left of its text.
enum Swatch {
    Robot,
    RobotPath,
    Tick,
    Goal,
    Group(RGBColor),
    Hull,
    Forecast,
    Obstacle,
    Arena,
}

fn legend_rows(trace: &EpisodeTrace, whole_paths: bool) -> Vec<(Swatch, String)> {
    let mut rows = vec![
        (Swatch::Robot, if whole_paths { "robot at the end" } else { "robot" }.to_owned()),
        (Swatch::RobotPath, "robot path".to_owned()),
        (Swatch::Tick, format!("time tick, every {TICK_S} s")),
        (Swatch::Goal, "robot goal".to_owned()),
    ];
    for g in 0..trace.n_groups() {
        let n = trace.groups.iter().filter(|&&group| group == g).count();
        let humans = if n == 1 { "human" } else { "humans" };
        rows.push((Swatch::Group(palette::colour(g)), format!("group {} ({n} {humans})", g + 1)));
    }
    let hull = if whole_paths { "group hull, 0 s and end" } else { "group hull" };
    rows.push((Swatch::Hull, hull.to_owned()));
    if let Some(log) = &trace.forecasts {
        rows.push((Swatch::Forecast, format!("observed forecast, {} steps", log.steps)));
    }
    rows.push((Swatch::Obstacle, "obstacle".to_owned()));
    rows.push((Swatch::Arena, "arena boundary".to_owned()));
    rows
}

fn draw_legend(area: &Area<'_>, trace: &EpisodeTrace, whole_paths: bool, layout: &Layout) -> Drawn {
    let font = layout.font(40);
    let row = (font * 2) as i32;
    let swatch = (font * 3) as i32;
    let left = (layout.height / 80) as i32;
    let mut y = (layout.height / 30) as i32 + row / 2;
    for (kind, label) in legend_rows(trace, whole_paths) {
        draw_swatch(area, &kind, (left, left + swatch), y, font)?;
        area.draw(&Text::new(label, (left + swatch + font as i32 * 2 / 3, y), text_style(font, HPos::Left)))?;
        y += row;
    }
    let small = layout.font(50);
    for line in metric_notes(trace.intrusion) {
        y += small as i32 * 3 / 2;
        area.draw(&Text::new(line, (left, y), text_style(small, HPos::Left)))?;
    }
    Ok(())
}

/// What the title's metrics mean, in lines short enough for the legend column.
fn metric_notes(rule: IntrusionRule) -> [String; 5] {
    [
        "Ticks: the same times on every path.".to_owned(),
        "ITR: share of steps with a human".to_owned(),
        format!("within {} m in the next {} steps.", rule.radius, rule.horizon),
        "SD: mean of those closest distances.".to_owned(),
        "GI: robot centre inside a group hull.".to_owned(),
    ]
}

/// Draws `kind` between x = `x.0` and `x.1`, centred on row `y`, sized for text of `font` px.
fn draw_swatch(area: &Area<'_>, kind: &Swatch, x: (i32, i32), y: i32, font: u32) -> Drawn {
    let (mid, r) = ((x.0 + x.1) / 2, (font as i32 * 2 / 5).max(2));
    let line = |colour: RGBColor, width| PathElement::new(vec![(x.0, y), (x.1, y)], colour.stroke_width(width));
    let dot = (font as i32 / 4).max(2);
    match kind {
        Swatch::Robot => area.draw(&Circle::new((mid, y), r, ROBOT.filled()))?,
        Swatch::RobotPath => area.draw(&line(ROBOT, 3))?,
        Swatch::Tick => {
            area.draw(&Circle::new((x.0 + r, y), dot + 1, ROBOT.stroke_width(2)))?;
            area.draw(&Circle::new((x.0 + 4 * r, y), dot, palette::colour(0).filled()))?;
        }
        Swatch::Goal => {
            area.draw(&PathElement::new(vec![(mid - r, y - r), (mid + r, y + r)], ROBOT.stroke_width(3)))?;
            area.draw(&PathElement::new(vec![(mid - r, y + r), (mid + r, y - r)], ROBOT.stroke_width(3)))?;
        }
        Swatch::Group(colour) => {
            area.draw(&line(*colour, 2))?;
            area.draw(&Circle::new((x.1 - r, y), r, WHITE.filled()))?;
            area.draw(&Circle::new((x.1 - r, y), r, colour.stroke_width(2)))?;
        }
        Swatch::Hull => {
            let corners = [(x.0, y - r), (x.1, y + r)];
            area.draw(&Rectangle::new(corners, palette::colour(0).mix(0.15).filled()))?;
            area.draw(&Rectangle::new(corners, palette::colour(0).mix(0.6).stroke_width(1)))?;
        }
        Swatch::Forecast => {
            let colour = palette::colour(0);
            area.draw(&PathElement::new(vec![(x.0, y), (x.1, y)], colour.stroke_width(1)))?;
            area.draw(&Circle::new((mid, y), (r / 3).max(1), colour.filled()))?;
        }
        Swatch::Obstacle => area.draw(&Circle::new((mid, y), r, OBSTACLE.filled()))?,
        Swatch::Arena => area.draw(&Rectangle::new([(x.0, y - r), (x.1, y + r)], ROBOT.stroke_width(2)))?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One human standing still at (2, 0.5); the robot walks (0,0) -> (3,0) -> (3,4) in 2 steps of 0.5 s.
    fn hand_made(outcome: Outcome, human_y: f64) -> EpisodeTrace {
        let robot = vec![Vec2::new(0.0, 0.0), Vec2::new(3.0, 0.0), Vec2::new(3.0, 4.0)];
        EpisodeTrace {
            policy: PolicyName::Dsoa,
            seed: 7,
            episode: 3,
            dt: 0.5,
            half_size: 6.0,
            obstacles: vec![Obstacle { position: Vec2::new(-3.0, 3.0), radius: 0.5 }],
            groups: vec![0],
            human_radii: vec![0.3],
            human_positions: vec![Vec2::new(2.0, human_y); 3],
            robot_positions: robot,
            robot_radius: 0.3,
            goal: Vec2::new(3.0, 4.0),
            outcome,
            intrusion: IntrusionRule { horizon: 1, radius: 1.2 },
            entered_group_hull: true,
            gi_hull: HullShape::default(),
            forecasts: None,
        }
    }

    /// A trained navigator's forecasts are drawn ahead of each human it saw, and only then.
    #[test]
    fn observed_forecasts_are_drawn_and_listed() {
        let mut trace = hand_made(Outcome::Success, 0.5);
        trace.policy = PolicyName::Rl;
        let log = ForecastLog {
            steps: 2,
            n_humans: 1,
            predicted: [Vec2::new(2.5, 0.5), Vec2::new(3.0, 0.5)].repeat(3),
            visible: vec![true, true, false],
        };
        assert_eq!(log.at(0, 0).map(|f| f.collect::<Vec<_>>()), Some(vec![Vec2::new(2.5, 0.5), Vec2::new(3.0, 0.5)]));
        assert!(log.at(2, 0).is_none(), "an unseen human has no forecast");
        let dir = tempfile::tempdir().unwrap();
        let options = RenderOptions { pixels: 200, frame_delay_ms: 50, frame_stride: 1 };
        let draw = |trace: &EpisodeTrace, name: &str| {
            let png = dir.path().join(name);
            render_episode(trace, &png, None, &options).expect("renders");
            std::fs::read(png).unwrap()
        };
        trace.forecasts = Some(log);
        assert!(legend_rows(&trace, true).iter().any(|(_, text)| text == "observed forecast, 2 steps"));
        // The PNG shows the last state, where the human is unseen: draw state 1 instead.
        trace.robot_positions.truncate(2);
        trace.human_positions.truncate(2);
        let with = draw(&trace, "with.png");
        trace.forecasts = None;
        assert_ne!(with, draw(&trace, "without.png"), "the forecast changed nothing");
    }

    #[test]
    fn the_title_names_the_outcome_and_the_metrics() {
        // Path 3 + 4 = 7 m in 2 steps = 1 s. Intrusions, horizon 1: state 0 sees the human at
        // state 1 at sqrt(4 + 0.25) = 2.06 m (none); state 1 sees it at sqrt(1 + 0.25) = 1.118 m.
        let title = episode_title(&hand_made(Outcome::Success, 0.5));
        assert_eq!(
            title,
            "DSOA, episode 3 (seed 7): success\n\
             time 1.00 s · path 7.00 m · ITR 50.0 % · SD 1.12 m · entered a group hull (GI): yes"
        );
        let far = hand_made(Outcome::HumanCollision, 5.0);
        let title = episode_title(&far);
        assert!(title.contains("human collision"), "{title}");
        assert!(title.contains("ITR 0.0 % · SD – (no intrusion)"), "{title}");
        assert!(frame_title(&far, 1).starts_with("DSOA, episode 3 (seed 7): human collision · t = 0.50 s\n"));
    }

    #[test]
    fn ticks_fall_on_multiples_of_the_tick_period() {
        let trace = EpisodeTrace { dt: 0.25, ..hand_made(Outcome::Timeout, 0.5) };
        assert_eq!(tick_states(&trace, 0, 45).collect::<Vec<_>>(), vec![0, 20, 40]);
        assert_eq!(tick_states(&trace, 3, 45).collect::<Vec<_>>(), vec![20, 40]);
        assert_eq!(tick_states(&trace, 21, 39).count(), 0);
    }

    #[test]
    fn renders_a_png_and_a_gif_of_a_real_episode() {
        let config: NavEvalConfig = serde_json::from_value(serde_json::json!({ "policy": "dsoa" })).unwrap();
        let navigator =
            config.baseline(std::sync::Arc::new(crate::sim::forecast::ConstantVelocity)).expect("dsoa is a baseline");
        let trace = trace_episode(&config, &navigator, 3, 0).expect("episode runs");
        assert!(trace.n_states() > 2);
        // The title's metrics are the ones nav.eval records for this episode.
        let (record, _) =
            super::super::eval::run_episode(&config, &navigator, &JobContext::local(3), 0).expect("episode runs");
        assert!((trace.metrics().time_s - record.time).abs() < 1e-9);
        assert_eq!(trace.robot_positions, record.robot_positions);
        assert_eq!(trace.entered_group_hull, record.entered_group_hull);
        let dir = tempfile::tempdir().unwrap();
        let (png, gif) = (dir.path().join("episode.png"), dir.path().join("episode.gif"));
        let options = RenderOptions { pixels: 160, frame_delay_ms: 50, frame_stride: 8 };
        render_episode(&trace, &png, Some(&gif), &options).expect("renders");
        let png_bytes = std::fs::read(&png).unwrap();
        let gif_bytes = std::fs::read(&gif).unwrap();
        assert_eq!(&png_bytes[1..4], b"PNG");
        assert_eq!(&gif_bytes[..3], b"GIF");
    }

    #[test]
    fn an_empty_trace_is_refused() {
        let empty = EpisodeTrace { robot_positions: vec![], ..hand_made(Outcome::Running, 0.5) };
        let dir = tempfile::tempdir().unwrap();
        let err = render_episode(&empty, &dir.path().join("x.png"), None, &RenderOptions::default());
        assert!(matches!(err, Err(RenderError::Empty)));
    }
}
