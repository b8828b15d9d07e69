//! The `mazerl` command line: parses, calls the library, prints. Every error becomes one message
//! on stderr and a non-zero exit; nothing here panics on user input.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand};

use mazerl::backend::{self, BackendRequest};
use mazerl::batch::{new_batch, Actions};
use mazerl::bench::{self, BenchOptions};
use mazerl::dqn::{DqnBatchConfig, DqnConfig};
use mazerl::env::{AutoReset, EnvConfig, MazeSet, Rewards, StartMode};
use mazerl::maze::{render, GenOptions, Maze, Overlay, ParseOptions, SolveOptions};
use mazerl::{Error, Result};

/// The shipped paper maze (61x21, Table 2 metrics), used when `--maze` is not given.
const PAPER_MAZE: &str = include_str!("../mazes/paper-61x21.txt");

#[derive(Parser, Debug)]
#[command(
    name = "mazerl",
    version,
    about = "Thousands of grid-maze environments and RL agents at once, on GPU (wgpu) or CPU (rayon)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate, measure, draw and solve mazes.
    #[command(subcommand)]
    Maze(MazeCmd),
    /// Batched environments.
    #[command(subcommand)]
    Env(EnvCmd),
    /// Train a batch of agents.
    #[command(subcommand)]
    Train(TrainCmd),
    /// Throughput table: env-steps/s and Q-learning agent-steps/s by backend and batch size.
    Bench(BenchArgs),
    /// Sweeps from a TOML spec: run (with resume and shards), merge, summary.
    #[command(subcommand)]
    Sweep(mazerl::sweep::cli::SweepCmd),
    /// Reproduce the paper on its 61x21 maze: Tables 2-6 beside ours, plots and raw results in
    /// DIR/report.md (resumes when DIR holds an interrupted run of the same command).
    Paper(PaperArgs),
    /// GPU adapters found, and what `--backend auto` would pick.
    Devices {
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand, Debug)]
enum MazeCmd {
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
struct ReadArgs {
    /// Accept a maze whose goal cannot be reached from the start.
    #[arg(long)]
    allow_unreachable: bool,
}

#[derive(Args, Debug)]
struct GenArgs {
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
struct ShowArgs {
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
struct RewardArgs {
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
    fn rewards(&self) -> Rewards {
        Rewards { goal: self.reward_goal, step: self.reward_step, wall: self.reward_wall }
    }
}

#[derive(Args, Debug)]
struct SolveArgs {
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

#[derive(Subcommand, Debug)]
enum EnvCmd {
    /// Step a batch of environments with random actions and report episodes and throughput.
    Run(EnvRunArgs),
}

#[derive(Args, Debug)]
struct BackendArg {
    /// auto (hardware GPU, else CPU), gpu (any adapter, software included) or cpu.
    #[arg(long, env = "MAZERL_BACKEND", default_value = "auto")]
    backend: String,
}

impl BackendArg {
    fn request(&self) -> Result<BackendRequest> {
        self.backend.parse()
    }
}

#[derive(Args, Debug)]
struct PaperArgs {
    /// Output folder: report.md, its plots and CSV tables, and the sweeps under q/ and dqn/.
    #[arg(long, default_value = "results/paper")]
    out: PathBuf,
    /// A smaller reproduction in seconds: 10 Q-learning repeats, one DQN seed of 200 iterations.
    #[arg(long)]
    quick: bool,
    /// Q-learning repeats per configuration (default 50, the paper's; 10 with --quick).
    #[arg(long)]
    repeats: Option<u32>,
    /// Seeds per Table 5 network (default 3; 1 with --quick).
    #[arg(long)]
    dqn_seeds: Option<u32>,
    #[command(flatten)]
    backend: BackendArg,
}

#[derive(Args, Debug)]
struct EnvRunArgs {
    /// Maze file (default: the shipped paper maze, mazes/paper-61x21.txt).
    #[arg(long)]
    maze: Option<PathBuf>,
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

#[derive(Subcommand, Debug)]
enum TrainCmd {
    /// Tabular Q-learning: N agents, each with its own Q-table, trained side by side.
    Q(Box<TrainQArgs>),
    /// Deep Q-networks: N small networks (widths from --hidden, in turn) trained side by side.
    Dqn(Box<TrainDqnArgs>),
}

/// The floor of the default DQN epsilon schedule.
fn dqn_epsilon_min() -> f32 {
    match DqnConfig::default().epsilon_schedule {
        mazerl::qlearn::EpsilonSchedule::Decay { min, .. } => min,
        _ => 0.1,
    }
}

/// The default hard target-copy period.
fn dqn_target_every() -> u32 {
    match DqnConfig::default().target {
        mazerl::dqn::TargetUpdate::Hard { every } => every,
        mazerl::dqn::TargetUpdate::Soft { .. } => 250,
    }
}

#[derive(Args, Debug)]
struct TrainDqnArgs {
    /// Maze file; give it several times (or comma-separated) to train every network on all of them,
    /// one per iteration in turn (default: the shipped paper maze).
    #[arg(long, value_delimiter = ',')]
    maze: Vec<PathBuf>,
    /// Mazes the networks never saw: report the greedy policy's success rate on them.
    #[arg(long, value_delimiter = ',')]
    eval_mazes: Vec<PathBuf>,
    /// Networks (seed --seed, streams 0..N).
    #[arg(long, default_value_t = 9)]
    agents: usize,
    /// Hidden widths (1..=64), taken by the agents in turn (default: the paper's Table 5).
    #[arg(long, value_delimiter = ',', default_value = "20,20,15,10,25,5,30,18,15")]
    hidden: Vec<u32>,
    /// Iterations per network: one iteration is one training episode.
    #[arg(long, default_value_t = DqnConfig::default().episodes)]
    iterations: u32,
    /// Per-episode step cap.
    #[arg(long, default_value_t = DqnConfig::default().max_steps)]
    max_steps: u32,
    /// What the network sees: onehot (cell index), coords (row, col), sensors (walls around,
    /// position, offset to the goal).
    #[arg(long, default_value = "onehot")]
    encoding: String,
    #[arg(long, default_value_t = DqnConfig::default().gamma)]
    gamma: f32,
    #[arg(long, default_value_t = DqnConfig::default().epsilon)]
    epsilon: f32,
    /// Pure greedy, no exploration.
    #[arg(long, conflicts_with_all = ["epsilon_decay", "epsilon_linear", "adaptive_epsilon", "epsilon_fixed"])]
    no_epsilon: bool,
    /// Keep epsilon constant.
    #[arg(long, conflicts_with_all = ["epsilon_decay", "epsilon_linear", "adaptive_epsilon"])]
    epsilon_fixed: bool,
    /// Multiply epsilon by (1 - D) every step, down to --epsilon-min (the default schedule).
    #[arg(long, conflicts_with_all = ["epsilon_linear", "adaptive_epsilon"])]
    epsilon_decay: Option<f32>,
    /// Lower epsilon linearly to --epsilon-min over this many steps.
    #[arg(long, conflicts_with = "adaptive_epsilon")]
    epsilon_linear: Option<u32>,
    /// Adapt epsilon per episode with this rate.
    #[arg(long)]
    adaptive_epsilon: Option<f32>,
    #[arg(long, default_value_t = dqn_epsilon_min())]
    epsilon_min: f32,
    /// Learning rate.
    #[arg(long, default_value_t = DqnConfig::default().lr, allow_negative_numbers = true)]
    lr: f32,
    /// Decay the learning rate linearly to this value over --lr-decay-steps gradient steps.
    #[arg(long, default_value_t = DqnConfig::default().lr_decay.map_or(0.0, |d| d.min))]
    lr_min: f32,
    /// Gradient steps of the learning-rate decay (0: a constant rate).
    #[arg(long, default_value_t = DqnConfig::default().lr_decay.map_or(0, |d| d.steps))]
    lr_decay_steps: u32,
    /// sgd or adam.
    #[arg(long, default_value = "adam")]
    optimizer: String,
    #[arg(long, default_value_t = 0.9)]
    beta1: f32,
    #[arg(long, default_value_t = 0.999)]
    beta2: f32,
    #[arg(long, default_value_t = 1e-8)]
    adam_eps: f32,
    /// Huber loss with this delta (default 1; --mse for the paper's mean squared error).
    #[arg(long, default_value_t = 1.0, conflicts_with = "mse")]
    huber: f32,
    /// Mean squared error loss instead of Huber.
    #[arg(long)]
    mse: bool,
    /// Clip every gradient element to [-C, C].
    #[arg(long)]
    grad_clip: Option<f32>,
    /// L2 weight decay (added to the gradient).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    weight_decay: f32,
    /// Minibatch size (1..=64).
    #[arg(long, default_value_t = DqnConfig::default().batch_size)]
    batch_size: u32,
    /// Replay memory capacity (transitions).
    #[arg(long, default_value_t = DqnConfig::default().buffer)]
    buffer: u32,
    /// Held-out memory capacity (transitions never trained on, for the R^2 against TD targets).
    #[arg(long, default_value_t = DqnConfig::default().holdout)]
    holdout: u32,
    /// Transitions stored before the first gradient step.
    #[arg(long, default_value_t = DqnConfig::default().learn_start)]
    learn_start: u32,
    /// A gradient step every this many environment steps.
    #[arg(long, default_value_t = DqnConfig::default().train_every)]
    train_every: u32,
    /// Gradient steps (each on its own minibatch) at every training step.
    #[arg(long, default_value_t = DqnConfig::default().updates_per_step)]
    updates_per_step: u32,
    /// Copy the online network to the target network every this many gradient steps.
    #[arg(long, default_value_t = dqn_target_every(), conflicts_with = "tau")]
    target_update: u32,
    /// Soft target updates: target += TAU (online - target) every gradient step.
    #[arg(long)]
    tau: Option<f32>,
    /// Plain DQN targets (default: double DQN, the online network picks the bootstrap action).
    #[arg(long)]
    no_double: bool,
    /// Early stopping: end a network's training at the first check (--check-every) whose greedy
    /// path is a shortest path, keeping the network as it was then.
    #[arg(long)]
    stop_at_converged: bool,
    /// n-step targets: sum this many rewards before bootstrapping (1 = classic DQN).
    #[arg(long, default_value_t = DqnConfig::default().n_step)]
    n_step: u32,
    /// Initial bias of the Q outputs: every Q starts here (the default is mildly optimistic far
    /// from the goal of the paper maze, where V* is 0.16 at the start).
    #[arg(long, default_value_t = DqnConfig::default().q_init, allow_negative_numbers = true)]
    q_init: f32,
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Start every episode on the maze's start cell (default: exploring starts, a random open
    /// cell per episode; the greedy path is always measured from the start cell).
    #[arg(long)]
    fixed_start: bool,
    /// Alternate the starts: even iterations on the start cell, odd ones on a random open cell.
    #[arg(long, conflicts_with = "fixed_start")]
    alternate_starts: bool,
    /// The last fraction of the iterations starts on the maze's start cell even with exploring
    /// starts, so training ends on the states of the path it is judged on (0: never).
    #[arg(long, default_value_t = DqnConfig::default().fixed_tail)]
    fixed_tail: f32,
    /// Check the greedy path against the BFS shortest path every this many iterations (0: never).
    #[arg(long, default_value_t = DqnBatchConfig::default().check_every)]
    check_every: u32,
    /// Environment steps per dispatch (0: chosen to take ~0.2 s).
    #[arg(long, default_value_t = 0)]
    steps_per_dispatch: u32,
    #[command(flatten)]
    rewards: RewardArgs,
    #[command(flatten)]
    backend: BackendArg,
    /// Write agents.csv, curves.csv and summary.json here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary (with per-agent rows) as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Save every network's Q-values at every cell of the first --maze as float32 .npy, shape
    /// [agents, height, width, 4] (the layout of `train q --save-q`).
    #[arg(long)]
    save_q: Option<PathBuf>,
    /// Save every network's weights as .safetensors (tensors agent<i>.w1 .. agent<i>.b3,
    /// weights input-major: w[k][j] maps input k to output j).
    #[arg(long)]
    save_weights: Option<PathBuf>,
    #[command(flatten)]
    read: ReadArgs,
}

#[derive(Args, Debug)]
struct TrainQArgs {
    /// Maze file (default: the shipped paper maze, mazes/paper-61x21.txt).
    #[arg(long)]
    maze: Option<PathBuf>,
    /// Agents (seeds: --seed, streams 0..N).
    #[arg(long, default_value_t = 50)]
    agents: usize,
    /// Learning rate, in (0, 1].
    #[arg(long, default_value_t = 0.7)]
    alpha: f32,
    /// Discount, in [0, 1].
    #[arg(long, default_value_t = 0.7)]
    gamma: f32,
    /// Exploration rate, in [0, 1].
    #[arg(long, default_value_t = 0.3)]
    epsilon: f32,
    /// Pure greedy, no exploration (the paper's "without epsilon-greedy").
    #[arg(long, conflicts_with_all = ["epsilon_decay", "epsilon_linear", "adaptive_epsilon"])]
    no_epsilon: bool,
    /// Multiply epsilon by (1 - D) every step, down to --epsilon-min.
    #[arg(long, conflicts_with_all = ["epsilon_linear", "adaptive_epsilon"])]
    epsilon_decay: Option<f32>,
    /// Lower epsilon linearly to --epsilon-min over this many steps.
    #[arg(long, conflicts_with = "adaptive_epsilon")]
    epsilon_linear: Option<u32>,
    /// Adapt epsilon per episode with this rate (down when the return rose, back up when it fell).
    #[arg(long)]
    adaptive_epsilon: Option<f32>,
    #[arg(long, default_value_t = 0.01)]
    epsilon_min: f32,
    /// Adaptive alpha: alpha <- clamp(alpha * exp(-BETA * mean|dQ|), --alpha-min, 1) per episode.
    #[arg(long)]
    adaptive_alpha: Option<f32>,
    #[arg(long, default_value_t = 0.01)]
    alpha_min: f32,
    /// Adaptive gamma: gamma +/- ETA per episode as the return rose or fell.
    #[arg(long)]
    adaptive_gamma: Option<f32>,
    #[arg(long, default_value_t = 0.0)]
    gamma_min: f32,
    #[arg(long, default_value_t = 1.0)]
    gamma_max: f32,
    /// Initial Q value (default: --reward-goal, an optimistic start: untried actions look best,
    /// so agents explore systematically even without epsilon).
    #[arg(long, allow_negative_numbers = true)]
    q_init: Option<f32>,
    /// Episode budget per agent.
    #[arg(long, default_value_t = 1000)]
    episodes: u32,
    /// Per-episode step cap.
    #[arg(long, default_value_t = 10_000)]
    max_steps: u32,
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Start episodes on random open cells.
    #[arg(long)]
    random_start: bool,
    /// Check the greedy path against the BFS shortest path every this many episodes (0: never).
    #[arg(long, default_value_t = 1)]
    check_every: u32,
    /// Steps per dispatch (0: chosen to take ~0.2 s).
    #[arg(long, default_value_t = 0)]
    steps_per_dispatch: u32,
    #[command(flatten)]
    rewards: RewardArgs,
    #[command(flatten)]
    backend: BackendArg,
    /// Write agents.csv, curves.csv and summary.json here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary (with per-agent rows) as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Save the Q-tables as float32 .npy of shape [agents, height, width, 4].
    #[arg(long)]
    save_q: Option<PathBuf>,
    #[command(flatten)]
    read: ReadArgs,
}

#[derive(Args, Debug)]
struct BenchArgs {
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
    /// One JSON array of rows on stdout (progress on stderr).
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    // A bug must still end in one line, not a trace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("mazerl: internal error: {info}. Please report this with the command you ran.");
    }));
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mazerl: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Maze(cmd) => maze_cmd(cmd),
        Command::Env(EnvCmd::Run(args)) => env_run(args),
        Command::Train(TrainCmd::Q(args)) => train_q(*args),
        Command::Train(TrainCmd::Dqn(args)) => train_dqn(*args),
        Command::Bench(args) => bench_cmd(args),
        Command::Sweep(cmd) => mazerl::sweep::cli::run(cmd),
        Command::Paper(args) => paper(args),
        Command::Devices { json } => devices(json),
    }
}

/// Writes to stdout; a closed pipe (`mazerl ... | head`) ends quietly instead of erroring.
fn emit(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Error::io("stdout", e)),
    }
}

fn json_text<T: serde::Serialize>(value: &T) -> Result<String> {
    serde_json::to_string_pretty(value).map(|s| s + "\n").map_err(|e| Error::setting("json", e.to_string()))
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

fn load(path: &Path, read: &ReadArgs) -> Result<Maze> {
    Ok(Maze::load(path, &ParseOptions { allow_unreachable: read.allow_unreachable, file: None })?)
}

fn load_or_paper(path: Option<&Path>, read: &ReadArgs) -> Result<Maze> {
    match path {
        Some(p) => load(p, read),
        None => Ok(Maze::parse(
            PAPER_MAZE,
            &ParseOptions { allow_unreachable: false, file: Some("mazes/paper-61x21.txt".into()) },
        )?),
    }
}

fn maze_cmd(cmd: MazeCmd) -> Result<()> {
    match cmd {
        MazeCmd::Gen(a) => {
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
                Some(path) => write_file(&path, maze.to_digits().as_bytes()),
                None => emit(&maze.to_digits()),
            }
        }
        MazeCmd::Info { file, json, read } => {
            let maze = load(&file, &read)?;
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
            let maze = load(&a.file, &a.read)?;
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
                write_file(p, &render::to_png(&maze, Some(&overlay), a.cell_px)?)?;
                eprintln!("wrote {}", p.display());
                wrote = true;
            }
            if let Some(p) = &a.svg {
                write_file(p, render::to_svg(&maze, Some(&overlay)).as_bytes())?;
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
    let maze = load(&a.file, &a.read)?;
    let rewards = a.rewards.rewards();
    let sol = maze.value_iteration(&rewards, a.gamma, &SolveOptions::default())?;
    // The greedy path under Q* from the start, as far as it goes (at most one visit per cell).
    let mut path = vec![maze.start()];
    let mut seen = vec![false; maze.len()];
    seen[maze.start()] = true;
    let mut at = maze.start();
    while maze.cells()[at] != mazerl::maze::Cell::Goal {
        let Some(next) = sol.policy[at].and_then(|act| maze.neighbor(at, act)) else { break };
        if seen[next] {
            break;
        }
        seen[next] = true;
        path.push(next);
        at = next;
    }
    let reached = maze.cells()[at] == mazerl::maze::Cell::Goal;
    if let Some(p) = &a.save_v {
        mazerl::npy::write(p, &[maze.height(), maze.width()], &sol.v)?;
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

fn env_run(a: EnvRunArgs) -> Result<()> {
    let maze = load_or_paper(a.maze.as_deref(), &a.read)?;
    if a.steps == 0 {
        return Err(Error::setting("--steps", "must be at least 1"));
    }
    let config = EnvConfig {
        rewards: a.rewards.rewards(),
        start: if a.random_start { StartMode::RandomOpen } else { StartMode::Fixed },
        autoreset: if a.autoreset == "same-step" { AutoReset::SameStep } else { AutoReset::NextStep },
        max_steps: a.max_steps,
        seed: a.seed,
    };
    config.validate()?;
    let selected = backend::select(a.backend.request()?)?;
    eprintln!("{}", selected.reason);
    let env_maze = mazerl::batch::replicate(a.envs)?;
    let mut batch = new_batch(selected.gpu.as_ref(), MazeSet::single(&maze)?, env_maze, config)?;
    let show_progress = std::io::stderr().is_terminal();
    let slice = a.steps.div_ceil(20).max(1);
    let t0 = Instant::now();
    let mut done = 0;
    while done < a.steps {
        let k = slice.min(a.steps - done);
        batch.run(Actions::Random, k)?;
        done += k;
        if show_progress {
            batch.sync()?;
            eprint!("\r  {done}/{} steps per env ({:.0}%)", a.steps, 100.0 * done as f64 / a.steps as f64);
        }
    }
    batch.sync()?;
    let seconds = t0.elapsed().as_secs_f64();
    if show_progress {
        eprintln!();
    }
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
    }
    let summary = Summary {
        envs: a.envs,
        steps_per_env: a.steps,
        total_steps,
        backend: selected.name(),
        adapter: selected.device_name(),
        software_adapter: selected.is_software(),
        wall_seconds: seconds,
        steps_per_second: total_steps as f64 / seconds,
        episodes_ended: episodes,
        episodes_reached_goal: goals,
        mean_last_return,
    };
    if a.json {
        return emit(&json_text(&summary)?);
    }
    emit(&format!(
        "{} random-action environments x {} steps on {} ({}{})\n  {:.3e} env-steps/s ({} steps in {:.3} s)\n  \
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

fn train_q(a: TrainQArgs) -> Result<()> {
    use mazerl::qlearn::{
        self, AdaptiveAlpha, AdaptiveGamma, AgentConfig, BatchConfig, EpsilonSchedule, QBatchData,
    };
    let maze = load_or_paper(a.maze.as_deref(), &a.read)?;
    if a.agents == 0 || a.agents > u32::MAX as usize {
        return Err(Error::setting("--agents", format!("{} must be between 1 and {}", a.agents, u32::MAX)));
    }
    let schedule = if a.no_epsilon {
        EpsilonSchedule::None
    } else if let Some(decay) = a.epsilon_decay {
        EpsilonSchedule::Decay { decay, min: a.epsilon_min }
    } else if let Some(steps) = a.epsilon_linear {
        EpsilonSchedule::Linear { steps, min: a.epsilon_min }
    } else if let Some(rate) = a.adaptive_epsilon {
        EpsilonSchedule::Adaptive { rate, min: a.epsilon_min }
    } else {
        EpsilonSchedule::Fixed
    };
    let base = AgentConfig {
        alpha: a.alpha,
        gamma: a.gamma,
        epsilon: a.epsilon,
        epsilon_schedule: schedule,
        adaptive_alpha: a.adaptive_alpha.map(|beta| AdaptiveAlpha { beta, min: a.alpha_min }),
        adaptive_gamma: a.adaptive_gamma.map(|eta| AdaptiveGamma { eta, min: a.gamma_min, max: a.gamma_max }),
        q_init: a.q_init.unwrap_or(a.rewards.reward_goal),
        max_steps: a.max_steps,
        episodes: a.episodes,
        seed: a.seed,
        stream: 0,
        maze: 0,
    };
    base.validate(None)?;
    let batch = BatchConfig {
        rewards: a.rewards.rewards(),
        start: if a.random_start { StartMode::RandomOpen } else { StartMode::Fixed },
        check_every: a.check_every,
        ..BatchConfig::default()
    };
    // Refuse a batch the host cannot hold before building anything for it (configs and result
    // rows add ~256 bytes an agent to the tables).
    let per_agent = qlearn::bytes_per_agent(maze.len(), batch.curve_len) + 256;
    mazerl::mem::check_host_memory(per_agent * a.agents as u64, per_agent, "agents of this maze")?;
    let configs: Vec<AgentConfig> = (0..a.agents).map(|i| AgentConfig { stream: i as u32, ..base }).collect();
    let set = MazeSet::single(&maze)?;
    let data = QBatchData::new(set.clone(), &configs, &batch)?;
    let params = data.params;
    let selected = backend::select(a.backend.request()?)?;
    eprintln!("{}", selected.reason);
    let mut q_batch = qlearn::new_q_batch(selected.gpu.as_ref(), data)?;
    let stop = stop_on_ctrl_c();
    let show = std::io::stderr().is_terminal();
    let result = qlearn::train(
        q_batch.as_mut(),
        &set,
        &configs,
        &params,
        a.steps_per_dispatch,
        selected.is_software(),
        &stop,
        |p| progress_bar(show, p),
    )?;
    if show {
        eprintln!();
    }
    if let Some(path) = &a.save_q {
        // One maze: each agent's table is exactly height x width rows of 4.
        let q = q_batch.q_tables()?;
        let flat: &[f32] = bytemuck::cast_slice(&q);
        mazerl::npy::write(path, &[a.agents, maze.height(), maze.width(), 4], flat)?;
        eprintln!(
            "wrote {} (float32, shape [{}, {}, {}, 4])",
            path.display(),
            a.agents,
            maze.height(),
            maze.width()
        );
    }
    if let Some(dir) = &a.out {
        write_train_outputs(dir, &result)?;
        eprintln!("wrote {}/agents.csv, curves.csv, summary.json", dir.display());
    }
    if a.json {
        return emit(&json_text(&result)?);
    }
    let shortest = maze.metrics().shortest_path.map_or("none".into(), |d| d.to_string());
    emit(&format!(
        "Q-learning: {} agents on {} ({}{}){}\n  {} steps in {:.3} s: {:.3e} agent-steps/s\n  converged (greedy path = \
         BFS shortest {shortest}): {:.0}% of agents\n  mean final greedy path length: {}\n",
        result.agents,
        result.backend,
        result.adapter,
        if result.software_adapter { ", software adapter: not a speed figure" } else { "" },
        if result.interrupted { " [interrupted]" } else { "" },
        result.total_steps,
        result.wall_seconds,
        result.agent_steps_per_second,
        100.0 * result.converged_fraction,
        result.mean_final_path_len.map_or("no agent reaches the goal greedily".into(), |l| format!("{l:.2}")),
    ))
}

/// Ctrl-C: the first stops training after the dispatch in flight (results are written); a second
/// one quits at once.
fn paper(a: PaperArgs) -> Result<()> {
    let opts = mazerl::paper::PaperOptions {
        out: a.out,
        quick: a.quick,
        q_repeats: a.repeats,
        dqn_seeds: a.dqn_seeds,
        backend: a.backend.request()?,
        progress: std::io::stderr().is_terminal(),
    };
    let stop = stop_on_ctrl_c();
    let t = mazerl::paper::run(&opts, &stop, &mut |line| eprintln!("{line}"))?;
    if let Some(why) = t.interrupted {
        eprintln!("mazerl: {why}");
        std::process::exit(130);
    }
    eprintln!(
        "paper reproduction in {:.1} s (Q-learning {:.1} s, DQN {:.1} s): open {}",
        t.total_seconds,
        t.q_seconds,
        t.dqn_seconds,
        opts.out.join("report.md").display()
    );
    Ok(())
}

fn stop_on_ctrl_c() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, std::sync::atomic::Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!(
            "\ninterrupted: finishing the current dispatch and writing results (Ctrl-C again to quit now)"
        );
    });
    stop
}

/// One line of progress on stderr (when it is a terminal).
fn progress_bar(show: bool, p: &mazerl::qlearn::Progress) {
    if show {
        let frac = p.episodes_done as f64 / p.episodes_total.max(1) as f64;
        let eta = if frac > 0.0 { p.seconds * (1.0 - frac) / frac } else { f64::NAN };
        let bar: String = (0..30).map(|i| if (i as f64) < frac * 30.0 { '#' } else { '-' }).collect();
        eprint!(
            "\r[{bar}] {:5.1}%  agents done {}/{}  {:.2e} steps/s  ETA {:.0}s   ",
            100.0 * frac,
            p.agents_done,
            p.agents,
            p.steps as f64 / p.seconds.max(1e-9),
            eta
        );
    }
}

fn write_train_outputs(dir: &Path, r: &mazerl::qlearn::TrainResult) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let opt = |v: Option<u32>| v.map_or(String::new(), |x| x.to_string());
    let mut agents = String::from(
        "agent,seed,stream,alpha,gamma,epsilon,episodes,goals,steps,steps_to_first_goal,converged,converged_episode,\
         converged_steps,converged_seconds,final_path_len,final_alpha,final_gamma,final_epsilon\n",
    );
    let mut curves = String::from("agent,episode,steps,return\n");
    for row in &r.rows {
        agents.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            row.agent,
            row.seed,
            row.stream,
            row.alpha,
            row.gamma,
            row.epsilon,
            row.episodes,
            row.goals,
            row.steps,
            opt(row.steps_to_first_goal),
            row.converged,
            opt(row.converged_episode),
            opt(row.converged_steps),
            row.converged_seconds.map_or(String::new(), |s| format!("{s:.6}")),
            opt(row.final_path_len),
            row.final_alpha,
            row.final_gamma,
            row.final_epsilon
        ));
        for p in &row.curve {
            curves.push_str(&format!("{},{},{},{}\n", row.agent, p.episode, p.steps, p.ret));
        }
    }
    write_file(&dir.join("agents.csv"), agents.as_bytes())?;
    write_file(&dir.join("curves.csv"), curves.as_bytes())?;
    write_file(&dir.join("summary.json"), json_text(r)?.as_bytes())
}

fn train_dqn(a: TrainDqnArgs) -> Result<()> {
    use mazerl::dqn::{self, DqnBatchData};
    use mazerl::sweep::DqnSettings;
    let mazes: Vec<Maze> = if a.maze.is_empty() {
        vec![load_or_paper(None, &a.read)?]
    } else {
        a.maze.iter().map(|p| load(p, &a.read)).collect::<Result<_>>()?
    };
    let eval: Vec<Maze> = a.eval_mazes.iter().map(|p| load(p, &a.read)).collect::<Result<_>>()?;
    if a.agents == 0 || a.agents > u32::MAX as usize {
        return Err(Error::setting("--agents", format!("{} must be between 1 and {}", a.agents, u32::MAX)));
    }
    if a.hidden.is_empty() {
        return Err(Error::setting("--hidden", "give at least one width"));
    }
    let maze_count = mazes.len() as u32;
    // The command line and sweep specs share one mapping from settings to networks.
    let settings = |hidden: u32| DqnSettings {
        maze: String::new(),
        hidden,
        iterations: a.iterations,
        max_steps: a.max_steps,
        encoding: a.encoding.clone(),
        gamma: a.gamma,
        epsilon: a.epsilon,
        no_epsilon: a.no_epsilon,
        epsilon_fixed: a.epsilon_fixed,
        epsilon_decay: a.epsilon_decay,
        epsilon_linear: a.epsilon_linear,
        adaptive_epsilon: a.adaptive_epsilon,
        epsilon_min: a.epsilon_min,
        lr: a.lr,
        lr_min: a.lr_min,
        lr_decay_steps: a.lr_decay_steps,
        optimizer: a.optimizer.clone(),
        beta1: a.beta1,
        beta2: a.beta2,
        adam_eps: a.adam_eps,
        huber: a.huber,
        mse: a.mse,
        grad_clip: a.grad_clip,
        weight_decay: a.weight_decay,
        batch_size: a.batch_size,
        buffer: a.buffer,
        holdout: a.holdout,
        learn_start: a.learn_start,
        train_every: a.train_every,
        updates_per_step: a.updates_per_step,
        target_update: a.target_update,
        tau: a.tau,
        no_double: a.no_double,
        stop_at_converged: a.stop_at_converged,
        n_step: a.n_step,
        q_init: a.q_init,
        fixed_tail: a.fixed_tail,
        reward_goal: a.rewards.reward_goal,
        reward_step: a.rewards.reward_step,
        reward_wall: a.rewards.reward_wall,
        fixed_start: a.fixed_start,
        alternate_starts: a.alternate_starts,
        check_every: a.check_every,
    };
    // Spec keys (`batch_size`) back to this command's flags (`--batch-size`).
    let flags = |e: Error| match e {
        Error::InvalidSetting { name, message } => {
            let flag = |k: &str| format!("--{}", k.replace('_', "-"));
            Error::setting(name.split('/').map(flag).collect::<Vec<_>>().join("/"), message)
        }
        other => other,
    };
    let base = settings(a.hidden[0]).dqn_config(a.seed, 0, maze_count).map_err(flags)?;
    for &h in &a.hidden {
        settings(h).dqn_config(a.seed, 0, maze_count).map_err(flags)?;
    }
    let batch = settings(a.hidden[0]).batch_config().map_err(flags)?;
    let encoding = batch.encoding;
    let cells = mazes.iter().map(|m| m.len()).max().unwrap_or(1) as u32;
    let widest = DqnConfig { hidden: *a.hidden.iter().max().unwrap_or(&1), ..base };
    let per_agent = dqn::bytes_per_agent(encoding.in_dim(cells), &widest, batch.curve_len) + 512;
    mazerl::mem::check_host_memory(per_agent * a.agents as u64, per_agent, "networks of this size")?;
    let configs: Vec<DqnConfig> = (0..a.agents)
        .map(|i| DqnConfig { hidden: a.hidden[i % a.hidden.len()], stream: i as u32, ..base })
        .collect();
    let data = DqnBatchData::new(&mazes, &configs, &batch)?;
    let selected = backend::select(a.backend.request()?)?;
    eprintln!("{}", selected.reason);
    let mut nets = dqn::new_dqn_batch(selected.gpu.as_ref(), data.clone())?;
    let stop = stop_on_ctrl_c();
    let show = std::io::stderr().is_terminal();
    let result = dqn::train(
        nets.as_mut(),
        &data,
        &mazes,
        &configs,
        &eval,
        a.steps_per_dispatch,
        selected.is_software(),
        &stop,
        |p| progress_bar(show, p),
    )?;
    if show {
        eprintln!();
    }
    if a.save_q.is_some() || a.save_weights.is_some() {
        let all = nets.nets()?;
        if let Some(path) = &a.save_q {
            let maze = &mazes[0];
            let mut flat: Vec<f32> = Vec::with_capacity(a.agents * maze.len() * 4);
            for ap in &data.agents {
                let l = dqn::NetLayout::new(data.params.in_dim, ap.hidden);
                let th = &all[ap.net_offset as usize..][..l.len];
                let q = dqn::metrics::q_values(th, &l, &data.params, &data.feat, 0, maze.len() as u32);
                flat.extend(q.iter().flatten());
            }
            mazerl::npy::write(path, &[a.agents, maze.height(), maze.width(), 4], &flat)?;
            eprintln!(
                "wrote {} (float32, shape [{}, {}, {}, 4])",
                path.display(),
                a.agents,
                maze.height(),
                maze.width()
            );
        }
        if let Some(path) = &a.save_weights {
            let bytes = dqn::weights::safetensors(&all, &data)?;
            write_file(path, &bytes)?;
            eprintln!("wrote {} (safetensors, {} networks)", path.display(), a.agents);
        }
    }
    if let Some(dir) = &a.out {
        write_dqn_outputs(dir, &result)?;
        eprintln!("wrote {}/agents.csv, curves.csv, summary.json", dir.display());
    }
    if a.json {
        return emit(&json_text(&result)?);
    }
    let shortest = mazes[0].metrics().shortest_path.map_or("none".into(), |d| d.to_string());
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.3}"));
    let mut text = format!(
        "DQN: {} networks on {} ({}{}){}, encoding {}\n  {} env steps, {} gradient steps in {:.2} s ({:.2} ms per \
         iteration): {:.3e} sample-gradients/s\n  greedy path = BFS shortest {shortest}: {:.0}% of networks (converged \
         at a check: {:.0}%); reaches the goal: {:.0}%\n  R^2 vs TD targets (held out): {}   R^2 vs V*: {}\n",
        result.agents,
        result.backend,
        result.adapter,
        if result.software_adapter { ", software adapter: not a speed figure" } else { "" },
        if result.interrupted { " [interrupted]" } else { "" },
        result.encoding,
        result.total_steps,
        result.total_updates,
        result.wall_seconds,
        1e3 * result.seconds_per_iteration,
        result.sample_gradients_per_second,
        100.0 * result.optimal_fraction,
        100.0 * result.converged_fraction,
        100.0 * result.success_fraction,
        f(result.r2_targets_mean),
        f(result.r2_vstar_mean),
    );
    if let Some(e) = result.eval_success_mean {
        text.push_str(&format!("  success on {} unseen mazes: {:.1}%\n", eval.len(), 100.0 * e));
    }
    text.push_str("  hidden  path  R2_targets  R2_vstar  converged_at\n");
    for r in &result.rows {
        text.push_str(&format!(
            "  {:>6}  {:>4}  {:>10}  {:>8}  {:>12}\n",
            r.hidden,
            r.final_path_len.map_or("-".into(), |l| l.to_string()),
            f(r.r2_targets),
            f(r.r2_vstar),
            r.converged_episode.map_or("-".into(), |e| e.to_string())
        ));
    }
    emit(&text)
}

fn write_dqn_outputs(dir: &Path, r: &mazerl::dqn::DqnTrainResult) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let opt = |v: Option<u32>| v.map_or(String::new(), |x| x.to_string());
    let optf = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.6}"));
    let mut agents = String::from(
        "agent,seed,stream,hidden,gamma,lr,batch_size,episodes,goals,steps,updates,steps_to_first_goal,converged,\
         converged_episode,converged_steps,converged_seconds,final_path_len,success,optimal,final_epsilon,final_loss,\
         r2_targets,r2_vstar,eval_success,agent_seconds\n",
    );
    let mut curves = String::from("agent,episode,steps,return,loss\n");
    for row in &r.rows {
        agents.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            row.agent,
            row.seed,
            row.stream,
            row.hidden,
            row.gamma,
            row.lr,
            row.batch_size,
            row.episodes,
            row.goals,
            row.steps,
            row.updates,
            opt(row.steps_to_first_goal),
            row.converged,
            opt(row.converged_episode),
            opt(row.converged_steps),
            optf(row.converged_seconds),
            opt(row.final_path_len),
            row.success,
            row.optimal,
            row.final_epsilon,
            row.final_loss.map_or(String::new(), |l| l.to_string()),
            optf(row.r2_targets),
            optf(row.r2_vstar),
            optf(row.eval_success),
            optf(row.agent_seconds),
        ));
        for p in &row.curve {
            curves.push_str(&format!(
                "{},{},{},{},{}\n",
                row.agent,
                p.episode,
                p.steps,
                p.ret,
                p.loss.map_or(String::new(), |l| l.to_string())
            ));
        }
    }
    write_file(&dir.join("agents.csv"), agents.as_bytes())?;
    write_file(&dir.join("curves.csv"), curves.as_bytes())?;
    write_file(&dir.join("summary.json"), json_text(r)?.as_bytes())
}

fn bench_cmd(a: BenchArgs) -> Result<()> {
    let maze = load_or_paper(a.maze.as_deref(), &ReadArgs { allow_unreachable: false })?;
    if a.sizes.is_empty() || a.sizes.contains(&0) {
        return Err(Error::setting("--sizes", "give one or more batch sizes, each at least 1"));
    }
    if a.dqn_sizes.contains(&0) {
        return Err(Error::setting("--dqn-sizes", "each batch size must be at least 1"));
    }
    let (cpu, gpu) = match a.backend.as_str() {
        "all" => (true, true),
        "cpu" => (true, false),
        "gpu" => (false, true),
        other => return Err(Error::setting("--backend", format!("'{other}' is not one of all, cpu, gpu"))),
    };
    let opts = if a.quick {
        BenchOptions { min_time: Duration::from_millis(50), max_steps: 1 << 14 }
    } else {
        BenchOptions::default()
    };
    let progress = |r: &bench::BenchRow| {
        eprintln!("  {} {} n={}: {:.3e} {}", r.workload, r.backend, r.n, r.steps_per_second, r.unit);
    };
    let mut rows = Vec::new();
    if cpu {
        rows.extend(bench::env_step_rows(&maze, None, &a.sizes, &opts, progress)?);
        rows.extend(bench::q_learn_rows(&maze, None, &a.sizes, &opts, progress)?);
        rows.extend(bench::dqn_rows(&maze, None, &a.dqn_sizes, &a.dqn_hidden, &opts, progress)?);
    }
    if gpu {
        match mazerl::gpu::GpuContext::new(true) {
            Ok(ctx) => {
                if ctx.is_software() {
                    eprintln!(
                        "note: {} is a software adapter: its figures check correctness, not speed",
                        ctx.adapter.name
                    );
                }
                let ctx = std::sync::Arc::new(ctx);
                rows.extend(bench::env_step_rows(&maze, Some(&ctx), &a.sizes, &opts, progress)?);
                rows.extend(bench::q_learn_rows(&maze, Some(&ctx), &a.sizes, &opts, progress)?);
                rows.extend(bench::dqn_rows(
                    &maze,
                    Some(&ctx),
                    &a.dqn_sizes,
                    &a.dqn_hidden,
                    &opts,
                    progress,
                )?);
            }
            Err(e) if cpu => eprintln!("skipping GPU rows: {e}"),
            Err(e) => return Err(e),
        }
    }
    if a.json {
        emit(&(serde_json::to_string(&rows).map_err(|e| Error::setting("json", e.to_string()))? + "\n"))
    } else {
        emit(&bench::table(&rows))
    }
}

fn devices(json: bool) -> Result<()> {
    let adapters = mazerl::gpu::list_adapters();
    // select(Auto) falls back to the CPU on any GPU failure, so this always answers.
    let auto = backend::select(BackendRequest::Auto)?;
    if json {
        #[derive(serde::Serialize)]
        struct Out {
            adapters: Vec<mazerl::gpu::AdapterSummary>,
            auto: &'static str,
            auto_device: String,
            reason: String,
        }
        return emit(&json_text(&Out {
            adapters,
            auto: auto.name(),
            auto_device: auto.device_name(),
            reason: auto.reason.clone(),
        })?);
    }
    let mut text = String::new();
    if adapters.is_empty() {
        text.push_str(&format!("no GPU adapters.\n  {}\n", mazerl::gpu::no_adapter_message()));
    }
    for (i, a) in adapters.iter().enumerate() {
        text.push_str(&format!(
            "[{i}] {} ({}, {}{}) {}\n",
            a.name,
            a.backend,
            a.device_type,
            if a.software { ", software: correctness only" } else { "" },
            a.driver
        ));
    }
    text.push_str(&format!("{}\n", auto.reason));
    emit(&text)
}
