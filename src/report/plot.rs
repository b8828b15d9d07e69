//! Charts for reports: line charts with confidence bands, scatter plots, grouped bar charts and
//! heat maps, written as SVG and PNG without any plotting dependency.
//!
//! Each chart is laid out once into a [`Scene`] (a display list of rectangles, polylines,
//! polygons, discs and text); the SVG writer and the PNG rasteriser both draw that same list, so
//! the two files show the same picture. PNG text uses a built-in 5x7 bitmap font drawn at twice
//! its size; SVG text uses a monospace font of the same advance, so labels fit in both.
//!
//! Ticks fall on 1-2-5 steps (whole decades on a log axis) and are written compactly: plain
//! decimals from 0.001 to 9999, `10k` / `2.5M` above, `1e-4` below. Non-finite values (and, on
//! a log axis, values that are not positive) are skipped, breaking the line where they sit; a
//! chart with nothing left to draw is an [`Error::InvalidSetting`] naming it.
//!
//! ```
//! use mazerl::report::{Chart, LineChart, Series};
//!
//! let episodes: Vec<f64> = (1..=50).map(f64::from).collect();
//! let mean: Vec<(f64, f64)> = episodes.iter().map(|&e| (e, 400.0 / e + 20.0)).collect();
//! let ci: Vec<(f64, f64)> = mean.iter().map(|&(_, y)| (y * 0.9, y * 1.1)).collect();
//! let chart = LineChart {
//!     title: "Learning curve, case 3".into(),
//!     x_label: "episode".into(),
//!     y_label: "steps per episode".into(),
//!     series: vec![Series::new("Q-learning", mean).with_band(ci)],
//!     ..Default::default()
//! };
//! let svg = chart.to_svg()?;
//! assert!(svg.starts_with("<svg"));
//! let png = chart.to_png()?;
//! assert_eq!(&png[1..4], b"PNG");
//! // chart.save(Path::new("out/learning-curve"))? writes out/learning-curve.svg and .png.
//! # Ok::<(), mazerl::Error>(())
//! ```

use std::path::Path;

use super::axis::{clip_polygon, clip_polyline, usable, Axis, Rect};
use super::layout::{self, place, widest, Entry, Frame, LegendBox, Swatch, INK, PAD, TEXT, WHITE};
use super::scene::{fit_text, text_width, Anchor, Prim, Rgb, Scene, PALETTE};
use crate::{Error, Result};

/// Default chart width, in pixels.
pub const DEFAULT_WIDTH: u32 = 800;
/// Default chart height, in pixels.
pub const DEFAULT_HEIGHT: u32 = 500;

/// Opacity of a confidence band (out of 255).
const BAND_ALPHA: u8 = 56;
const LINE_W: f64 = 2.0;
const DASH: f64 = 6.0;
const MARKER_R: f64 = 3.5;

/// Something that can be drawn: every chart type here.
pub trait Chart {
    /// Lays the chart out into its display list; errors name the chart and what is wrong.
    fn scene(&self) -> Result<Scene>;

    /// The chart as an SVG document.
    fn to_svg(&self) -> Result<String> {
        Ok(self.scene()?.to_svg())
    }

    /// The chart as PNG bytes (8-bit RGB).
    fn to_png(&self) -> Result<Vec<u8>> {
        self.scene()?.to_png()
    }

    /// Writes `<stem>.svg` and `<stem>.png` (the suffixes are appended, so `fig.v2` gives
    /// `fig.v2.svg`), creating the parent folder when it is missing.
    fn save(&self, stem: &Path) -> Result<()> {
        let scene = self.scene()?;
        let with = |ext: &str| {
            let mut s = stem.as_os_str().to_owned();
            s.push(ext);
            std::path::PathBuf::from(s)
        };
        if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        let svg = with(".svg");
        std::fs::write(&svg, scene.to_svg()).map_err(|e| Error::io(&svg, e))?;
        let png = with(".png");
        std::fs::write(&png, scene.to_png()?).map_err(|e| Error::io(&png, e))?;
        Ok(())
    }
}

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

/// The colour of series `i` when it has none of its own, and whether it is dashed to tell it
/// from an earlier series of the same colour.
pub(crate) fn series_style(i: usize, color: Option<Rgb>) -> (Rgb, bool) {
    (color.unwrap_or(PALETTE[i % PALETTE.len()]), i >= PALETTE.len() && color.is_none())
}

/// One line of a [`LineChart`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; a series with an empty name is left out of the legend.
    pub name: String,
    /// `(x, y)` points, joined in the order given.
    pub points: Vec<(f64, f64)>,
    /// Optional shaded band, `(y_lo, y_hi)` for each point (a confidence interval); empty for
    /// none, otherwise as long as `points`.
    pub band: Vec<(f64, f64)>,
    /// Colour; `None` takes the next palette colour.
    pub color: Option<Rgb>,
    /// Draw the line dashed.
    pub dashed: bool,
}

impl Series {
    /// A solid line in the next palette colour, without a band.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, ..Default::default() }
    }

    /// The series with a shaded band, `(y_lo, y_hi)` per point.
    pub fn with_band(mut self, band: Vec<(f64, f64)>) -> Self {
        self.band = band;
        self
    }
}

/// Lines of `(x, y)` points, each with an optional shaded band: learning curves, time or R² as a
/// function of width.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Logarithmic x axis (points with x <= 0 are skipped).
    pub log_x: bool,
    /// Logarithmic y axis (points and band ends <= 0 are skipped).
    pub log_y: bool,
    /// Fixed x range; `None` fits the data, rounded out to ticks.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data and bands, rounded out to ticks.
    pub y_range: Option<(f64, f64)>,
    /// A disc at every point (a run of a single point always gets one, to be visible).
    pub markers: bool,
    pub legend: Legend,
    pub width: u32,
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
pub struct ScatterSeries {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Text written beside each point; empty for none, otherwise as long as `points` (an empty
    /// string leaves that point unlabelled).
    pub labels: Vec<String>,
    pub color: Option<Rgb>,
}

impl ScatterSeries {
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
pub struct ScatterChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<ScatterSeries>,
    pub log_x: bool,
    pub log_y: bool,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    pub legend: Legend,
    pub width: u32,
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
    color: Rgb,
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

impl Chart for LineChart {
    fn scene(&self) -> Result<Scene> {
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
        layout_xy(&XyChart {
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

impl Chart for ScatterChart {
    fn scene(&self) -> Result<Scene> {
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
        layout_xy(&XyChart {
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

/// Smallest and largest of the usable values, if any.
pub(crate) fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

fn layout_xy(c: &XyChart) -> Result<Scene> {
    let f = &c.frame;
    f.check_size()?;
    check_range(f, "x_range", c.x_range, c.log_x)?;
    check_range(f, "y_range", c.y_range, c.log_y)?;
    for s in &c.series {
        if !s.band.is_empty() && s.band.len() != s.points.len() {
            return Err(f.bad(format!(
                "series \"{}\" has {} band values for {} points",
                s.name,
                s.band.len(),
                s.points.len()
            )));
        }
        if !s.labels.is_empty() && s.labels.len() != s.points.len() {
            return Err(f.bad(format!(
                "series \"{}\" has {} labels for {} points",
                s.name,
                s.labels.len(),
                s.points.len()
            )));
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
    let xa = match c.x_range {
        Some((lo, hi)) => Axis::new(lo, hi, c.log_x, false),
        None => Axis::new(xs.0, xs.1, c.log_x, true),
    };
    let ya = match c.y_range {
        Some((lo, hi)) => Axis::new(lo, hi, c.log_y, false),
        None => Axis::new(ys.0, ys.1, c.log_y, true),
    };
    let (x_labels, y_labels) = (xa.labels(), ya.labels());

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
    let legend = LegendBox::new(entries, c.legend, w, h);
    let outside = legend.as_ref().filter(|_| c.legend == Legend::Outside).map_or(0.0, |l| l.outside_width());
    // The last x label is centred on the right edge; leave room for its half.
    let right = outside.max(x_labels.last().map_or(0.0, |l| widest(std::slice::from_ref(l)) / 2.0 - PAD));
    let plot = f.plot_area(widest(&y_labels), right);

    let mut s = Scene::new(f.width, f.height);
    s.rect(0.0, 0.0, w, h, WHITE);
    layout::draw_y_axis(&mut s, &plot, &ya, &y_labels);
    layout::draw_x_axis(&mut s, &plot, &xa, &x_labels);

    let to_px = |(x, y): (f64, f64)| (place(&xa, x, plot.x0, plot.x1), place(&ya, y, plot.y1, plot.y0));
    let data_from = s.items.len();
    // Bands first, all of them, so that every line is drawn over every band.
    for ser in c.series.iter().filter(|s| !s.band.is_empty()) {
        s.group("band");
        for run in runs(ser.points.len(), |i| {
            let ((x, _), (lo, hi)) = (ser.points[i], ser.band[i]);
            usable(x, c.log_x) && usable(lo, c.log_y) && usable(hi, c.log_y)
        }) {
            let upper = run.clone().map(|i| to_px((ser.points[i].0, ser.band[i].1)));
            let lower = run.rev().map(|i| to_px((ser.points[i].0, ser.band[i].0)));
            let poly = clip_polygon(&upper.chain(lower).collect::<Vec<_>>(), &plot);
            if !poly.is_empty() {
                s.push(Prim::Polygon { points: poly, fill: ser.color, alpha: BAND_ALPHA });
            }
        }
        s.end_group();
    }
    for ser in &c.series {
        s.group("series");
        let mut marks = Vec::new();
        for run in runs(ser.points.len(), |i| ok(ser.points[i])) {
            if ser.line && run.len() > 1 {
                let line: Vec<(f64, f64)> = run.clone().map(|i| to_px(ser.points[i])).collect();
                for piece in clip_polyline(&line, &plot) {
                    s.push(Prim::Polyline {
                        points: piece,
                        color: ser.color,
                        width: LINE_W,
                        dash: ser.dashed.then_some(DASH),
                    });
                }
            }
            if ser.markers || run.len() == 1 {
                marks.extend(run);
            }
        }
        for i in marks {
            let (x, y) = to_px(ser.points[i]);
            if plot.contains((x, y)) {
                s.push(Prim::Circle { cx: x, cy: y, r: MARKER_R, fill: ser.color });
                if let Some(label) = ser.labels.get(i).filter(|l| !l.is_empty()) {
                    point_label(&mut s, &plot, (x, y), label);
                }
            }
        }
        s.end_group();
    }
    layout::draw_box(&mut s, &plot);
    if let Some(l) = &legend {
        l.place(&mut s, &plot, c.legend, data_from);
    }
    f.draw_titles(&mut s, &plot);
    Ok(s)
}

/// Writes a point's label above and to the right of it, or wherever on the other side keeps it
/// inside the plot area.
fn point_label(s: &mut Scene, plot: &Rect, (x, y): (f64, f64), label: &str) {
    let label = fit_text(label, 2, (plot.x1 - plot.x0) / 2.0);
    let w = text_width(&label, 2);
    let (lx, anchor) =
        if x + 7.0 + w <= plot.x1 - 2.0 { (x + 7.0, Anchor::Start) } else { (x - 7.0, Anchor::End) };
    let ly = if y - 6.0 - TEXT >= plot.y0 + 2.0 { y - 6.0 } else { y + 6.0 + TEXT };
    s.text(lx.round(), ly.round(), label, anchor, INK);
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

/// One group of bars of a [`BarChart`]: a value (and optionally an error) per category.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BarGroup {
    pub name: String,
    /// One value per category; a non-finite value leaves its bar out.
    pub values: Vec<f64>,
    /// Half-length of an error bar per category (drawn as value ± error); empty for none.
    pub errors: Vec<f64>,
    pub color: Option<Rgb>,
}

impl BarGroup {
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
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub categories: Vec<String>,
    pub groups: Vec<BarGroup>,
    /// Fixed y range; `None` fits zero, the values and their error bars, rounded out to ticks.
    pub y_range: Option<(f64, f64)>,
    pub legend: Legend,
    pub width: u32,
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

impl Chart for BarChart {
    fn scene(&self) -> Result<Scene> {
        super::bar::layout(self)
    }
}

/// A matrix of values shown as coloured cells (viridis), e.g. convergence rate over alpha and
/// gamma. Row 0 is drawn at the top, as a table reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Column labels (x); empty for the column numbers, otherwise one per column.
    pub x_ticks: Vec<String>,
    /// Row labels (y); empty for the row numbers, otherwise one per row.
    pub y_ticks: Vec<String>,
    /// Rows of cells, all the same length; `None` (or a non-finite value) is a grey cell marked
    /// "–".
    pub values: Vec<Vec<Option<f64>>>,
    /// Values mapped to the ends of the colour map; `None` uses the data's minimum and maximum.
    pub range: Option<(f64, f64)>,
    /// Write each cell's value with this many decimals (where it fits in the cell).
    pub annotate: Option<usize>,
    /// Label beside the colour bar.
    pub colorbar_label: String,
    pub width: u32,
    pub height: u32,
}

impl Default for Heatmap {
    fn default() -> Self {
        Heatmap {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            x_ticks: Vec::new(),
            y_ticks: Vec::new(),
            values: Vec::new(),
            range: None,
            annotate: None,
            colorbar_label: String::new(),
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
        }
    }
}

impl Chart for Heatmap {
    fn scene(&self) -> Result<Scene> {
        super::heatmap::layout(self)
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

    #[test]
    fn report_auto_dash_after_palette() {
        assert_eq!(series_style(0, None), (PALETTE[0], false));
        assert_eq!(series_style(8, None), (PALETTE[0], true));
        assert_eq!(series_style(8, Some(Rgb(1, 2, 3))), (Rgb(1, 2, 3), false));
    }
}
