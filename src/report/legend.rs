//! The legend: where it goes ([`Legend`]), its box laid out from the named series, and for
//! [`Legend::Auto`] the inside corner that covers the least of the data.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{Circle, DashedPathElement, PathElement};
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::HPos;
use plotters::style::{Color, RGBColor};

use super::axis::Rect;
use super::layout::{fill, rule, PAD, RIGHT_MAX};
use super::render::{DrawResult, Target};
use super::style::{INK, LEGEND_BORDER, WHITE};
use super::text::{fit, widest, width, Label, CAP, TEXT};

/// Where the legend goes. Inside positions sit in a corner of the plot area; `Outside` takes room
/// at the right of it. A legend lists the series that have a name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    #[default]
    TopRight,
    TopLeft,
    BottomRight,
    BottomLeft,
    /// The inside corner that hides the least data (top right on a tie).
    Auto,
    Outside,
    Hidden,
}

/// How a legend entry shows its series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Swatch {
    Line { dashed: bool, marker: bool },
    Marker,
    Block,
}

#[derive(Debug, Clone)]
pub(crate) struct Entry {
    pub name: String,
    pub color: RGBColor,
    pub swatch: Swatch,
}

const ROW: f64 = 22.0;
const SWATCH_W: f64 = 28.0;
/// Gap between the plot and an outside legend, and between an inside legend and the plot's edge.
const GAP: f64 = 14.0;
const INSET: f64 = 8.0;

/// A legend laid out: entries (names already shortened), its size and, once placed, its corner.
#[derive(Debug, Clone)]
pub(crate) struct LegendBox {
    entries: Vec<Entry>,
    more: usize,
    pub w: f64,
    pub h: f64,
    /// Top-left corner, set by [`LegendBox::place`].
    pub at: (f64, f64),
}

impl LegendBox {
    /// Lays out the entries with a name for a canvas of `width` x `height`; `None` when there are
    /// none or the legend is hidden. Names are cut to fit, and entries beyond 60% of the height
    /// are summarised as "… N more".
    pub fn new(entries: Vec<Entry>, pos: Legend, width: f64, height: f64) -> Option<LegendBox> {
        // Inside, up to 40% of the canvas; outside, what `Frame::plot_area` leaves at the right.
        let max_w = if pos == Legend::Outside { width * RIGHT_MAX - GAP - PAD } else { width * 0.4 };
        let mut entries: Vec<Entry> = entries.into_iter().filter(|e| !e.name.is_empty()).collect();
        if entries.is_empty() || pos == Legend::Hidden {
            return None;
        }
        let fit_rows = ((((height * 0.6) - 10.0) / ROW).floor() as usize).max(1);
        let mut more = 0;
        if entries.len() > fit_rows {
            more = entries.len() - (fit_rows - 1);
            entries.truncate(fit_rows - 1);
        }
        let name_w = (max_w - SWATCH_W - 28.0).max(24.0);
        for e in &mut entries {
            e.name = fit(&e.name, TEXT, name_w);
        }
        let more_w = if more > 0 { self::width(&format!("… {more} more"), TEXT) } else { 0.0 };
        let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
        let w = (widest(&names, TEXT) + SWATCH_W + 28.0).max(more_w + 20.0).ceil();
        let rows = entries.len() + usize::from(more > 0);
        Some(LegendBox { entries, more, w, h: (rows as f64 * ROW + 10.0).ceil(), at: (0.0, 0.0) })
    }

    /// Room an outside legend takes at the right of the plot.
    pub fn outside_width(&self) -> f64 {
        self.w + GAP
    }

    /// Puts the legend at its place relative to the plot area. For [`Legend::Auto`], that is the
    /// corner covering the fewest of `samples` (points along what the data draws).
    pub fn place(&mut self, plot: &Rect, pos: Legend, samples: &[(f64, f64)]) {
        let corner = |pos: Legend| match pos {
            Legend::TopLeft => (plot.x0 + INSET, plot.y0 + INSET),
            Legend::BottomRight => (plot.x1 - self.w - INSET, plot.y1 - self.h - INSET),
            Legend::BottomLeft => (plot.x0 + INSET, plot.y1 - self.h - INSET),
            Legend::Outside => (plot.x1 + GAP, plot.y0),
            Legend::TopRight | Legend::Hidden | Legend::Auto => (plot.x1 - self.w - INSET, plot.y0 + INSET),
        };
        let pos = if pos == Legend::Auto {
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
        self.at = (x.round(), y.round());
    }

    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, t: Target) -> DrawResult<DB> {
        let (x, y) = self.at;
        // Nearly opaque: data under an inside legend shows faintly instead of vanishing.
        fill(root, t, &Rect { x0: x, y0: y, x1: x + self.w, y1: y + self.h }, WHITE.mix(0.92))?;
        rule(root, t, (x, y), self.w, true, LEGEND_BORDER)?;
        rule(root, t, (x, y + self.h - 1.0), self.w, true, LEGEND_BORDER)?;
        rule(root, t, (x, y), self.h, false, LEGEND_BORDER)?;
        rule(root, t, (x + self.w - 1.0, y), self.h, false, LEGEND_BORDER)?;
        let row_middle = |i: usize| y + 5.0 + ROW * i as f64 + ROW / 2.0;
        for (i, e) in self.entries.iter().enumerate() {
            let cy = row_middle(i);
            let (sx0, sx1) = (x + 10.0, x + 10.0 + SWATCH_W);
            match e.swatch {
                Swatch::Line { dashed, marker } => {
                    let style = e.color.stroke_width(t.stroke(2.0));
                    let ends = vec![t.at((sx0, cy)), t.at((sx1, cy))];
                    if dashed {
                        root.draw(&DashedPathElement::new(ends, t.px(6.0), t.px(4.0), style))?;
                    } else {
                        root.draw(&PathElement::new(ends, style))?;
                    }
                    if marker {
                        root.draw(&Circle::new(t.at(((sx0 + sx1) / 2.0, cy)), t.px(3.5), e.color.filled()))?;
                    }
                }
                Swatch::Marker => {
                    root.draw(&Circle::new(t.at(((sx0 + sx1) / 2.0, cy)), t.px(4.0), e.color.filled()))?
                }
                Swatch::Block => {
                    let block = Rect { x0: sx0 + 6.0, y0: cy - 7.0, x1: sx0 + 22.0, y1: cy + 7.0 };
                    fill(root, t, &block, e.color)?
                }
            }
            Label::new(e.name.clone(), (sx1 + 8.0, cy + CAP * TEXT / 2.0), HPos::Left, INK).draw(root, t)?;
        }
        if self.more > 0 {
            let cy = row_middle(self.entries.len());
            let text = format!("… {} more", self.more);
            Label::new(text, (x + 10.0, cy + CAP * TEXT / 2.0), HPos::Left, INK).draw(root, t)?;
        }
        Ok(())
    }
}
