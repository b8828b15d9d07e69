//! Axis arithmetic shared by the charts: "nice" tick values (steps of 1, 2 or 5 times a power of
//! ten, or whole decades on a log axis), compact tick labels, the data-to-pixel mapping, and the
//! clipping of lines and polygons to the plot area. [`Axis`] is also a plotters coordinate
//! ([`Ranged`]), so the mesh puts its grid lines and labels where the layout computed them.
//! Clipping is done here because plotters does not clip: a line beyond a fixed range would run
//! over the axis labels.

use std::ops::Range;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};

/// Values beyond this magnitude are treated like non-finite ones: skipped. Their differences
/// would overflow, and no chart in this crate has a reason to show them.
const HUGE: f64 = 1e300;

/// Whether `v` can be placed on an axis (finite, not absurdly large, positive on a log axis).
pub fn usable(v: f64, log: bool) -> bool {
    v.is_finite() && v.abs() <= HUGE && (!log || v > 0.0)
}

/// One axis: its range, its scale and where its ticks go.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    pub ticks: Vec<f64>,
    /// Spacing of the ticks (a factor of ten per decade step on a log axis), which sets how many
    /// decimals the labels need.
    pub step: f64,
    /// The label of each tick; empty for a tick left unlabelled to keep its neighbours readable.
    pub labels: Vec<String>,
    /// Unlabelled values between the ticks that get a faint grid line: 2, 3, ... 9 times each
    /// decade on a log axis with a tick per decade (a log axis is hard to read without them).
    pub minor: Vec<f64>,
}

/// Widens a degenerate range (all values equal) so it can still carry ticks.
fn widen(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    let span = hi - lo;
    if log {
        if hi / lo < 1.0 + 1e-9 {
            return (lo / 10.0, hi * 10.0);
        }
        return (lo, hi);
    }
    let mag = lo.abs().max(hi.abs());
    if span <= mag * 1e-9 || span == 0.0 {
        if mag == 0.0 {
            return (-1.0, 1.0);
        }
        let pad = mag * 0.1;
        return (lo - pad, hi + pad);
    }
    (lo, hi)
}

/// A step of 1, 2 or 5 times a power of ten giving about `target` intervals over `span`.
fn nice_step(span: f64, target: f64) -> f64 {
    let raw = span / target;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let nice = if norm <= 1.0 {
        1.0
    } else if norm <= 2.0 {
        2.0
    } else if norm <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

impl Axis {
    /// An axis covering `[lo, hi]` (in data units, `lo <= hi`, both usable). When `expand`, the
    /// range grows outwards to the nearest ticks, so the axis starts and ends on a labelled value;
    /// otherwise it stays exactly as given (a fixed range the caller asked for).
    pub fn new(lo: f64, hi: f64, log: bool, expand: bool) -> Axis {
        let (lo, hi) = widen(lo, hi, log);
        if log {
            let (a, b) = (lo.log10(), hi.log10());
            // Up to two decades, decades alone would leave two or three labels: tick 1, 2 and 5
            // times each power of ten instead, the range grown to the nearest of them.
            if b - a <= 2.0 + 1e-9 {
                let fine: Vec<f64> = (a.floor() as i32..=b.ceil() as i32)
                    .flat_map(|d| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(d)))
                    .collect();
                let (lo, hi) = if expand {
                    let below = fine.iter().rev().find(|&&v| v <= lo * (1.0 + 1e-9));
                    let above = fine.iter().find(|&&v| v >= hi * (1.0 - 1e-9));
                    (below.copied().unwrap_or(lo), above.copied().unwrap_or(hi))
                } else {
                    (lo, hi)
                };
                let ticks: Vec<f64> =
                    fine.into_iter().filter(|&v| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9)).collect();
                if ticks.len() >= 2 {
                    return Axis::labelled(lo, hi, log, ticks, 10.0);
                }
            }
            let (mut da, mut db) = (a.floor(), b.ceil());
            if !expand {
                da = a.ceil();
                db = b.floor();
            }
            let every = ((db - da) / 8.0).ceil().max(1.0);
            let mut ticks = Vec::new();
            let mut k = (da / every).ceil() * every;
            while k <= db + 1e-9 && ticks.len() < 64 {
                ticks.push(10f64.powf(k));
                k += every;
            }
            let (lo, hi) = if expand { (10f64.powf(da), 10f64.powf(db)) } else { (lo, hi) };
            if ticks.len() < 2 {
                // A fixed range inside one decade: label its ends.
                ticks = vec![lo, hi];
            }
            return Axis::labelled(lo, hi, log, ticks, 10f64.powf(every));
        }
        let step = nice_step(hi - lo, 5.0);
        let (lo, hi) =
            if expand { ((lo / step).floor() * step, (hi / step).ceil() * step) } else { (lo, hi) };
        let (k0, k1) = ((lo / step - 1e-9).ceil(), (hi / step + 1e-9).floor());
        let mut ticks = Vec::new();
        let mut k = k0;
        while k <= k1 && ticks.len() < 64 {
            let v = k * step;
            ticks.push(if v.abs() < step * 1e-9 { 0.0 } else { v });
            k += 1.0;
        }
        Axis::labelled(lo, hi, log, ticks, step)
    }

    fn labelled(lo: f64, hi: f64, log: bool, ticks: Vec<f64>, step: f64) -> Axis {
        let labels = if log {
            // Each decade in the form that is shortest for it (`1e-4`, `0.01`, `100`, `10k`).
            ticks.iter().map(|&v| Format::for_values(&[v], None).format(v)).collect()
        } else {
            let f = Format::for_values(&ticks, Some(step));
            ticks.iter().map(|&v| f.format(v)).collect()
        };
        let minor = if log && step == 10.0 {
            let first = lo.log10().floor() as i32;
            let last = hi.log10().ceil() as i32;
            (first..last)
                .flat_map(|d| (2..10).map(move |m| m as f64 * 10f64.powi(d)))
                .filter(|&v| v > lo && v < hi && !ticks.contains(&v))
                .collect()
        } else {
            Vec::new()
        };
        Axis { lo, hi, log, ticks, step, labels, minor }
    }

    /// An axis over `[lo, hi]` without ticks: the slots of bars, whose labels are the categories.
    pub fn bare(lo: f64, hi: f64) -> Axis {
        Axis { lo, hi, log: false, ticks: Vec::new(), step: 1.0, labels: Vec::new(), minor: Vec::new() }
    }

    /// Blanks labels so that those left are at least `gap` pixels apart when the axis is `length`
    /// pixels long and a label is `widest` pixels wide: every second (third, ...) is kept.
    pub fn thin(&mut self, length: f64, widest: f64, gap: f64) {
        let spacing = self
            .ticks
            .windows(2)
            .map(|w| (self.frac(w[1]) - self.frac(w[0])) * length)
            .fold(f64::MAX, f64::min);
        // The epsilon keeps a spacing of exactly what is needed from counting as too little.
        let every = ((widest + gap) / spacing.max(1.0) - 1e-9).ceil().max(1.0) as usize;
        for (i, l) in self.labels.iter_mut().enumerate() {
            if i % every != 0 {
                l.clear();
            }
        }
    }

    /// Where `v` falls along the axis, 0 at `lo` and 1 at `hi` (outside that for values beyond).
    pub fn frac(&self, v: f64) -> f64 {
        let t = |v: f64| if self.log { v.log10() } else { v };
        let span = t(self.hi) - t(self.lo);
        if span == 0.0 || !span.is_finite() {
            return 0.5;
        }
        (t(v) - t(self.lo)) / span
    }
}

/// The axis as plotters' coordinate: the mesh asks it where values go and which to label.
impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, (a, b): (i32, i32)) -> i32 {
        // Ticks are always inside the range, so this never meets a value that would overflow.
        (a as f64 + self.frac(*v) * (b - a) as f64).round() as i32
    }

    /// The ticks, for the mesh's bold lines; none when it asks for no points (the light lines,
    /// which these charts do without).
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        self.ticks.iter().copied().take(hint.max_num_points()).collect()
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format_ext(&self, v: &f64) -> String {
        self.ticks.iter().position(|t| t == v).map_or_else(String::new, |i| self.labels[i].clone())
    }
}

/// How the numbers of one axis (or one colour bar) are written, chosen once from all of them so
/// that the labels agree: plain decimals from 0.001 up to 9999, with as many decimals as the tick
/// step needs; SI suffixes (`10k`, `2.5M`) from 10 000 up; and `1e-4` style below 0.001.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Format {
    kind: Kind,
    decimals: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Plain,
    Si(f64, &'static str),
    Sci,
}

/// Decimals needed to write multiples of `step` exactly (capped at 6).
fn decimals_for(step: f64) -> usize {
    if !(step.is_finite() && step > 0.0) {
        return 2;
    }
    (0..=6)
        .find(|&d| {
            let scaled = step * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(6)
}

impl Format {
    /// The format for `values`; `step` is their spacing when they are evenly spaced (ticks),
    /// `None` when each value should carry its own decimals (decades, colour bar ends).
    pub fn for_values(values: &[f64], step: Option<f64>) -> Format {
        let max = values.iter().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs()));
        let pick = |div: f64| match step {
            Some(s) => decimals_for(s / div),
            None => values
                .iter()
                .filter(|v| v.is_finite())
                .map(|v| decimals_for(v.abs() / div))
                .max()
                .unwrap_or(0),
        };
        if max >= 1e15 {
            Format { kind: Kind::Sci, decimals: 0 }
        } else if max >= 1e4 {
            let (div, suffix) = if max >= 1e12 {
                (1e12, "T")
            } else if max >= 1e9 {
                (1e9, "G")
            } else if max >= 1e6 {
                (1e6, "M")
            } else {
                (1e3, "k")
            };
            Format { kind: Kind::Si(div, suffix), decimals: pick(div).min(3) }
        } else if max > 0.0 && max < 1e-3 {
            Format { kind: Kind::Sci, decimals: 0 }
        } else {
            Format { kind: Kind::Plain, decimals: pick(1.0).min(6) }
        }
    }

    /// A format with a fixed number of decimals (heat-map annotations).
    pub fn fixed(decimals: usize) -> Format {
        Format { kind: Kind::Plain, decimals: decimals.min(12) }
    }

    /// `v` written in this format.
    pub fn format(&self, v: f64) -> String {
        if !v.is_finite() {
            return "–".to_string();
        }
        let d = self.decimals;
        if v == 0.0 && self.kind != Kind::Plain {
            return "0".to_string();
        }
        let s = match self.kind {
            Kind::Plain => format!("{v:.d$}"),
            Kind::Si(div, suffix) => format!("{:.d$}{suffix}", v / div),
            Kind::Sci => {
                // Rust writes `2.50e-4`; keep the significant digits only.
                let s = format!("{v:.2e}");
                match s.split_once('e') {
                    Some((m, e)) => {
                        let m =
                            if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
                        format!("{m}e{e}")
                    }
                    None => s,
                }
            }
        };
        // "-0.0" reads as a bug; it is zero.
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.' || c.is_alphabetic()) {
            s[1..].to_string()
        } else {
            s
        }
    }
}

/// A rectangle in pixels (the plot area, a cell, a legend box).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    /// Where the ends of an axis along this plot area go: the middles of the frame's lines, which
    /// run just outside the area (so a value at the end of the range sits on the frame).
    pub fn x_span(&self) -> (f64, f64) {
        (self.x0 - 0.5, self.x1 + 0.5)
    }

    /// As [`Rect::x_span`], bottom (low values) first.
    pub fn y_span(&self) -> (f64, f64) {
        (self.y1 + 0.5, self.y0 - 0.5)
    }

    /// The rectangle the spans bound: what lines are cut to.
    pub fn spans(&self) -> Rect {
        Rect { x0: self.x0 - 0.5, y0: self.y0 - 0.5, x1: self.x1 + 0.5, y1: self.y1 + 0.5 }
    }

    /// Whether `(x, y)` lies inside, or within half a pixel of the border.
    pub fn contains(&self, (x, y): (f64, f64)) -> bool {
        let e = 0.5;
        x >= self.x0 - e && x <= self.x1 + e && y >= self.y0 - e && y <= self.y1 + e
    }
}

/// The part of the segment `a`-`b` inside `r` (Liang-Barsky), with the parameters where it
/// enters and leaves (0 and 1 when it does not cross the border).
fn clip_segment(a: (f64, f64), b: (f64, f64), r: &Rect) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - r.x0), (dx, r.x1 - a.0), (-dy, a.1 - r.y0), (dy, r.y1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
            continue;
        }
        let t = q / p;
        if p < 0.0 {
            t0 = t0.max(t);
        } else {
            t1 = t1.min(t);
        }
        if t0 > t1 {
            return None;
        }
    }
    Some((t0, t1))
}

/// Cuts a polyline to the pieces inside `r`.
pub fn clip_polyline(points: &[(f64, f64)], r: &Rect) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let at = |a: (f64, f64), b: (f64, f64), t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
    for seg in points.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        match clip_segment(a, b, r) {
            None => {
                if cur.len() > 1 {
                    out.push(std::mem::take(&mut cur));
                }
                cur.clear();
            }
            Some((t0, t1)) => {
                if t0 > 0.0 || cur.is_empty() {
                    if cur.len() > 1 {
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                    cur.push(at(a, b, t0));
                }
                cur.push(at(a, b, t1));
                if t1 < 1.0 {
                    if cur.len() > 1 {
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.clear();
                }
            }
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Cuts a polygon to `r` (Sutherland-Hodgman); empty when nothing of it is inside.
pub fn clip_polygon(points: &[(f64, f64)], r: &Rect) -> Vec<(f64, f64)> {
    let mut poly = points.to_vec();
    // Each border: the coordinate it bounds (0 = x, 1 = y), where, and which side is inside.
    let borders = [(0, r.x0, true), (0, r.x1, false), (1, r.y0, true), (1, r.y1, false)];
    for (axis, c, above) in borders {
        if poly.is_empty() {
            break;
        }
        let input = std::mem::take(&mut poly);
        let inside = |p: (f64, f64)| {
            let v = if axis == 0 { p.0 } else { p.1 };
            if above {
                v >= c
            } else {
                v <= c
            }
        };
        let cross = |a: (f64, f64), b: (f64, f64)| {
            let (pa, pb) = if axis == 0 { (a.0, b.0) } else { (a.1, b.1) };
            let t = (c - pa) / (pb - pa);
            let p = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if axis == 0 {
                (c, p.1)
            } else {
                (p.0, c)
            }
        };
        for i in 0..input.len() {
            let (prev, cur) = (input[(i + input.len() - 1) % input.len()], input[i]);
            match (inside(prev), inside(cur)) {
                (true, true) => poly.push(cur),
                (true, false) => poly.push(cross(prev, cur)),
                (false, true) => {
                    poly.push(cross(prev, cur));
                    poly.push(cur);
                }
                (false, false) => {}
            }
        }
    }
    if poly.len() < 3 {
        poly.clear();
    }
    poly
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_ticks_are_nice() {
        let a = Axis::new(0.0, 0.93, false, true);
        assert_eq!((a.lo, a.hi), (0.0, 1.0));
        assert_eq!(a.labels, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let a = Axis::new(3.0, 487.0, false, true);
        assert_eq!(a.labels, ["0", "100", "200", "300", "400", "500"]);
        let a = Axis::new(-0.3, 0.3, false, true);
        assert!(a.labels.contains(&"0.0".to_string()), "{:?}", a.labels);
        let a = Axis::new(0.0, 48_000.0, false, true);
        assert_eq!(a.labels, ["0", "10k", "20k", "30k", "40k", "50k"]);
        let a = Axis::new(0.0, 2.5e6, false, true);
        assert_eq!(a.labels, ["0", "0.5M", "1.0M", "1.5M", "2.0M", "2.5M"]);
    }

    #[test]
    fn report_degenerate_ranges_still_have_ticks() {
        for (lo, hi) in [(0.0, 0.0), (5.0, 5.0), (-2.0, -2.0), (1e-9, 1e-9), (1e200, 1e200)] {
            let a = Axis::new(lo, hi, false, true);
            assert!(a.lo < a.hi && a.ticks.len() >= 2, "{lo}: {a:?}");
            assert!(a.ticks.iter().all(|t| t.is_finite()));
        }
        let a = Axis::new(100.0, 100.0, true, true);
        assert_eq!(a.labels, ["10", "20", "50", "100", "200", "500", "1000"]);
    }

    #[test]
    fn report_log_ticks_are_decades() {
        let a = Axis::new(3.0, 4000.0, true, true);
        assert_eq!(a.labels, ["1", "10", "100", "1000", "10k"]);
        // Two decades or less: 1-2-5 ticks, the range grown to them, 3, 4, 6 ... as minor lines.
        let a = Axis::new(120.0, 310.0, true, true);
        assert_eq!((a.lo, a.hi), (100.0, 500.0));
        assert_eq!(a.labels, ["100", "200", "500"]);
        assert_eq!(a.minor, [300.0, 400.0]);
        let a = Axis::new(0.0021, 0.04, true, false);
        assert_eq!(a.labels, ["0.005", "0.01", "0.02"]);
        let a = Axis::new(1e-5, 1.0, true, true);
        assert_eq!(a.labels, ["1e-5", "1e-4", "0.001", "0.01", "0.1", "1"]);
        assert_eq!(a.minor.len(), 8 * 5, "2..9 in each of the five decades");
        let a = Axis::new(1e-30, 1e30, true, true);
        assert!(a.ticks.len() <= 9, "{:?}", a.ticks);
        assert!(a.minor.is_empty(), "ticks every few decades have no minor lines");
    }

    #[test]
    fn report_thinning_keeps_every_kth_label() {
        let mut a = Axis::new(0.0, 10.0, false, true);
        assert_eq!(a.labels.len(), 6);
        a.thin(100.0, 30.0, 10.0);
        assert_eq!(a.labels, ["0", "", "4", "", "8", ""]);
        assert_eq!(a.format_ext(&4.0), "4");
        assert_eq!(a.format_ext(&3.0), "", "not a tick");
    }

    #[test]
    fn report_fixed_range_is_kept() {
        let a = Axis::new(0.0, 1.05, false, false);
        assert_eq!((a.lo, a.hi), (0.0, 1.05));
        assert_eq!(*a.ticks.last().unwrap(), 1.0);
    }

    #[test]
    fn report_format_is_compact() {
        assert_eq!(Format::for_values(&[2.5e-4], None).format(2.5e-4), "2.5e-4");
        assert_eq!(Format::for_values(&[-0.0], Some(0.5)).format(-0.0), "0.0");
        assert_eq!(Format::fixed(2).format(0.956), "0.96");
        assert_eq!(Format::fixed(2).format(f64::NAN), "–");
    }

    #[test]
    fn report_clipping() {
        let r = Rect { x0: 0.0, y0: 0.0, x1: 10.0, y1: 10.0 };
        let parts = clip_polyline(&[(-5.0, 5.0), (5.0, 5.0), (5.0, 20.0), (8.0, 20.0), (8.0, 5.0)], &r);
        assert_eq!(parts, vec![vec![(0.0, 5.0), (5.0, 5.0), (5.0, 10.0)], vec![(8.0, 10.0), (8.0, 5.0)]]);
        let poly = clip_polygon(&[(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)], &r);
        assert_eq!(poly.len(), 4);
        assert!(poly.iter().all(|p| r.contains(*p)));
        assert!(clip_polygon(&[(20.0, 20.0), (30.0, 20.0), (30.0, 30.0)], &r).is_empty());
    }
}
