//! Layout pieces the charts share: the checks and error messages every chart makes, the margins
//! around the plot area, the titles, the axes (plotters' mesh on an [`Axis`] pair), labels under
//! evenly spaced slots (bar categories, heat-map columns), and crisp axis-aligned lines.

use plotters::chart::ChartBuilder;
use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::Rectangle;
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::HPos;
use plotters::style::{Color, RGBColor, TRANSPARENT};

use super::axis::{Axis, Rect};
use super::render::{DrawResult, Target};
use super::style::{AXIS, GRID, GRID_MINOR, INK};
use super::text::{self, fit, widest, width, Label, CAP, DESCENT, TEXT, TITLE};
use crate::{Error, Result};

/// Outer padding, in pixels.
pub(crate) const PAD: f64 = 12.0;
/// Length of a tick mark; tick labels sit twice that from the axis (plotters' mesh rule).
pub(crate) const TICK: f64 = 5.0;
/// Largest share of the width the right margin (outside legend, colour bar) may take.
pub(crate) const RIGHT_MAX: f64 = 0.35;
/// Height a row of tick labels takes below the axis: the gap, then capitals and descenders.
pub(crate) const TICK_ROW: f64 = 2.0 * TICK + (CAP + DESCENT + 0.15) * TEXT;
/// Most ticks an axis gets (the mesh is asked for up to this many).
const MAX_TICKS: usize = 64;

/// Smallest and largest chart sizes accepted, in pixels.
pub(crate) const MIN_SIZE: (u32, u32) = (200, 150);
pub(crate) const MAX_SIZE: u32 = 8192;

/// What every chart has around its data.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame<'a> {
    pub kind: &'static str,
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub width: u32,
    pub height: u32,
}

impl Frame<'_> {
    /// How errors name this chart: by its title, or by its kind when it has none.
    pub fn name(&self) -> String {
        if self.title.trim().is_empty() {
            format!("untitled {}", self.kind)
        } else {
            format!("{} \"{}\"", self.kind, self.title)
        }
    }

    /// The checks before any layout: the font is there (layout measures text with it) and the
    /// size is one a chart can be drawn at.
    pub fn check(&self) -> Result<()> {
        text::register()?;
        let (w, h) = (self.width, self.height);
        if w < MIN_SIZE.0 || h < MIN_SIZE.1 || w > MAX_SIZE || h > MAX_SIZE {
            return Err(Error::invalid(
                format!("size of {}", self.name()),
                format!("{w}x{h} pixels; use {}x{} up to {MAX_SIZE}x{MAX_SIZE}", MIN_SIZE.0, MIN_SIZE.1),
            ));
        }
        Ok(())
    }

    /// The error for a chart with nothing to draw.
    pub fn no_data(&self) -> Error {
        Error::invalid(self.name(), "has no data to plot (no series holds a finite value)")
    }

    /// The error for data that does not fit the chart, `message` saying how.
    pub fn bad(&self, message: impl Into<String>) -> Error {
        Error::invalid(self.name(), message)
    }

    /// The plot area left once the title, the axis titles, `left` (tick labels), `right` (an
    /// outside legend, a colour bar) and `below` (what sits under the x axis) have their room.
    /// Whole pixels, so that cells and bars can be laid on whole pixels too.
    pub fn plot_area(&self, left: f64, right: f64, below: f64) -> Rect {
        let top = if self.title.is_empty() { PAD + 8.0 } else { PAD + (CAP + DESCENT) * TITLE + 14.0 };
        let mut left = PAD + left + 2.0 * TICK + 2.0;
        if !self.y_label.is_empty() {
            left += (CAP + DESCENT) * TEXT + 10.0;
        }
        let mut bottom = PAD + below;
        if !self.x_label.is_empty() {
            bottom += (CAP + DESCENT) * TEXT + 8.0;
        }
        let right = (PAD * 2.0).max(right + PAD);
        let (w, h) = (self.width as f64, self.height as f64);
        // Keep at least a quarter of the canvas for the data, whatever the labels claim.
        let left = left.min(w * 0.4).round();
        let right = right.min(w * RIGHT_MAX).round();
        let y1 = (h - bottom).max(top + h * 0.25).round();
        Rect { x0: left, y0: top.round(), x1: (w - right).max(left + w * 0.25).round(), y1 }
    }

    /// The title over the plot and the two axis titles, cut to fit the canvas.
    pub fn titles(&self, plot: &Rect) -> Vec<Label> {
        let (w, h) = (self.width as f64, self.height as f64);
        let cx = (plot.x0 + plot.x1) / 2.0;
        // Centred on the plot, but slid back inside the canvas where that would cut it.
        let centred = |text: &str, size: f64| {
            let text = fit(text, size, w - 2.0 * PAD);
            let half = width(&text, size) / 2.0;
            (cx.clamp(PAD + half, (w - PAD - half).max(PAD + half)), text)
        };
        let mut out = Vec::new();
        if !self.title.is_empty() {
            let (x, text) = centred(self.title, TITLE);
            out.push(Label::new(text, (x, PAD + CAP * TITLE), HPos::Center, INK).size(TITLE));
        }
        if !self.x_label.is_empty() {
            let (x, text) = centred(self.x_label, TEXT);
            out.push(Label::new(text, (x, h - PAD - DESCENT * TEXT), HPos::Center, INK));
        }
        if !self.y_label.is_empty() {
            let text = fit(self.y_label, TEXT, plot.y1 - plot.y0 + 2.0 * PAD);
            let half = width(&text, TEXT) / 2.0;
            let cy = ((plot.y0 + plot.y1) / 2.0).clamp(PAD + half, (h - PAD - half).max(PAD + half));
            out.push(Label::new(text, (PAD + CAP * TEXT, cy), HPos::Center, INK).up());
        }
        out
    }
}

/// Fills `r` (edges rounded to backend pixels) with `color`.
pub(crate) fn fill<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    t: Target,
    r: &Rect,
    color: impl Color,
) -> DrawResult<DB> {
    root.draw(&Rectangle::new([t.at((r.x0, r.y0)), t.at((r.x1, r.y1))], color.filled()))
}

/// A one-pixel line along the pixel row or column that holds `(x, y)`, `len` pixels right
/// (`horizontal`) or down: axis-aligned lines drawn as rectangles stay crisp.
pub(crate) fn rule<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    t: Target,
    (x, y): (f64, f64),
    len: f64,
    horizontal: bool,
    color: RGBColor,
) -> DrawResult<DB> {
    let (x, y) = (x.floor(), y.floor());
    let r = if horizontal {
        Rect { x0: x, y0: y, x1: x + len, y1: y + 1.0 }
    } else {
        Rect { x0: x, y0: y, x1: x + 1.0, y1: y + len }
    };
    fill(root, t, &r, color)
}

/// The frame around the plot area, just outside it.
pub(crate) fn draw_box<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    t: Target,
    p: &Rect,
) -> DrawResult<DB> {
    let (w, h) = (p.x1 - p.x0 + 2.0, p.y1 - p.y0 + 2.0);
    rule(root, t, (p.x0 - 1.0, p.y0 - 1.0), w, true, AXIS)?;
    rule(root, t, (p.x0 - 1.0, p.y1), w, true, AXIS)?;
    rule(root, t, (p.x0 - 1.0, p.y0 - 1.0), h, false, AXIS)?;
    rule(root, t, (p.x1, p.y0 - 1.0), h, false, AXIS)
}

/// Grid lines, tick marks and tick labels of `x` and `y` around `plot` on a canvas of `size`.
/// plotters' mesh writes the labels; the lines are drawn here as one-pixel rules, because the
/// mesh strokes them as polygons a pixel wider than asked, which blurs a one-pixel line.
pub(crate) fn mesh<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    t: Target,
    plot: &Rect,
    size: (u32, u32),
    x: &Axis,
    y: &Axis,
) -> DrawResult<DB> {
    let (pw, ph) = (plot.x1 - plot.x0, plot.y1 - plot.y0);
    let ((xa, xb), (ya, yb)) = (plot.x_span(), plot.y_span());
    let xs = |vs: &[f64]| vs.iter().map(|&v| place(x, v, xa, xb).floor()).collect::<Vec<_>>();
    let ys = |vs: &[f64]| vs.iter().map(|&v| place(y, v, ya, yb).floor()).collect::<Vec<_>>();
    // Faint lines only where they are far enough apart to help, and never on the frame.
    let dense = |a: &Axis, len: f64| a.ticks.len() > 1 && len / (a.ticks.len() - 1) as f64 <= 40.0;
    let inside = |v: f64, lo: f64, hi: f64| v > lo && v < hi - 1.0;
    let minor_x = if dense(x, pw) { Vec::new() } else { xs(&x.minor) };
    let minor_y = if dense(y, ph) { Vec::new() } else { ys(&y.minor) };
    for (lines, color) in [((minor_x, minor_y), GRID_MINOR), ((xs(&x.ticks), ys(&y.ticks)), GRID)] {
        for &px in lines.0.iter().filter(|&&v| inside(v, plot.x0, plot.x1)) {
            rule(root, t, (px, plot.y0), ph, false, color)?;
        }
        for &py in lines.1.iter().filter(|&&v| inside(v, plot.y0, plot.y1)) {
            rule(root, t, (plot.x0, py), pw, true, color)?;
        }
    }
    for px in xs(&x.ticks) {
        rule(root, t, (px, plot.y1 + 1.0), TICK, false, AXIS)?;
    }
    // (Ticks at the ends of the range fall on the frame's lines, which they extend.)
    for py in ys(&y.ticks) {
        rule(root, t, (plot.x0 - 1.0 - TICK, py), TICK, true, AXIS)?;
    }
    // The mesh maps the axis onto its plotting area less one backend pixel: make that area one
    // pixel larger than `plot` at the right and bottom, so its labels sit on our ticks (to
    // within half a pixel).
    let mut chart = ChartBuilder::on(root)
        .margin_top(t.px(plot.y0))
        .margin_right(t.px(size.0 as f64 - plot.x1 - 1.0))
        .y_label_area_size(t.px(plot.x0))
        .x_label_area_size(t.px(size.1 as f64 - plot.y1 - 1.0))
        .build_cartesian_2d(x.clone(), y.clone())?;
    // The mesh centres y labels on their tick by a text box that sits higher than the digits;
    // this moves them down to the tick (by the share of the size each backend is off).
    let y_offset = TEXT * if t.svg { 0.07 } else { 0.22 };
    chart
        .configure_mesh()
        .disable_mesh()
        .axis_style(TRANSPARENT)
        .set_all_tick_mark_size(t.px(TICK))
        .label_style(text::style(TEXT * t.k, INK))
        .x_labels(MAX_TICKS)
        .y_labels(MAX_TICKS)
        .y_label_offset(t.px(y_offset))
        .draw()
}

/// Pixel position of data value `v` along an axis spanning `[a, b]` pixels.
pub(crate) fn place(axis: &Axis, v: f64, a: f64, b: f64) -> f64 {
    a + axis.frac(v) * (b - a)
}

/// Labels centred under evenly spaced slots (bar categories, heat-map columns): one row when they
/// fit; otherwise staggered over two rows with twice the room (cut with `…` if still too long);
/// and when slots are too narrow even for that, only every k-th slot is labelled.
#[derive(Debug, Clone)]
pub(crate) struct SlotLabels {
    labels: Vec<String>,
    rows: usize,
    every: usize,
}

/// Height of one row of slot labels.
const SLOT_ROW: f64 = TEXT + 6.0;

impl SlotLabels {
    /// Fits `labels` under slots centred at `centers` (evenly spaced) on a canvas `width` wide.
    pub fn new(labels: &[String], centers: &[f64], width: f64) -> SlotLabels {
        let gap = 10.0;
        let slot = match centers {
            [a, b, ..] => b - a,
            _ => width - 2.0 * PAD,
        };
        let need = widest(labels, TEXT) + gap;
        let (rows, every, room) = if need <= slot || labels.len() < 2 {
            (1, 1, slot - 4.0)
        } else if 2.0 * slot - gap >= text::width("abcd", TEXT) {
            (2, 1, 2.0 * slot - gap)
        } else {
            let every = (need / slot.max(1.0)).ceil().max(1.0) as usize;
            (1, every, every as f64 * slot - gap)
        };
        // No label may reach past the canvas, whatever room the slots give it.
        let edge = |i: usize| centers.get(i).map_or(0.0, |&c| 2.0 * (c - PAD).min(width - PAD - c)).max(0.0);
        let labels = labels.iter().enumerate().map(|(i, l)| fit(l, TEXT, room.min(edge(i)))).collect();
        SlotLabels { labels, rows, every }
    }

    /// Height the labels take below the axis.
    pub fn height(&self) -> f64 {
        TICK_ROW + (self.rows - 1) as f64 * SLOT_ROW
    }

    /// Draws tick marks at `centers` and the labels under them, below the plot's bottom edge `y1`.
    pub fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        t: Target,
        centers: &[f64],
        y1: f64,
    ) -> DrawResult<DB> {
        for (i, (&cx, label)) in centers.iter().zip(&self.labels).enumerate().step_by(self.every) {
            let drop = (i % self.rows) as f64 * SLOT_ROW;
            rule(root, t, (cx, y1), TICK + drop, false, AXIS)?;
            let baseline = y1 + 2.0 * TICK + CAP * TEXT + drop;
            Label::new(label.clone(), (cx, baseline), HPos::Center, INK).draw(root, t)?;
        }
        Ok(())
    }
}
