//! From a laid-out chart to files: the SVG through plotters' `SVGBackend`, the PNG through its
//! `BitMapBackend` into an RGB buffer encoded with the `png` crate.
//!
//! The PNG is drawn at twice its size and averaged down 2x2. plotters smooths text, 1-pixel lines
//! and circles, but fills wide lines and polygons with hard steps; drawing at double resolution
//! and averaging gives every edge (and the text) four samples per pixel.

use plotters::coord::Shift;
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind};
use plotters::prelude::{BitMapBackend, DrawingBackend, IntoDrawingArea, SVGBackend};

use crate::{Error, Result};

/// Linear supersampling factor of the PNG.
const PNG_SCALE: u32 = 2;

/// What drawing into a plotters area gives back.
pub(crate) type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// How one output is drawn: layouts are in chart pixels, `k` backend pixels each.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Target {
    pub k: f64,
    /// The SVG backend (whose text sits at another height than the bitmap's, see `text::Label`).
    pub svg: bool,
}

impl Target {
    /// A length in chart pixels as backend pixels.
    pub fn px(self, v: f64) -> i32 {
        (v * self.k).round() as i32
    }

    /// A point in chart pixels as backend pixels.
    pub fn at(self, (x, y): (f64, f64)) -> (i32, i32) {
        (self.px(x), self.px(y))
    }

    /// A line width in chart pixels as the stroke width to ask plotters for. The bitmap
    /// rasteriser fills a wide line's outline including both edges, one pixel wider than asked.
    pub fn stroke(self, w: f64) -> u32 {
        let px = self.px(w).max(1);
        (if self.svg || px == 1 { px } else { px - 1 }) as u32
    }
}

/// A chart laid out and checked, ready to draw into any plotters backend.
pub(crate) trait Plan {
    /// How errors name the chart.
    fn name(&self) -> String;
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws everything, background included, into `root` (`size` times `t.k` pixels).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, t: Target) -> DrawResult<DB>;
}

fn failed(plan: &impl Plan, what: impl std::fmt::Display) -> Error {
    Error::Chart { chart: plan.name(), message: what.to_string() }
}

/// The chart as an SVG document.
pub(crate) fn svg(plan: &impl Plan) -> Result<String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, plan.size()).into_drawing_area();
        let t = Target { k: 1.0, svg: true };
        plan.draw(&root, t).and_then(|()| root.present()).map_err(|e| failed(plan, e))?;
    }
    Ok(out)
}

/// The chart as PNG bytes (8-bit RGB).
pub(crate) fn png(plan: &impl Plan) -> Result<Vec<u8>> {
    let (w, h) = plan.size();
    let (bw, bh) = (w * PNG_SCALE, h * PNG_SCALE);
    let mut big = vec![255u8; bw as usize * bh as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut big, (bw, bh)).into_drawing_area();
        let t = Target { k: PNG_SCALE as f64, svg: false };
        plan.draw(&root, t).and_then(|()| root.present()).map_err(|e| failed(plan, e))?;
    }
    let pixels = downsample(&big, w as usize, h as usize, PNG_SCALE as usize);
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let encoded = encoder.write_header().and_then(|mut wr| {
        wr.write_image_data(&pixels)?;
        wr.finish()
    });
    encoded.map_err(|e| failed(plan, format!("PNG encoding: {e}")))?;
    Ok(out)
}

/// Averages each `k` x `k` block of the RGB image `src` (`w * k` by `h * k` pixels) into one pixel.
fn downsample(src: &[u8], w: usize, h: usize, k: usize) -> Vec<u8> {
    let mut out = vec![0u8; w * h * 3];
    let n = (k * k) as u32;
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut sum = 0u32;
                for dy in 0..k {
                    let row = (y * k + dy) * w * k;
                    for dx in 0..k {
                        sum += src[(row + x * k + dx) * 3 + c] as u32;
                    }
                }
                out[(y * w + x) * 3 + c] = ((sum + n / 2) / n) as u8;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plan whose drawing fails inside plotters, as a font or backend failure would.
    struct Broken;

    impl Plan for Broken {
        fn name(&self) -> String {
            "line chart \"broken\"".into()
        }

        fn size(&self) -> (u32, u32) {
            (200, 150)
        }

        fn draw<DB: DrawingBackend>(&self, _: &DrawingArea<DB, Shift>, _: Target) -> DrawResult<DB> {
            Err(DrawingAreaErrorKind::LayoutError)
        }
    }

    #[test]
    fn report_plotters_failures_name_the_chart() {
        for err in [svg(&Broken).unwrap_err(), png(&Broken).unwrap_err()] {
            match &err {
                Error::Chart { chart, .. } => assert_eq!(chart, "line chart \"broken\""),
                other => panic!("expected Error::Chart, got {other}"),
            }
            assert!(err.to_string().starts_with("cannot draw line chart \"broken\": "), "{err}");
        }
    }

    #[test]
    fn report_downsample_averages_blocks() {
        // A 4x2 image of two 2x2 blocks: one black and white half and half, one all red.
        let px = |v: [u8; 3]| v.to_vec();
        let rows = [
            [px([0, 0, 0]), px([255, 255, 255]), px([255, 0, 0]), px([255, 0, 0])].concat(),
            [px([0, 0, 0]), px([255, 255, 255]), px([255, 0, 0]), px([255, 0, 0])].concat(),
        ]
        .concat();
        assert_eq!(downsample(&rows, 2, 1, 2), vec![128, 128, 128, 255, 0, 0]);
    }
}
