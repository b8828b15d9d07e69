//! `mazerl paper`: the paper's experiments on its 61 x 21 maze, in one command.
//!
//! Two sweeps through the sweep machinery (so they resume after a crash and leave their raw
//! `runs.jsonl`): the built-in `examples/paper-q.toml` (Tables 3 and 4: nine cases x 50 repeats,
//! with and without epsilon-greedy, adaptive alpha/gamma off and on) into `DIR/q`, and
//! `examples/paper-dqn.toml` (Table 5's RL reading: nine widths x 2000 episodes x several seeds)
//! into `DIR/dqn`; then Table 5 as the paper ran it, nine supervised regressions of Q*
//! ([`crate::fit`], about a second). [`tables`] reads everything back, [`plots`] draws it, and
//! [`report`] puts our figures beside the paper's ([`reference`](mod@reference)) in
//! `DIR/report.md` and its CSV tables.

pub mod plots;
pub mod reference;
pub mod report;
pub mod tables;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::kernels::DeviceRequest;
use crate::sweep::{self, RunOptions, Spec};

/// The two shipped specs, built in so `mazerl paper` runs from any folder.
///
/// `examples/paper-q.toml`: Tables 3 and 4 (nine cases x 50 repeats, with and without
/// epsilon-greedy, adaptive alpha/gamma off and on).
pub const PAPER_Q_SPEC: &str = include_str!("../../examples/paper-q.toml");
/// `examples/paper-dqn.toml`: Table 5's RL reading (nine hidden widths, seeds x 2000 episodes).
pub const PAPER_DQN_SPEC: &str = include_str!("../../examples/paper-dqn.toml");

/// What `mazerl paper` runs.
#[derive(Clone, Debug)]
pub struct PaperOptions {
    /// The output folder: the sweeps go to `out/q` and `out/dqn`, the report to `out/report.md`.
    pub out: PathBuf,
    /// A smaller reproduction: [`QUICK_Q_REPEATS`] repeats, [`QUICK_DQN_ITERATIONS`] DQN
    /// iterations, one seed per width.
    pub quick: bool,
    /// Q-learning repeats per configuration (default: the spec's 50, or the quick value).
    pub q_repeats: Option<u32>,
    /// DQN seeds per width (default [`DQN_SEEDS`]).
    pub dqn_seeds: Option<u32>,
    /// Training episodes per DQN (default: the spec's 2000, or [`QUICK_DQN_ITERATIONS`]).
    pub dqn_iterations: Option<u32>,
    /// The device to train on (`auto`, `cpu` or `gpu`).
    pub backend: DeviceRequest,
    /// Show progress bars (they stay hidden anyway when stderr is not a terminal).
    pub progress: bool,
}

/// Q-learning repeats per configuration with `--quick` (the full run has 50).
pub const QUICK_Q_REPEATS: u32 = 10;
/// DQN episodes per network with `--quick` (the full run has 2000).
pub const QUICK_DQN_ITERATIONS: u32 = 200;
/// Seeds per Table 5 width in the full reproduction: one network per width, as the paper's Table 5
/// (more seeds show the spread between seeds; each one adds about a minute on two cores).
pub const DQN_SEEDS: u32 = 1;

/// How long each part took.
#[derive(Clone, Debug, Default)]
pub struct PaperTimes {
    /// Wall seconds of the Q-learning sweep in this invocation (runs found done cost nothing).
    pub q_seconds: f64,
    /// Wall seconds of the DQN sweep in this invocation.
    pub dqn_seconds: f64,
    /// The supervised Table 5 (nine fits of Q*).
    pub fit_seconds: f64,
    /// Wall seconds of the supervised fits, reading back, plotting and writing the report.
    pub report_seconds: f64,
    /// Wall seconds of the whole command.
    pub total_seconds: f64,
    /// The device kind the sweeps trained on (`cpu` or `gpu`; empty when every run was already done).
    pub backend: String,
    /// Set when `stop` ended the run early: what is saved and how to resume. No report is written.
    pub interrupted: Option<String>,
}

/// Replaces the value of a top-level `key = value` line of a spec (the value must be there).
fn set_line(text: &str, key: &str, value: u32) -> Result<String> {
    let mut found = false;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            let bare = l.split('#').next().unwrap_or("").trim();
            match bare.split_once('=') {
                Some((k, _)) if k.trim() == key && !found => {
                    found = true;
                    format!("{key} = {value}")
                }
                _ => l.to_string(),
            }
        })
        .collect();
    if !found {
        return Err(Error::invalid(key, "the built-in paper spec has no such line (a mazerl bug)"));
    }
    Ok(out.join("\n") + "\n")
}

/// The Q-learning spec `mazerl paper` runs with these options.
pub fn q_spec(opts: &PaperOptions) -> Result<Spec> {
    let repeats = opts.q_repeats.or(opts.quick.then_some(QUICK_Q_REPEATS));
    let text = match repeats {
        Some(0) => return Err(Error::setting("repeats", "must be at least 1")),
        Some(r) => set_line(PAPER_Q_SPEC, "repeats", r)?,
        None => PAPER_Q_SPEC.to_string(),
    };
    Spec::parse(&text, "examples/paper-q.toml (built in)")
}

/// The DQN spec `mazerl paper` runs with these options.
pub fn dqn_spec(opts: &PaperOptions) -> Result<Spec> {
    let seeds = opts.dqn_seeds.unwrap_or(DQN_SEEDS);
    if seeds == 0 {
        return Err(Error::setting("dqn_seeds", "must be at least 1"));
    }
    let mut text = set_line(PAPER_DQN_SPEC, "repeats", seeds)?;
    match opts.dqn_iterations.or(opts.quick.then_some(QUICK_DQN_ITERATIONS)) {
        Some(0) => return Err(Error::setting("dqn_iterations", "must be at least 1")),
        Some(i) => text = set_line(&text, "iterations", i)?,
        None => {}
    }
    Spec::parse(&text, "examples/paper-dqn.toml (built in)")
}

/// Runs (or resumes) both sweeps into `opts.out` and writes the report. `stop` ends early after the
/// dispatch in flight, keeping every finished batch (run the same command again to resume).
pub fn run(opts: &PaperOptions, stop: &AtomicBool, log: &mut dyn FnMut(&str)) -> Result<PaperTimes> {
    let t0 = Instant::now();
    let q = q_spec(opts)?;
    let d = dqn_spec(opts)?;
    let mut times = PaperTimes::default();
    for (spec, sub, what) in [(&q, "q", "Q-learning (Tables 3-4)"), (&d, "dqn", "DQN (Table 5)")] {
        let t = Instant::now();
        log(&format!(
            "{what}: {} configurations x {} repeats = {} runs -> {}",
            spec.configs.len(),
            spec.repeats,
            spec.total_runs(),
            opts.out.join(sub).display()
        ));
        let r = sweep::run_sweep(
            spec,
            &RunOptions {
                out: opts.out.join(sub),
                backend: opts.backend,
                resume: true,
                shard: sweep::Shard::ALL,
                batch: None,
                progress: opts.progress,
            },
            stop,
            log,
        )?;
        if r.interrupted {
            times.interrupted = Some(format!(
                "stopped: {} of {} {what} runs are saved in {}; run the same command again to resume",
                r.done_before + r.trained,
                r.expected,
                opts.out.join(sub).display()
            ));
            return Ok(times);
        }
        if !r.backend.is_empty() {
            times.backend = r.backend.clone();
        }
        let secs = t.elapsed().as_secs_f64();
        log(&format!("  {} trained now, {} found done, in {secs:.1} s", r.trained, r.done_before));
        if sub == "q" {
            times.q_seconds = secs;
        } else {
            times.dqn_seconds = secs;
        }
    }
    let t = Instant::now();
    let maze = &q.mazes.values().next().expect("the paper spec names a maze").maze;
    let fits = crate::fit::table5(maze, &crate::fit::FitOptions::default())?;
    times.fit_seconds = t.elapsed().as_secs_f64();
    log(&format!("Table 5 as the paper ran it: nine supervised fits of Q* in {:.2} s", times.fit_seconds));
    let t = Instant::now();
    sweep::write_summary(&opts.out.join("q"))?;
    sweep::write_summary(&opts.out.join("dqn"))?;
    let tables = tables::Tables::read(&opts.out, &q, &d, (fits, times.fit_seconds))?;
    let pictures = plots::draw(&tables, maze, &opts.out)?;
    times.report_seconds = t.elapsed().as_secs_f64();
    times.total_seconds = t0.elapsed().as_secs_f64();
    report::write(&tables, opts, &times, &pictures)?;
    log(&format!("wrote {}/report.md ({} plots, PNG and SVG)", opts.out.display(), pictures.len()));
    Ok(times)
}
