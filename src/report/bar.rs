//! [`BarChart`]: category slots along x, one bar per group in each, rising from zero, with
//! optional error bars; non-finite values leave their bar out.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::prelude::DrawingBackend;
use plotters::style::{RGBColor, WHITE};

use super::axis::{usable, Axis, Rect};
use super::frame::{draw_box, fill, mesh, place, rule, Frame, SlotLabels};
use super::legend::{Entry, Legend, LegendBox, Swatch};
use super::render::{self, DrawResult, Plan, Target};
use super::style::{series_style, AXIS, INK};
use super::text::{widest, CAP, TEXT};
use super::xy::{axis_for, check_range, extent};
use super::{Chart, DEFAULT_HEIGHT, DEFAULT_WIDTH};
use crate::Result;

/// One group of bars of a [`BarChart`]: a value (and optionally an error) per category.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BarGroup {
    /// Legend text; empty leaves the group out of the legend.
    pub name: String,
    /// One value per category; a non-finite value leaves its bar out.
    pub values: Vec<f64>,
    /// Half-length of an error bar per category (drawn as value ± error); empty for none.
    pub errors: Vec<f64>,
    /// Colour; `None` takes the next palette colour.
    pub color: Option<RGBColor>,
}

impl BarGroup {
    /// A group of bars without error bars, in the next palette colour.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        BarGroup { name: name.into(), values, ..Default::default() }
    }

    /// The group with error bars, ± `errors[i]` on category `i`.
    pub fn with_errors(mut self, errors: Vec<f64>) -> Self {
        self.errors = errors;
        self
    }
}

/// Categories along x, one bar per group in each: e.g. cases 1 to 9, greedy against
/// epsilon-greedy. Bars rise from zero; the y axis includes zero.
#[derive(Debug, Clone, PartialEq)]
pub struct BarChart {
    /// Title over the plot; also how errors name the chart.
    pub title: String,
    /// Title of the x axis.
    pub x_label: String,
    /// Title of the y axis.
    pub y_label: String,
    /// The slots along x, one label each.
    pub categories: Vec<String>,
    /// One bar per category each, side by side in the slot.
    pub groups: Vec<BarGroup>,
    /// Fixed y range; `None` fits zero, the values and their error bars, rounded out to ticks.
    pub y_range: Option<(f64, f64)>,
    /// Where the legend goes.
    pub legend: Legend,
    /// Width in pixels (200 to 8192).
    pub width: u32,
    /// Height in pixels (150 to 8192).
    pub height: u32,
}

impl Default for BarChart {
    fn default() -> Self {
        BarChart {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            categories: Vec::new(),
            groups: Vec::new(),
            y_range: None,
            legend: Legend::default(),
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
        }
    }
}

impl BarChart {
    /// Whether there is no bar to draw: no group holds a finite value. Drawing such a chart is an
    /// error; callers that may meet one (a sweep in which nothing converged) ask first.
    pub fn is_empty(&self) -> bool {
        !self.groups.iter().flat_map(|g| &g.values).any(|&v| usable(v, false))
    }

    fn plan(&self) -> Result<BarPlan> {
        let f = Frame {
            kind: "bar chart",
            title: &self.title,
            x_label: &self.x_label,
            y_label: &self.y_label,
            width: self.width,
            height: self.height,
        };
        f.check()?;
        check_range(&f, "y_range", self.y_range, false)?;
        let n = self.categories.len();
        for g in &self.groups {
            if g.values.len() != n || !(g.errors.is_empty() || g.errors.len() == n) {
                return Err(f.bad(format!(
                    "group \"{}\" has {} values and {} errors for {n} categories",
                    g.name,
                    g.values.len(),
                    g.errors.len()
                )));
            }
        }
        // A missing or non-finite error draws no error bar.
        let err = |g: &BarGroup, i: usize| {
            g.errors.get(i).copied().filter(|&e| usable(e, false)).map_or(0.0, f64::abs)
        };
        let tops = self.groups.iter().flat_map(|g| {
            g.values.iter().enumerate().filter(|(_, v)| usable(**v, false)).flat_map(move |(i, &v)| {
                let e = err(g, i);
                [v, v - e, v + e]
            })
        });
        let (lo, hi) = extent(tops).ok_or_else(|| f.no_data())?;
        let mut ya = axis_for((lo.min(0.0), hi.max(0.0)), self.y_range, false);
        let (w, h) = (self.width as f64, self.height as f64);
        let entries = self
            .groups
            .iter()
            .enumerate()
            .map(|(i, g)| Entry {
                name: g.name.clone(),
                color: series_style(i, g.color).0,
                swatch: Swatch::Block,
            })
            .collect();
        let mut legend = LegendBox::new(entries, self.legend, w, h);
        let outside =
            legend.as_ref().filter(|_| self.legend == Legend::Outside).map_or(0.0, |l| l.outside_width());
        // Category labels may take two rows; lay out once to learn how many, then for real.
        let slots_for = |plot: &Rect| {
            let slot = (plot.x1 - plot.x0) / n as f64;
            let centers: Vec<f64> = (0..n).map(|k| plot.x0 + slot * (k as f64 + 0.5)).collect();
            let names = SlotLabels::new(&self.categories, &centers, w);
            (centers, names)
        };
        let first = f.plot_area(widest(&ya.labels, TEXT), outside, 0.0);
        let (_, names) = slots_for(&first);
        let plot = f.plot_area(widest(&ya.labels, TEXT), outside, names.height());
        let (centers, names) = slots_for(&plot);
        ya.thin(plot.y1 - plot.y0, CAP * TEXT, 8.0);

        let slot = (plot.x1 - plot.x0) / n as f64;
        let bar_w = slot * 0.8 / self.groups.len().max(1) as f64;
        let (bottom, top) = plot.y_span();
        let ypx = |v: f64| place(&ya, v, bottom, top).clamp(plot.y0, plot.y1);
        let base = ypx(0.0).round();
        let (mut bars, mut whiskers) = (Vec::new(), Vec::new());
        for (gi, g) in self.groups.iter().enumerate() {
            let color = series_style(gi, g.color).0;
            for (c, &v) in g.values.iter().enumerate() {
                if !usable(v, false) {
                    continue;
                }
                // Whole pixels and a one-pixel gap between neighbours, so bars read as separate.
                let x0 = plot.x0 + slot * (c as f64 + 0.1) + bar_w * gi as f64;
                let (bx0, bx1) = (x0.round(), (x0 + bar_w).round() - if bar_w >= 6.0 { 1.0 } else { 0.0 });
                let top = ypx(v).round();
                let (y0, y1) = (top.min(base), top.max(base).max(top.min(base) + 1.0));
                if bx1 > bx0 {
                    bars.push((Rect { x0: bx0, y0, x1: bx1, y1 }, color));
                }
                let e = err(g, c);
                if e > 0.0 {
                    let cx = ((bx0 + bx1) / 2.0).round();
                    let cap = (bar_w * 0.2).clamp(2.0, 8.0).round();
                    whiskers.push(Whisker { x: cx, lo: ypx(v - e), hi: ypx(v + e), cap });
                }
            }
        }
        if let Some(l) = &mut legend {
            // Each bar by a 4-pixel grid over it.
            let samples: Vec<(f64, f64)> = bars
                .iter()
                .flat_map(|(r, _)| {
                    let (nx, ny) =
                        (((r.x1 - r.x0) / 4.0).ceil() as usize, ((r.y1 - r.y0) / 4.0).ceil() as usize);
                    (0..=nx).flat_map(move |i| {
                        (0..=ny).map(move |j| {
                            (
                                r.x0 + (r.x1 - r.x0) * i as f64 / nx.max(1) as f64,
                                r.y0 + (r.y1 - r.y0) * j as f64 / ny.max(1) as f64,
                            )
                        })
                    })
                })
                .chain(whiskers.iter().map(|w| (w.x, w.hi)))
                .collect();
            l.place(&plot, self.legend, &samples);
        }
        let zero = (ya.lo < 0.0 && ya.hi > 0.0).then_some(base);
        Ok(BarPlan {
            name: f.name(),
            size: (self.width, self.height),
            x: Axis::bare(0.0, n as f64),
            y: ya,
            plot,
            centers,
            names,
            bars,
            whiskers,
            zero,
            legend,
            titles: f.titles(&plot),
        })
    }
}

impl Chart for BarChart {
    fn to_svg(&self) -> Result<String> {
        render::svg(&self.plan()?)
    }

    fn to_png(&self) -> Result<Vec<u8>> {
        render::png(&self.plan()?)
    }
}

/// An error bar: a vertical line from `lo` to `hi` (pixels) at `x`, with caps `cap` each side.
#[derive(Debug)]
struct Whisker {
    x: f64,
    lo: f64,
    hi: f64,
    cap: f64,
}

#[derive(Debug)]
struct BarPlan {
    name: String,
    size: (u32, u32),
    plot: Rect,
    /// The slots' axis (no ticks: the categories label it) and the values' axis.
    x: Axis,
    y: Axis,
    centers: Vec<f64>,
    names: SlotLabels,
    bars: Vec<(Rect, RGBColor)>,
    whiskers: Vec<Whisker>,
    /// Where the zero line goes, when zero is inside the range.
    zero: Option<f64>,
    legend: Option<super::legend::LegendBox>,
    titles: Vec<super::text::Label>,
}

impl Plan for BarPlan {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, t: Target) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        mesh(root, t, &self.plot, self.size, &self.x, &self.y)?;
        self.names.draw(root, t, &self.centers, self.plot.y1)?;
        for (r, color) in &self.bars {
            fill(root, t, r, *color)?;
        }
        for w in &self.whiskers {
            let (top, bottom) = (w.hi.min(w.lo), w.hi.max(w.lo));
            fill(root, t, &Rect { x0: w.x - 1.0, y0: top, x1: w.x + 1.0, y1: bottom }, INK)?;
            // Caps only where the bar's end is inside the plot, not where the range cut it.
            for y in [w.lo, w.hi].into_iter().filter(|&y| y > self.plot.y0 && y < self.plot.y1) {
                let y = y.round();
                fill(root, t, &Rect { x0: w.x - w.cap, y0: y - 1.0, x1: w.x + w.cap, y1: y + 1.0 }, INK)?;
            }
        }
        if let Some(y) = self.zero {
            rule(root, t, (self.plot.x0, y), self.plot.x1 - self.plot.x0, true, AXIS)?;
        }
        draw_box(root, t, &self.plot)?;
        self.titles.iter().try_for_each(|l| l.draw(root, t))?;
        self.legend.as_ref().map_or(Ok(()), |l| l.draw(root, t))
    }
}
