//! `sweep summary`: per configuration, statistics over its repeats (seeds) into `summary.csv`
//! (RFC 4180: CRLF line ends, a header row, fields quoted when they hold a comma, quote or line
//! break) and `summary.md`.
//!
//! Rates are over all runs of a configuration; a metric that a run may lack (the episode of
//! convergence of a run that never converged) is summarised over the runs that have it, and its
//! `_n` column says how many those are. The 95% confidence interval is the mean's, from Student's t
//! with n - 1 degrees of freedom.

use std::collections::BTreeMap;
use std::path::Path;

use super::store::{self, RunRecord};
use crate::error::{Error, Result};
use crate::learn::{Algorithm, Metric, METRICS};
use crate::stats::{pct, stats, Stats};

/// The metrics `sweep summary` summarises for runs of `algorithm`, in table order
/// ([`crate::learn::METRICS`] says which, with their headers and digits).
pub fn metrics(algorithm: Algorithm) -> Vec<&'static Metric> {
    METRICS.iter().filter(|m| m.summary.has(algorithm)).collect()
}

/// One configuration's row.
#[derive(Clone, Debug)]
pub struct Row {
    /// The configuration's 0-based index (column `config`).
    pub config: u32,
    /// Its 1-based case (column `case`), `None` when the spec has no cases.
    pub case: Option<u32>,
    /// The values of the settings that vary between configurations, as JSON text.
    pub settings: Vec<String>,
    /// Distinct runs of this configuration found in the folder (column `runs`).
    pub runs: usize,
    /// Runs whose greedy path equalled the BFS shortest path at a check.
    pub converged_rate: f64,
    /// Runs whose final greedy path reaches a goal.
    pub success_rate: f64,
    /// Statistics of each of [`metrics`]'s metrics, in its order; `None` when no run has it.
    pub metrics: Vec<Option<Stats>>,
    /// Mean steps per episode over the runs, per learning-curve window of `curve_every` episodes.
    pub curve: Vec<Option<f64>>,
    /// Episodes per curve window (the first run's `curve.every`).
    pub curve_every: u32,
}

/// The summary of a sweep folder.
#[derive(Clone, Debug)]
pub struct Summary {
    /// The sweep's name, from its manifest.
    pub name: String,
    /// The learner of its runs.
    pub algorithm: Algorithm,
    /// Runs the folder is meant to hold (its shard of the sweep).
    pub expected: u32,
    /// Distinct runs found in its runs.jsonl.
    pub found: usize,
    /// True when a run has a case, so the tables get a `case` column.
    pub has_cases: bool,
    /// Names of the settings columns.
    pub varying: Vec<String>,
    /// One row per configuration found, by configuration index.
    pub rows: Vec<Row>,
}

/// Summarises the runs in `dir`.
pub fn summarize(dir: &Path) -> Result<Summary> {
    let manifest = store::require_manifest(dir)?;
    let spec = store::folder_spec(dir, &manifest)?;
    let (lines, _) = store::read_runs(dir, false)?;
    let file = dir.join(store::RUNS_FILE);
    // Every line checked against the spec; a run found twice counts once when both lines agree
    // (timing aside), and is an error when they differ.
    let mut by_id: BTreeMap<u32, RunRecord> = BTreeMap::new();
    for r in lines {
        store::check_record(&spec, &r, &file)?;
        if !manifest.expected(r.id) {
            return Err(Error::invalid(
                file.display().to_string(),
                format!(
                    "run {} does not belong to this folder's {}",
                    r.id,
                    manifest.shard.map_or("sweep".to_string(), |s| format!("shard {s}"))
                ),
            ));
        }
        match by_id.get(&r.id) {
            None => {
                by_id.insert(r.id, r);
            }
            Some(kept) if kept.same_result(&r) => {}
            Some(_) => {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!("run {} appears twice with different results; remove one of its lines", r.id),
                ))
            }
        }
    }
    let records: Vec<RunRecord> = by_id.into_values().collect();
    let mut by_config: BTreeMap<u32, Vec<&RunRecord>> = BTreeMap::new();
    for r in &records {
        by_config.entry(r.config).or_default().push(r);
    }
    // Through text, so an f32 setting reads as written (0.3, not 0.30000001192092896).
    let settings_of = |r: &RunRecord| {
        serde_json::to_string(&r.settings)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default()
    };
    let values: Vec<serde_json::Value> = by_config.values().map(|rs| settings_of(rs[0])).collect();
    let algorithm = if manifest.algorithm == "dqn" { Algorithm::Dqn } else { Algorithm::Q };
    let defs = metrics(algorithm);
    let varying: Vec<String> = algorithm
        .keys()
        .iter()
        .filter(|k| values.iter().any(|v| v.get(**k) != values[0].get(**k)))
        .map(|k| k.to_string())
        .collect();
    let rows = by_config
        .iter()
        .zip(&values)
        .map(|((&config, rs), v)| {
            let n = rs.len();
            let rate = |f: fn(&RunRecord) -> bool| rs.iter().filter(|r| f(r)).count() as f64 / n as f64;
            Row {
                config,
                case: rs[0].case,
                settings: varying.iter().map(|k| v.get(k).map_or(String::new(), |x| x.to_string())).collect(),
                runs: n,
                converged_rate: rate(|r| r.outcome.converged),
                success_rate: rate(|r| r.outcome.final_path_len.is_some()),
                metrics: defs
                    .iter()
                    .map(|m| stats(&rs.iter().filter_map(|r| (m.value)(&r.outcome)).collect::<Vec<_>>()))
                    .collect(),
                curve: mean_curve(rs.iter().map(|r| r.curve.steps.as_slice())),
                curve_every: rs[0].curve.every,
            }
        })
        .collect();
    Ok(Summary {
        name: manifest.name.clone(),
        algorithm,
        expected: manifest.expected_count(),
        found: records.len(),
        has_cases: records.iter().any(|r| r.case.is_some()),
        varying,
        rows,
    })
}

/// The mean per window over curves of one layout (windows no run reached stay `None`).
pub fn mean_curve<'a>(curves: impl Iterator<Item = &'a [Option<f64>]>) -> Vec<Option<f64>> {
    let mut sum: Vec<(f64, u32)> = Vec::new();
    for c in curves {
        if sum.len() < c.len() {
            sum.resize(c.len(), (0.0, 0));
        }
        for (s, v) in sum.iter_mut().zip(c) {
            if let Some(v) = v {
                s.0 += v;
                s.1 += 1;
            }
        }
    }
    sum.into_iter().map(|(s, n)| (n > 0).then(|| s / n as f64)).collect()
}

/// One CSV field, quoted when RFC 4180 needs it.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\r', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

impl Summary {
    /// summary.csv's text.
    pub fn csv(&self) -> String {
        let mut header = vec!["config".to_string()];
        if self.has_cases {
            header.push("case".into());
        }
        header.extend(self.varying.iter().cloned());
        header.extend(["runs", "converged_rate", "success_rate"].map(String::from));
        for m in metrics(self.algorithm) {
            for s in ["n", "mean", "std", "median", "ci95_low", "ci95_high"] {
                header.push(format!("{}_{s}", m.key));
            }
        }
        let mut lines = vec![header];
        for r in &self.rows {
            let mut f = vec![r.config.to_string()];
            if self.has_cases {
                f.push(r.case.map_or(String::new(), |c| c.to_string()));
            }
            // Strings (maze paths) without their JSON quotes; numbers, booleans and null as written.
            f.extend(r.settings.iter().map(|s| s.trim_matches('"').to_string()));
            f.extend([r.runs.to_string(), num(r.converged_rate), num(r.success_rate)]);
            for s in &r.metrics {
                match s {
                    Some(s) => f.extend([
                        s.n.to_string(),
                        num(s.mean),
                        s.std.map_or(String::new(), num),
                        num(s.median),
                        s.ci95.map_or(String::new(), |c| num(c.0)),
                        s.ci95.map_or(String::new(), |c| num(c.1)),
                    ]),
                    None => f.extend([
                        "0".to_string(),
                        String::new(),
                        String::new(),
                        String::new(),
                        String::new(),
                        String::new(),
                    ]),
                }
            }
            lines.push(f);
        }
        lines.iter().map(|l| l.iter().map(|x| csv_field(x)).collect::<Vec<_>>().join(",") + "\r\n").collect()
    }

    /// summary.md's text.
    pub fn markdown(&self) -> String {
        let mut md = format!("# Sweep summary: {}\n\n", self.name);
        if self.found as u32 == self.expected {
            md.push_str(&format!("All {} runs of this folder are in.\n\n", self.expected));
        } else {
            md.push_str(&format!(
                "**Incomplete: {} of {} runs** (resume with `mazerl sweep run SPEC --out DIR --resume`).\n\n",
                self.found, self.expected
            ));
        }
        md.push_str(
            "Per configuration over its repeats: converged = greedy path equal to the BFS shortest path \
             at a check; success = final greedy path reaches a goal. Metrics over the runs that have \
             them: mean ± 95% CI half-width (median). Wall time depends on the machine.\n\n",
        );
        let mut head = vec!["config".to_string()];
        if self.has_cases {
            head.push("case".into());
        }
        head.extend(self.varying.iter().cloned());
        let defs = metrics(self.algorithm);
        head.extend(["runs", "converged", "success"].map(String::from));
        head.extend(defs.iter().map(|m| m.header(self.algorithm).to_string()));
        md.push_str(&format!("| {} |\n", head.join(" | ")));
        md.push_str(&format!("|{}\n", "---:|".repeat(head.len())));
        for r in &self.rows {
            let mut f = vec![r.config.to_string()];
            if self.has_cases {
                f.push(r.case.map_or(String::new(), |c| c.to_string()));
            }
            f.extend(r.settings.iter().map(|s| s.trim_matches('"').to_string()));
            f.extend([r.runs.to_string(), pct(r.converged_rate), pct(r.success_rate)]);
            for (i, s) in r.metrics.iter().enumerate() {
                f.push(s.map_or("–".into(), |s| md_stat(&s, defs[i].digits)));
            }
            md.push_str(&format!("| {} |\n", f.join(" | ")));
        }
        md
    }
}

fn md_stat(s: &Stats, digits: usize) -> String {
    let half = s.ci95.map_or(String::new(), |(lo, hi)| format!(" ± {:.digits$}", (hi - lo) / 2.0));
    format!("{:.digits$}{half} ({:.digits$})", s.mean, s.median)
}
