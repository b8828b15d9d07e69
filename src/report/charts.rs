//! The chart types on plotters: [`LineChart`] (lines cut at the plot's edge and broken where a
//! point cannot be placed), [`BarChart`] (bars from zero, error bars), [`Heatmap`] (viridis cells,
//! annotations, a colour bar), and the [`Legend`] (plotters' series labels; long names wrapped at
//! a space, since sweep configurations differ in their last setting; what does not fit summed up
//! as "… N more").

use plotters::chart::{ChartBuilder, ChartContext, SeriesLabelPosition};
use plotters::coord::{cartesian::Cartesian2d, Shift};
use plotters::drawing::DrawingArea;
use plotters::element::{Circle, DashedPathElement, EmptyElement, PathElement, Rectangle, Text};
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{Color, RGBColor, TRANSPARENT};

use super::axis::{clip_polyline, extent, runs, usable, Axis};
use super::{
    chart_on, fit, mesh, rgb, series_style, slot_labels, style, widest, width, DrawResult, Frame, Plot,
};
use super::{frame, Size, AXIS, INK, TEXT, WHITE};
use crate::Result;

/// Where the legend goes. It lists the series that have a name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Inside the plot, top right.
    #[default]
    TopRight,
    /// Right of the plot, which narrows to make room.
    Outside,
    /// No legend.
    Hidden,
}

/// How an entry shows its series: a line (dashed, with a disc) or a block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Swatch {
    Line { dashed: bool, marker: bool },
    Block,
}

pub(super) const BORDER: RGBColor = rgb(0xb0b0b0);
/// The swatch's room, the box's margin, the gap to the plot, a row: plotters' 1.25 lines.
const SWATCH_W: f64 = 30.0;
const MARGIN: f64 = 8.0;
const GAP: f64 = 14.0;
const ROW: f64 = 1.25 * TEXT;

/// A legend laid out: each entry's lines, how many were left out, its width in chart pixels.
pub(super) struct Layout {
    entries: Vec<(RGBColor, Swatch, Vec<String>)>,
    more: usize,
    outside: bool,
    w: f64,
}

impl Layout {
    /// Lays out the named entries for a canvas `width` wide and a plot `height` high; `None`
    /// when the legend is hidden or nothing has a name.
    pub fn new(all: Vec<(String, RGBColor, Swatch)>, pos: Legend, width: f64, height: f64) -> Option<Layout> {
        let named: Vec<_> = all.into_iter().filter(|e| !e.0.is_empty() && pos != Legend::Hidden).collect();
        let outside = pos == Legend::Outside;
        let max_w = (width * if outside { 0.35 } else { 0.4 } - SWATCH_W - 2.0 * MARGIN).max(30.0);
        let (mut entries, mut rows) = (Vec::new(), 0);
        for (i, (name, color, swatch)) in named.iter().enumerate() {
            let lines = wrap(name, max_w);
            rows += lines.len();
            if i > 0 && (rows + usize::from(i + 1 < named.len())) as f64 * ROW + 2.0 * MARGIN > height {
                break;
            }
            entries.push((*color, *swatch, lines));
        }
        let more = named.len() - entries.len();
        let mut lines: Vec<String> = entries.iter().flat_map(|e| e.2.clone()).collect();
        lines.extend((more > 0).then(|| format!("… {more} more")));
        let w = (widest(&lines, TEXT) + SWATCH_W + 2.0 * MARGIN).ceil();
        (!named.is_empty()).then_some(Layout { entries, more, outside, w })
    }

    /// Room an outside legend takes right of the plot.
    pub fn right(&self) -> f64 {
        if self.outside {
            self.w + GAP
        } else {
            0.0
        }
    }

    /// Registers the entries with plotters and draws the box: inside `chart`'s plot, or for an
    /// outside legend in `side` (plotters keeps what a chart draws inside its plot, so an outside
    /// legend is a chart of its own).
    pub fn draw<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<Axis, Axis>>,
        side: &'a DrawingArea<DB, Shift>,
        k: f64,
    ) -> DrawResult<DB> {
        if !self.outside {
            return self.entries_into(chart, SeriesLabelPosition::UpperRight, k);
        }
        let none = || Axis::slots(Vec::new());
        let mut beside =
            ChartBuilder::on(side).margin_left((GAP * k) as i32).build_cartesian_2d(none(), none())?;
        self.entries_into(&mut beside, SeriesLabelPosition::Coordinate(0, 0), k)
    }

    fn entries_into<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<Axis, Axis>>,
        position: SeriesLabelPosition,
        k: f64,
    ) -> DrawResult<DB> {
        let empty = std::iter::empty::<Circle<(f64, f64), i32>>;
        let px = move |v: f64| (v * k).round() as i32;
        for &(color, swatch, ref lines) in &self.entries {
            // From the left end of its row: a block, or three dashes that touch unless dashed, and
            // a disc. One element type for every kind: plotters' legend takes no dynamic element.
            let (c, none) = (color.to_rgba(), TRANSPARENT);
            let (block, line, dashed, disc) = match swatch {
                Swatch::Block => (c, none, false, none),
                Swatch::Line { dashed, marker } => (none, c, dashed, if marker { c } else { none }),
            };
            let stroke = line.stroke_width(px(2.0) as u32);
            let dash = move |a: f64, b: f64| PathElement::new(vec![(px(a), 0), (px(b), 0)], stroke);
            let (a, b, c) = if dashed { (6.0, (10.0, 18.0), 22.0) } else { (8.0, (8.0, 16.0), 16.0) };
            chart.draw_series(empty())?.label(lines[0].as_str()).legend(move |at| {
                EmptyElement::at(at)
                    + Rectangle::new([(px(4.0), -px(7.0)), (px(20.0), px(7.0))], block.filled())
                    + dash(0.0, a)
                    + dash(b.0, b.1)
                    + dash(c, 24.0)
                    + Circle::new((px(12.0), 0), px(3.5), disc.filled())
            });
            for line in &lines[1..] {
                chart.draw_series(empty())?.label(line.as_str());
            }
        }
        if self.more > 0 {
            chart.draw_series(empty())?.label(format!("… {} more", self.more));
        }
        chart
            .configure_series_labels()
            .position(position)
            .margin(MARGIN * k)
            .legend_area_size(SWATCH_W * k)
            .label_font(style(TEXT * k, INK))
            .background_style(WHITE.mix(0.92).filled())
            .border_style(BORDER.stroke_width(k as u32))
            .draw()
    }
}

/// `text` broken at a space onto at most two lines of `max_w` pixels; the rest cut with `…`.
fn wrap(text: &str, max_w: f64) -> Vec<String> {
    let fits = |s: &str| width(s, TEXT) <= max_w;
    let cut = text.match_indices(' ').map(|(i, _)| i).take_while(|&i| fits(text[..i].trim_end())).last();
    match cut.filter(|_| !fits(text)) {
        Some(i) => vec![text[..i].trim_end().to_string(), fit(text[i..].trim_start(), TEXT, max_w)],
        None => vec![fit(text, TEXT, max_w)],
    }
}

/// One line of a [`LineChart`], in the next palette colour (dashed after the eighth); a series
/// with an empty name is left out of the legend.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// `(x, y)` points, joined in the order given.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series of `points` named `name`.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points }
    }
}

/// Lines of `(x, y)` points, drawn in order (later ones on top).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineChart {
    /// Title over the plot (also how errors name the chart), and the axes' titles.
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Logarithmic y axis (points with y <= 0 are skipped).
    pub log_y: bool,
    /// Fixed y range, beyond which lines are cut; `None` fits the data, rounded out to ticks.
    pub y_range: Option<(f64, f64)>,
    /// A disc at every point (a run of a single point always gets one, to be visible).
    pub markers: bool,
    /// Where the legend goes.
    pub legend: Legend,
    /// Size in pixels.
    pub size: Size,
}

impl LineChart {
    fn ok(&self, (x, y): (f64, f64)) -> bool {
        usable(x, false) && usable(y, self.log_y)
    }

    /// The x and y ranges of the points that can be placed.
    fn extents(&self) -> Option<((f64, f64), (f64, f64))> {
        let points = || self.series.iter().flat_map(|s| s.points.iter().copied().filter(|&p| self.ok(p)));
        Some((extent(points().map(|p| p.0))?, extent(points().map(|p| p.1))?))
    }
}

impl Plot for LineChart {
    frame!("line chart");

    fn check(&self) -> Result<()> {
        let (f, log) = (self.frame(), self.log_y);
        match self.y_range {
            Some((lo, hi)) if !(usable(lo, log) && usable(hi, log) && lo < hi) => Err(f.bad(format!(
                "y_range ({lo}, {hi}) must be two finite values, low below high{}",
                if log { ", both positive on a log axis" } else { "" }
            ))),
            _ => self.extents().map(|_| ()).ok_or_else(|| f.no_data()),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> DrawResult<DB> {
        let f = self.frame();
        let ((area, w, h), Some((xs, ys))) = (f.area(root, k)?, self.extents()) else { return Ok(()) };
        let entries = self.series.iter().enumerate().map(|(i, s)| {
            let (color, dashed) = series_style(i);
            (s.name.clone(), color, Swatch::Line { dashed, marker: self.markers })
        });
        let plot_h = h - f.below();
        let legend = Layout::new(entries.collect(), self.legend, f.size.0 as f64, plot_h);
        let (lo, hi) = self.y_range.unwrap_or(ys);
        let mut ya = Axis::numbers(lo, hi, self.log_y, self.y_range.is_some(), (plot_h / 45.0) as usize);
        ya.thin(plot_h, TEXT + 4.0);
        let (left, outside) = (f.left(widest(&ya.labels, TEXT)), legend.as_ref().map_or(0.0, Layout::right));
        let mut xa =
            Axis::numbers(xs.0, xs.1, false, false, ((w - left - outside) / 75.0).clamp(2.0, 12.0) as usize);
        // The last x label is centred on the plot's right edge: leave room for its half.
        let right = xa.labels.last().map_or(0.0, |l| width(l, TEXT) / 2.0).max(outside);
        xa.thin(w - left - right, widest(&xa.labels, TEXT) + 14.0);
        let px = |v: f64| (v * k).round() as i32;
        let (main, side) = area.split_horizontally(px(w - outside));
        let mut chart = chart_on(&main, (&f, k), (left, right - outside), (xa, ya))?;
        mesh(&mut chart, &f, k, [true, true])?;

        let (xr, yr) = chart.plotting_area().get_pixel_range();
        let clip = [xr.start as f64, yr.start as f64, (xr.end - 1) as f64, (yr.end - 1) as f64];
        for (i, s) in self.series.iter().enumerate() {
            let (color, dashed) = series_style(i);
            let style = color.stroke_width(px(2.0) as u32);
            for run in runs(s.points.len(), |j| self.ok(s.points[j])) {
                let at = |j: usize| chart.backend_coord(&s.points[j]);
                let line: Vec<(f64, f64)> = run.clone().map(at).map(|(x, y)| (x as f64, y as f64)).collect();
                for piece in clip_polyline(&line, clip) {
                    let piece: Vec<(i32, i32)> =
                        piece.iter().map(|p| (p.0.round() as i32, p.1.round() as i32)).collect();
                    if dashed {
                        root.draw(&DashedPathElement::new(piece, px(6.0), px(5.0), style))?;
                    } else {
                        root.draw(&PathElement::new(piece, style))?;
                    }
                }
                let marked = (self.markers || run.len() == 1).then_some(run).into_iter().flatten();
                for p in marked.map(at).filter(|p| xr.contains(&p.0) && yr.contains(&p.1)) {
                    root.draw(&Circle::new(p, px(3.5), color.filled()))?;
                }
            }
        }
        legend.map_or(Ok(()), |l| l.draw(&mut chart, &side, k))
    }
}

/// One group of bars of a [`BarChart`], in the next palette colour.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BarGroup {
    /// Legend text; empty leaves the group out of the legend.
    pub name: String,
    /// One value per category; a non-finite value leaves its bar out.
    pub values: Vec<f64>,
    /// Half-length of an error bar per category (value ± error); empty for none.
    pub errors: Vec<f64>,
}

impl BarGroup {
    /// A group of bars without error bars.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        BarGroup { name: name.into(), values, errors: Vec::new() }
    }

    /// The group with error bars, ± `errors[i]` on category `i`.
    pub fn with_errors(mut self, errors: Vec<f64>) -> Self {
        self.errors = errors;
        self
    }

    /// The error bar's half-length at category `i`: 0 when missing or not finite.
    fn error(&self, i: usize) -> f64 {
        self.errors.get(i).copied().filter(|&e| usable(e, false)).map_or(0.0, f64::abs)
    }
}

/// Categories along x, one bar per group in each (cases 1 to 9, greedy against
/// epsilon-greedy). The y axis includes zero.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BarChart {
    /// Title over the plot (also how errors name the chart), and the axes' titles.
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The slots along x, one label each.
    pub categories: Vec<String>,
    /// One bar per category each, side by side in the slot.
    pub groups: Vec<BarGroup>,
    /// Where the legend goes.
    pub legend: Legend,
    /// Size in pixels.
    pub size: Size,
}

impl BarChart {
    /// Whether there is no bar to draw: no group holds a finite value. Drawing such a chart is an
    /// error; callers that may meet one (a sweep in which nothing converged) ask first.
    pub fn is_empty(&self) -> bool {
        !self.groups.iter().flat_map(|g| &g.values).any(|&v| usable(v, false))
    }

    /// Zero, the values and the ends of their error bars: what the y axis spans.
    fn span(&self) -> Option<(f64, f64)> {
        let ends = self.groups.iter().flat_map(|g| {
            let placed = g.values.iter().enumerate().filter(|(_, v)| usable(**v, false));
            placed.flat_map(move |(i, &v)| [v - g.error(i), v + g.error(i)])
        });
        extent(ends.chain([0.0])).filter(|_| !self.is_empty())
    }
}

impl Plot for BarChart {
    frame!("bar chart");

    fn check(&self) -> Result<()> {
        let (f, n) = (self.frame(), self.categories.len());
        match self
            .groups
            .iter()
            .find(|g| g.values.len() != n || !(g.errors.is_empty() || g.errors.len() == n))
        {
            Some(g) => Err(f.bad(format!(
                "group \"{}\" has {} values and {} errors for {n} categories",
                g.name,
                g.values.len(),
                g.errors.len()
            ))),
            None => self.span().map(|_| ()).ok_or_else(|| f.no_data()),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> DrawResult<DB> {
        let f = self.frame();
        let ((area, w, h), Some((lo, hi))) = (f.area(root, k)?, self.span()) else { return Ok(()) };
        let entries =
            self.groups.iter().enumerate().map(|(i, g)| (g.name.clone(), series_style(i).0, Swatch::Block));
        let (plot_h, n, px) = (h - f.below(), self.categories.len(), |v: f64| (v * k).round() as i32);
        let legend = Layout::new(entries.collect(), self.legend, f.size.0 as f64, plot_h);
        let mut ya = Axis::numbers(lo, hi, false, false, (plot_h / 45.0) as usize);
        ya.thin(plot_h, TEXT + 4.0);
        let (left, right) = (f.left(widest(&ya.labels, TEXT)), legend.as_ref().map_or(0.0, Layout::right));
        let xa = Axis::slots(slot_labels(self.categories.iter().cloned(), (w - left - right) / n as f64));
        let (main, side) = area.split_horizontally(px(w - right));
        let mut chart = chart_on(&main, (&f, k), (left, 0.0), (xa, ya))?;
        mesh(&mut chart, &f, k, [false, true])?;

        let (ylo, yhi) = (chart.as_coord_spec().y_spec().lo, chart.as_coord_spec().y_spec().hi);
        let at = |x: f64, y: f64| chart.backend_coord(&(x, y.clamp(ylo, yhi)));
        let (bar_w, stroke) = (0.8 / self.groups.len().max(1) as f64, INK.stroke_width(px(2.0) as u32));
        for (gi, g) in self.groups.iter().enumerate() {
            for (c, &v) in g.values.iter().enumerate().filter(|(_, v)| usable(**v, false)) {
                let x0 = c as f64 + 0.1 + bar_w * gi as f64;
                let ((ax, top), (bx, base)) = (at(x0, v), at(x0 + bar_w, 0.0));
                // A pixel's gap between neighbours, so bars read as separate.
                let bx = if bx - ax >= px(6.0) { bx - px(1.0) } else { bx };
                root.draw(&Rectangle::new([(ax, top), (bx, base)], series_style(gi).0.filled()))?;
                // Three lines rather than plotters' `ErrorBar`, which rings the mean, over the
                // bar's top; caps only where the range did not cut the whisker.
                let (e, cx, cap) = (g.error(c), (ax + bx) / 2, px((bar_w * 50.0).clamp(2.0, 6.0)));
                let ends = [(at(0.0, v - e).1, v - e), (at(0.0, v + e).1, v + e)];
                if e > 0.0 {
                    root.draw(&PathElement::new(vec![(cx, ends[0].0), (cx, ends[1].0)], stroke))?;
                }
                for (y, _) in ends.into_iter().filter(|&(_, end)| e > 0.0 && end > ylo && end < yhi) {
                    root.draw(&PathElement::new(vec![(cx - cap, y), (cx + cap, y)], stroke))?;
                }
            }
        }
        legend.map_or(Ok(()), |l| l.draw(&mut chart, &side, k))
    }
}

/// A matrix of values shown as coloured cells, e.g. convergence rate over alpha and gamma. Row 0
/// is drawn at the top, as a table reads.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Heatmap {
    /// Title over the plot (also how errors name the chart), and the axes' titles.
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Column labels; empty for the column numbers, otherwise one per column.
    pub x_ticks: Vec<String>,
    /// Row labels; empty for the row numbers, otherwise one per row.
    pub y_ticks: Vec<String>,
    /// Rows of cells, all the same length; `None` (or a non-finite value) is a grey cell marked "–".
    pub values: Vec<Vec<Option<f64>>>,
    /// Values at the ends of the colour map; `None` uses the data's minimum and maximum.
    pub range: Option<(f64, f64)>,
    /// Write each cell's value with this many decimals (where it fits in the cell).
    pub annotate: Option<usize>,
    /// Title of the colour bar.
    pub colorbar_label: String,
    /// Size in pixels.
    pub size: Size,
}

/// Viridis (matplotlib's perceptually uniform, colour-blind-safe map) at eleven stops.
const VIRIDIS: [u32; 11] = [
    0x440154, 0x482475, 0x414487, 0x355f8d, 0x2a788e, 0x21918c, 0x22a884, 0x44bf70, 0x7ad151, 0xbddf26,
    0xfde725,
];

/// The colour at `t` in 0..=1 (clamped) of the viridis map.
fn viridis(t: f64) -> RGBColor {
    let (pos, i) = (t.clamp(0.0, 1.0) * 10.0, ((t.clamp(0.0, 1.0) * 10.0) as usize).min(9));
    let (a, b) = (rgb(VIRIDIS[i]), rgb(VIRIDIS[i + 1]));
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * (pos - i as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

impl Heatmap {
    /// The values at the colour map's ends, when there is a cell to colour.
    fn ends(&self) -> Option<(f64, f64)> {
        let cells = self.values.iter().flatten().filter_map(|v| v.filter(|&v| usable(v, false)));
        extent(cells).map(|data| self.range.unwrap_or(data))
    }

    /// `n` labels from `ticks`, or the numbers from 0 when there are none.
    fn names(ticks: &[String], n: usize) -> impl Iterator<Item = String> + '_ {
        (0..n).map(move |i| ticks.get(i).cloned().unwrap_or_else(|| i.to_string()))
    }
}

impl Plot for Heatmap {
    frame!("heatmap");

    fn check(&self) -> Result<()> {
        let (f, rows, cols) = (self.frame(), self.values.len(), self.values.first().map_or(0, Vec::len));
        if let Some((i, r)) = self.values.iter().enumerate().find(|(_, r)| r.len() != cols) {
            return Err(f.bad(format!("row {i} has {} cells where row 0 has {cols}", r.len())));
        }
        for (what, ticks, n) in [("x_ticks", &self.x_ticks, cols), ("y_ticks", &self.y_ticks, rows)] {
            if !ticks.is_empty() && ticks.len() != n {
                return Err(f.bad(format!("{} {what} for {n} {}", ticks.len(), &what[..1])));
            }
        }
        match self.range {
            Some((lo, hi)) if !(usable(lo, false) && usable(hi, false) && lo < hi) => {
                Err(f.bad(format!("range ({lo}, {hi}) must be two finite values, low below high")))
            }
            _ => self.ends().map(|_| ()).ok_or_else(|| f.no_data()),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> DrawResult<DB> {
        let f = self.frame();
        let ((area, w, h), Some((lo, hi))) = (f.area(root, k)?, self.ends()) else { return Ok(()) };
        let (rows, cols, plot_h) = (self.values.len(), self.values[0].len(), h - f.below());
        // The colour bar: a chart of its own right of the plot, its ticks and title on the right.
        let mut bar_axis = Axis::numbers(lo, hi, false, true, (plot_h / 45.0) as usize);
        bar_axis.thin(plot_h, TEXT + 4.0);
        let title = if self.colorbar_label.is_empty() { 0.0 } else { TEXT + 8.0 };
        let (labels, room) = (widest(&bar_axis.labels, TEXT) + 16.0 + title, 38.0);
        let (main, side) = area.split_horizontally(((w - room - labels) * k) as i32);
        let mut bar = ChartBuilder::on(&side);
        bar.margin_left((18.0 * k) as i32)
            .x_label_area_size(f.below() * k)
            .right_y_label_area_size(labels * k);
        let mut bar = bar.build_cartesian_2d(Axis::slots(Vec::new()), bar_axis)?;
        for i in 0..64 {
            let (a, b) = (lo + (hi - lo) * i as f64 / 64.0, lo + (hi - lo) * (i + 1) as f64 / 64.0);
            let strip = viridis((i as f64 + 0.5) / 64.0).filled();
            bar.draw_series([Rectangle::new([(0.0, a), (1.0, b)], strip)])?;
        }
        mesh(&mut bar, &Frame { x_label: "", y_label: &self.colorbar_label, ..f }, k, [false, false])?;
        let (xr, yr) = bar.plotting_area().get_pixel_range();
        let edge = vec![(xr.start, yr.start), (xr.start, yr.end - 1)];
        root.draw(&PathElement::new(edge, AXIS.stroke_width(k as u32)))?;

        // The cells: row r spans rows - r - 1 to rows - r, so that row 0 is at the top.
        let y_names = Self::names(&self.y_ticks, rows).map(|n| fit(&n, TEXT, w * 0.25)).collect::<Vec<_>>();
        let mut ya = Axis::slots(y_names.into_iter().rev().collect());
        ya.thin(plot_h, TEXT + 4.0);
        let left = f.left(widest(&ya.labels, TEXT));
        let (slot, row_h) = ((w - room - labels - left) / cols as f64, plot_h / rows as f64);
        let xa = Axis::slots(slot_labels(Self::names(&self.x_ticks, cols), slot));
        let mut chart = chart_on(&main, (&f, k), (left, 0.0), (xa, ya))?;
        for (r, c) in (0..rows).flat_map(|r| (0..cols).map(move |c| (r, c))) {
            let color = |v: f64| viridis(if hi > lo { (v - lo) / (hi - lo) } else { 0.5 });
            let (fill, text) = match self.values[r][c].filter(|&v| usable(v, false)) {
                Some(v) => (color(v), self.annotate.map(|d| format!("{v:.d$}"))),
                None => (rgb(0xd4d4d4), Some("–".to_string())),
            };
            let (x, y) = (c as f64, (rows - r - 1) as f64);
            chart.draw_series([Rectangle::new([(x, y), (x + 1.0, y + 1.0)], fill.filled())])?;
            // At the larger size that fits the cell, if any, in ink that reads on the fill
            // (perceived brightness by ITU-R BT.601 weights).
            let bright = 0.299 * fill.0 as f64 + 0.587 * fill.1 as f64 + 0.114 * fill.2 as f64 > 140.0;
            let Some((text, size)) = text.and_then(|t| {
                let fits = |s: &f64| width(&t, *s) + 4.0 <= slot && s * 1.2 + 2.0 <= row_h;
                [TEXT, 11.0].into_iter().find(fits).map(|s| (t, s))
            }) else {
                continue;
            };
            let ink =
                style(size * k, if bright { INK } else { WHITE }).pos(Pos::new(HPos::Center, VPos::Center));
            chart.draw_series([Text::new(text, (x + 0.5, y + 0.5), ink)])?;
        }
        mesh(&mut chart, &f, k, [false, false])
    }
}
