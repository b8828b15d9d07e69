//! `mazerl bench`: env-steps/s, Q-learning agent-steps/s and DQN sample-gradients/s per backend,
//! maze and batch size, labelled with the adapter. A row whose batch does not fit the host's memory
//! is skipped with a note naming what would fit.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use super::{emit, load_or_paper, ReadArgs};
use mazerl::bench::{self, BenchOptions};
use mazerl::kernels::Device;
use mazerl::maze::{GenOptions, Maze};
use mazerl::{Error, Result};

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Maze file (default: the shipped paper maze).
    #[arg(long, conflicts_with = "mazes")]
    maze: Option<PathBuf>,
    /// Mazes to measure each workload on, comma-separated: maze files, or WIDTHxHEIGHT for a
    /// generated maze (`mazerl maze gen --seed 0`), e.g. 61x21,121x41,201x101,401x201.
    #[arg(long, value_delimiter = ',')]
    mazes: Vec<String>,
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
    let read = ReadArgs { allow_unreachable: false };
    let mazes = if a.mazes.is_empty() {
        vec![load_or_paper(a.maze.as_deref(), &read)?]
    } else {
        a.mazes.iter().map(|m| maze_arg(m, &read)).collect::<Result<_>>()?
    };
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
        let (m, setup) = (&r.maze, r.setup_seconds);
        eprintln!(
            "  {w} {b} {m} n={n}: {:.3e} {}, range {} (set-up {setup:.2} s)",
            r.steps_per_second,
            r.unit,
            r.range()
        );
    };
    let mut rows = Vec::new();
    let mut devices = Vec::new();
    if cpu {
        devices.push(Device::Cpu);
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
                devices.push(gpu);
            }
            Err(e) if cpu => eprintln!("skipping GPU rows: {e}"),
            Err(e) => return Err(e),
        }
    }
    for device in &devices {
        let b = device.kind();
        for &n in &a.sizes {
            let r = bench::env_pool_rows(device, &[n], &opts, progress);
            rows.extend(fitting(&format!("env_step_pool {b} n={n}"), r)?);
        }
        for maze in &mazes {
            let m = format!("{}x{}", maze.width(), maze.height());
            for &n in &a.sizes {
                let r = bench::env_step_rows(maze, device, &[n], &opts, progress);
                rows.extend(fitting(&format!("env_step {b} {m} n={n}"), r)?);
            }
            for &n in &a.sizes {
                let r = bench::q_learn_rows(maze, device, &[n], &opts, progress);
                rows.extend(fitting(&format!("q_learn {b} {m} n={n}"), r)?);
            }
            for &h in &a.dqn_hidden {
                for &n in &a.dqn_sizes {
                    let r = bench::dqn_rows(maze, device, &[n], &[h], &opts, progress);
                    rows.extend(fitting(&format!("dqn_h{h} {b} {m} n={n}"), r)?);
                }
            }
        }
    }
    if a.json {
        emit(&(serde_json::to_string(&rows).map_err(|e| Error::invalid("json", e.to_string()))? + "\n"))
    } else {
        emit(&bench::table(&rows))
    }
}

/// A `--mazes` entry: a maze file, or `WIDTHxHEIGHT` for a generated one (seed 0) when no file of
/// that name exists.
fn maze_arg(arg: &str, read: &ReadArgs) -> Result<Maze> {
    let path = std::path::Path::new(arg);
    if path.exists() {
        return load_or_paper(Some(path), read);
    }
    let size =
        arg.split_once('x').and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)));
    match size {
        Some((w, h)) => Ok(Maze::generate(&GenOptions::new(w, h, 0))?),
        None => Err(Error::setting(
            "mazes",
            format!("'{arg}' is neither a maze file nor a size WIDTHxHEIGHT (e.g. 401x201)"),
        )),
    }
}

/// The rows of one measurement, or none, with a note, when its batch does not fit the host's
/// memory (the note names what would fit); any other error stops the bench.
fn fitting(what: &str, rows: Result<Vec<bench::BenchRow>>) -> Result<Vec<bench::BenchRow>> {
    match rows {
        Err(Error::TooLarge(why)) => {
            eprintln!("  {what}: skipped, {why}");
            Ok(Vec::new())
        }
        r => r,
    }
}
