//! `mazerl train q|dqn`: one batch of agents; a summary on stdout (or JSON), CSV tables and JSON
//! in `--out`, Q-values as `.npy`, DQN weights as `.safetensors`.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::{check_outputs, emit, json_text, load_or_paper, BackendArg, ReadArgs};
use mazerl::dqn::DqnBatch;
use mazerl::env::MazeSet;
use mazerl::learn::Snapshot;
use mazerl::maze::Maze;
use mazerl::progress::{interrupt_flag, rate, Bar};
use mazerl::qlearn::QBatch;
use mazerl::settings::dqn::DqnRun;
use mazerl::settings::q::QRun;
use mazerl::settings::{DqnSettings, QSettings};
use mazerl::{Error, Result};

#[derive(Subcommand, Debug)]
pub enum TrainCmd {
    /// Tabular Q-learning: N agents, each with its own Q-table, trained side by side.
    Q(Box<TrainQArgs>),
    /// Deep Q-networks: N small networks (widths from --hidden, in turn) trained side by side.
    Dqn(Box<TrainDqnArgs>),
}

/// What every `train` command takes besides the learner's settings.
#[derive(Args, Debug)]
pub struct Common {
    /// Seed of every agent (their RNG streams are 0..N).
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Steps per dispatch (0: chosen to take ~0.2 s).
    #[arg(long, default_value_t = 0)]
    steps_per_dispatch: u32,
    #[command(flatten)]
    backend: BackendArg,
    /// Write agents.csv, curves.csv and summary.json here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary (with per-agent rows) as JSON on stdout.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    read: ReadArgs,
}

#[derive(Args, Debug)]
pub struct TrainQArgs {
    /// Maze file (default: the shipped paper maze, mazes/paper-61x21.txt).
    #[arg(long)]
    maze: Option<PathBuf>,
    /// Agents.
    #[arg(long, default_value_t = 50)]
    agents: usize,
    #[command(flatten)]
    settings: QSettings,
    #[command(flatten)]
    common: Common,
    /// Save the Q-tables as float32 .npy of shape [agents, height, width, 4].
    #[arg(long)]
    save_q: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct TrainDqnArgs {
    /// Maze file; give it several times (or comma-separated) to train every network on all of them,
    /// one per iteration in turn (default: the shipped paper maze).
    #[arg(long, value_delimiter = ',')]
    maze: Vec<PathBuf>,
    /// Mazes the networks never saw: report the greedy policy's success rate on them.
    #[arg(long, value_delimiter = ',')]
    eval_mazes: Vec<PathBuf>,
    /// Networks.
    #[arg(long, default_value_t = 9)]
    agents: usize,
    /// Hidden widths (1..=64), taken by the networks in turn (default: the paper's Table 5).
    #[arg(long, value_delimiter = ',', default_value = "20,20,15,10,25,5,30,18,15")]
    hidden: Vec<u32>,
    #[command(flatten)]
    settings: DqnSettings,
    #[command(flatten)]
    common: Common,
    /// Save every network's Q-values at every cell of the first --maze as float32 .npy, shape
    /// [agents, height, width, 4] (the layout of `train q --save-q`).
    #[arg(long)]
    save_q: Option<PathBuf>,
    /// Save every network's weights as .safetensors (tensors agent<i>.w1 .. agent<i>.b3,
    /// weights input-major: w[k][j] maps input k to output j).
    #[arg(long)]
    save_weights: Option<PathBuf>,
}

/// Runs one `mazerl train` subcommand.
pub fn run(cmd: TrainCmd) -> Result<()> {
    match cmd {
        TrainCmd::Q(a) => train_q(*a),
        TrainCmd::Dqn(a) => train_dqn(*a),
    }
}

fn check_agents(n: usize) -> Result<()> {
    if n == 0 || n > u32::MAX as usize {
        return Err(Error::setting("agents", format!("{n} must be between 1 and {}", u32::MAX)));
    }
    Ok(())
}

/// Checks the output paths, before any work.
fn check_common(c: &Common, files: &[&Option<PathBuf>]) -> Result<()> {
    check_outputs(files.iter().copied())?;
    if let Some(dir) = &c.out {
        mazerl::io::check_dir(dir)?;
    }
    Ok(())
}

/// Makes `--out` and locks it for the whole run, once every option is checked and the device found
/// (a second process writing the same folder is refused, naming this one's pid).
fn lock_out(c: &Common) -> Result<Option<mazerl::io::lock::FolderLock>> {
    let Some(dir) = &c.out else { return Ok(None) };
    mazerl::io::make_dir(dir)?;
    mazerl::io::lock::lock_dir(dir, "--out").map(Some)
}

/// Training was stopped by Ctrl-C: its partial results (marked interrupted) are written and
/// printed as usual, and mazerl exits with 130 so scripts see it.
fn interrupted(c: &Common) {
    let saved = c.out.as_ref().map_or(String::new(), |d| format!("; partial results in {}", d.display()));
    eprintln!("stopped by Ctrl-C before every budget was spent{saved} (marked interrupted); exit 130");
    super::stopped();
}

/// The progress bar of a training run, fed by the learner.
fn bar(total: u64) -> (Bar, impl Fn(&Snapshot)) {
    let bar = if std::io::stderr().is_terminal() { Bar::new(total, "episodes") } else { Bar::hidden() };
    let shown = bar.clone_handle();
    (bar, move |p: &Snapshot| shown.set(p.episodes_done, &rate(p.steps as f64, p.seconds, "agent-steps")))
}

/// Writes every agent's Q-values on `maze` (`[agents][height][width][4]`, float32) to `path`.
fn write_q(path: &std::path::Path, agents: usize, maze: &Maze, q: &[[f32; 4]]) -> Result<()> {
    mazerl::io::npy::write(
        path,
        &[agents, maze.height(), maze.width(), 4],
        bytemuck::cast_slice::<_, f32>(q),
    )?;
    eprintln!("wrote {} (float32, shape [{agents}, {}, {}, 4])", path.display(), maze.height(), maze.width());
    Ok(())
}

/// What both learners do after training: `--out`'s files, the note that training was
/// interrupted, and `--json`'s text (then `true`: no summary to print).
fn outputs(c: &Common, result: &mazerl::learn::TrainResult) -> Result<bool> {
    if let Some(dir) = &c.out {
        result.write_outputs(dir)?;
        eprintln!("wrote {}/agents.csv, curves.csv, summary.json", dir.display());
    }
    if result.interrupted {
        interrupted(c);
    }
    if c.json {
        emit(&json_text(result)?)?;
    }
    Ok(c.json)
}

/// The start of a summary: `N <what> on <backend> (<adapter>)`, with notes for a software adapter
/// and an interrupted run.
fn headline(result: &mazerl::learn::TrainResult, what: &str) -> String {
    format!(
        "{} {what} on {} ({}{}){}",
        result.agents,
        result.backend,
        result.adapter,
        if result.software_adapter { ", software adapter: not a speed figure" } else { "" },
        if result.interrupted { " [interrupted]" } else { "" },
    )
}

fn train_q(a: TrainQArgs) -> Result<()> {
    // Ctrl-C from here on stops training after the dispatch in flight (installed before the
    // device line is printed, so a script that waits for that line can interrupt).
    let stop = interrupt_flag();
    check_common(&a.common, &[&a.save_q])?;
    check_agents(a.agents)?;
    let maze = load_or_paper(a.maze.as_deref(), &a.common.read)?;
    a.settings.validate()?;
    // Refuse a batch the host cannot hold before building anything for it (result rows add ~256
    // bytes an agent to the tables).
    let per_agent =
        mazerl::qlearn::bytes_per_agent(maze.len(), mazerl::learn::CurveLayout::DEFAULT_LEN) + 256;
    mazerl::kernels::mem::check_host_memory(per_agent * a.agents as u64, per_agent, "agents of this maze")?;
    let runs: Vec<QRun<'_>> = (0..a.agents)
        .map(|i| QRun { settings: &a.settings, seed: a.common.seed, stream: i as u32 })
        .collect();
    let data = mazerl::settings::q::batch_data(MazeSet::single(&maze)?, &runs)?;
    let device = a.common.backend.select()?.device;
    let _lock = lock_out(&a.common)?;
    let mut batch = QBatch::new(&device, data)?;
    let (shown, progress) = bar(a.agents as u64 * a.settings.episodes as u64);
    let result = batch.train(a.common.steps_per_dispatch, &stop, progress)?;
    shown.clear();
    if let Some(path) = &a.save_q {
        // One maze: each agent's table is exactly height x width rows of 4. The batch is done
        // with: its tables move out, no second copy of gigabytes of them.
        write_q(path, a.agents, &maze, &batch.into_q_tables()?)?;
    }
    if outputs(&a.common, &result)? {
        return Ok(());
    }
    let shortest = maze.metrics().shortest_path.map_or("none".into(), |d| d.to_string());
    emit(&format!(
        "Q-learning: {}\n  {} steps in {:.3} s: {:.3e} agent-steps/s\n  converged (greedy path = \
         BFS shortest {shortest}): {:.0}% of agents\n  mean final greedy path length: {}\n",
        headline(&result, "agents"),
        result.total_steps,
        result.wall_seconds,
        result.agent_steps_per_second,
        100.0 * result.converged_fraction,
        result.mean_final_path_len.map_or("no agent reaches the goal greedily".into(), |l| format!("{l:.2}")),
    ))
}

fn train_dqn(a: TrainDqnArgs) -> Result<()> {
    // Ctrl-C from here on stops training after the dispatch in flight (installed before the
    // device line is printed, so a script that waits for that line can interrupt).
    let stop = interrupt_flag();
    check_common(&a.common, &[&a.save_q, &a.save_weights])?;
    check_agents(a.agents)?;
    if a.hidden.is_empty() {
        return Err(Error::setting("hidden", "give at least one width"));
    }
    let read = a.common.read.options();
    let pooled = a.settings.pool.is_some();
    if pooled && !a.maze.is_empty() {
        return Err(Error::setting("maze/pool", "a pool replaces the mazes; give one of them"));
    }
    if pooled && a.save_q.is_some() {
        return Err(Error::setting(
            "save_q",
            "saves the Q-values of one maze's cells; a pool has many mazes (use --save-weights)",
        ));
    }
    // Checked before a pool is generated (the pool's size is checked there).
    a.settings.validate(a.settings.pool.unwrap_or(1).max(1))?;
    let (pool, eval_pool) = a.settings.pools()?;
    let mazes: Vec<Maze> = match pool {
        Some(pool) => pool,
        None if a.maze.is_empty() => vec![load_or_paper(None, &a.common.read)?],
        None => a.maze.iter().map(|p| Ok(Maze::load(p, &read)?)).collect::<Result<_>>()?,
    };
    let mut eval: Vec<Maze> =
        a.eval_mazes.iter().map(|p| Ok(Maze::load(p, &read)?)).collect::<Result<_>>()?;
    eval.extend(eval_pool);
    // One settings value per width: the networks take the widths in turn.
    let widths: Vec<DqnSettings> =
        a.hidden.iter().map(|&hidden| DqnSettings { hidden, ..a.settings.clone() }).collect();
    for s in &widths {
        s.validate(mazes.len() as u32)?;
    }
    let cells = mazes.iter().map(|m| m.len()).max().unwrap_or(1) as u32;
    let widest = widths.iter().max_by_key(|s| s.hidden).expect("at least one width");
    let in_dim = widest.encoding()?.in_dim(cells);
    let per_agent = mazerl::dqn::bytes_per_agent(
        in_dim,
        &widest.agent_params(0, 0, 0, 1),
        mazerl::learn::CurveLayout::DEFAULT_LEN,
    ) + 512;
    mazerl::kernels::mem::check_host_memory(per_agent * a.agents as u64, per_agent, "networks of this size")?;
    let runs: Vec<DqnRun<'_>> = (0..a.agents)
        .map(|i| DqnRun { settings: &widths[i % widths.len()], seed: a.common.seed, stream: i as u32 })
        .collect();
    let data = mazerl::settings::dqn::batch_data(&mazes, &runs)?;
    let device = a.common.backend.select()?.device;
    let _lock = lock_out(&a.common)?;
    let mut batch = DqnBatch::new(&device, data)?;
    batch.set_eval_epsilon(a.settings.eval_epsilon);
    let (shown, progress) = bar(a.agents as u64 * a.settings.iterations as u64);
    let result = batch.train(&mazes, &eval, a.common.steps_per_dispatch, &stop, progress)?;
    shown.clear();
    if let Some(path) = &a.save_q {
        write_q(path, a.agents, &mazes[0], &batch.q_values(0)?)?;
    }
    if let Some(path) = &a.save_weights {
        let bytes = mazerl::dqn::weights::safetensors(&batch.nets()?, batch.layout())?;
        mazerl::io::write_file(path, &bytes)?;
        eprintln!("wrote {} (safetensors, {} networks)", path.display(), a.agents);
    }
    if outputs(&a.common, &result)? {
        return Ok(());
    }
    let shortest = mazes[0].metrics().shortest_path.map_or("none".into(), |d| d.to_string());
    let on = if pooled {
        format!(
            " on a pool of {} {} mazes (path metrics on its first one),",
            mazes.len(),
            a.settings.pool_size
        )
    } else {
        String::new()
    };
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.3}"));
    let Some(totals) = &result.dqn else {
        return Err(Error::invalid("train dqn", "a DQN batch reported no DQN totals"));
    };
    let mut text = format!(
        "DQN: {}, encoding {}\n  {} env steps, {} gradient steps in {:.2} s ({:.2} ms per \
         iteration): {:.3e} sample-gradients/s\n  greedy path = BFS shortest {shortest}: {:.0}% of networks (converged \
         at a check: {:.0}%); reaches the goal: {:.0}%\n  R^2 vs TD targets (held out): {}   R^2 vs V*: {}\n",
        headline(&result, &format!("networks{on}")),
        totals.encoding,
        result.total_steps,
        totals.total_updates,
        result.wall_seconds,
        1e3 * totals.seconds_per_iteration,
        totals.sample_gradients_per_second,
        100.0 * totals.optimal_fraction,
        100.0 * result.converged_fraction,
        100.0 * totals.success_fraction,
        f(totals.r2_targets_mean),
        f(totals.r2_vstar_mean),
    );
    if let Some(e) = totals.eval_success_mean {
        text.push_str(&format!(
            "  {} on {} unseen mazes: success {:.1}%, path / shortest {}\n",
            if a.settings.eval_epsilon > 0.0 {
                format!("epsilon {}", a.settings.eval_epsilon)
            } else {
                "greedy".into()
            },
            eval.len(),
            100.0 * e,
            f(totals.eval_path_ratio_mean)
        ));
    }
    if let Some(r) = &totals.eval_random {
        text.push_str(&format!(
            "  random policy there ({} walks a maze, at most {} steps): success {:.1}%, path / shortest {}\n",
            r.walks,
            r.max_steps,
            100.0 * r.success,
            f(r.path_ratio)
        ));
    }
    text.push_str("  hidden  path  R2_targets  R2_vstar  converged_at\n");
    for r in &result.rows {
        text.push_str(&format!(
            "  {:>6}  {:>4}  {:>10}  {:>8}  {:>12}\n",
            r.shown.iter().find(|(k, _)| *k == "hidden").map_or(0, |(_, v)| match v {
                mazerl::learn::Shown::U32(h) => *h,
                mazerl::learn::Shown::F32(_) => 0,
            }),
            r.outcome.final_path_len.map_or("-".into(), |l| l.to_string()),
            f(r.outcome.r2_targets),
            f(r.outcome.r2_vstar),
            r.outcome.converged_episode.map_or("-".into(), |e| e.to_string())
        ));
    }
    emit(&text)
}
