//! Figures of trained predictors, drawn with plotters as PNG and SVG:
//! the paper's Fig. 7 (a) curves, (b) error vs horizon, (c) incidence heat maps, and Fig. 8 / 9 scenes.
//!
//! Each figure is a value ([`LineChart`], [`Heatmap`], [`SceneFigure`]) drawn by
//! [`save`] twice, once on the bitmap backend and once on the SVG one, from one
//! drawing function generic over plotters' `DrawingBackend`. Text uses DejaVu Sans
//! compiled into the binary (the `dejavu` crate), so no system fonts are needed.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::fonts::{FONT, register_font};
use crate::palette::colour;

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure could not be drawn (nothing to draw), or the backend failed (file, encoding, font).
    #[error("drawing {path}: {message}")]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// Something [`save`] can draw on any plotters backend.
pub trait Figure {
    /// The picture's size in pixels (SVG user units).
    fn size(&self) -> (u32, u32);
    /// Draws the figure on `area`.
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Writes `figure` to `<stem>.png` and `<stem>.svg` and returns the two paths.
pub fn save(figure: &impl Figure, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let failed = |path: &Path| {
        let path = path.to_owned();
        move |message: String| PlotError::Draw { path, message }
    };
    register_font().map_err(failed(&png))?;
    let area = BitMapBackend::new(&png, figure.size()).into_drawing_area();
    figure.draw(&area).and_then(|()| area.present().map_err(|err| err.to_string())).map_err(failed(&png))?;
    drop(area);
    let area = SVGBackend::new(&svg, figure.size()).into_drawing_area();
    figure.draw(&area).and_then(|()| area.present().map_err(|err| err.to_string())).map_err(failed(&svg))?;
    drop(area);
    Ok([png, svg])
}

/// One named line of a [`LineChart`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// The legend's text.
    pub label: String,
    /// Points in x order; non-finite ones are skipped.
    pub points: Vec<(f64, f64)>,
    /// A shaded spread around the line, `(x, low, high)` in x order (Fig. 7 a, b:
    /// the spread over seeds); empty for none.
    pub band: Vec<(f64, f64, f64)>,
}

/// Where a chart's legend goes: away from where its lines are expected to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Corner {
    /// Top left (for rising lines).
    UpperLeft,
    /// Top right (for falling lines).
    #[default]
    UpperRight,
}

/// Lines over a shared x axis: training curves (Fig. 7 a) and error vs horizon (Fig. 7 b).
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    /// The caption.
    pub title: String,
    /// The x axis' label.
    pub x_label: String,
    /// The y axis' label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// The legend's corner.
    pub legend: Corner,
}

/// Several charts in a grid of `columns`, each with its own y range: the loss terms of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct ChartGrid {
    /// The charts, row by row.
    pub charts: Vec<LineChart>,
    /// Charts per row.
    pub columns: usize,
}

impl Figure for ChartGrid {
    fn size(&self) -> (u32, u32) {
        let columns = self.columns.max(1);
        let rows = self.charts.len().div_ceil(columns).max(1);
        (480 * columns as u32, 320 * rows as u32)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        if self.charts.is_empty() {
            return Err("a grid without charts".into());
        }
        area.fill(&WHITE).map_err(|err| err.to_string())?;
        let columns = self.columns.max(1);
        let rows = self.charts.len().div_ceil(columns);
        for (chart, cell) in self.charts.iter().zip(area.split_evenly((rows, columns))) {
            chart.draw(&cell)?;
        }
        Ok(())
    }
}

/// Tick labels short enough for the label area: 0.25, 0.0125, 3.1e5, 2.0e-4 (three
/// decimals below 0.1, so ticks 0.0125 apart stay distinct).
fn compact(value: &f64) -> String {
    let magnitude = value.abs();
    match (magnitude != 0.0 && !(1e-2..1e4).contains(&magnitude), magnitude != 0.0 && magnitude < 0.1) {
        (true, _) => format!("{value:.1e}"),
        (false, true) => format!("{value:.3}"),
        (false, false) => format!("{value:.2}"),
    }
}

/// An x tick: epochs and steps as integers, large counts (env steps) in exponent form.
fn count(value: &f64) -> String {
    match (value.abs() >= 1e4, value.fract() == 0.0) {
        (true, _) => format!("{value:.1e}"),
        (false, true) => format!("{value:.0}"),
        (false, false) => format!("{value:.2}"),
    }
}

impl LineChart {
    /// Every finite point of the lines and of their bands' edges.
    fn finite_points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let bands = self.series.iter().flat_map(|s| s.band.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]));
        self.series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .chain(bands)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    }
}

/// `lo..hi` padded by 5 % (or by 0.5 when the range is a point).
fn padded(lo: f64, hi: f64) -> std::ops::Range<f64> {
    let pad = if hi - lo > 1e-9 { (hi - lo) * 0.05 } else { 0.5 };
    (lo - pad)..(hi + pad)
}

/// The most points of a series drawn with a marker each.
const MAX_MARKED_POINTS: usize = 100;

impl Figure for LineChart {
    fn size(&self) -> (u32, u32) {
        (720, 480)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for (x, y) in self.finite_points() {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        if !x0.is_finite() {
            return Err(format!("{}: no finite point", self.title));
        }
        area.fill(&WHITE).map_err(|err| err.to_string())?;
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(padded(x0, x1), padded(y0.min(0.0), y1))
            .map_err(|err| err.to_string())?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_label_formatter(&count)
            .y_label_formatter(&compact)
            .label_style((FONT, 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|err| err.to_string())?;
        for (index, series) in self.series.iter().enumerate() {
            if let Some(outline) = band_outline(&series.band) {
                let fill = colour(index).mix(0.18).filled();
                chart.draw_series(std::iter::once(Polygon::new(outline, fill))).map_err(|err| err.to_string())?;
            }
        }
        for (index, series) in self.series.iter().enumerate() {
            let points: Vec<(f64, f64)> =
                series.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
            // A polyline wider than 1 px is drawn as a polygon with mitred joins, whose
            // spikes at the sharp turns of a dense noisy curve (thousands of PPO updates)
            // reach far outside the chart; 1 px lines have no joins.
            let width = if points.len() <= MAX_MARKED_POINTS { 2 } else { 1 };
            let style = ShapeStyle::from(&colour(index)).stroke_width(width);
            chart
                .draw_series(LineSeries::new(points.clone(), style))
                .map_err(|err| err.to_string())?
                .label(&series.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
            // Markers for per-epoch curves; a per-update curve of thousands is a line alone.
            if points.len() <= MAX_MARKED_POINTS {
                chart
                    .draw_series(points.into_iter().map(|point| Circle::new(point, 3, style.filled())))
                    .map_err(|err| err.to_string())?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .position(match self.legend {
                Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
                Corner::UpperRight => SeriesLabelPosition::UpperRight,
            })
            .draw()
            .map_err(|err| err.to_string())
    }
}

/// A band's outline, its upper edge left to right and then its lower edge back;
/// `None` for fewer than two finite points.
fn band_outline(band: &[(f64, f64, f64)]) -> Option<Vec<(f64, f64)>> {
    let finite: Vec<_> = band.iter().filter(|(x, lo, hi)| x.is_finite() && lo.is_finite() && hi.is_finite()).collect();
    (2 <= finite.len()).then(|| {
        let upper = finite.iter().map(|&&(x, _, hi)| (x, hi));
        upper.chain(finite.iter().rev().map(|&&(x, lo, _)| (x, lo))).collect()
    })
}

/// A matrix of values in [0, 1] with each cell's value written in it: the
/// incidence matrix of Fig. 7 (c), rows hyperedges and columns agents.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// The caption.
    pub title: String,
    /// Values, `[rows, cols]` row-major.
    pub values: Vec<f32>,
    /// Rows (hyperedges).
    pub rows: usize,
    /// Columns (agents).
    pub cols: usize,
    /// Row label prefix (`e` gives e1, e2, ...).
    pub row_prefix: String,
    /// Column label prefix.
    pub col_prefix: String,
}

impl Figure for Heatmap {
    fn size(&self) -> (u32, u32) {
        let cell = 56;
        let title = 9 * self.title.chars().count() as u32 + 40;
        ((120 + cell * self.cols.max(1) as u32).max(title), 110 + cell * self.rows.max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        if self.values.len() != self.rows * self.cols || self.values.is_empty() {
            return Err(format!("{} values for a {} x {} heat map", self.values.len(), self.rows, self.cols));
        }
        area.fill(&WHITE).map_err(|err| err.to_string())?;
        let (rows, cols) = (self.rows, self.cols);
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0..cols, 0..rows)
            .map_err(|err| err.to_string())?;
        // Row r is drawn from the top (the first hyperedge first).
        let cell = |r: usize, c: usize| [(c, rows - r), (c + 1, rows - 1 - r)];
        let cells = (0..rows).flat_map(|r| (0..cols).map(move |c| (r, c)));
        chart
            .draw_series(cells.clone().map(|(r, c)| {
                let value = f64::from(self.values[r * cols + c]).clamp(0.0, 1.0);
                // White to blue, as the paper's Fig. 7 (c).
                let shade = |full: u8| (255.0 - (255.0 - f64::from(full)) * value) as u8;
                Rectangle::new(cell(r, c), RGBColor(shade(8), shade(81), shade(156)).filled())
            }))
            .map_err(|err| err.to_string())?;
        let plot = chart.plotting_area();
        let centre = |[a, b]: [(usize, usize); 2]| {
            let ((x0, y0), (x1, y1)) = (plot.map_coordinate(&a), plot.map_coordinate(&b));
            ((x0 + x1) / 2, (y0 + y1) / 2)
        };
        fn text(size: u32, colour: &'static RGBColor) -> TextStyle<'static> {
            TextStyle::from((FONT, size).into_font()).color(colour).pos(Pos::new(HPos::Center, VPos::Center))
        }
        for (r, c) in cells {
            let value = self.values[r * cols + c];
            let colour = if value > 0.55 { &WHITE } else { &BLACK };
            area.draw_text(&format!("{value:.2}"), &text(13, colour), centre(cell(r, c)))
                .map_err(|err| err.to_string())?;
        }
        // Labels in the middle of each row and column, beside the matrix.
        for c in 0..cols {
            let (x, _) = centre(cell(0, c));
            let (_, y) = plot.map_coordinate(&(c, 0));
            area.draw_text(&format!("{}{}", self.col_prefix, c + 1), &text(13, &BLACK), (x, y + 14))
                .map_err(|err| err.to_string())?;
        }
        for r in 0..rows {
            let (_, y) = centre(cell(r, 0));
            let (x, _) = plot.map_coordinate(&(0, 0));
            area.draw_text(&format!("{}{}", self.row_prefix, r + 1), &text(13, &BLACK), (x - 18, y))
                .map_err(|err| err.to_string())?;
        }
        Ok(())
    }
}

/// One test window with the model's samples and inferred groups: Fig. 8 / 9.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneFigure {
    /// The caption.
    pub title: String,
    /// Observed positions per agent.
    pub observed: Vec<Vec<[f32; 2]>>,
    /// Ground-truth future per agent.
    pub future: Vec<Vec<[f32; 2]>>,
    /// Sampled futures, `[k][agent][step]`.
    pub samples: Vec<Vec<Vec<[f32; 2]>>>,
    /// The agents of each inferred hyperedge (drawn as an ellipse around their
    /// positions at the last observed frame).
    pub hyperedges: Vec<Vec<usize>>,
}

impl SceneFigure {
    /// A square view (equal axis scales) around every point, padded.
    fn bounds(&self) -> Option<([f64; 2], f64)> {
        let points = self.observed.iter().chain(&self.future).chain(self.samples.iter().flatten()).flatten();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for point in points.filter(|p| p[0].is_finite() && p[1].is_finite()) {
            for axis in 0..2 {
                lo[axis] = lo[axis].min(f64::from(point[axis]));
                hi[axis] = hi[axis].max(f64::from(point[axis]));
            }
        }
        if !lo[0].is_finite() {
            return None;
        }
        let half = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 2.0 + 1.0).max(1.0);
        Some(([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0], half))
    }
}

/// The outline of an ellipse enclosing `points`: centred on their mean, with axes
/// along the eigenvectors of their covariance (plus `margin`^2 I, so two or three
/// members still give a round shape) scaled to reach the farthest point, plus `margin`.
pub fn enclosing_ellipse(points: &[[f64; 2]], margin: f64, segments: usize) -> Vec<(f64, f64)> {
    if points.is_empty() {
        return Vec::new();
    }
    let n = points.len() as f64;
    let centre = [points.iter().map(|p| p[0]).sum::<f64>() / n, points.iter().map(|p| p[1]).sum::<f64>() / n];
    let (mut sxx, mut sxy, mut syy) = (margin * margin, 0.0, margin * margin);
    for p in points {
        let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
        sxx += dx * dx / n;
        sxy += dx * dy / n;
        syy += dy * dy / n;
    }
    // Eigen-decomposition of the symmetric 2 x 2 covariance.
    let mean = (sxx + syy) / 2.0;
    let spread = (((sxx - syy) / 2.0).powi(2) + sxy * sxy).sqrt();
    let (l1, l2) = (mean + spread, (mean - spread).max(1e-12));
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (sin, cos) = angle.sin_cos();
    // The farthest point in the ellipse's own (whitened) frame sets the scale.
    let scale = points
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            let (u, v) = (dx * cos + dy * sin, -dx * sin + dy * cos);
            (u * u / l1 + v * v / l2).sqrt()
        })
        .fold(1.0f64, f64::max);
    let (a, b) = (l1.sqrt() * scale + margin, l2.sqrt() * scale + margin);
    (0..=segments)
        .map(|s| {
            let t = std::f64::consts::TAU * s as f64 / segments as f64;
            let (u, v) = (a * t.cos(), b * t.sin());
            (centre[0] + u * cos - v * sin, centre[1] + u * sin + v * cos)
        })
        .collect()
}

impl Figure for SceneFigure {
    fn size(&self) -> (u32, u32) {
        (640, 680)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ([cx, cy], half) = self.bounds().ok_or_else(|| format!("{}: no finite point", self.title))?;
        area.fill(&WHITE).map_err(|err| err.to_string())?;
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 18))
            .margin(12)
            .margin_bottom(26)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
            .map_err(|err| err.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x")
            .y_desc("y")
            .label_style((FONT, 13))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()
            .map_err(|err| err.to_string())?;
        let line = |track: &[[f32; 2]]| -> Vec<(f64, f64)> {
            track.iter().map(|p| (f64::from(p[0]), f64::from(p[1]))).collect()
        };
        // Hyperedges first, beneath the trajectories.
        for (index, members) in self.hyperedges.iter().enumerate().filter(|(_, m)| !m.is_empty()) {
            let points: Vec<[f64; 2]> = members
                .iter()
                .filter_map(|&agent| self.observed.get(agent)?.last())
                .map(|p| [f64::from(p[0]), f64::from(p[1])])
                .collect();
            let outline = enclosing_ellipse(&points, 0.35, 72);
            let hue = colour(index + 3);
            chart
                .draw_series([Polygon::new(outline.clone(), hue.mix(0.15).filled())])
                .map_err(|err| err.to_string())?;
            chart
                .draw_series([PathElement::new(outline, ShapeStyle::from(&hue).stroke_width(2))])
                .map_err(|err| err.to_string())?;
        }
        for (agent, track) in self.observed.iter().enumerate() {
            let hue = colour(agent);
            for sample in &self.samples {
                if let (Some(future), Some(last)) = (sample.get(agent), track.last()) {
                    let mut points = line(std::slice::from_ref(last));
                    points.extend(line(future));
                    chart
                        .draw_series([PathElement::new(points, ShapeStyle::from(&hue.mix(0.35)).stroke_width(1))])
                        .map_err(|err| err.to_string())?;
                }
            }
            if let (Some(truth), Some(last)) = (self.future.get(agent), track.last()) {
                let mut points = line(std::slice::from_ref(last));
                points.extend(line(truth));
                chart
                    .draw_series(DashedLineSeries::new(points, 6, 4, ShapeStyle::from(&BLACK).stroke_width(2)))
                    .map_err(|err| err.to_string())?;
            }
            let observed = line(track);
            chart
                .draw_series([PathElement::new(observed.clone(), ShapeStyle::from(&hue).stroke_width(3))])
                .map_err(|err| err.to_string())?;
            if let Some(&last) = observed.last() {
                chart.draw_series([Circle::new(last, 4, hue.filled())]).map_err(|err| err.to_string())?;
            }
        }
        let legend = format!(
            "solid: observed   dashed: ground truth   thin: {} samples   ellipses: {} hyperedges",
            self.samples.len(),
            self.hyperedges.iter().filter(|m| !m.is_empty()).count()
        );
        let (width, height) = self.size();
        let style = TextStyle::from((FONT, 12).into_font()).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Bottom));
        area.draw_text(&legend, &style, (width as i32 / 2, height as i32 - 4)).map_err(|err| err.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_of_close_ticks_differ() {
        let ticks = [0.01, 0.0125, 0.015, 0.0175, 0.02];
        let labels: std::collections::BTreeSet<String> = ticks.iter().map(compact).collect();
        assert_eq!(labels.len(), ticks.len(), "{labels:?}");
        assert_eq!(
            (compact(&0.25), compact(&0.0), compact(&3.1e5), compact(&2e-4)),
            ("0.25".into(), "0.00".into(), "3.1e5".into(), "2.0e-4".into())
        );
    }

    #[test]
    fn an_ellipse_encloses_every_member() {
        let points = [[0.0, 0.0], [4.0, 1.0], [2.0, 0.4], [1.0, -0.3]];
        let outline = enclosing_ellipse(&points, 0.2, 360);
        assert_eq!(outline.len(), 361);
        // Inside a closed polygon by the even-odd rule.
        let inside = |p: [f64; 2]| {
            let mut inside = false;
            for pair in outline.windows(2) {
                let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
                if (y0 > p[1]) != (y1 > p[1]) && p[0] < x0 + (p[1] - y0) * (x1 - x0) / (y1 - y0) {
                    inside = !inside;
                }
            }
            inside
        };
        assert!(points.iter().all(|&p| inside(p)), "every member inside");
        assert!(!inside([2.0, 3.0]) && !inside([-2.0, 0.0]), "far points outside");
        // A lone member gets a circle of the margin's radius.
        let circle = enclosing_ellipse(&[[1.0, 1.0]], 0.5, 8);
        for (x, y) in circle {
            let radius = ((x - 1.0).powi(2) + (y - 1.0).powi(2)).sqrt();
            assert!((radius - 1.0).abs() < 1e-9, "radius {radius}: sqrt(margin^2) * 1 + margin");
        }
    }

    #[test]
    fn a_band_outline_runs_along_the_top_and_back_along_the_bottom() {
        let band = [(1.0, 0.0, 2.0), (2.0, f64::NAN, 3.0), (3.0, 1.0, 4.0)];
        let outline = band_outline(&band).expect("two finite points");
        assert_eq!(outline, vec![(1.0, 2.0), (3.0, 4.0), (3.0, 1.0), (1.0, 0.0)]);
        assert_eq!(band_outline(&band[..2]), None, "one finite point is no area");
    }

    #[test]
    fn every_figure_writes_a_png_and_an_svg() {
        let dir = tempfile::tempdir().expect("temp dir");
        let chart = LineChart {
            title: "val minADE20".into(),
            x_label: "epoch".into(),
            y_label: "m".into(),
            series: vec![
                Series {
                    label: "scg".into(),
                    points: vec![(1.0, 0.8), (2.0, 0.5), (3.0, f64::NAN), (4.0, 0.4)],
                    band: vec![(1.0, 0.7, 0.9), (2.0, 0.45, 0.55), (4.0, 0.3, 0.5)],
                },
                Series { label: "full".into(), points: vec![(1.0, 0.7), (2.0, 3.0e5)], ..Series::default() },
            ],
            legend: Corner::UpperLeft,
        };
        let grid = ChartGrid { charts: vec![chart.clone(), chart.clone(), chart.clone()], columns: 2 };
        let heatmap = Heatmap {
            title: "incidence".into(),
            values: vec![0.9, 0.1, 0.5, 0.0, 1.0, 0.25],
            rows: 2,
            cols: 3,
            row_prefix: "e".into(),
            col_prefix: "a".into(),
        };
        let scene = SceneFigure {
            title: "window".into(),
            observed: vec![vec![[0.0, 0.0], [0.5, 0.0]], vec![[0.0, 1.0], [0.5, 1.0]]],
            future: vec![vec![[1.0, 0.0], [1.5, 0.0]], vec![[1.0, 1.0], [1.5, 1.1]]],
            samples: vec![vec![vec![[1.0, 0.1], [1.4, 0.2]], vec![[1.0, 0.9], [1.6, 1.0]]]; 3],
            hyperedges: vec![vec![0, 1], vec![]],
        };
        for (stem, written) in [
            ("curves", save(&chart, &dir.path().join("curves"))),
            ("grid", save(&grid, &dir.path().join("grid"))),
            ("incidence", save(&heatmap, &dir.path().join("incidence"))),
            ("scene", save(&scene, &dir.path().join("scene"))),
        ] {
            let [png, svg] = written.unwrap_or_else(|err| panic!("{stem}: {err}"));
            let png_bytes = std::fs::read(&png).expect("png written");
            assert_eq!(&png_bytes[1..4], b"PNG", "{stem}");
            let svg_text = std::fs::read_to_string(&svg).expect("svg written");
            assert!(svg_text.contains("<svg") && svg_text.contains("<text"), "{stem}: SVG with text");
        }
        let empty = LineChart { series: vec![], ..chart };
        assert!(save(&empty, &dir.path().join("empty")).is_err(), "a chart without points is an error");
        let no_charts = ChartGrid { charts: vec![], columns: 2 };
        assert!(save(&no_charts, &dir.path().join("none")).is_err(), "a grid without charts is an error");
        assert_eq!(
            (compact(&0.25), compact(&3.1e5), compact(&2.0e-4), compact(&0.0)),
            ("0.25".into(), "3.1e5".into(), "2.0e-4".into(), "0.00".into())
        );
        let ragged = Heatmap { values: vec![0.5; 5], ..heatmap };
        assert!(save(&ragged, &dir.path().join("ragged")).is_err(), "values must fill the matrix");
    }
}
