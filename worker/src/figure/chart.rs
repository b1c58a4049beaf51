//! Line charts over a shared x axis and grids of them: training curves (Fig. 7 a), error
//! against horizon (Fig. 7 b), the loss terms of a run, and the mean of curves over seeds.

use std::collections::HashMap;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Figure;
use super::fonts::FONT;
use super::palette::colour;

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

impl Series {
    /// The mean over `curves` at every x that all of them have, with a band of one sample
    /// standard deviation (n - 1, as `relnav table` reports it; 0 for one curve) on each side.
    /// The paper's Fig. 7 shades "variance" without saying over what; read as the spread over
    /// random initialisations (seeds), as its text says.
    pub fn mean_over(label: &str, curves: &[Vec<(f64, f64)>]) -> Option<Series> {
        let first = curves.first()?;
        // Each curve's first y at each x, looked up by the x's bits (-0 read as 0; NaN never
        // matches, as with `==`): a search per point was quadratic in the curve's length, and
        // a 2e7-step nav.train run logs 41,667 points.
        let key = |x: f64| (x + 0.0).to_bits();
        let lookups: Vec<HashMap<u64, f64>> =
            curves.iter().map(|curve| curve.iter().rev().map(|&(x, y)| (key(x), y)).collect()).collect();
        let values_at = |x: f64| -> Option<Vec<f64>> {
            match x.is_nan() {
                true => None,
                false => lookups.iter().map(|lookup| lookup.get(&key(x)).copied()).collect(),
            }
        };
        let (mut points, mut band) = (Vec::new(), Vec::new());
        for values in first.iter().filter_map(|&(x, _)| Some((x, values_at(x)?))) {
            let (x, ys) = values;
            let mean = ys.iter().sum::<f64>() / ys.len() as f64;
            let dof = ys.len().saturating_sub(1).max(1) as f64;
            let std = (ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / dof).sqrt();
            points.push((x, mean));
            band.push((x, mean - std, mean + std));
        }
        let label = format!("{label} ({} seeds)", curves.len());
        (!points.is_empty()).then_some(Series { label, points, band })
    }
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
    // A tick at zero computed in floating point can come out as +-5.6e-17; nothing drawn
    // here is that small (the smallest learning rates are 1e-9), so it is labelled zero.
    let value = if value.abs() < 1e-12 { &0.0 } else { value };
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

/// The caption's font size, the margin around the chart and the x labels' height, in pixels.
const CAPTION_PX: u32 = 22;
const MARGIN_PX: u32 = 12;
const X_LABEL_AREA_PX: u32 = 40;
/// What of a chart's height is not its plot: the caption (font size and its gap), both
/// margins and the x labels.
const CHROME_HEIGHT_PX: u32 = CAPTION_PX + 10 + 2 * MARGIN_PX + X_LABEL_AREA_PX;
/// The legend box's height per line and its frame (14 px labels, plotters' spacing).
const LEGEND_LINE_PX: f64 = 20.0;
const LEGEND_FRAME_PX: f64 = 16.0;

/// `range` extended upwards so that the legend box of `lines` lines, drawn at the top of a
/// plot `plot_height` pixels high, covers none of it: a line near the top (entropy,
/// sigma, a rate near 100 %) stays visible. The room is capped at half the plot.
fn with_legend_room(range: std::ops::Range<f64>, lines: usize, plot_height: f64) -> std::ops::Range<f64> {
    let legend = lines as f64 * LEGEND_LINE_PX + LEGEND_FRAME_PX;
    let share = match plot_height > 0.0 {
        true => (legend / plot_height).min(0.5),
        false => 0.5,
    };
    let top = range.start + (range.end - range.start) / (1.0 - share);
    range.start..top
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
        let plot_height = f64::from(area.dim_in_pixel().1) - f64::from(CHROME_HEIGHT_PX);
        let y_range = with_legend_room(padded(y0.min(0.0), y1), self.series.len(), plot_height);
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, CAPTION_PX))
            .margin(MARGIN_PX)
            .x_label_area_size(X_LABEL_AREA_PX)
            .y_label_area_size(56)
            .build_cartesian_2d(padded(x0, x1), y_range)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_of_close_ticks_differ() {
        let ticks = [0.01, 0.0125, 0.015, 0.0175, 0.02];
        let labels: std::collections::BTreeSet<String> = ticks.iter().map(compact).collect();
        assert_eq!(labels.len(), ticks.len(), "{labels:?}");
        assert_eq!(
            (compact(&0.25), compact(&0.0), compact(&3.1e5), compact(&2e-4), compact(&-5.55e-17), compact(&1e-9)),
            ("0.25".into(), "0.00".into(), "3.1e5".into(), "2.0e-4".into(), "0.00".into(), "1.0e-9".into())
        );
    }

    #[test]
    fn the_legend_box_covers_no_data() {
        for (lines, plot_height) in [(1, 226.0), (3, 226.0), (1, 386.0), (12, 226.0), (1, -5.0)] {
            let (lo, hi) = (-2.0, 3.0);
            let range = with_legend_room(lo..hi, lines, plot_height);
            let legend_px = (lines as f64 * LEGEND_LINE_PX + LEGEND_FRAME_PX).min(0.5 * plot_height.max(0.0));
            // Pixels from the plot's top down to the highest data point.
            let above_data_px = (range.end - hi) / (range.end - range.start) * plot_height.max(0.0);
            assert!(
                above_data_px >= legend_px - 1e-9,
                "{lines} lines, {plot_height} px: {above_data_px} < {legend_px}"
            );
            assert_eq!(range.start, lo, "the bottom stays");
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
    fn a_seed_mean_reads_each_curves_first_point_at_an_x() {
        let curves =
            [vec![(1.0, 1.0), (1.0, 5.0), (2.0, 2.0)], vec![(2.0, 4.0), (1.0, 3.0)], vec![(1.0, 2.0), (2.0, 3.0)]];
        let line = Series::mean_over("g", &curves).expect("a line");
        assert_eq!(
            line.points,
            vec![(1.0, 2.0), (1.0, 2.0), (2.0, 3.0)],
            "x order of the first curve, first y of each"
        );
        assert!(Series::mean_over("g", &[vec![(f64::NAN, 1.0)], vec![(f64::NAN, 1.0)]]).is_none(), "NaN never matches");
        let zero = Series::mean_over("g", &[vec![(0.0, 1.0)], vec![(-0.0, 3.0)]]).expect("0 and -0 match");
        assert_eq!(zero.points, vec![(0.0, 2.0)]);
    }
}
