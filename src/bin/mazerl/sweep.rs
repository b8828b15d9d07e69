//! `mazerl sweep run|summary|export|merge`: TOML sweeps with resume and shards, their statistics,
//! a Parquet table of their runs, and joining shard folders.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Args, Subcommand};

use mazerl::error::printable;
use mazerl::progress::interrupt_flag;
use mazerl::sweep::{run_sweep, RunOptions, Shard, Spec};
use mazerl::{Error, Result};

#[derive(Subcommand, Debug)]
pub enum SweepCmd {
    /// Train every run of a TOML sweep spec (or one shard of it), appending results to DIR/runs.jsonl.
    Run(RunArgs),
    /// Statistics over seeds per configuration: DIR/summary.csv and DIR/summary.md.
    Summary {
        /// A sweep output folder.
        dir: PathBuf,
    },
    /// Every run of a sweep folder as one Parquet table (one row per run: its settings, metrics,
    /// timing and curve as typed columns), for pandas, polars or DuckDB.
    Export {
        /// A sweep output folder.
        dir: PathBuf,
        /// The Parquet file to write (replaced whole when the export succeeds).
        #[arg(long)]
        parquet: PathBuf,
    },
    /// Join the output folders of one sweep's shards into a new folder OUT.
    Merge {
        out: PathBuf,
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The sweep spec (TOML; see docs/sweeps.md).
    pub spec: PathBuf,
    /// Output folder: spec.toml, manifest.json, runs.jsonl.
    #[arg(long)]
    pub out: PathBuf,
    /// auto (hardware GPU, else CPU), gpu (any adapter, software included) or cpu [default: auto, or
    /// MAZERL_BACKEND when set].
    #[arg(long)]
    pub backend: Option<String>,
    /// Continue the sweep in --out, skipping finished runs (starts fresh when --out has none).
    #[arg(long)]
    pub resume: bool,
    /// Only the runs whose id % n == k (`k/n`), or `auto` from Slurm / Kubernetes variables.
    // A value such as `-1/2` is taken as the value (and refused by Shard::parse), not as a flag.
    #[arg(long, allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Shard count for `--shard auto` under a Kubernetes Indexed Job (else MAZERL_SHARD_COUNT).
    #[arg(long)]
    pub shards: Option<u32>,
    /// Most runs trained side by side in one batch (default: Q-learning 256 on the CPU, 65536 on a
    /// GPU; DQN 64 on the CPU, 4096 on a GPU).
    #[arg(long)]
    pub batch: Option<usize>,
}

/// Runs one `mazerl sweep` subcommand.
pub fn run(cmd: SweepCmd) -> Result<()> {
    match cmd {
        SweepCmd::Run(a) => run_cmd(a),
        SweepCmd::Summary { dir } => {
            let s = mazerl::sweep::write_summary(&dir)?;
            eprintln!(
                "{} configurations, {} of {} runs: wrote {}/summary.csv and summary.md",
                s.rows.len(),
                s.found,
                s.expected,
                dir.display()
            );
            if s.torn {
                eprintln!(
                    "note: {}/runs.jsonl ends in a torn line (a crash mid-write); it was left out, and \
                     `mazerl sweep run SPEC --out {} --resume` trains that run again",
                    dir.display(),
                    dir.display()
                );
            }
            Ok(())
        }
        SweepCmd::Export { dir, parquet } => {
            let r = mazerl::sweep::export::export_parquet(&dir, &parquet)?;
            eprintln!("wrote {} runs x {} columns to {}", r.rows, r.columns, parquet.display());
            if r.torn {
                eprintln!(
                    "note: {}/runs.jsonl ends in a torn line (a crash mid-write); it was left out",
                    dir.display()
                );
            }
            Ok(())
        }
        SweepCmd::Merge { out, dirs } => {
            let r = mazerl::sweep::merge::merge(&out, &dirs)?;
            eprintln!(
                "merged {} runs of {} from {} folders into {} ({} duplicate lines dropped)",
                r.merged,
                r.total_runs,
                r.folders,
                out.display(),
                r.duplicates
            );
            for dir in &r.torn {
                eprintln!(
                    "note: {}/runs.jsonl ends in a torn line (a crash mid-write); it was skipped",
                    dir.display()
                );
            }
            if r.missing > 0 {
                let first: Vec<String> = r.missing_ids.iter().map(u32::to_string).collect();
                eprintln!(
                    "missing {} runs (ids {}{}); `mazerl sweep run SPEC --out {} --resume` trains them",
                    r.missing,
                    first.join(", "),
                    if r.missing as usize > r.missing_ids.len() { ", ..." } else { "" },
                    out.display()
                );
            }
            Ok(())
        }
    }
}

fn run_cmd(a: RunArgs) -> Result<()> {
    let spec = Spec::load(&a.spec)?;
    let shard = match &a.shard {
        None => Shard::ALL,
        Some(s) => Shard::parse(s, a.shards, |k| std::env::var(k).ok())?,
    };
    if a.shards.is_some() && a.shard.as_deref() != Some("auto") {
        return Err(Error::invalid("--shards", "only goes with --shard auto"));
    }
    let opts = RunOptions {
        out: a.out.clone(),
        backend: super::backend_request(a.backend.as_deref())?,
        resume: a.resume,
        shard,
        batch: a.batch,
        progress: std::io::stderr().is_terminal(),
    };
    eprintln!(
        "sweep {}: {} configurations x {} repeats = {} runs{}",
        printable(&spec.name, false),
        spec.configs.len(),
        spec.repeats,
        spec.total_runs(),
        if shard == Shard::ALL { String::new() } else { format!(", shard {shard}") }
    );
    // Ctrl-C: stop after the dispatch in flight; finished batches are already on disk.
    let stop = interrupt_flag();
    let r = run_sweep(&spec, &opts, &stop, &mut |line| eprintln!("{line}"))?;
    let dir = a.out.display();
    if r.interrupted {
        eprintln!(
            "stopped: {} of {} runs in {dir}/runs.jsonl; continue with `mazerl sweep run {} --out {dir} --resume`",
            r.done_before + r.trained,
            r.expected,
            a.spec.display()
        );
        super::stopped();
        return Ok(());
    }
    if r.trained == 0 {
        eprintln!("nothing to do: all {} runs are in {dir}/runs.jsonl", r.expected);
    } else {
        eprintln!(
            "trained {} runs in {} batches on {} in {:.2} s ({:.1} runs/s); {} of {} runs in {dir}/runs.jsonl",
            r.trained,
            r.batches,
            r.backend,
            r.seconds,
            r.trained as f64 / r.seconds.max(1e-9),
            r.done_before + r.trained,
            r.expected
        );
    }
    Ok(())
}
