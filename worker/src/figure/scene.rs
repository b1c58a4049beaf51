//! Scenes of one window: observed, true and sampled trajectories with the inferred groups
//! drawn as ellipses (Fig. 8 / 9).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Figure;
use super::fonts::FONT;
use super::palette::colour;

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
}
