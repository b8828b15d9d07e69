//! The legend: where it goes ([`Legend`]), its box laid out from the named series, and for
//! [`Legend::Auto`] the inside corner that covers the least of the data.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{Circle, DashedPathElement, PathElement};
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::HPos;
use plotters::style::{Color, RGBColor};

use super::axis::Rect;
use super::frame::{fill, rule, PAD, RIGHT_MAX};
use super::render::{DrawResult, Target};
use super::style::{INK, LEGEND_BORDER, WHITE};
use super::text::{widest, width, wrap, Label, CAP, TEXT};

/// Where the legend goes. Inside positions sit in a corner of the plot area; `Outside` takes room
/// at the right of it. A legend lists the series that have a name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Inside the plot, top right.
    #[default]
    TopRight,
    /// Inside the plot, top left.
    TopLeft,
    /// Inside the plot, bottom right.
    BottomRight,
    /// Inside the plot, bottom left.
    BottomLeft,
    /// The inside corner that hides the least data (top right on a tie).
    Auto,
    /// Right of the plot, which narrows to make room.
    Outside,
    /// No legend.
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
/// What each further line of a wrapped name adds to its row.
const LINE: f64 = 17.0;
/// Most lines a name is wrapped onto before it is cut.
const MAX_LINES: usize = 2;
const SWATCH_W: f64 = 28.0;
/// Gap between the plot and an outside legend, and between an inside legend and the plot's edge.
const GAP: f64 = 14.0;
const INSET: f64 = 8.0;

/// A legend laid out: entries with their names wrapped, where each row starts, its size and,
/// once placed, its corner.
#[derive(Debug, Clone)]
pub(crate) struct LegendBox {
    entries: Vec<(Entry, Vec<String>)>,
    /// Top of each entry's row (then of the "… N more" row), from the box's top.
    tops: Vec<f64>,
    more: usize,
    pub w: f64,
    pub h: f64,
    /// Top-left corner, set by [`LegendBox::place`].
    pub at: (f64, f64),
}

impl LegendBox {
    /// Lays out the entries with a name for a canvas of `width` x `height`; `None` when there are
    /// none or the legend is hidden. Long names are wrapped onto a second line at a space (names
    /// of sweep configurations differ in their last setting) and cut after that; entries beyond
    /// 60% of the height (80% outside the plot) are summarised as "… N more".
    pub fn new(entries: Vec<Entry>, pos: Legend, width: f64, height: f64) -> Option<LegendBox> {
        let outside = pos == Legend::Outside;
        // Inside, up to 40% of the canvas; outside, what `Frame::plot_area` leaves at the right.
        let max_w = if outside { width * RIGHT_MAX - GAP - PAD } else { width * 0.4 };
        let max_h = height * if outside { 0.8 } else { 0.6 };
        let entries: Vec<Entry> = entries.into_iter().filter(|e| !e.name.is_empty()).collect();
        if entries.is_empty() || pos == Legend::Hidden {
            return None;
        }
        let name_w = (max_w - SWATCH_W - 28.0).max(24.0);
        let (mut laid, mut tops, mut more) = (Vec::new(), Vec::new(), 0);
        let mut y = 5.0;
        for (i, e) in entries.iter().enumerate() {
            let lines = wrap(&e.name, TEXT, name_w, MAX_LINES);
            let row = ROW + (lines.len() - 1) as f64 * LINE;
            // Room for this row, and for the summary row when entries are left after it.
            let summary = if i + 1 < entries.len() { ROW } else { 0.0 };
            if !laid.is_empty() && y + row + summary + 5.0 > max_h {
                more = entries.len() - i;
                break;
            }
            tops.push(y);
            y += row;
            laid.push((e.clone(), lines));
        }
        if more > 0 {
            tops.push(y);
            y += ROW;
        }
        let more_w = if more > 0 { self::width(&format!("… {more} more"), TEXT) } else { 0.0 };
        let names: Vec<&str> = laid.iter().flat_map(|(_, lines)| lines.iter().map(String::as_str)).collect();
        let w = (widest(&names, TEXT) + SWATCH_W + 28.0).max(more_w + 20.0).ceil();
        Some(LegendBox { entries: laid, tops, more, w, h: (y + 5.0).ceil(), at: (0.0, 0.0) })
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

    /// Draws the box, a swatch and the name of each entry, at the place [`LegendBox::place`] chose.
    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, t: Target) -> DrawResult<DB> {
        let (x, y) = self.at;
        // Nearly opaque: data under an inside legend shows faintly instead of vanishing.
        fill(root, t, &Rect { x0: x, y0: y, x1: x + self.w, y1: y + self.h }, WHITE.mix(0.92))?;
        rule(root, t, (x, y), self.w, true, LEGEND_BORDER)?;
        rule(root, t, (x, y + self.h - 1.0), self.w, true, LEGEND_BORDER)?;
        rule(root, t, (x, y), self.h, false, LEGEND_BORDER)?;
        rule(root, t, (x + self.w - 1.0, y), self.h, false, LEGEND_BORDER)?;
        for (i, (e, lines)) in self.entries.iter().enumerate() {
            // The swatch sits by the first line.
            let cy = y + self.tops[i] + ROW / 2.0;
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
            for (k, line) in lines.iter().enumerate() {
                let baseline = cy + CAP * TEXT / 2.0 + k as f64 * LINE;
                Label::new(line.clone(), (sx1 + 8.0, baseline), HPos::Left, INK).draw(root, t)?;
            }
        }
        if self.more > 0 {
            let cy = y + self.tops[self.entries.len()] + ROW / 2.0;
            let text = format!("… {} more", self.more);
            Label::new(text, (x + 10.0, cy + CAP * TEXT / 2.0), HPos::Left, INK).draw(root, t)?;
        }
        Ok(())
    }
}
