//! Charts of `(x, y)` points: [`LineChart`] (joined points, optional confidence bands and
//! markers; learning curves, time against width) and [`ScatterChart`] (unjoined, optionally
//! labelled points). Both are laid out by one function into an [`XyPlan`] in chart pixels.

use plotters::coord::Shift;
use plotters::drawing::DrawingArea;
use plotters::element::{Circle, DashedPathElement, PathElement, Polygon};
use plotters::prelude::DrawingBackend;
use plotters::style::text_anchor::HPos;
use plotters::style::{Color, RGBColor, WHITE};

use super::axis::{clip_polygon, clip_polyline, usable, Axis, Rect};
use super::frame::{draw_box, mesh, place, Frame, PAD, TICK_ROW};
use super::legend::{Entry, Legend, LegendBox, Swatch};
use super::render::{self, DrawResult, Plan, Target};
use super::style::{series_style, INK};
use super::text::{fit, widest, width, Label, CAP, TEXT};
use super::{Chart, DEFAULT_HEIGHT, DEFAULT_WIDTH};
use crate::Result;

/// Opacity of a confidence band.
const BAND_ALPHA: f64 = 0.22;
const LINE_W: f64 = 2.0;
const DASH: f64 = 6.0;
const MARKER_R: f64 = 3.5;

/// One line of a [`LineChart`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; a series with an empty name is left out of the legend.
    pub name: String,
    /// `(x, y)` points, joined in the order given; a non-finite point breaks the line.
    pub points: Vec<(f64, f64)>,
    /// Optional shaded band, `(y_lo, y_hi)` for each point (a confidence interval); empty for
    /// none, otherwise as long as `points`.
    pub band: Vec<(f64, f64)>,
    /// Colour; `None` takes the next palette colour.
    pub color: Option<RGBColor>,
    /// Draw the line dashed.
    pub dashed: bool,
}

impl Series {
    /// A solid line in the next palette colour, without a band.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, ..Default::default() }
    }

    /// The series with a shaded band, `(y_lo, y_hi)` per point.
    #[cfg_attr(
        not(test),
        allow(dead_code, reason = "no report draws a scatter chart or a band yet; the unit tests do")
    )]
    pub fn with_band(mut self, band: Vec<(f64, f64)>) -> Self {
        self.band = band;
        self
    }
}

/// Lines of `(x, y)` points, each with an optional shaded band: learning curves, time or R² as a
/// function of width.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    /// Title over the plot; also how errors name the chart.
    pub title: String,
    /// Title of the x axis.
    pub x_label: String,
    /// Title of the y axis.
    pub y_label: String,
    /// The lines, drawn in order (later ones on top).
    pub series: Vec<Series>,
    /// Logarithmic x axis (points with x <= 0 are skipped).
    pub log_x: bool,
    /// Logarithmic y axis (points and band ends <= 0 are skipped).
    pub log_y: bool,
    /// Fixed x range; `None` fits the data, rounded out to ticks.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data and bands, rounded out to ticks. Lines beyond it are
    /// cut at the plot's edge.
    pub y_range: Option<(f64, f64)>,
    /// A disc at every point (a run of a single point always gets one, to be visible).
    pub markers: bool,
    /// Where the legend goes.
    pub legend: Legend,
    /// Width in pixels (200 to 8192).
    pub width: u32,
    /// Height in pixels (150 to 8192).
    pub height: u32,
}

impl Default for LineChart {
    fn default() -> Self {
        LineChart {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            log_x: false,
            log_y: false,
            x_range: None,
            y_range: None,
            markers: false,
            legend: Legend::default(),
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
        }
    }
}

/// One set of points of a [`ScatterChart`].
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(
    not(test),
    allow(dead_code, reason = "no report draws a scatter chart or a band yet; the unit tests do")
)]
pub struct ScatterSeries {
    /// Legend text; empty leaves the set out of the legend.
    pub name: String,
    /// `(x, y)` points; non-finite ones are skipped.
    pub points: Vec<(f64, f64)>,
    /// Text written beside each point; empty for none, otherwise as long as `points` (an empty
    /// string leaves that point unlabelled).
    pub labels: Vec<String>,
    /// Colour; `None` takes the next palette colour.
    pub color: Option<RGBColor>,
}

#[cfg_attr(
    not(test),
    allow(dead_code, reason = "no report draws a scatter chart or a band yet; the unit tests do")
)]
impl ScatterSeries {
    /// Unlabelled points in the next palette colour.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        ScatterSeries { name: name.into(), points, ..Default::default() }
    }

    /// The series with a label per point.
    pub fn with_labels(mut self, labels: Vec<String>) -> Self {
        self.labels = labels;
        self
    }
}

/// Unjoined points, optionally labelled one by one.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    not(test),
    allow(dead_code, reason = "no report draws a scatter chart or a band yet; the unit tests do")
)]
pub struct ScatterChart {
    /// Title over the plot; also how errors name the chart.
    pub title: String,
    /// Title of the x axis.
    pub x_label: String,
    /// Title of the y axis.
    pub y_label: String,
    /// The sets of points, drawn in order.
    pub series: Vec<ScatterSeries>,
    /// Logarithmic x axis (points with x <= 0 are skipped).
    pub log_x: bool,
    /// Logarithmic y axis (points with y <= 0 are skipped).
    pub log_y: bool,
    /// Fixed x range; `None` fits the data, rounded out to ticks.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data, rounded out to ticks.
    pub y_range: Option<(f64, f64)>,
    /// Where the legend goes.
    pub legend: Legend,
    /// Width in pixels (200 to 8192).
    pub width: u32,
    /// Height in pixels (150 to 8192).
    pub height: u32,
}

impl Default for ScatterChart {
    fn default() -> Self {
        ScatterChart {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            log_x: false,
            log_y: false,
            x_range: None,
            y_range: None,
            legend: Legend::default(),
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
        }
    }
}

/// What the line and scatter layouts share: a series reduced to what gets drawn.
struct XySeries<'a> {
    name: &'a str,
    points: &'a [(f64, f64)],
    band: &'a [(f64, f64)],
    labels: &'a [String],
    color: RGBColor,
    dashed: bool,
    line: bool,
    markers: bool,
}

struct XyChart<'a> {
    frame: Frame<'a>,
    series: Vec<XySeries<'a>>,
    log_x: bool,
    log_y: bool,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    legend: Legend,
}

impl LineChart {
    fn plan(&self) -> Result<XyPlan> {
        let series = self
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let (color, auto_dash) = series_style(i, s.color);
                XySeries {
                    name: &s.name,
                    points: &s.points,
                    band: &s.band,
                    labels: &[],
                    color,
                    dashed: s.dashed || auto_dash,
                    line: true,
                    markers: self.markers,
                }
            })
            .collect();
        plan(&XyChart {
            frame: Frame {
                kind: "line chart",
                title: &self.title,
                x_label: &self.x_label,
                y_label: &self.y_label,
                width: self.width,
                height: self.height,
            },
            series,
            log_x: self.log_x,
            log_y: self.log_y,
            x_range: self.x_range,
            y_range: self.y_range,
            legend: self.legend,
        })
    }
}

impl Chart for LineChart {
    fn to_svg(&self) -> Result<String> {
        render::svg(&self.plan()?)
    }

    fn to_png(&self) -> Result<Vec<u8>> {
        render::png(&self.plan()?)
    }
}

#[cfg_attr(
    not(test),
    allow(dead_code, reason = "no report draws a scatter chart or a band yet; the unit tests do")
)]
impl ScatterChart {
    fn plan(&self) -> Result<XyPlan> {
        let series = self
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| XySeries {
                name: &s.name,
                points: &s.points,
                band: &[],
                labels: &s.labels,
                color: series_style(i, s.color).0,
                dashed: false,
                line: false,
                markers: true,
            })
            .collect();
        plan(&XyChart {
            frame: Frame {
                kind: "scatter chart",
                title: &self.title,
                x_label: &self.x_label,
                y_label: &self.y_label,
                width: self.width,
                height: self.height,
            },
            series,
            log_x: self.log_x,
            log_y: self.log_y,
            x_range: self.x_range,
            y_range: self.y_range,
            legend: self.legend,
        })
    }
}

impl Chart for ScatterChart {
    fn to_svg(&self) -> Result<String> {
        render::svg(&self.plan()?)
    }

    fn to_png(&self) -> Result<Vec<u8>> {
        render::png(&self.plan()?)
    }
}

/// Checks a fixed range the caller gave: finite, increasing, positive on a log axis.
pub(crate) fn check_range(frame: &Frame, which: &str, r: Option<(f64, f64)>, log: bool) -> Result<()> {
    match r {
        Some((lo, hi)) if !(usable(lo, log) && usable(hi, log) && lo < hi) => Err(frame.bad(format!(
            "{which} ({lo}, {hi}) must be two finite values, low below high{}",
            if log { ", both positive on a log axis" } else { "" }
        ))),
        _ => Ok(()),
    }
}

/// Smallest and largest of the values, if any.
pub(crate) fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// The axis for data spanning `data`, or exactly the fixed range when there is one.
pub(crate) fn axis_for(data: (f64, f64), fixed: Option<(f64, f64)>, log: bool) -> Axis {
    match fixed {
        Some((lo, hi)) => Axis::new(lo, hi, log, false),
        None => Axis::new(data.0, data.1, log, true),
    }
}

/// A stretch of a line between gaps and cuts.
#[derive(Debug)]
struct Piece {
    points: Vec<(f64, f64)>,
    color: RGBColor,
    dashed: bool,
}

/// A line chart or scatter chart laid out, in chart pixels.
#[derive(Debug)]
pub(crate) struct XyPlan {
    name: String,
    size: (u32, u32),
    plot: Rect,
    x: Axis,
    y: Axis,
    /// Band polygons, already cut to the plot.
    bands: Vec<(Vec<(f64, f64)>, RGBColor)>,
    /// Line pieces, already cut to the plot.
    lines: Vec<Piece>,
    marks: Vec<((f64, f64), RGBColor)>,
    /// Point labels, then the titles.
    labels: Vec<Label>,
    legend: Option<LegendBox>,
}

fn plan(c: &XyChart) -> Result<XyPlan> {
    let f = &c.frame;
    f.check()?;
    check_range(f, "x_range", c.x_range, c.log_x)?;
    check_range(f, "y_range", c.y_range, c.log_y)?;
    for s in &c.series {
        for (what, n) in [("band values", s.band.len()), ("labels", s.labels.len())] {
            if n != 0 && n != s.points.len() {
                return Err(f.bad(format!(
                    "series \"{}\" has {n} {what} for {} points",
                    s.name,
                    s.points.len()
                )));
            }
        }
    }
    let ok = |(x, y): (f64, f64)| usable(x, c.log_x) && usable(y, c.log_y);
    let points = || c.series.iter().flat_map(|s| s.points.iter().copied().filter(|&p| ok(p)));
    let xs = extent(points().map(|p| p.0)).ok_or_else(|| f.no_data())?;
    let band_ends = c.series.iter().flat_map(|s| {
        s.band.iter().zip(s.points).filter(|(_, p)| usable(p.0, c.log_x)).flat_map(|(&(lo, hi), _)| [lo, hi])
    });
    let ys = extent(points().map(|p| p.1).chain(band_ends.filter(|&v| usable(v, c.log_y))))
        .ok_or_else(|| f.no_data())?;
    let (mut xa, mut ya) = (axis_for(xs, c.x_range, c.log_x), axis_for(ys, c.y_range, c.log_y));

    let entries = c
        .series
        .iter()
        .map(|s| Entry {
            name: s.name.to_string(),
            color: s.color,
            swatch: if s.line {
                Swatch::Line { dashed: s.dashed, marker: s.markers }
            } else {
                Swatch::Marker
            },
        })
        .collect();
    let (w, h) = (f.width as f64, f.height as f64);
    let mut legend = LegendBox::new(entries, c.legend, w, h);
    let outside = legend.as_ref().filter(|_| c.legend == Legend::Outside).map_or(0.0, |l| l.outside_width());
    // The last x label is centred on the right edge; leave room for its half.
    let last_half = xa.labels.last().map_or(0.0, |l| width(l, TEXT) / 2.0 - PAD + 2.0);
    let plot = f.plot_area(widest(&ya.labels, TEXT), outside.max(last_half), TICK_ROW);
    xa.thin(plot.x1 - plot.x0, widest(&xa.labels, TEXT), 14.0);
    ya.thin(plot.y1 - plot.y0, CAP * TEXT, 8.0);

    let ((x0, x1), (y0, y1), clip) = (plot.x_span(), plot.y_span(), plot.spans());
    let to_px = |(x, y): (f64, f64)| (place(&xa, x, x0, x1), place(&ya, y, y0, y1));
    let mut bands = Vec::new();
    for ser in c.series.iter().filter(|s| !s.band.is_empty()) {
        for run in runs(ser.points.len(), |i| {
            let ((x, _), (lo, hi)) = (ser.points[i], ser.band[i]);
            usable(x, c.log_x) && usable(lo, c.log_y) && usable(hi, c.log_y)
        }) {
            let upper = run.clone().map(|i| to_px((ser.points[i].0, ser.band[i].1)));
            let lower = run.rev().map(|i| to_px((ser.points[i].0, ser.band[i].0)));
            let poly = clip_polygon(&upper.chain(lower).collect::<Vec<_>>(), &clip);
            if !poly.is_empty() {
                bands.push((poly, ser.color));
            }
        }
    }
    let (mut lines, mut marks, mut labels) = (Vec::new(), Vec::new(), Vec::new());
    for ser in &c.series {
        for run in runs(ser.points.len(), |i| ok(ser.points[i])) {
            if ser.line && run.len() > 1 {
                let line: Vec<(f64, f64)> = run.clone().map(|i| to_px(ser.points[i])).collect();
                lines.extend(clip_polyline(&line, &clip).into_iter().map(|points| Piece {
                    points,
                    color: ser.color,
                    dashed: ser.dashed,
                }));
            }
            if !(ser.markers || run.len() == 1) {
                continue;
            }
            for i in run {
                let p = to_px(ser.points[i]);
                if clip.contains(p) {
                    marks.push((p, ser.color));
                    if let Some(label) = ser.labels.get(i).filter(|l| !l.is_empty()) {
                        labels.push(point_label(&plot, p, label));
                    }
                }
            }
        }
    }
    if let Some(l) = &mut legend {
        let mut samples: Vec<(f64, f64)> = lines.iter().flat_map(|p| sample(&p.points)).collect();
        samples.extend(marks.iter().map(|(p, _)| *p));
        samples.extend(labels.iter().map(|l| l.at));
        l.place(&plot, c.legend, &samples);
    }
    labels.extend(f.titles(&plot));
    Ok(XyPlan {
        name: f.name(),
        size: (f.width, f.height),
        plot,
        x: xa,
        y: ya,
        bands,
        lines,
        marks,
        labels,
        legend,
    })
}

/// Points every 4 pixels along a polyline: what a legend placed over it would hide.
pub(crate) fn sample(line: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for seg in line.windows(2) {
        let ((x0, y0), (x1, y1)) = (seg[0], seg[1]);
        let n = ((x1 - x0).hypot(y1 - y0) / 4.0).ceil().clamp(1.0, 4096.0) as usize;
        out.extend((0..=n).map(|k| {
            let t = k as f64 / n as f64;
            (x0 + t * (x1 - x0), y0 + t * (y1 - y0))
        }));
    }
    out
}

/// A point's label above and to the right of it, or wherever on the other side keeps it inside
/// the plot area.
fn point_label(plot: &Rect, (x, y): (f64, f64), label: &str) -> Label {
    let label = fit(label, TEXT, (plot.x1 - plot.x0) / 2.0);
    let w = width(&label, TEXT);
    let (lx, h) = if x + 7.0 + w <= plot.x1 - 2.0 { (x + 7.0, HPos::Left) } else { (x - 7.0, HPos::Right) };
    let cap = CAP * TEXT;
    let ly = if y - 6.0 - cap >= plot.y0 + 2.0 { y - 6.0 } else { y + 6.0 + cap };
    Label::new(label, (lx, ly), h, INK)
}

/// The maximal runs of consecutive indices in `0..n` for which `keep` holds.
fn runs(n: usize, keep: impl Fn(usize) -> bool) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for i in 0..=n {
        match (start, i < n && keep(i)) {
            (None, true) => start = Some(i),
            (Some(a), false) => {
                out.push(a..i);
                start = None;
            }
            _ => {}
        }
    }
    out
}

impl Plan for XyPlan {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, t: Target) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        mesh(root, t, &self.plot, self.size, &self.x, &self.y)?;
        let px = |pts: &[(f64, f64)]| pts.iter().map(|&p| t.at(p)).collect::<Vec<_>>();
        // Bands first, all of them, so that every line is drawn over every band.
        for (poly, color) in &self.bands {
            root.draw(&Polygon::new(px(poly), color.mix(BAND_ALPHA).filled()))?;
        }
        for p in &self.lines {
            let style = p.color.stroke_width(t.stroke(LINE_W));
            if p.dashed {
                root.draw(&DashedPathElement::new(px(&p.points), t.px(DASH), t.px(DASH), style))?;
            } else {
                root.draw(&PathElement::new(px(&p.points), style))?;
            }
        }
        for (p, color) in &self.marks {
            root.draw(&Circle::new(t.at(*p), t.px(MARKER_R), color.filled()))?;
        }
        draw_box(root, t, &self.plot)?;
        self.labels.iter().try_for_each(|l| l.draw(root, t))?;
        self.legend.as_ref().map_or(Ok(()), |l| l.draw(root, t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_runs_split_at_gaps() {
        let keep = [true, true, false, true, false, false, true];
        assert_eq!(runs(keep.len(), |i| keep[i]), vec![0..2, 3..4, 6..7]);
        assert!(runs(0, |_| true).is_empty());
    }
}
