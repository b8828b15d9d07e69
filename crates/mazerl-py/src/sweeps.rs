//! `sweep_run` and `sweep_summary` from Python: the library's `run_sweep` and `write_summary`, the
//! functions behind `mazerl sweep run|summary`, so a folder written from Python is one the CLI
//! resumes, merges and summarises, and the other way round.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::{json, Value};

use crate::errors::{setting, IntoPy};
use crate::interrupt::interruptible;
use crate::maze::json_to_py;
use mazerl::sweep::summary::{metrics, Summary};
use mazerl::sweep::{run_sweep, RunOptions, Shard, Spec};

/// Trains the sweep `spec` (a TOML file) into `out`; returns the run report as a dict. `shard` is
/// `"k/n"` or `"auto"` (Slurm / Kubernetes variables, `shards` for an Indexed Job). Ctrl-C ends it
/// after the dispatch in flight; finished batches are on disk and `resume=True` continues.
#[pyfunction]
#[pyo3(signature = (spec, out, backend, resume, shard, shards, batch, verbose))]
pub fn sweep_run<'py>(
    py: Python<'py>,
    spec: PathBuf,
    out: PathBuf,
    backend: &str,
    resume: bool,
    shard: Option<String>,
    shards: Option<u32>,
    batch: Option<usize>,
    verbose: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let parsed = Spec::load(&spec).py_err()?;
    if shards.is_some() && shard.as_deref() != Some("auto") {
        return Err(setting("shards", "only goes with shard=\"auto\""));
    }
    let shard = match &shard {
        None => Shard::ALL,
        Some(s) => Shard::parse(s, shards, |k| std::env::var(k).ok()).py_err()?,
    };
    let opts = RunOptions {
        out: out.clone(),
        backend: backend.parse::<mazerl::kernels::DeviceRequest>().py_err()?,
        resume,
        shard,
        batch,
        progress: false,
    };
    let (report, signal) = interruptible(py, |stop| {
        let mut log = Vec::new();
        let r = run_sweep(&parsed, &opts, stop, &mut |line| {
            if verbose {
                eprintln!("{line}");
            }
            log.push(line.to_string());
        });
        r.map(|r| (r, log))
    })?;
    let (r, log) = report.py_err()?;
    let d = PyDict::new(py);
    d.set_item("out", out.to_string_lossy())?;
    d.set_item("expected", r.expected)?;
    d.set_item("done_before", r.done_before)?;
    d.set_item("trained", r.trained)?;
    d.set_item("batches", r.batches)?;
    d.set_item("interrupted", r.interrupted || signal.is_some())?;
    d.set_item("seconds", r.seconds)?;
    d.set_item("backend", r.backend)?;
    d.set_item("log", log)?;
    crate::interrupt::raise_with(py, signal, d.as_any())?;
    Ok(d)
}

/// Writes `summary.csv`, `summary.md` and the plots into the sweep folder `out`, as `mazerl sweep
/// summary` does, and returns the summary as a dict (one row per configuration).
#[pyfunction]
pub fn sweep_summary(py: Python<'_>, out: PathBuf) -> PyResult<Bound<'_, PyAny>> {
    let s = py.detach(|| mazerl::sweep::write_summary(&out)).py_err()?;
    json_to_py(py, &summary_json(&s))
}

/// The summary as JSON: the columns of `summary.csv`, with each metric as an object.
fn summary_json(s: &Summary) -> Value {
    let names = metrics(s.algorithm);
    let rows: Vec<Value> = s
        .rows
        .iter()
        .map(|r| {
            let settings: serde_json::Map<String, Value> = s
                .varying
                .iter()
                .zip(&r.settings)
                .map(|(k, v)| {
                    (k.clone(), serde_json::from_str(v).unwrap_or_else(|_| Value::String(v.clone())))
                })
                .collect();
            let stats: serde_json::Map<String, Value> = names
                .iter()
                .zip(&r.metrics)
                .map(|(metric, m)| {
                    let v = m.map_or(Value::Null, |m| {
                        json!({
                            "n": m.n, "mean": m.mean, "std": m.std, "median": m.median,
                            "ci95": m.ci95.map(|(lo, hi)| [lo, hi]),
                        })
                    });
                    (metric.key.to_string(), v)
                })
                .collect();
            json!({
                "config": r.config, "case": r.case, "settings": settings, "runs": r.runs,
                "converged_rate": r.converged_rate, "success_rate": r.success_rate, "metrics": stats,
                "curve_every": r.curve_every, "curve": r.curve,
            })
        })
        .collect();
    json!({
        "name": s.name, "algorithm": s.algorithm.name(), "expected": s.expected, "found": s.found,
        "varying": s.varying, "rows": rows,
    })
}
