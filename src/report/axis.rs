//! An axis as a plotters coordinate: plotters' linear or log mapping with ticks that read well
//! (plotters' 1-2-5 key points, the range rounded out to them; on a log axis decades, or 1-2-5
//! within two decades or so, the other multiples as faint lines), compact labels (`0.25`,
//! `10k`, `1e-4`), category slots; and the cutting of lines at the plot's edge.

use std::ops::Range;

use plotters::coord::combinators::{IntoLogRange, LogCoord};
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;

/// Whether `v` can be placed on an axis: finite, not so large that differences overflow,
/// positive on a log axis.
pub(super) fn usable(v: f64, log: bool) -> bool {
    v.is_finite() && v.abs() <= 1e300 && (!log || v > 0.0)
}

/// Smallest and largest of the values, if any.
pub(super) fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| Some(acc.map_or((v, v), |(lo, hi): (f64, f64)| (lo.min(v), hi.max(v)))))
}

/// One axis: plotters' mapping, the ticks (grid lines and labels), the faint lines between.
pub(super) struct Axis {
    log: Option<LogCoord<f64>>,
    lin: RangedCoordf64,
    pub lo: f64,
    pub hi: f64,
    pub ticks: Vec<f64>,
    minor: Vec<f64>,
    /// One per tick; empty where left out to keep the neighbours readable.
    pub labels: Vec<String>,
}

/// The 1-2-5 values from the last at or below `lo` to the first at or above `hi`.
fn one_two_five(lo: f64, hi: f64) -> Vec<f64> {
    let decades = lo.log10().floor() as i32 - 1..=hi.log10().ceil() as i32;
    let all: Vec<f64> = decades.flat_map(|d| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(d))).collect();
    let first = all.iter().rposition(|&v| v <= lo * (1.0 + 1e-9)).unwrap_or(0);
    let last = all.iter().position(|&v| v >= hi * (1.0 - 1e-9)).unwrap_or(all.len() - 1);
    all[first..=last].to_vec()
}

impl Axis {
    /// An axis over data from `lo` to `hi`, rounded out to ticks unless `fixed`, with at most
    /// about `max_ticks` ticks.
    pub fn numbers(lo: f64, hi: f64, log: bool, fixed: bool, max_ticks: usize) -> Axis {
        let (mut lo, mut hi) = widen(lo, hi, log);
        if !log {
            let step = |lo: f64, hi: f64| match RangedCoordf64::from(lo..hi).key_points(max_ticks)[..] {
                [a, b, ..] => b - a,
                _ => hi - lo,
            };
            // Out to the step, again while the wider range takes a wider step.
            for _ in 0..4 {
                let s = step(lo, hi);
                let out = ((lo / s).floor() * s, (hi / s).ceil() * s);
                if fixed || out == (lo, hi) {
                    break;
                }
                (lo, hi) = out;
            }
            let ticks = RangedCoordf64::from(lo..hi).key_points(max_ticks);
            let labels = labels(&ticks, step(lo, hi));
            return Axis { log: None, lin: (lo..hi).into(), lo, hi, ticks, minor: Vec::new(), labels };
        }
        let short = hi / lo <= 300.0;
        if !fixed && short {
            let v = one_two_five(lo, hi);
            (lo, hi) = (v[0], v[v.len() - 1]);
        } else if !fixed {
            (lo, hi) = (10f64.powf(lo.log10().floor()), 10f64.powf(hi.log10().ceil()));
        }
        let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
        let ticks: Vec<f64> = if short {
            one_two_five(lo, hi).into_iter().filter(inside).collect()
        } else {
            let (a, b) = (lo.log10().ceil() as i32, hi.log10().floor() as i32);
            let every = ((b - a) as usize).div_ceil(max_ticks.max(2) - 1).max(1);
            (a..=b).step_by(every).map(|d| 10f64.powi(d)).collect()
        };
        // Faint lines at the other multiples, where ticks come every decade or closer.
        let mut minor = Vec::new();
        if ticks.len() > 1 && ticks.windows(2).all(|w| w[1] / w[0] <= 10.0 * (1.0 + 1e-9)) {
            let multiples = (lo.log10().floor() as i32..hi.log10().ceil() as i32)
                .flat_map(|d| (2..10).map(move |m| m as f64 * 10f64.powi(d)));
            minor = multiples
                .filter(|v| inside(v) && !ticks.iter().any(|t| (t / v - 1.0).abs() < 1e-9))
                .collect();
        }
        // Each written alone: 0.005 beside 0.01 needs no trailing zero.
        let labels = ticks.iter().flat_map(|&v| labels(&[v], v)).collect();
        Axis { log: Some((lo..hi).log_scale().into()), lin: (lo..hi).into(), lo, hi, ticks, minor, labels }
    }

    /// `names.len()` slots from 0, each a unit wide, labelled at its middle.
    pub fn slots(names: Vec<String>) -> Axis {
        let n = names.len().max(1) as f64;
        let ticks = (0..names.len()).map(|i| i as f64 + 0.5).collect();
        Axis { log: None, lin: (0.0..n).into(), lo: 0.0, hi: n, ticks, minor: Vec::new(), labels: names }
    }

    /// Blanks labels so that those left are `room` pixels apart on an axis `length` pixels
    /// long: every second (third, ...) is kept.
    pub fn thin(&mut self, length: f64, room: f64) {
        let frac = |v: f64| self.map(&v, (0, 1 << 20)) as f64 / (1 << 20) as f64;
        let gaps = self.ticks.windows(2).map(|w| (frac(w[1]) - frac(w[0])) * length);
        let every = (room / gaps.fold(f64::MAX, f64::min).max(1.0) - 1e-3).ceil().max(1.0) as usize;
        self.labels.iter_mut().enumerate().filter(|(i, _)| i % every != 0).for_each(|(_, l)| l.clear());
    }
}

/// Widens a degenerate range (all values equal) so that it can still carry ticks.
fn widen(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    let mag = lo.abs().max(hi.abs());
    match () {
        _ if log && hi / lo < 1.0 + 1e-9 => (lo / 10.0, hi * 10.0),
        _ if log => (lo, hi),
        _ if mag == 0.0 => (-1.0, 1.0),
        _ if hi - lo <= mag * 1e-9 => (lo - mag * 0.1, hi + mag * 0.1),
        _ => (lo, hi),
    }
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        self.log.as_ref().map_or_else(|| self.lin.map(v, limit), |c| c.map(v, limit))
    }

    /// The ticks for the mesh's grid lines and labels; the minor values for its light lines.
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.ticks.clone()
        }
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

/// Labels for `ticks` spaced `step` apart, written alike: plain decimals (as many as the step
/// needs) up to 9999, `10k` or `2.5M` above, `1e-4` below 0.001.
pub(super) fn labels(ticks: &[f64], step: f64) -> Vec<String> {
    let max = ticks.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (div, suffix) = match max {
        1e4..1e6 => (1e3, "k"),
        1e6..1e9 => (1e6, "M"),
        _ => (1.0, ""),
    };
    let d = (0..=6)
        .find(|&d| {
            let s = (step / div).abs() * 10f64.powi(d as i32);
            (s - s.round()).abs() < 1e-6 * s.max(1.0)
        })
        .unwrap_or(6);
    let sci = |v: f64| {
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
    };
    let write = |v: f64| match v {
        0.0 => format!("{:.*}", if div == 1.0 { d } else { 0 }, 0.0),
        _ if !(1e-3..1e9).contains(&max) => sci(v),
        _ => format!("{:.d$}{suffix}", v / div),
    };
    ticks.iter().map(|&v| write(v)).collect()
}

/// The part of segment `a`-`b` inside `r` (x0, y0, x1, y1) as the parameters where it enters and
/// leaves (Liang-Barsky); `None` when it misses.
fn clip_segment(a: (f64, f64), b: (f64, f64), r: [f64; 4]) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - r[0]), (dx, r[2] - a.0), (-dy, a.1 - r[1]), (dy, r[3] - a.1)] {
        match p {
            0.0 if q < 0.0 => return None,
            0.0 => {}
            _ if p < 0.0 => t0 = t0.max(q / p),
            _ => t1 = t1.min(q / p),
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Cuts a polyline to the pieces inside `r` (x0, y0, x1, y1).
pub(super) fn clip_polyline(points: &[(f64, f64)], r: [f64; 4]) -> Vec<Vec<(f64, f64)>> {
    let at = |a: (f64, f64), b: (f64, f64), t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
    let (mut out, mut cur) = (Vec::new(), Vec::new());
    for seg in points.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let Some((t0, t1)) = clip_segment(a, b, r) else {
            out.push(std::mem::take(&mut cur));
            continue;
        };
        if t0 > 0.0 || cur.is_empty() {
            out.push(std::mem::take(&mut cur));
            cur.push(at(a, b, t0));
        }
        cur.push(at(a, b, t1));
        if t1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    out.push(cur);
    out.retain(|p: &Vec<(f64, f64)>| p.len() > 1);
    out
}

/// The maximal runs of consecutive indices in `0..n` for which `keep` holds.
pub(super) fn runs(n: usize, keep: impl Fn(usize) -> bool) -> Vec<Range<usize>> {
    let mut out: Vec<Range<usize>> = Vec::new();
    for i in (0..n).filter(|&i| keep(i)) {
        match out.last_mut() {
            Some(r) if r.end == i => r.end += 1,
            _ => out.push(i..i + 1),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_ticks_are_nice_and_compact() {
        let a = Axis::numbers(0.0, 0.93, false, false, 8);
        assert_eq!(
            (a.lo, a.hi, a.labels),
            (0.0, 1.0, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"].map(String::from).to_vec())
        );
        assert_eq!(
            Axis::numbers(3.0, 487.0, false, false, 8).labels,
            ["0", "100", "200", "300", "400", "500"]
        );
        assert_eq!(
            Axis::numbers(0.0, 48e3, false, false, 8).labels,
            ["0", "10k", "20k", "30k", "40k", "50k"]
        );
        assert_eq!(Axis::numbers(-1.0, 1.0, false, true, 8).labels[0], "-1.0");
        assert_eq!(
            (labels(&[2.5e-4], 1e-4), labels(&[-0.0, 0.5], 0.5)),
            (vec!["2.5e-4".into()], vec!["0.0".into(), "0.5".into()])
        );
        for (lo, hi) in [(0.0, 0.0), (5.0, 5.0), (-2.0, -2.0), (1e200, 1e200)] {
            let a = Axis::numbers(lo, hi, false, false, 8);
            assert!(a.lo < a.hi && a.ticks.len() >= 2, "{lo}: {:?}", a.ticks);
        }
        let mut a = Axis::numbers(0.0, 10.0, false, false, 8);
        a.thin(100.0, 40.0);
        assert_eq!(a.labels, ["0", "", "4", "", "8", ""]);
        assert_eq!((a.format_ext(&4.0), a.format_ext(&3.0)), ("4".into(), String::new()));
    }

    #[test]
    fn report_log_ticks_are_decades_or_one_two_five() {
        assert_eq!(Axis::numbers(3.0, 4000.0, true, false, 10).labels, ["1", "10", "100", "1000", "10k"]);
        let a = Axis::numbers(120.0, 310.0, true, false, 10);
        assert_eq!(
            (a.lo, a.hi, a.labels, a.minor),
            (100.0, 500.0, vec!["100".into(), "200".into(), "500".into()], vec![300.0, 400.0])
        );
        assert_eq!(Axis::numbers(0.0021, 0.04, true, true, 10).labels, ["0.005", "0.01", "0.02"]);
        let a = Axis::numbers(1e-5, 1.0, true, false, 10);
        assert_eq!((a.labels.join(" "), a.minor.len()), ("1e-5 1e-4 0.001 0.01 0.1 1".into(), 8 * 5));
        let wide = Axis::numbers(1e-30, 1e30, true, false, 10);
        assert!(wide.ticks.len() <= 11 && wide.minor.is_empty(), "{:?}", wide.ticks);
    }

    #[test]
    fn report_lines_are_cut_at_the_edge_and_at_gaps() {
        let r = [0.0, 0.0, 10.0, 10.0];
        let parts = clip_polyline(&[(-5.0, 5.0), (5.0, 5.0), (5.0, 20.0), (8.0, 20.0), (8.0, 5.0)], r);
        assert_eq!(parts, vec![vec![(0.0, 5.0), (5.0, 5.0), (5.0, 10.0)], vec![(8.0, 10.0), (8.0, 5.0)]]);
        assert!(clip_polyline(&[(20.0, 20.0), (30.0, 20.0)], r).is_empty());
        let keep = [true, true, false, true, false, false, true];
        assert_eq!(runs(keep.len(), |i| keep[i]), vec![0..2, 3..4, 6..7]);
    }
}
