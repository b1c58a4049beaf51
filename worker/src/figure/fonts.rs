//! The one font every figure writes with: DejaVu Sans, compiled into the binary (the
//! `dejavu` crate) and registered with plotters once per process, so no system fonts are needed.

use std::sync::OnceLock;

use plotters::style::FontStyle;

/// The font family registered for every figure.
pub const FONT: &str = "sans-serif";

/// Registers DejaVu Sans as [`FONT`] once per process; later calls return the first result.
pub fn register_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "DejaVu Sans could not be loaded".to_owned())
        })
        .clone()
}
