//! The `mazerl` command line: one file per command, each parsing its arguments, calling the
//! library and printing. Every error becomes one line on stderr naming the problem and the fix
//! (settings spelled as the flags that set them) and a non-zero exit; nothing here panics on user
//! input.

mod bench;
mod devices;
mod env;
mod maze;
mod paper;
mod sweep;
mod train;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Args, Parser, Subcommand};

use mazerl::error::printable;
use mazerl::kernels::{self, DeviceRequest, Selection};
use mazerl::maze::{Maze, ParseOptions};
use mazerl::settings::{load_maze, PAPER_MAZE_PATH};
use mazerl::{Error, Result};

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
    Maze(maze::MazeCmd),
    /// Batched environments.
    #[command(subcommand)]
    Env(env::EnvCmd),
    /// Train a batch of agents.
    #[command(subcommand)]
    Train(train::TrainCmd),
    /// Throughput table: env-steps/s, Q-learning agent-steps/s and DQN sample-gradients/s by
    /// backend and batch size.
    Bench(bench::BenchArgs),
    /// Sweeps from a TOML spec: run (with resume and shards), merge, summary.
    #[command(subcommand)]
    Sweep(sweep::SweepCmd),
    /// Reproduce the paper on its 61x21 maze: Tables 2-6 beside ours, plots and raw results in
    /// DIR/report.md (resumes when DIR holds an interrupted run of the same command).
    Paper(paper::PaperArgs),
    /// GPU adapters found, and what `--backend auto` would pick.
    Devices(devices::DevicesArgs),
}

fn main() -> ExitCode {
    // A bug must still end in one line, not a trace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("mazerl: internal error: {info}. Please report this with the command you ran.");
    }));
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Maze(cmd) => maze::run(cmd),
        Command::Env(cmd) => env::run(cmd),
        Command::Train(cmd) => train::run(cmd),
        Command::Bench(args) => bench::run(args),
        Command::Sweep(cmd) => sweep::run(cmd),
        Command::Paper(args) => paper::run(args),
        Command::Devices(args) => devices::run(args),
    };
    match result {
        // Stopped by Ctrl-C with its partial results kept: 130, as a shell reports SIGINT.
        Ok(()) if STOPPED.load(Ordering::Relaxed) => ExitCode::from(130),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A message may quote a file or a setting: no control character reaches the terminal.
            eprintln!("mazerl: error: {}", printable(&e.for_cli().to_string(), true));
            ExitCode::FAILURE
        }
    }
}

/// Set by a command whose work Ctrl-C cut short, after it kept and reported what it had.
static STOPPED: AtomicBool = AtomicBool::new(false);

/// Marks the command as stopped by Ctrl-C: it finishes normally, and mazerl exits with 130.
fn stopped() {
    STOPPED.store(true, Ordering::Relaxed);
}

/// `--allow-unreachable`, for every command that reads a maze.
#[derive(Args, Debug, Clone, Copy)]
struct ReadArgs {
    /// Accept a maze whose goal cannot be reached from the start.
    #[arg(long)]
    allow_unreachable: bool,
}

impl ReadArgs {
    fn options(&self) -> ParseOptions {
        ParseOptions { allow_unreachable: self.allow_unreachable, file: None }
    }
}

/// `--backend`, for every command that runs kernels.
#[derive(Args, Debug)]
struct BackendArg {
    /// auto (hardware GPU, else CPU), gpu (any adapter, software included) or cpu [default: auto, or
    /// MAZERL_BACKEND when set].
    #[arg(long)]
    backend: Option<String>,
}

impl BackendArg {
    fn request(&self) -> Result<DeviceRequest> {
        backend_request(self.backend.as_deref())
    }

    /// The device, after saying which and why on stderr.
    fn select(&self) -> Result<Selection> {
        let s = kernels::select(self.request()?)?;
        eprintln!("{}", s.reason);
        Ok(s)
    }
}

/// The device `--backend` asks for when given, else `MAZERL_BACKEND` (a bad value of either is
/// named as the user set it).
fn backend_request(flag: Option<&str>) -> Result<DeviceRequest> {
    match flag {
        Some(v) => v.parse(),
        None => DeviceRequest::from_env(),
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

/// `value` as pretty JSON with a final newline.
fn json_text<T: serde::Serialize>(value: &T) -> Result<String> {
    serde_json::to_string_pretty(value).map(|s| s + "\n").map_err(|e| Error::invalid("json", e.to_string()))
}

/// The maze at `path`, or the shipped paper maze when `path` is `None`.
fn load_or_paper(path: Option<&Path>, read: &ReadArgs) -> Result<Maze> {
    match path {
        Some(p) => Ok(Maze::load(p, &read.options())?),
        None => load_maze(PAPER_MAZE_PATH, &read.options()),
    }
}

/// Checks every output file a command was given, before it starts work.
fn check_outputs<'a>(paths: impl IntoIterator<Item = &'a Option<std::path::PathBuf>>) -> Result<()> {
    for p in paths.into_iter().flatten() {
        mazerl::io::check_output(p)?;
    }
    Ok(())
}
