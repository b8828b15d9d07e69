//! `sweep summary`'s plots, each as PNG and SVG beside `summary.md`, drawn from what the sweep
//! varies:
//!
//! - `curves`: the learning curve (mean steps per episode over repeats) of each configuration, the
//!   first [`MAX_CURVES`] when there are more;
//! - `heatmap`: the convergence rate over the first varying setting (rows) and the combination of
//!   the others (columns), when at least two settings vary;
//! - `epsilon_bars`: episodes to convergence with and without epsilon-greedy, when `no_epsilon`
//!   varies;
//! - `width_time` and `width_r2`: DQN hidden width against time per network and against R^2, when
//!   `hidden` varies.
//!
//! Settings that change together (a bundle axis sets several keys) count as one: a key whose value
//! follows from an earlier one is left out of labels.

use std::collections::BTreeMap;
use std::path::Path;

use super::summary::{metrics, Row, Summary};
use crate::error::Result;
use crate::report::{BarChart, BarGroup, Chart, Heatmap, Legend, LineChart, Series, Size};
use crate::stats::{mean, Stats};

/// Most configurations drawn in one learning-curve plot.
pub const MAX_CURVES: usize = 10;
/// Most columns (or bar categories) a plot gets before it is left out.
const MAX_COLUMNS: usize = 40;

/// One thing that varies between configurations: `case`, or a setting.
struct Dim {
    name: String,
    /// This dimension's value text per row.
    values: Vec<String>,
}

impl Dim {
    fn label(&self, row: usize) -> String {
        if self.name == "case" {
            format!("case {}", self.values[row])
        } else {
            format!("{}={}", self.name, self.values[row])
        }
    }
}

/// `case` (when the sweep has cases) and the varying settings, without those that follow from an
/// earlier one.
fn dims(s: &Summary) -> Vec<Dim> {
    let mut all = Vec::new();
    if s.has_cases {
        all.push(Dim {
            name: "case".into(),
            values: s.rows.iter().map(|r| r.case.map_or(String::new(), |c| c.to_string())).collect(),
        });
    }
    for (i, k) in s.varying.iter().enumerate() {
        all.push(Dim {
            name: k.clone(),
            values: s.rows.iter().map(|r| r.settings[i].trim_matches('"').to_string()).collect(),
        });
    }
    let mut kept: Vec<Dim> = Vec::new();
    for d in all {
        let follows = kept.iter().any(|k| {
            let mut map: BTreeMap<&str, &str> = BTreeMap::new();
            k.values.iter().zip(&d.values).all(|(a, b)| *map.entry(a).or_insert(b) == b.as_str())
        });
        if !follows {
            kept.push(d);
        }
    }
    kept
}

/// `case 3, no_epsilon=true`: for legends.
fn label(dims: &[&Dim], row: usize) -> String {
    if dims.is_empty() {
        return "all".into();
    }
    dims.iter().map(|d| d.label(row)).collect::<Vec<_>>().join(", ")
}

/// `3 / true`: for tick labels, with [`names`] as the axis title.
fn short(dims: &[&Dim], row: usize) -> String {
    if dims.is_empty() {
        return "all".into();
    }
    dims.iter().map(|d| d.values[row].as_str()).collect::<Vec<_>>().join(" / ")
}

fn names(dims: &[&Dim]) -> String {
    dims.iter().map(|d| d.name.as_str()).collect::<Vec<_>>().join(" / ")
}

/// Distinct values in order of first appearance.
fn distinct(values: impl Iterator<Item = String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for v in values {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}

fn metric(s: &Summary, name: &str) -> Option<usize> {
    metrics(s.algorithm).iter().position(|m| m.key == name)
}

/// Draws the plots that fit `s` into `dir`; returns the stems written.
pub fn draw(s: &Summary, dir: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    if s.rows.is_empty() {
        return Ok(out);
    }
    let dims = dims(s);
    let all: Vec<&Dim> = dims.iter().collect();
    let mut save = |stem: &str, chart: &dyn Chart| -> Result<()> {
        chart.save(&dir.join(stem))?;
        out.push(stem.to_string());
        Ok(())
    };
    // Learning curves.
    let series: Vec<Series> = s
        .rows
        .iter()
        .enumerate()
        .take(MAX_CURVES)
        .map(|(i, r)| {
            let every = r.curve_every.max(1) as f64;
            let pts = r
                .curve
                .iter()
                .enumerate()
                .filter_map(|(w, v)| v.map(|v| (w as f64 * every + (every + 1.0) / 2.0, v)))
                .collect();
            Series::new(label(&all, i), pts)
        })
        .filter(|x| !x.points.is_empty())
        .collect();
    if !series.is_empty() {
        let shown = series.len();
        let chart = LineChart {
            title: if s.rows.len() > shown {
                format!("{}: steps per episode (first {shown} of {} configs)", s.name, s.rows.len())
            } else {
                format!("{}: steps per episode", s.name)
            },
            x_label: "episode".into(),
            y_label: "steps per episode (mean over repeats)".into(),
            series,
            log_y: true,
            legend: Legend::Outside,
            ..Default::default()
        };
        save("curves", &chart)?;
    }
    // Convergence rate: first dimension down, the rest across.
    if dims.len() >= 2 {
        let rest: Vec<&Dim> = dims[1..].iter().collect();
        let rows = distinct((0..s.rows.len()).map(|i| dims[0].values[i].clone()));
        let cols = distinct((0..s.rows.len()).map(|i| short(&rest, i)));
        if cols.len() <= MAX_COLUMNS && rows.len() <= MAX_COLUMNS {
            let mut cells: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); cols.len()]; rows.len()];
            for (i, r) in s.rows.iter().enumerate() {
                let y = rows.iter().position(|v| *v == dims[0].values[i]).expect("listed");
                let x = cols.iter().position(|v| *v == short(&rest, i)).expect("listed");
                cells[y][x].push(r.converged_rate);
            }
            let chart = Heatmap {
                title: format!("{}: share of runs that converged", s.name),
                x_label: names(&rest),
                y_label: dims[0].name.clone(),
                x_ticks: cols,
                y_ticks: rows
                    .iter()
                    .map(|v| if dims[0].name == "case" { format!("case {v}") } else { v.clone() })
                    .collect(),
                values: cells
                    .iter()
                    .map(|row| row.iter().map(|c| mean(c.iter().copied())).collect())
                    .collect(),
                range: Some((0.0, 1.0)),
                annotate: Some(2),
                colorbar_label: "converged".into(),
                size: Size(
                    (s.rows.len() as u32 / rows.len().max(1) as u32 * 140 + 320).clamp(800, 4000),
                    500,
                ),
            };
            save("heatmap", &chart)?;
        }
    }
    // With and without epsilon-greedy.
    if let (Some(eps), Some(m)) =
        (dims.iter().position(|d| d.name == "no_epsilon"), metric(s, "converged_episode"))
    {
        let others: Vec<&Dim> = dims.iter().enumerate().filter(|(i, _)| *i != eps).map(|(_, d)| d).collect();
        let cats = distinct((0..s.rows.len()).map(|i| short(&others, i)));
        if cats.len() <= MAX_COLUMNS {
            let group = |greedy: bool, name: &str| {
                let pick = |c: &String| -> Option<&Row> {
                    s.rows.iter().enumerate().find_map(|(i, r)| {
                        (short(&others, i) == *c && dims[eps].values[i] == greedy.to_string()).then_some(r)
                    })
                };
                let stat = |c: &String| -> Option<Stats> { pick(c).and_then(|r| r.metrics[m]) };
                BarGroup::new(name, cats.iter().map(|c| stat(c).map_or(f64::NAN, |s| s.mean)).collect())
                    .with_errors(
                        cats.iter()
                            .map(|c| stat(c).and_then(|s| s.ci95).map_or(0.0, |(lo, hi)| (hi - lo) / 2.0))
                            .collect(),
                    )
            };
            let chart = BarChart {
                title: format!("{}: episodes to convergence", s.name),
                x_label: names(&others),
                y_label: "episodes (mean, 95% CI)".into(),
                categories: cats.clone(),
                groups: vec![group(false, "epsilon-greedy"), group(true, "pure greedy")],
                legend: Legend::Outside,
                size: Size((cats.len() as u32 * 80 + 200).clamp(800, 4000), 500),
            };
            // A sweep in which nothing converged has no bar to draw.
            if !chart.is_empty() {
                save("epsilon_bars", &chart)?;
            }
        }
    }
    // DQN width against time and R^2.
    // `hidden` itself, even when it follows from the case (Table 5's case list).
    if let Some(hi) = s.varying.iter().position(|k| k == "hidden") {
        let h =
            Dim { name: "hidden".into(), values: s.rows.iter().map(|r| r.settings[hi].clone()).collect() };
        let by_width = |name: &str| -> Vec<(f64, f64)> {
            let Some(m) = metric(s, name) else { return vec![] };
            let mut acc: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
            for (i, r) in s.rows.iter().enumerate() {
                if let (Ok(w), Some(st)) = (h.values[i].parse::<u32>(), r.metrics[m]) {
                    acc.entry(w).or_default().push(st.mean);
                }
            }
            acc.into_iter().filter_map(|(w, v)| mean(v).map(|m| (w as f64, m))).collect()
        };
        let time = by_width("agent_seconds");
        if !time.is_empty() {
            let chart = LineChart {
                title: format!("{}: hidden width against time", s.name),
                x_label: "neurons per hidden layer".into(),
                y_label: "seconds per network (CPU)".into(),
                series: vec![Series::new("mean over configurations and seeds", time)],
                markers: true,
                legend: Legend::Hidden,
                ..Default::default()
            };
            save("width_time", &chart)?;
        }
        let r2 = [("R² vs TD targets", by_width("r2_targets")), ("R² vs V*", by_width("r2_vstar"))];
        if r2.iter().any(|(_, v)| !v.is_empty()) {
            let chart = LineChart {
                title: format!("{}: hidden width against R²", s.name),
                x_label: "neurons per hidden layer".into(),
                y_label: "R² (below -1 cut off)".into(),
                series: r2.into_iter().map(|(n, v)| Series::new(n, v)).collect(),
                markers: true,
                y_range: Some((-1.0, 1.0)),
                legend: Legend::Outside,
                ..Default::default()
            };
            save("width_r2", &chart)?;
        }
    }
    Ok(out)
}
