//! `mazerl bench`: env-steps/s, Q-learning agent-steps/s and DQN sample-gradients/s per backend
//! and batch size, labelled with the adapter.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use super::{emit, load_or_paper, ReadArgs};
use mazerl::bench::{self, BenchOptions};
use mazerl::kernels::Device;
use mazerl::{Error, Result};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Maze file (default: the shipped paper maze).
    #[arg(long)]
    maze: Option<PathBuf>,
    /// Batch sizes, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,64,1024,4096,65536")]
    sizes: Vec<usize>,
    /// DQN batch sizes (networks), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,64,1024")]
    dqn_sizes: Vec<usize>,
    /// DQN hidden widths, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "10,30")]
    dqn_hidden: Vec<u32>,
    /// cpu, gpu or all (default: all: the CPU path and every GPU adapter found, software labelled).
    #[arg(long, default_value = "all")]
    backend: String,
    /// Short measurements (smoke runs).
    #[arg(long)]
    quick: bool,
    /// Timed runs of each row's work; the row reports their median and range (default 3, 1 with
    /// --quick).
    #[arg(long)]
    repeats: Option<u32>,
    /// One JSON array of rows on stdout (progress on stderr).
    #[arg(long)]
    json: bool,
}

/// Runs `mazerl bench`.
pub fn run(a: BenchArgs) -> Result<()> {
    let maze = load_or_paper(a.maze.as_deref(), &ReadArgs { allow_unreachable: false })?;
    if a.sizes.is_empty() || a.sizes.contains(&0) {
        return Err(Error::setting("sizes", "give one or more batch sizes, each at least 1"));
    }
    if a.dqn_sizes.contains(&0) {
        return Err(Error::setting("dqn_sizes", "each batch size must be at least 1"));
    }
    let (cpu, gpu) = match a.backend.as_str() {
        "all" => (true, true),
        "cpu" => (true, false),
        "gpu" => (false, true),
        other => return Err(Error::setting("backend", format!("'{other}' is not one of all, cpu, gpu"))),
    };
    if a.repeats == Some(0) {
        return Err(Error::setting("repeats", "must be at least 1 (one timed run per row)"));
    }
    let opts = if a.quick {
        BenchOptions {
            min_time: Duration::from_millis(50),
            max_steps: 1 << 14,
            repeats: a.repeats.unwrap_or(1),
        }
    } else {
        let default = BenchOptions::default();
        BenchOptions { repeats: a.repeats.unwrap_or(default.repeats), ..default }
    };
    let progress = |r: &bench::BenchRow| {
        let (w, b, n) = (&r.workload, &r.backend, r.n);
        eprintln!("  {w} {b} n={n}: {:.3e} {}, range {}", r.steps_per_second, r.unit, r.range());
    };
    let mut rows = Vec::new();
    if cpu {
        let cpu = Device::Cpu;
        rows.extend(bench::env_step_rows(&maze, &cpu, &a.sizes, &opts, progress)?);
        rows.extend(bench::q_learn_rows(&maze, &cpu, &a.sizes, &opts, progress)?);
        rows.extend(bench::dqn_rows(&maze, &cpu, &a.dqn_sizes, &a.dqn_hidden, &opts, progress)?);
    }
    if gpu {
        match Device::gpu(true) {
            Ok(gpu) => {
                if gpu.is_software() {
                    eprintln!(
                        "note: {} is a software adapter: its figures check correctness, not speed",
                        gpu.name()
                    );
                }
                rows.extend(bench::env_step_rows(&maze, &gpu, &a.sizes, &opts, progress)?);
                rows.extend(bench::q_learn_rows(&maze, &gpu, &a.sizes, &opts, progress)?);
                rows.extend(bench::dqn_rows(&maze, &gpu, &a.dqn_sizes, &a.dqn_hidden, &opts, progress)?);
            }
            Err(e) if cpu => eprintln!("skipping GPU rows: {e}"),
            Err(e) => return Err(e),
        }
    }
    if a.json {
        emit(&(serde_json::to_string(&rows).map_err(|e| Error::invalid("json", e.to_string()))? + "\n"))
    } else {
        emit(&bench::table(&rows))
    }
}
