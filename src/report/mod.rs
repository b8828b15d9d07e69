//! Charts for `mazerl sweep summary` and `mazerl paper`, written as PNG and SVG: line charts (on
//! an optional log axis), grouped bar charts with error bars, heat maps with a colour bar.
//!
//! A thin layer on plotters, whose chart builder, mesh, log coordinates and series labels draw
//! them. Added: ticks that read well (1-2-5 steps, `10k`), legend names wrapped, and lines cut at
//! the plot's edge and broken where a value cannot be placed (plotters squeezes points outside a
//! plot onto its edge). Text is DejaVu Sans, embedded. Bad input (nothing finite to draw, lengths
//! that disagree, a nonsense size) is an [`Error::Invalid`](crate::Error::Invalid) naming the chart.

mod axis;
mod charts;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::chart::{ChartBuilder, ChartContext};
use plotters::coord::{cartesian::Cartesian2d, Shift};
use plotters::drawing::{DrawingArea, DrawingAreaErrorKind};
use plotters::element::PathElement;
use plotters::prelude::{BitMapBackend, DrawingBackend, IntoDrawingArea, SVGBackend};
use plotters::style::{register_font, Color, FontDesc, FontFamily, FontStyle, RGBColor, TextStyle};

pub use charts::{BarChart, BarGroup, Heatmap, Legend, LineChart, Series};

use crate::{Error, Result};
use axis::Axis;

/// Width and height of a chart in pixels, 200x150 up to 8192x8192; 800x500 by default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Size(pub u32, pub u32);

impl Default for Size {
    fn default() -> Self {
        Size(800, 500)
    }
}

/// Font sizes (ascent to descent) of labels and titles, outer padding and ticks, in pixels.
const TEXT: f64 = 15.0;
const TITLE: f64 = 18.0;
const PAD: f64 = 12.0;
const TICK: f64 = 5.0;
const INK: RGBColor = rgb(0x222222);
const AXIS: RGBColor = rgb(0x444444);
const WHITE: RGBColor = rgb(0xffffff);
/// Okabe-Ito, the most distinct on white first; series beyond eight reuse it, dashed.
const PALETTE: [u32; 8] = [0x0072B2, 0xD55E00, 0x009E73, 0xCC79A7, 0xE69F00, 0x56B4E9, 0x000000, 0xF0E442];

const fn rgb(c: u32) -> RGBColor {
    RGBColor((c >> 16) as u8, (c >> 8) as u8, c as u8)
}

/// The colour of series `i`, and whether it is dashed to tell it from an earlier one.
fn series_style(i: usize) -> (RGBColor, bool) {
    (rgb(PALETTE[i % 8]), i >= 8)
}

/// Every chart type here. Errors name the chart (by kind and title) and what is wrong with it.
pub trait Chart {
    /// The chart as an SVG document.
    fn to_svg(&self) -> Result<String>;

    /// The chart as PNG bytes (8-bit RGB).
    fn to_png(&self) -> Result<Vec<u8>>;

    /// Writes `<stem>.svg` and `<stem>.png` (the suffixes appended: `fig.v2` gives `fig.v2.svg`),
    /// creating the parent folder; both are drawn first, so bad data writes neither.
    fn save(&self, stem: &Path) -> Result<()> {
        let (svg, png) = (self.to_svg()?, self.to_png()?);
        if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        for (ext, bytes) in [(".svg", svg.as_bytes()), (".png", png.as_slice())] {
            let mut path = stem.as_os_str().to_owned();
            path.push(ext);
            crate::io::write_file(&PathBuf::from(path), bytes)?;
        }
        Ok(())
    }
}

type DrawResult<DB, T = ()> = std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A chart type: its frame, the checks of its data, and how plotters draws it into `root`,
/// whose pixels are `k` chart pixels each.
trait Plot {
    fn frame(&self) -> Frame<'_>;
    fn check(&self) -> Result<()>;
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> DrawResult<DB>;
}

impl<T: Plot> Chart for T {
    fn to_svg(&self) -> Result<String> {
        let (f, mut out) = (checked(self)?, String::new());
        let root = SVGBackend::with_string(&mut out, (f.size.0, f.size.1)).into_drawing_area();
        root.fill(&WHITE)
            .and_then(|_| self.draw(&root, 1.0))
            .and_then(|_| root.present())
            .map_err(|e| f.failed(e))?;
        drop(root);
        Ok(out)
    }

    /// Drawn at twice the size and averaged down: plotters fills wide lines with hard steps.
    fn to_png(&self) -> Result<Vec<u8>> {
        let (f, mut big, mut out) = (checked(self)?, Vec::new(), Vec::new());
        let Size(w, h) = f.size;
        big.resize((w * h * 12) as usize, 255u8);
        let root = BitMapBackend::with_buffer(&mut big, (w * 2, h * 2)).into_drawing_area();
        root.fill(&WHITE)
            .and_then(|_| self.draw(&root, 2.0))
            .and_then(|_| root.present())
            .map_err(|e| f.failed(e))?;
        drop(root);
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        let pixels = downsample(&big, w as usize, h as usize, 2);
        let written = encoder.write_header().and_then(|mut png| {
            png.write_image_data(&pixels)?;
            png.finish()
        });
        written.map_err(|e| f.failed(format!("PNG encoding: {e}")))?;
        Ok(out)
    }
}

fn checked(p: &impl Plot) -> Result<Frame<'_>> {
    let f = p.frame();
    f.check()?;
    p.check()?;
    Ok(f)
}

/// Averages each `k` x `k` block of the RGB image `src` (`w * k` by `h * k` pixels) into one pixel.
fn downsample(src: &[u8], w: usize, h: usize, k: usize) -> Vec<u8> {
    let at = |x: usize, y: usize, c: usize| src[((y * w * k) + x) * 3 + c] as usize;
    let block =
        |i: usize| (0..k * k).map(|d| at(i / 3 % w * k + d % k, i / 3 / w * k + d / k, i % 3)).sum::<usize>();
    (0..w * h * 3).map(|i| ((block(i) + k * k / 2) / (k * k)) as u8).collect()
}

/// What every chart has around its data.
#[derive(Debug, Clone, Copy)]
struct Frame<'a> {
    kind: &'static str,
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    size: Size,
}

impl Frame<'_> {
    /// How errors name this chart: by its title, or by its kind when it has none.
    fn name(&self) -> String {
        match self.title.trim() {
            "" => format!("untitled {}", self.kind),
            t => format!("{} \"{t}\"", self.kind),
        }
    }

    /// The font is there (layout measures text with it) and the size is one a chart can have.
    fn check(&self) -> Result<()> {
        register_font_once()?;
        match self.size {
            Size(200..=8192, 150..=8192) => Ok(()),
            Size(w, h) => Err(Error::invalid(
                format!("size of {}", self.name()),
                format!("{w}x{h} pixels; use 200x150 up to 8192x8192"),
            )),
        }
    }

    fn no_data(&self) -> Error {
        self.bad("has no data to plot (no series holds a finite value)")
    }

    fn bad(&self, message: impl Into<String>) -> Error {
        Error::invalid(self.name(), message)
    }

    fn failed(&self, what: impl std::fmt::Display) -> Error {
        Error::Chart { chart: self.name(), message: what.to_string() }
    }

    /// The canvas inside the padding, below the title, and its size in chart pixels.
    fn area<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        k: f64,
    ) -> DrawResult<DB, (DrawingArea<DB, Shift>, f64, f64)> {
        let mut area = root.margin((PAD * k) as i32, (PAD * k) as i32, (PAD * k) as i32, (PAD * k) as i32);
        if !self.title.is_empty() {
            let title = fit(self.title, TITLE, self.size.0 as f64 - 2.0 * PAD);
            area = area.titled(&title, style(TITLE * k, INK))?.margin((6.0 * k) as i32, 0, 0, 0);
        }
        let (w, h) = area.dim_in_pixel();
        Ok((area, w as f64 / k, h as f64 / k))
    }

    /// Room left of the plot for the y axis: its title, tick labels `labels_w` wide, the ticks.
    fn left(&self, labels_w: f64) -> f64 {
        labels_w + 2.0 * TICK + 6.0 + if self.y_label.is_empty() { 0.0 } else { TEXT + 8.0 }
    }

    /// Room below the plot for the x axis: the ticks, a row of labels, the axis title.
    fn below(&self) -> f64 {
        2.0 * TICK + TEXT + 4.0 + if self.x_label.is_empty() { 0.0 } else { TEXT + 6.0 }
    }
}

/// Registers DejaVu Sans 2.37 (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`) as
/// plotters' `sans-serif`, once; SVG viewers without it use a sans-serif of their own.
fn register_font_once() -> Result<()> {
    static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    if *REGISTERED.get_or_init(|| register_font("sans-serif", FontStyle::Normal, FONT).is_ok()) {
        return Ok(());
    }
    let message = "the embedded font does not parse; restore assets/fonts/DejaVuSans.ttf and rebuild";
    Err(Error::Chart { chart: "every chart".into(), message: message.into() })
}

fn font(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, size, FontStyle::Normal)
}

/// Text of `size` backend pixels in `color`.
fn style(size: f64, color: RGBColor) -> TextStyle<'static> {
    font(size).color(&color)
}

/// The width of `text` at font `size`, in pixels (measured 16 times larger: plotters rounds).
fn width(text: &str, size: f64) -> f64 {
    font(size * 16.0)
        .box_size(text)
        .map_or(text.chars().count() as f64 * size * 0.6, |(w, _)| w as f64 / 16.0)
}

fn widest<S: AsRef<str>>(labels: &[S], size: f64) -> f64 {
    labels.iter().map(|l| width(l.as_ref(), size)).fold(0.0, f64::max)
}

/// `text` cut with a trailing `…` to at most `max_w` pixels at `size` (empty if nothing fits).
fn fit(text: &str, size: f64, max_w: f64) -> String {
    let chars: Vec<char> = text.chars().collect();
    let cut = |n: usize| format!("{}…", chars[..n].iter().collect::<String>().trim_end());
    let shorter = (1..chars.len()).rev().map(cut);
    std::iter::once(text.to_string()).chain(shorter).find(|c| width(c, size) <= max_w).unwrap_or_default()
}

/// Labels under slots `slot` pixels wide, each cut to fit.
fn slot_labels(names: impl Iterator<Item = String>, slot: f64) -> Vec<String> {
    names.map(|n| fit(&n, TEXT, slot - 8.0)).collect()
}

/// `Plot::frame` of a chart type with `title`, `x_label`, `y_label` and `size` fields.
macro_rules! frame {
    ($kind:literal) => {
        fn frame(&self) -> Frame<'_> {
            Frame {
                kind: $kind,
                title: &self.title,
                x_label: &self.x_label,
                y_label: &self.y_label,
                size: self.size,
            }
        }
    };
}
pub(crate) use frame;

type XyChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;

/// A plotters chart on `area` over `x` and `y`, `left` pixels for the y axis, the frame's room
/// below for the x axis, and `right` to spare at the right.
fn chart_on<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    (f, k): (&Frame, f64),
    (left, right): (f64, f64),
    (x, y): (Axis, Axis),
) -> DrawResult<DB, XyChart<'a, DB>> {
    let mut builder = ChartBuilder::on(area);
    builder.margin_right(right * k).x_label_area_size(f.below() * k).y_label_area_size(left * k);
    builder.build_cartesian_2d(x, y)
}

/// plotters' mesh on `chart` (grid lines at the ticks along x and y as `grid` says, faint ones
/// between decades, tick marks and labels, axis titles), then the frame's top and right sides.
fn mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut XyChart<'a, DB>,
    f: &Frame,
    k: f64,
    grid: [bool; 2],
) -> DrawResult<DB> {
    let one = k.round() as u32;
    let mut mesh = chart.configure_mesh();
    mesh.label_style(style(TEXT * k, INK))
        .axis_desc_style(style(TEXT * k, INK))
        .bold_line_style(rgb(0xe4e4e4).stroke_width(one))
        .light_line_style(rgb(0xf2f2f2).stroke_width(one))
        .axis_style(AXIS.stroke_width(one))
        .set_all_tick_mark_size((TICK * k) as i32)
        .x_desc(f.x_label)
        .y_desc(f.y_label);
    if !grid[0] {
        mesh.disable_x_mesh();
    }
    if !grid[1] {
        mesh.disable_y_mesh();
    }
    mesh.draw()?;
    let area = chart.plotting_area().strip_coord_spec();
    let (w, h) = (area.dim_in_pixel().0 as i32 - 1, area.dim_in_pixel().1 as i32 - 1);
    area.draw(&PathElement::new(vec![(0, 0), (w, 0), (w, h)], AXIS.stroke_width(one)))
}
