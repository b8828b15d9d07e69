//! `mazerl env run`: N environments x K random steps, on one maze or on a generated pool (a new
//! maze every episode); throughput and episodes.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};

use super::maze::RewardArgs;
use super::{emit, json_text, load_or_paper, BackendArg, ReadArgs};
use mazerl::env::{replicate, Actions, AutoReset, EnvBatch, EnvConfig, MazeSet, StartMode};
use mazerl::maze::{GenOptions, Maze};
use mazerl::progress::{rate, Bar};
use mazerl::{Error, Result};

#[derive(Subcommand, Debug)]
pub enum EnvCmd {
    /// Step a batch of environments with random actions and report episodes and throughput.
    Run(EnvRunArgs),
}

#[derive(Args, Debug)]
pub struct EnvRunArgs {
    /// Maze file (default: the shipped paper maze, mazes/paper-61x21.txt).
    #[arg(long, conflicts_with = "pool")]
    maze: Option<PathBuf>,
    /// Run on a pool of this many generated mazes, each episode's maze drawn from it.
    #[arg(long)]
    pool: Option<usize>,
    /// Size of the pool's mazes, WIDTHxHEIGHT (odd sides).
    #[arg(long, default_value = "21x21", requires = "pool")]
    pool_size: String,
    /// Seed of the pool's generator (another seed gives other mazes).
    #[arg(long, default_value_t = 0, requires = "pool")]
    pool_seed: u32,
    /// Environments in the batch.
    #[arg(long, default_value_t = 4096)]
    envs: usize,
    /// Steps per environment.
    #[arg(long, default_value_t = 10_000)]
    steps: u32,
    /// Per-episode step cap (truncation).
    #[arg(long, default_value_t = EnvConfig::default().max_steps)]
    max_steps: u32,
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Start each episode on a random open cell instead of the start cell.
    #[arg(long)]
    random_start: bool,
    /// Auto-reset: next-step (the step after an episode's end resets, reward 0) or same-step.
    #[arg(long, default_value = "next-step", value_parser = ["next-step", "same-step"])]
    autoreset: String,
    #[command(flatten)]
    rewards: RewardArgs,
    #[command(flatten)]
    backend: BackendArg,
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    read: ReadArgs,
}

/// Runs one `mazerl env` subcommand.
pub fn run(cmd: EnvCmd) -> Result<()> {
    let EnvCmd::Run(a) = cmd;
    if a.steps == 0 {
        return Err(Error::setting("steps", "must be at least 1"));
    }
    let mazes = match a.pool {
        None => vec![load_or_paper(a.maze.as_deref(), &a.read)?],
        Some(count) => {
            let (w, h) = parse_size(&a.pool_size)?;
            let opts = GenOptions::new(w, h, a.pool_seed);
            // The generator's width and height are this command's --pool-size.
            opts.validate().map_err(|e| Error::setting("pool_size", e.to_string()))?;
            Maze::generate_pool(&opts, count)?
        }
    };
    let config = EnvConfig {
        rewards: a.rewards.rewards(),
        start: if a.random_start { StartMode::RandomOpen } else { StartMode::Fixed },
        autoreset: if a.autoreset == "same-step" { AutoReset::SameStep } else { AutoReset::NextStep },
        max_steps: a.max_steps,
        seed: a.seed,
        pool: a.pool.map_or(0, |_| mazes.len() as u32),
    };
    config.validate()?;
    let device = a.backend.select()?.device;
    let env_maze = replicate(a.envs)?;
    let set = MazeSet::new(&mazes)?;
    let maze_bytes = set.bytes();
    let mut batch = EnvBatch::new(&device, set, env_maze, config)?;
    // Progress in slices of the run; without a terminal the run is one dispatch sequence.
    let show = std::io::stderr().is_terminal();
    let bar = if show { Bar::new(a.steps as u64, "steps per env") } else { Bar::hidden() };
    let slice = if show { a.steps.div_ceil(20).max(1) } else { a.steps };
    let t0 = Instant::now();
    let mut done = 0;
    while done < a.steps {
        let k = slice.min(a.steps - done);
        batch.run(Actions::Random, k)?;
        done += k;
        if show {
            batch.sync()?;
            let steps = a.envs as f64 * done as f64;
            bar.set(done as u64, &rate(steps, t0.elapsed().as_secs_f64(), "env-steps"));
        }
    }
    batch.sync()?;
    let seconds = t0.elapsed().as_secs_f64();
    bar.clear();
    let s = batch.state()?;
    let total_steps = a.envs as u64 * a.steps as u64;
    let episodes: u64 = s.episodes.iter().map(|&e| e as u64).sum();
    let goals: u64 = s.goals.iter().map(|&g| g as u64).sum();
    let ended: Vec<f32> = (0..s.len()).filter(|&i| s.episodes[i] > 0).map(|i| s.last_ret[i]).collect();
    let mean_last_return = if ended.is_empty() {
        None
    } else {
        Some(ended.iter().map(|&r| r as f64).sum::<f64>() / ended.len() as f64)
    };
    #[derive(serde::Serialize)]
    struct Summary {
        envs: usize,
        steps_per_env: u32,
        total_steps: u64,
        backend: &'static str,
        adapter: String,
        software_adapter: bool,
        wall_seconds: f64,
        steps_per_second: f64,
        episodes_ended: u64,
        episodes_reached_goal: u64,
        mean_last_return: Option<f64>,
        pool: Option<usize>,
        maze_table_bytes: u64,
    }
    let summary = Summary {
        envs: a.envs,
        steps_per_env: a.steps,
        total_steps,
        backend: device.kind(),
        adapter: device.name(),
        software_adapter: device.is_software(),
        wall_seconds: seconds,
        steps_per_second: total_steps as f64 / seconds,
        episodes_ended: episodes,
        episodes_reached_goal: goals,
        mean_last_return,
        pool: a.pool,
        maze_table_bytes: maze_bytes,
    };
    if a.json {
        return emit(&json_text(&summary)?);
    }
    let on = match a.pool {
        Some(k) => format!(" on a pool of {k} {} mazes ({} bytes of maze tables)", a.pool_size, maze_bytes),
        None => String::new(),
    };
    emit(&format!(
        "{} random-action environments{on} x {} steps on {} ({}{})\n  {:.3e} env-steps/s ({} steps in {:.3} s)\n  \
         episodes ended {}, reached the goal {}, mean return of each env's last episode {}\n",
        summary.envs,
        summary.steps_per_env,
        summary.backend,
        summary.adapter,
        if summary.software_adapter { ", software adapter: not a speed figure" } else { "" },
        summary.steps_per_second,
        summary.total_steps,
        summary.wall_seconds,
        summary.episodes_ended,
        summary.episodes_reached_goal,
        summary.mean_last_return.map_or("n/a".into(), |r| format!("{r:.3}")),
    ))
}

/// `WIDTHxHEIGHT` as two numbers.
fn parse_size(text: &str) -> Result<(usize, usize)> {
    let bad = || Error::setting("pool_size", format!("'{text}' is not WIDTHxHEIGHT (for example 21x11)"));
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?))
}
