//! `mazerl maze gen|info|show|solve`: generate, measure, draw and solve mazes.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::{check_outputs, emit, json_text, ReadArgs};
use mazerl::maze::{render, GenOptions, Maze, Overlay, Rewards, SolveOptions};
use mazerl::Result;

#[derive(Subcommand, Debug)]
pub enum MazeCmd {
    /// Generate a seeded maze (perfect maze plus braiding) and write it as digits.
    Gen(GenArgs),
    /// The paper's Table 2 metrics of a maze.
    Info {
        file: PathBuf,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        read: ReadArgs,
    },
    /// Draw a maze in the terminal, or to PNG / SVG.
    Show(ShowArgs),
    /// Value iteration: V* and Q* for the given rewards and gamma (the learners' oracle).
    Solve(SolveArgs),
}

#[derive(Args, Debug)]
pub struct GenArgs {
    /// Columns (odd, >= 3).
    #[arg(long)]
    width: usize,
    /// Rows (odd, >= 3).
    #[arg(long)]
    height: usize,
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Target fraction of wall cells (down from the perfect maze's ~0.5).
    #[arg(long)]
    wall_density: Option<f64>,
    /// Target mean number of open neighbours of an open cell.
    #[arg(long)]
    branching: Option<f64>,
    /// Wanted BFS distance from start to goal (clamped to the largest there is).
    #[arg(long)]
    path_length: Option<u32>,
    /// Fraction of dead ends to open before the density/branching step, in [0, 1].
    #[arg(long)]
    braid: Option<f64>,
    /// Write here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct ShowArgs {
    file: PathBuf,
    /// Write a PNG picture here.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Write an SVG picture here.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Pixels per cell in the PNG.
    #[arg(long, default_value_t = 12)]
    cell_px: u32,
    /// Overlay the BFS shortest path.
    #[arg(long)]
    path: bool,
    /// Overlay the optimal policy of value iteration (default rewards, --gamma).
    #[arg(long)]
    policy: bool,
    #[arg(long, default_value_t = 0.9)]
    gamma: f64,
    #[command(flatten)]
    read: ReadArgs,
}

#[derive(Args, Debug, Clone, Copy)]
pub struct RewardArgs {
    /// Reward for entering a goal cell.
    #[arg(long, default_value_t = Rewards::default().goal, allow_negative_numbers = true)]
    reward_goal: f32,
    /// Reward for any other move.
    #[arg(long, default_value_t = Rewards::default().step, allow_negative_numbers = true)]
    reward_step: f32,
    /// Reward for bumping into a wall or the grid edge (the agent stays).
    #[arg(long, default_value_t = Rewards::default().wall, allow_negative_numbers = true)]
    reward_wall: f32,
}

impl RewardArgs {
    pub fn rewards(&self) -> Rewards {
        Rewards { goal: self.reward_goal, step: self.reward_step, wall: self.reward_wall }
    }
}

#[derive(Args, Debug)]
pub struct SolveArgs {
    file: PathBuf,
    #[arg(long, default_value_t = 0.9)]
    gamma: f64,
    #[command(flatten)]
    rewards: RewardArgs,
    /// Print V*, the greedy path and the convergence as JSON.
    #[arg(long)]
    json: bool,
    /// Save V* as a float64 .npy array of shape [height, width] (NaN on walls).
    #[arg(long)]
    save_v: Option<PathBuf>,
    /// Draw the optimal policy in the terminal.
    #[arg(long)]
    show: bool,
    #[command(flatten)]
    read: ReadArgs,
}

/// Runs one `mazerl maze` subcommand.
pub fn run(cmd: MazeCmd) -> Result<()> {
    match cmd {
        MazeCmd::Gen(a) => {
            check_outputs([&a.out])?;
            let opts = GenOptions {
                width: a.width,
                height: a.height,
                seed: a.seed,
                wall_density: a.wall_density,
                branching: a.branching,
                path_length: a.path_length,
                braid: a.braid,
            };
            let maze = Maze::generate(&opts)?;
            let m = maze.metrics();
            eprintln!(
                "{}x{}: wall density {:.4}, branching {:.4}, shortest path {}, dead ends {}",
                m.width,
                m.height,
                m.wall_density,
                m.branching_factor,
                m.shortest_path.map_or("none".to_string(), |d| d.to_string()),
                m.dead_ends
            );
            match a.out {
                Some(path) => mazerl::io::write_file(&path, maze.to_digits().as_bytes()),
                None => emit(&maze.to_digits()),
            }
        }
        MazeCmd::Info { file, json, read } => {
            let maze = Maze::load(&file, &read.options())?;
            let m = maze.metrics();
            if json {
                return emit(&json_text(&m)?);
            }
            let path = m.shortest_path.map_or("unreachable".to_string(), |d| format!("{d} steps"));
            emit(&format!(
                "{}\n  size              {} x {} ({} cells)\n  wall density      {:.4}\n  open ratio        {:.4}\n  \
                 branching factor  {:.4}\n  shortest path     {path}\n  dead ends         {}\n  reachable cells   {}\n",
                file.display(),
                m.width,
                m.height,
                m.width * m.height,
                m.wall_density,
                m.open_ratio,
                m.branching_factor,
                m.dead_ends,
                m.reachable_cells
            ))
        }
        MazeCmd::Show(a) => {
            check_outputs([&a.png, &a.svg])?;
            let maze = Maze::load(&a.file, &a.read.options())?;
            let path = if a.path { maze.shortest_path_cells() } else { None };
            let solution = if a.policy {
                Some(maze.value_iteration(&Rewards::default(), a.gamma, &SolveOptions::default())?)
            } else {
                None
            };
            let overlay =
                Overlay { path: path.as_deref(), policy: solution.as_ref().map(|s| s.policy.as_slice()) };
            let mut wrote = false;
            if let Some(p) = &a.png {
                mazerl::io::write_file(p, &render::to_png(&maze, Some(&overlay), a.cell_px)?)?;
                eprintln!("wrote {}", p.display());
                wrote = true;
            }
            if let Some(p) = &a.svg {
                mazerl::io::write_file(p, render::to_svg(&maze, Some(&overlay)).as_bytes())?;
                eprintln!("wrote {}", p.display());
                wrote = true;
            }
            if !wrote {
                emit(&render::to_terminal(&maze, Some(&overlay)))?;
            }
            Ok(())
        }
        MazeCmd::Solve(a) => solve(a),
    }
}

fn solve(a: SolveArgs) -> Result<()> {
    check_outputs([&a.save_v])?;
    let maze = Maze::load(&a.file, &a.read.options())?;
    let rewards = a.rewards.rewards();
    let sol = maze.value_iteration(&rewards, a.gamma, &SolveOptions::default())?;
    let (path, reached) = sol.greedy_path(&maze);
    if let Some(p) = &a.save_v {
        mazerl::io::npy::write(p, &[maze.height(), maze.width()], &sol.v)?;
        eprintln!("wrote {} (float64, shape [{}, {}])", p.display(), maze.height(), maze.width());
    }
    let v_start = sol.v[maze.start()];
    if a.json {
        #[derive(serde::Serialize)]
        struct Out<'a> {
            gamma: f64,
            reward_goal: f32,
            reward_step: f32,
            reward_wall: f32,
            iterations: usize,
            converged: bool,
            v_start: f64,
            greedy_path_len: Option<usize>,
            shortest_path: Option<u32>,
            v: &'a [f64],
        }
        let v: Vec<f64> = sol.v.clone();
        return emit(&json_text(&Out {
            gamma: a.gamma,
            reward_goal: rewards.goal,
            reward_step: rewards.step,
            reward_wall: rewards.wall,
            iterations: sol.iterations,
            converged: sol.converged,
            v_start,
            greedy_path_len: reached.then(|| path.len() - 1),
            shortest_path: maze.metrics().shortest_path,
            v: &v,
        })?);
    }
    let mut text = format!(
        "value iteration: gamma {}, rewards goal {} step {} wall {}\n  iterations   {} ({})\n  V*(start)    {v_start:.6}\n",
        a.gamma,
        rewards.goal,
        rewards.step,
        rewards.wall,
        sol.iterations,
        if sol.converged { "converged" } else { "NOT converged" },
    );
    text.push_str(&match (reached, maze.metrics().shortest_path) {
        (true, Some(bfs)) => format!("  greedy path  {} steps (BFS shortest: {bfs})\n", path.len() - 1),
        _ => "  greedy path  does not reach a goal\n".to_string(),
    });
    if a.show {
        text.push_str(&render::to_terminal(&maze, Some(&Overlay { policy: Some(&sol.policy), path: None })));
    }
    emit(&text)
}
