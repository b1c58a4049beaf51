//! Heat maps of values in [0, 1] with each cell's value written in it: the incidence
//! matrix of Fig. 7 (c), rows hyperedges and columns agents.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Figure;
use super::fonts::FONT;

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
