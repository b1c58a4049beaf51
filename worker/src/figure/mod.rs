//! Figures drawn with plotters as PNG and SVG, shared by the simulator, the navigator, the
//! predictor and the CLI: line charts (Fig. 7 a, b), heat maps (Fig. 7 c), scenes (Fig. 8 / 9).
//!
//! Each figure is a value ([`LineChart`], [`Heatmap`], [`SceneFigure`]) drawn by
//! [`save`] twice, once on the bitmap backend and once on the SVG one, from one
//! drawing function generic over plotters' `DrawingBackend`. Text uses DejaVu Sans
//! compiled into the binary ([`fonts`]), so no system fonts are needed; colours come
//! from [`palette`].

/// Line charts and grids of them, and the mean of curves over seeds.
pub mod chart;
/// The font of every figure.
pub mod fonts;
/// Heat maps of values in [0, 1].
pub mod heatmap;
/// The colours of every figure.
pub mod palette;
/// Scenes of observed, true and sampled trajectories with their groups.
pub mod scene;

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

pub use chart::{ChartGrid, Corner, LineChart, Series};
use fonts::register_font;
pub use heatmap::Heatmap;
pub use scene::{SceneFigure, enclosing_ellipse};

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

#[cfg(test)]
mod tests {
    use super::*;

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
        let ragged = Heatmap { values: vec![0.5; 5], ..heatmap };
        assert!(save(&ragged, &dir.path().join("ragged")).is_err(), "values must fill the matrix");
    }
}
