//! `sweep summary`: per configuration, statistics over its repeats (seeds) into `summary.csv`
//! (RFC 4180: CRLF line ends, a header row, fields quoted when they hold a comma, quote or line
//! break) and `summary.md`.
//!
//! Rates are over all runs of a configuration; a metric that a run may lack (the episode of
//! convergence of a run that never converged) is summarised over the runs that have it, and its
//! `_n` column says how many those are. The 95% confidence interval is the mean's, from Student's t
//! with n - 1 degrees of freedom.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::store::{self, IdSet, Runs};
use crate::error::{Error, Result};
use crate::learn::{Algorithm, Metric, METRICS};
use crate::stats::stream::{median_ranks, stats_of, ExactSum, Select};
use crate::stats::{pct, Stats};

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
    /// Episodes per curve window (the runs' `curve.every`).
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
    /// runs.jsonl ends in a torn line (a crash mid-write), left out.
    pub torn: bool,
    /// True when a run has a case, so the tables get a `case` column.
    pub has_cases: bool,
    /// Names of the settings columns.
    pub varying: Vec<String>,
    /// One row per configuration found, by configuration index.
    pub rows: Vec<Row>,
}

/// Bytes the exact medians may take in one pass over the values (more groups: more passes).
const SELECT_BUDGET: usize = 32 << 20;

/// Most duplicated runs whose digests one pass keeps (more: more passes).
const DUPLICATE_BLOCK: usize = 1 << 20;

/// One metric of one configuration, so far.
#[derive(Clone, Debug)]
struct MetricSums {
    n: u64,
    sum: ExactSum,
    /// Sum of squared deviations from the mean (the second pass).
    squares: ExactSum,
    min: f64,
    max: f64,
}

impl Default for MetricSums {
    fn default() -> Self {
        Self {
            n: 0,
            sum: ExactSum::default(),
            squares: ExactSum::default(),
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl MetricSums {
    fn mean(&self) -> f64 {
        self.sum.value() / self.n as f64
    }
}

/// One configuration, so far.
#[derive(Clone, Debug)]
struct ConfigSums {
    runs: u64,
    converged: u64,
    success: u64,
    metrics: Vec<MetricSums>,
    /// Per curve window: the sum of the runs' values and how many had one.
    curve: Vec<(f64, u32)>,
    curve_every: u32,
    /// Each metric's statistics, once the passes over the values are done.
    stats: Vec<Option<Stats>>,
}

/// A file for the per-run values the later passes read again, removed when dropped (on Unix,
/// unlinked as soon as it is made, so not even `kill -9` leaves it behind).
struct Scratch {
    file: File,
    path: PathBuf,
}

impl Scratch {
    fn new(dir: &Path) -> Result<Self> {
        let path = dir.join(format!(".summary-values.{}.tmp", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        #[cfg(unix)]
        let _ = std::fs::remove_file(&path);
        Ok(Self { file, path })
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Summarises the runs in `dir`, reading runs.jsonl once (twice when a run appears twice) with
/// memory that depends on the configurations, not the runs: per configuration its counts, exact
/// sums and extremes, and its mean curve; per run one bit. Each run's summarised values go to a
/// scratch file beside runs.jsonl (8 bytes a metric), which the passes of the spreads and the
/// exact medians ([`Select`]) read again.
pub fn summarize(dir: &Path) -> Result<Summary> {
    let (manifest, spec) = store::open_folder(dir)?;
    let file = dir.join(store::RUNS_FILE);
    let algorithm = spec.algorithm;
    let defs = metrics(algorithm);
    let m = defs.len();
    let mut configs: Vec<Option<ConfigSums>> = vec![None; spec.configs.len()];
    let mut seen = IdSet::for_folder(&manifest);
    let mut twice = IdSet::for_folder(&manifest);
    let scratch = Scratch::new(dir)?;
    let mut values = BufWriter::with_capacity(1 << 20, &scratch.file);
    let io = |e| Error::io(&scratch.path, e);
    let mut runs = Runs::open(dir, &manifest, &spec)?;
    while let Some(r) = runs.read()? {
        // A run found twice counts once (its lines are compared below).
        if !seen.insert(r.id) {
            twice.insert(r.id);
            continue;
        }
        let c = configs[r.config as usize].get_or_insert_with(|| ConfigSums {
            runs: 0,
            converged: 0,
            success: 0,
            metrics: vec![MetricSums::default(); m],
            curve: Vec::new(),
            curve_every: r.curve.every,
            stats: Vec::new(),
        });
        c.runs += 1;
        c.converged += r.outcome.converged as u64;
        c.success += r.outcome.final_path_len.is_some() as u64;
        values.write_all(&r.config.to_le_bytes()).map_err(io)?;
        for (def, s) in defs.iter().zip(&mut c.metrics) {
            let x = (def.value)(&r.outcome);
            if let Some(x) = x {
                s.n += 1;
                s.sum.add(x);
                s.min = s.min.min(x);
                s.max = s.max.max(x);
            }
            values.write_all(&x.unwrap_or(f64::NAN).to_le_bytes()).map_err(io)?;
        }
        add_curve(&mut c.curve, &r.curve.steps);
    }
    values.flush().map_err(io)?;
    drop(values);
    let torn = runs.lines().is_some_and(|l| l.torn());
    if !twice.is_empty() {
        check_duplicates(dir, &manifest, &spec, &twice, &file)?;
    }
    spreads_and_medians(&scratch, seen.len() as u64, &mut configs, m)?;
    let found: Vec<u32> = (0..configs.len() as u32).filter(|&c| configs[c as usize].is_some()).collect();
    let json = |c: u32| json_settings(&spec.configs[c as usize].settings);
    let first = found.first().map(|&c| json(c));
    let varying: Vec<String> = match &first {
        None => vec![],
        Some(first) => {
            let mut differs = vec![false; algorithm.keys().len()];
            for &c in &found[1..] {
                let v = json(c);
                for (k, d) in algorithm.keys().iter().zip(&mut differs) {
                    *d |= v.get(*k) != first.get(*k);
                }
            }
            algorithm.keys().iter().zip(&differs).filter(|(_, d)| **d).map(|(k, _)| k.to_string()).collect()
        }
    };
    let rows = found
        .iter()
        .map(|&config| {
            let c = configs[config as usize].take().expect("a found configuration");
            let v = json(config);
            let n = c.runs as f64;
            Row {
                config,
                case: spec.configs[config as usize].case,
                settings: varying.iter().map(|k| v.get(k).map_or(String::new(), |x| x.to_string())).collect(),
                runs: c.runs as usize,
                converged_rate: c.converged as f64 / n,
                success_rate: c.success as f64 / n,
                metrics: c.stats,
                curve: c.curve.iter().map(|&(s, k)| (k > 0).then(|| s / k as f64)).collect(),
                curve_every: c.curve_every,
            }
        })
        .collect();
    Ok(Summary {
        name: manifest.name.clone(),
        algorithm,
        expected: manifest.expected_count(),
        found: seen.len(),
        torn,
        has_cases: found.iter().any(|&c| spec.configs[c as usize].case.is_some()),
        varying,
        rows,
    })
}

/// Adds a run's curve to a configuration's sums per window.
fn add_curve(sums: &mut Vec<(f64, u32)>, steps: &[Option<f64>]) {
    if sums.len() < steps.len() {
        sums.resize(steps.len(), (0.0, 0));
    }
    for (s, v) in sums.iter_mut().zip(steps) {
        if let Some(v) = v {
            s.0 += v;
            s.1 += 1;
        }
    }
}

/// Settings as JSON through their text, so an f32 reads as written (0.3, not 0.30000001192092896).
fn json_settings(settings: &crate::settings::Settings) -> serde_json::Value {
    serde_json::to_string(settings).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default()
}

/// The runs found twice (`twice`) must hold the same result each time: their lines' digests
/// ([`RunRecord::result_digest`]) are compared, a block of at most [`DUPLICATE_BLOCK`] runs per
/// pass over runs.jsonl.
fn check_duplicates(
    dir: &Path,
    manifest: &store::Manifest,
    spec: &super::Spec,
    twice: &IdSet,
    file: &Path,
) -> Result<()> {
    let mut ids = twice.iter().peekable();
    while ids.peek().is_some() {
        let block: Vec<u32> = ids.by_ref().take(DUPLICATE_BLOCK).collect();
        let (lo, hi) = (block[0], block[block.len() - 1]);
        let mut digests: std::collections::HashMap<u32, u64> =
            std::collections::HashMap::with_capacity(block.len());
        let mut runs = Runs::open(dir, manifest, spec)?;
        while let Some(r) = runs.read()? {
            if r.id < lo || r.id > hi || !twice.contains(&r.id) {
                continue;
            }
            let d = r.result_digest();
            if *digests.entry(r.id).or_insert(d) != d {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!("run {} appears twice with different results; remove one of its lines", r.id),
                ));
            }
        }
    }
    Ok(())
}

/// The passes over the scratch values (`runs` records of a config index and `m` values each): the
/// first adds each value's squared deviation from its mean, every pass feeds the exact medians
/// until they are found; then each configuration's statistics.
fn spreads_and_medians(
    scratch: &Scratch,
    runs: u64,
    configs: &mut [Option<ConfigSums>],
    m: usize,
) -> Result<()> {
    let mut select = Select::new(SELECT_BUDGET);
    let mut means = vec![f64::NAN; configs.len() * m];
    for (ci, c) in configs.iter().enumerate() {
        let Some(c) = c else { continue };
        for (j, s) in c.metrics.iter().enumerate() {
            if s.n > 0 {
                means[ci * m + j] = s.mean();
                select.want((ci * m + j) as u32, s.n, s.min, s.max, &median_ranks(s.n));
            }
        }
    }
    let io = |e| Error::io(&scratch.path, e);
    let mut first = true;
    while first || select.pending() {
        let selecting = select.pending();
        if selecting {
            select.begin();
        }
        (&scratch.file).seek(SeekFrom::Start(0)).map_err(io)?;
        let mut input = BufReader::with_capacity(1 << 20, &scratch.file);
        let mut rec = vec![0u8; 4 + 8 * m];
        for _ in 0..runs {
            input.read_exact(&mut rec).map_err(io)?;
            let ci = u32::from_le_bytes(rec[..4].try_into().expect("4 bytes")) as usize;
            for j in 0..m {
                let x = f64::from_le_bytes(rec[4 + 8 * j..12 + 8 * j].try_into().expect("8 bytes"));
                if x.is_nan() {
                    continue;
                }
                let g = ci * m + j;
                if first {
                    let d = x - means[g];
                    if let Some(c) = configs[ci].as_mut() {
                        c.metrics[j].squares.add(d * d);
                    }
                }
                if selecting {
                    select.feed(g as u32, x);
                }
            }
        }
        if selecting {
            select.end();
        }
        first = false;
    }
    for (ci, c) in configs.iter_mut().enumerate() {
        let Some(c) = c else { continue };
        c.stats = c
            .metrics
            .iter()
            .enumerate()
            .map(|(j, s)| {
                (s.n > 0).then(|| {
                    let g = (ci * m + j) as u32;
                    let [a, b] = median_ranks(s.n);
                    let median = match (select.get(g, a), select.get(g, b)) {
                        (Some(a), Some(b)) => (a + b) / 2.0,
                        _ => f64::NAN,
                    };
                    stats_of(s.n as usize, means[g as usize], s.squares.value(), median)
                })
            })
            .collect();
    }
    Ok(())
}

/// The mean per window over curves of one layout (windows no run reached stay `None`).
pub fn mean_curve<'a>(curves: impl Iterator<Item = &'a [Option<f64>]>) -> Vec<Option<f64>> {
    let mut sum: Vec<(f64, u32)> = Vec::new();
    for c in curves {
        add_curve(&mut sum, c);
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
    /// The headers of the columns that say which configuration a row is: `config`, `case` (when
    /// the sweep has cases) and each varying setting.
    fn key_header(&self) -> Vec<String> {
        let mut head = vec!["config".to_string()];
        if self.has_cases {
            head.push("case".into());
        }
        head.extend(self.varying.iter().cloned());
        head
    }

    /// Row `r`'s values of those columns: strings (maze paths) without their JSON quotes;
    /// numbers, booleans and null as written.
    fn key_columns(&self, r: &Row) -> Vec<String> {
        let mut f = vec![r.config.to_string()];
        if self.has_cases {
            f.push(r.case.map_or(String::new(), |c| c.to_string()));
        }
        f.extend(r.settings.iter().map(|s| s.trim_matches('"').to_string()));
        f
    }

    /// summary.csv's text.
    pub fn csv(&self) -> String {
        let mut header = self.key_header();
        header.extend(["runs", "converged_rate", "success_rate"].map(String::from));
        for m in metrics(self.algorithm) {
            for s in ["n", "mean", "std", "median", "ci95_low", "ci95_high"] {
                header.push(format!("{}_{s}", m.key));
            }
        }
        let mut lines = vec![header];
        for r in &self.rows {
            let mut f = self.key_columns(r);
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
        let mut head = self.key_header();
        let defs = metrics(self.algorithm);
        head.extend(["runs", "converged", "success"].map(String::from));
        head.extend(defs.iter().map(|m| m.header(self.algorithm).to_string()));
        md.push_str(&format!("| {} |\n", head.join(" | ")));
        md.push_str(&format!("|{}\n", "---:|".repeat(head.len())));
        for r in &self.rows {
            let mut f = self.key_columns(r);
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
