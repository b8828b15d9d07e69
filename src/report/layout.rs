//! Layout pieces the charts share: margins around the plot area, titles, axes with grid and tick
//! labels, the legend box, and the colour map.

use super::axis::{Axis, Rect};
use super::plot::Legend;
use super::scene::{cap_height, fit_text, text_width, Anchor, Prim, Rgb, Scene};
use crate::{Error, Result};

pub const INK: Rgb = Rgb::hex(0x222222);
pub const AXIS: Rgb = Rgb::hex(0x444444);
pub const GRID: Rgb = Rgb::hex(0xe4e4e4);
pub const WHITE: Rgb = Rgb::hex(0xffffff);
pub const MISSING: Rgb = Rgb::hex(0xd4d4d4);
const LEGEND_BORDER: Rgb = Rgb::hex(0xb0b0b0);

/// Outer padding, in pixels.
pub const PAD: f64 = 12.0;
/// Height of capitals at the text scale every label uses.
pub const TEXT: f64 = 14.0;
/// Largest share of the width the right margin (outside legend, colour bar) may take.
const RIGHT_MAX: f64 = 0.35;
/// Length of a tick mark.
const TICK: f64 = 5.0;

/// Smallest and largest chart sizes accepted, in pixels.
pub const MIN_SIZE: (u32, u32) = (200, 150);
pub const MAX_SIZE: u32 = 8192;

/// What every chart has around its data.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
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

    pub fn check_size(&self) -> Result<()> {
        let (w, h) = (self.width, self.height);
        if w < MIN_SIZE.0 || h < MIN_SIZE.1 || w > MAX_SIZE || h > MAX_SIZE {
            return Err(Error::setting(
                format!("size of {}", self.name()),
                format!("{w}x{h} pixels; use {}x{} up to {MAX_SIZE}x{MAX_SIZE}", MIN_SIZE.0, MIN_SIZE.1),
            ));
        }
        Ok(())
    }

    pub fn no_data(&self) -> Error {
        Error::setting(self.name(), "has no data to plot (no series holds a finite value)")
    }

    pub fn bad(&self, message: impl Into<String>) -> Error {
        Error::setting(self.name(), message)
    }

    /// The plot area left once the titles, the axis labels, `left_extra` (tick labels) and
    /// `right_extra` (an outside legend, a colour bar) have their room.
    pub fn plot_area(&self, left_extra: f64, right_extra: f64) -> Rect {
        let top = if self.title.is_empty() { PAD + 8.0 } else { PAD + TEXT + 18.0 };
        let mut left = PAD + left_extra + TICK + 6.0;
        if !self.y_label.is_empty() {
            left += TEXT + 14.0;
        }
        let mut bottom = TICK + 6.0 + TEXT + 4.0 + PAD;
        if !self.x_label.is_empty() {
            bottom += TEXT + 12.0;
        }
        let right = (PAD * 2.0).max(right_extra + PAD);
        let (w, h) = (self.width as f64, self.height as f64);
        // Keep at least a quarter of the canvas for the data, whatever the labels claim.
        let left = left.min(w * 0.4).round();
        let right = right.min(w * RIGHT_MAX).round();
        Rect { x0: left, y0: top, x1: (w - right).max(left + w * 0.25).round(), y1: (h - bottom).round() }
    }

    /// The background, the title over the plot and the two axis labels.
    pub fn draw_titles(&self, s: &mut Scene, plot: &Rect) {
        let w = self.width as f64;
        let cx = (plot.x0 + plot.x1) / 2.0;
        if !self.title.is_empty() {
            let avail = w - 2.0 * PAD;
            let text = fit_text(self.title, 2, avail);
            // Centred over the plot, but slid back inside the canvas when that would cut it.
            let half = text_width(&text, 2) / 2.0;
            let x = cx.clamp(PAD + half, w - PAD - half);
            s.push(Prim::Text {
                x,
                y: PAD + TEXT,
                text,
                scale: 2,
                color: INK,
                anchor: Anchor::Middle,
                rotated: false,
                bold: true,
            });
        }
        if !self.x_label.is_empty() {
            let text = fit_text(self.x_label, 2, w - 2.0 * PAD);
            let half = text_width(&text, 2) / 2.0;
            let x = cx.clamp(PAD + half, w - PAD - half);
            s.text(x, self.height as f64 - PAD - 2.0, text, Anchor::Middle, INK);
        }
        if !self.y_label.is_empty() {
            let text = fit_text(self.y_label, 2, plot.y1 - plot.y0 + 2.0 * PAD);
            let half = text_width(&text, 2) / 2.0;
            let cy = ((plot.y0 + plot.y1) / 2.0).clamp(PAD + half, self.height as f64 - PAD - half);
            s.push(Prim::Text {
                x: PAD + TEXT,
                y: cy,
                text,
                scale: 2,
                color: INK,
                anchor: Anchor::Middle,
                rotated: true,
                bold: false,
            });
        }
    }
}

/// Centre of the pixel row or column that holds `v`, so one-pixel lines are crisp.
pub fn crisp(v: f64) -> f64 {
    v.floor() + 0.5
}

/// The widest of `labels`, in pixels.
pub fn widest(labels: &[String]) -> f64 {
    labels.iter().map(|l| text_width(l, 2)).fold(0.0, f64::max)
}

/// Pixel position of data value `v` along an axis spanning `[a, b]` pixels.
pub fn place(axis: &Axis, v: f64, a: f64, b: f64) -> f64 {
    a + axis.frac(v) * (b - a)
}

/// Horizontal grid lines, tick marks and labels of a y axis.
pub fn draw_y_axis(s: &mut Scene, plot: &Rect, axis: &Axis, labels: &[String]) {
    for (&v, label) in axis.ticks.iter().zip(labels) {
        let y = crisp(place(axis, v, plot.y1, plot.y0));
        if y < plot.y0 - 1.0 || y > plot.y1 + 1.0 {
            continue;
        }
        s.line(vec![(plot.x0, y), (plot.x1, y)], GRID, 1.0);
        s.line(vec![(plot.x0 - TICK, y), (plot.x0, y)], AXIS, 1.0);
        s.text(plot.x0 - TICK - 4.0, (y + TEXT / 2.0).round(), label.clone(), Anchor::End, INK);
    }
}

/// Vertical grid lines, tick marks and labels of an x axis. Labels too crowded to read are
/// thinned to every second (third, ...) tick.
pub fn draw_x_axis(s: &mut Scene, plot: &Rect, axis: &Axis, labels: &[String]) {
    let n = axis.ticks.len().max(1);
    let spacing = (plot.x1 - plot.x0) / n as f64;
    let every = ((widest(labels) + 10.0) / spacing.max(1.0)).ceil().max(1.0) as usize;
    for (i, (&v, label)) in axis.ticks.iter().zip(labels).enumerate() {
        let x = crisp(place(axis, v, plot.x0, plot.x1));
        if x < plot.x0 - 1.0 || x > plot.x1 + 1.0 {
            continue;
        }
        s.line(vec![(x, plot.y0), (x, plot.y1)], GRID, 1.0);
        s.line(vec![(x, plot.y1), (x, plot.y1 + TICK)], AXIS, 1.0);
        if i % every == 0 {
            s.text(x, plot.y1 + TICK + 4.0 + TEXT, label.clone(), Anchor::Middle, INK);
        }
    }
}

/// Labels centred under evenly spaced slots (bar categories, heat-map columns): one row when they
/// fit; otherwise staggered over two rows with twice the room (cut with `…` if still too long);
/// and when slots are too narrow even for that, only every k-th slot is labelled.
#[derive(Debug, Clone)]
pub struct SlotLabels {
    labels: Vec<String>,
    rows: usize,
    every: usize,
}

impl SlotLabels {
    /// Fits `labels` under slots centred at `centers` (evenly spaced) on a canvas `width` wide.
    pub fn new(labels: &[String], centers: &[f64], width: f64) -> SlotLabels {
        let gap = 10.0;
        let slot = match centers {
            [a, b, ..] => b - a,
            _ => width - 2.0 * PAD,
        };
        let need = widest(labels) + gap;
        let (rows, every, room) = if need <= slot || labels.len() < 2 {
            (1, 1, slot - 4.0)
        } else if 2.0 * slot - gap >= text_width("abcd", 2) {
            (2, 1, 2.0 * slot - gap)
        } else {
            let every = (need / slot.max(1.0)).ceil().max(1.0) as usize;
            (1, every, every as f64 * slot - gap)
        };
        // No label may reach past the canvas, whatever room the slots give it.
        let edge = |i: usize| centers.get(i).map_or(0.0, |&c| 2.0 * (c - PAD).min(width - PAD - c)).max(0.0);
        let labels = labels.iter().enumerate().map(|(i, l)| fit_text(l, 2, room.min(edge(i)))).collect();
        SlotLabels { labels, rows, every }
    }

    /// Height the second row adds below the axis.
    pub fn extra_height(&self) -> f64 {
        (self.rows - 1) as f64 * (TEXT + 6.0)
    }

    /// Tick marks at `centers` and the labels under them, below the plot's bottom edge `y1`.
    pub fn draw(&self, s: &mut Scene, centers: &[f64], y1: f64) {
        for (i, (&cx, label)) in centers.iter().zip(&self.labels).enumerate().step_by(self.every) {
            let drop = (i % self.rows) as f64 * (TEXT + 6.0);
            s.line(vec![(crisp(cx), y1), (crisp(cx), y1 + TICK + drop)], AXIS, 1.0);
            s.text(cx.round(), y1 + TICK + 4.0 + TEXT + drop, label.clone(), Anchor::Middle, INK);
        }
    }
}

/// The box around the plot area.
pub fn draw_box(s: &mut Scene, plot: &Rect) {
    let (x0, y0, x1, y1) = (crisp(plot.x0 - 1.0), crisp(plot.y0 - 1.0), crisp(plot.x1), crisp(plot.y1));
    s.line(vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)], AXIS, 1.0);
}

/// How a legend entry shows its series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    Line { dashed: bool, marker: bool },
    Marker,
    Block,
}

#[derive(Debug, Clone)]
pub struct Entry {
    pub name: String,
    pub color: Rgb,
    pub swatch: Swatch,
}

const ROW: f64 = 22.0;
const SWATCH_W: f64 = 28.0;

/// A legend laid out: entries (names already shortened) and its size.
#[derive(Debug, Clone)]
pub struct LegendBox {
    entries: Vec<Entry>,
    more: usize,
    pub w: f64,
    pub h: f64,
}

impl LegendBox {
    /// Lays out the entries with a name for a canvas of `width` x `height`; `None` when there are
    /// none or the legend is hidden. Names are cut to fit, and entries beyond 60% of the height
    /// are summarised as "… N more".
    pub fn new(entries: Vec<Entry>, pos: Legend, width: f64, height: f64) -> Option<LegendBox> {
        // Inside, up to 40% of the canvas; outside, what `Frame::plot_area` leaves at the right.
        let max_w = if pos == Legend::Outside { width * RIGHT_MAX - 14.0 - PAD } else { width * 0.4 };
        let max_h = height * 0.6;
        let mut entries: Vec<Entry> = entries.into_iter().filter(|e| !e.name.is_empty()).collect();
        if entries.is_empty() || pos == Legend::Hidden {
            return None;
        }
        let fit = (((max_h - 12.0) / ROW).floor() as usize).max(1);
        let mut more = 0;
        if entries.len() > fit {
            more = entries.len() - (fit - 1);
            entries.truncate(fit - 1);
        }
        let name_w = (max_w - SWATCH_W - 28.0).max(24.0);
        for e in &mut entries {
            e.name = fit_text(&e.name, 2, name_w);
        }
        let more_w = if more > 0 { text_width(&format!("… {more} more"), 2) } else { 0.0 };
        let w = (widest(&entries.iter().map(|e| e.name.clone()).collect::<Vec<_>>()) + SWATCH_W + 28.0)
            .max(more_w + 20.0)
            .ceil();
        let rows = entries.len() + usize::from(more > 0);
        Some(LegendBox { entries, more, w, h: (rows as f64 * ROW + 10.0).ceil() })
    }

    /// Draws the legend with its top-left corner at `(x, y)` (whole pixels).
    pub fn draw(&self, s: &mut Scene, x: f64, y: f64) {
        s.group("legend");
        s.push(Prim::Rect { x, y, w: self.w, h: self.h, fill: WHITE, alpha: 235 });
        let (bx0, by0, bx1, by1) = (x + 0.5, y + 0.5, x + self.w - 0.5, y + self.h - 0.5);
        s.line(vec![(bx0, by0), (bx1, by0), (bx1, by1), (bx0, by1), (bx0, by0)], LEGEND_BORDER, 1.0);
        for (i, e) in self.entries.iter().enumerate() {
            let cy = (y + 5.0 + ROW * i as f64 + ROW / 2.0).round();
            let (sx0, sx1) = (x + 10.0, x + 10.0 + SWATCH_W);
            match e.swatch {
                Swatch::Line { dashed, marker } => {
                    s.push(Prim::Polyline {
                        points: vec![(sx0, cy), (sx1, cy)],
                        color: e.color,
                        width: 2.0,
                        dash: dashed.then_some(6.0),
                    });
                    if marker {
                        s.push(Prim::Circle { cx: (sx0 + sx1) / 2.0, cy, r: 3.5, fill: e.color });
                    }
                }
                Swatch::Marker => s.push(Prim::Circle { cx: (sx0 + sx1) / 2.0, cy, r: 4.0, fill: e.color }),
                Swatch::Block => s.rect(sx0 + 6.0, cy - 7.0, 16.0, 14.0, e.color),
            }
            s.text(sx1 + 8.0, cy + TEXT / 2.0, e.name.clone(), Anchor::Start, INK);
        }
        if self.more > 0 {
            let cy = (y + 5.0 + ROW * self.entries.len() as f64 + ROW / 2.0).round();
            s.text(x + 10.0, cy + TEXT / 2.0, format!("… {} more", self.more), Anchor::Start, INK);
        }
        s.end_group();
    }

    /// Room an outside legend takes at the right of the plot.
    pub fn outside_width(&self) -> f64 {
        self.w + 14.0
    }

    /// Draws the legend at its place relative to the plot area. For [`Legend::Auto`], the corner
    /// is the one covering the least of what `s.items[data_from..]` drew (the data).
    pub fn place(&self, s: &mut Scene, plot: &Rect, pos: Legend, data_from: usize) {
        let m = 8.0;
        let corner = |pos: Legend| match pos {
            Legend::TopLeft => (plot.x0 + m, plot.y0 + m),
            Legend::BottomRight => (plot.x1 - self.w - m, plot.y1 - self.h - m),
            Legend::BottomLeft => (plot.x0 + m, plot.y1 - self.h - m),
            Legend::Outside => (plot.x1 + 14.0, plot.y0),
            Legend::TopRight | Legend::Hidden | Legend::Auto => (plot.x1 - self.w - m, plot.y0 + m),
        };
        let pos = if pos == Legend::Auto {
            let samples = data_samples(&s.items[data_from.min(s.items.len())..]);
            let covered = |p: Legend| {
                let (x, y) = corner(p);
                samples
                    .iter()
                    .filter(|&&(sx, sy)| sx >= x && sx <= x + self.w && sy >= y && sy <= y + self.h)
                    .count()
            };
            // Ties keep the first, so an empty top right wins.
            [Legend::TopRight, Legend::TopLeft, Legend::BottomRight, Legend::BottomLeft]
                .into_iter()
                .min_by_key(|&p| covered(p))
                .unwrap_or(Legend::TopRight)
        } else {
            pos
        };
        let (x, y) = corner(pos);
        self.draw(s, x.round(), y.round());
    }
}

/// Points standing for what the primitives cover: polylines every 4 pixels, markers, and a
/// 4-pixel grid over rectangles. Translucent bands do not count; a legend over them still reads.
fn data_samples(items: &[Prim]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for item in items {
        match item {
            Prim::Polyline { points, .. } => {
                for seg in points.windows(2) {
                    let ((x0, y0), (x1, y1)) = (seg[0], seg[1]);
                    let n = ((x1 - x0).hypot(y1 - y0) / 4.0).ceil().clamp(1.0, 4096.0) as usize;
                    out.extend((0..=n).map(|k| {
                        let t = k as f64 / n as f64;
                        (x0 + t * (x1 - x0), y0 + t * (y1 - y0))
                    }));
                }
            }
            Prim::Circle { cx, cy, .. } => out.push((*cx, *cy)),
            Prim::Rect { x, y, w, h, .. } => {
                let (nx, ny) = (
                    (w / 4.0).ceil().clamp(1.0, 512.0) as usize,
                    (h / 4.0).ceil().clamp(1.0, 512.0) as usize,
                );
                for i in 0..=nx {
                    for j in 0..=ny {
                        out.push((x + w * i as f64 / nx as f64, y + h * j as f64 / ny as f64));
                    }
                }
            }
            Prim::Text { x, y, .. } => out.push((*x, *y)),
            Prim::Polygon { .. } | Prim::Group(_) | Prim::EndGroup => {}
        }
    }
    out
}

/// Viridis (matplotlib's perceptually uniform, colour-blind-safe map), sampled at eleven stops.
const VIRIDIS: [Rgb; 11] = [
    Rgb::hex(0x440154),
    Rgb::hex(0x482475),
    Rgb::hex(0x414487),
    Rgb::hex(0x355f8d),
    Rgb::hex(0x2a788e),
    Rgb::hex(0x21918c),
    Rgb::hex(0x22a884),
    Rgb::hex(0x44bf70),
    Rgb::hex(0x7ad151),
    Rgb::hex(0xbddf26),
    Rgb::hex(0xfde725),
];

/// The colour at `t` in 0..=1 (clamped; NaN gives the middle) of the viridis-like map.
pub fn viridis(t: f64) -> Rgb {
    let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
    let pos = t * (VIRIDIS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(VIRIDIS.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    Rgb(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Text colour that reads on `background`.
pub fn contrast(background: Rgb) -> Rgb {
    if background.brightness() > 140.0 {
        INK
    } else {
        WHITE
    }
}

/// Height of a line of text at scale 2 including its descender, for fitting text in cells.
pub fn line_height() -> f64 {
    cap_height(2) + 4.0
}
