//! Charts for `mazerl sweep summary` and `mazerl paper`: line charts (learning curves, with an
//! optional log axis and confidence bands), scatter charts, grouped bar charts with error bars,
//! and heat maps with a colour bar, each written as PNG and SVG, drawn with plotters.
//!
//! Each chart is first checked and laid out, in chart pixels, by this module: ticks on 1-2-5
//! steps (whole decades on a log axis) written compactly (`0.25`, `10k`, `1e-4`), margins
//! measured with the embedded font, legends placed (for [`Legend::Auto`] in the corner that hides
//! the least data), lines cut at the plot's edge. plotters then draws that layout (its mesh
//! draws the grid and tick labels) into an SVG string and into an RGB buffer for the PNG.
//! Non-finite values (and, on a log axis, values that are not positive) are skipped, breaking
//! the line where they sit; a chart with nothing left to draw is an [`Error::Invalid`]
//! naming it, never a panic.
//!
//! [`Error::Invalid`]: crate::Error::Invalid

mod axis;
mod bar;
mod frame;
mod heatmap;
mod legend;
mod render;
mod style;
mod text;
mod xy;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

pub use bar::{BarChart, BarGroup};
pub use heatmap::Heatmap;
pub use legend::Legend;
pub use xy::{LineChart, Series};
#[cfg_attr(
    not(test),
    allow(unused_imports, reason = "no report draws a scatter chart yet; the unit tests do")
)]
pub use xy::{ScatterChart, ScatterSeries};

use crate::{Error, Result};

/// Default chart width, in pixels.
pub const DEFAULT_WIDTH: u32 = 800;
/// Default chart height, in pixels.
pub const DEFAULT_HEIGHT: u32 = 500;

/// Something that can be drawn: every chart type here. Errors name the chart (by kind and
/// title) and what is wrong with it.
pub trait Chart {
    /// The chart as an SVG document.
    fn to_svg(&self) -> Result<String>;

    /// The chart as PNG bytes (8-bit RGB).
    fn to_png(&self) -> Result<Vec<u8>>;

    /// Writes `<stem>.svg` and `<stem>.png` (the suffixes are appended, so `fig.v2` gives
    /// `fig.v2.svg`), creating the parent folder when it is missing.
    fn save(&self, stem: &Path) -> Result<()> {
        // Both are drawn before either is written, so bad data leaves no half-written pair.
        let (svg, png) = (self.to_svg()?, self.to_png()?);
        let with = |ext: &str| {
            let mut s = stem.as_os_str().to_owned();
            s.push(ext);
            PathBuf::from(s)
        };
        if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        for (path, bytes) in [(with(".svg"), svg.as_bytes()), (with(".png"), png.as_slice())] {
            crate::io::write_file(&path, bytes)?;
        }
        Ok(())
    }
}
