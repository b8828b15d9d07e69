//! `mazerl bench`: throughput in domain units (env-steps/s), per backend and batch size, labelled
//! with the adapter. Times run through completion (the GPU is waited for), after a warm-up, and each
//! measurement repeats with 2-8x more work until it lasts long enough to trust; then it runs that
//! much work [`BenchOptions::repeats`] times in all and reports the median rate, with the fastest
//! and slowest beside it (a shared machine's speed drifts by tens of percent within minutes).
//! Building a batch (its buffers allocated, filled and uploaded) is timed apart from the run
//! ([`BenchRow::setup_seconds`]): on a large maze it is the first touch of gigabytes of tables.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::dqn::DqnBatch;
use crate::env::{Actions, EnvBatch, EnvConfig, MazeSet};
use crate::error::Result;
use crate::kernels::Device;
use crate::maze::Maze;
use crate::qlearn::QBatch;
use crate::settings::dqn::DqnRun;
use crate::settings::q::QRun;
use crate::settings::{DqnSettings, QSettings};

/// One line of the benchmark table.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// What was measured, e.g. "env_step" (random-action stepping).
    pub workload: String,
    /// "cpu" or "gpu".
    pub backend: String,
    /// Adapter name, or the CPU path with its thread count.
    pub adapter: String,
    /// True for a software GPU adapter: a correctness tool, not a speed figure.
    pub software: bool,
    /// The maze, `WIDTHxHEIGHT`.
    pub maze: String,
    /// Batch size (environments / agents).
    pub n: usize,
    /// Bytes of the batch's per-item buffers (env states, Q-tables, networks and replay memories),
    /// as the memory check counts them.
    pub batch_bytes: u64,
    /// Seconds to build the batch (allocate, fill and upload its buffers), not part of the rate.
    pub setup_seconds: f64,
    /// Steps timed in total (n x steps per environment).
    pub steps: u64,
    /// Wall seconds of the timed run (through completion: submit and wait on the GPU).
    pub seconds: f64,
    /// Units timed per second: env-steps (env_step), agent-steps (q_learn) or sample-gradients
    /// (dqn: minibatch samples x gradient steps), as `unit` says. The median of the repeats.
    pub steps_per_second: f64,
    /// The slowest repeat's rate, in the same unit.
    pub min_per_second: f64,
    /// The fastest repeat's rate, in the same unit.
    pub max_per_second: f64,
    /// Timed runs of the same work; `steps` and `seconds` are the median one's.
    pub repeats: u32,
    /// The unit of `steps_per_second`: `env-steps/s`, `agent-steps/s` or `sample-gradients/s`.
    pub unit: String,
}

impl BenchRow {
    /// A row of `units` per step (1, or a DQN's minibatch size) from measurement `m` of a batch
    /// that took `setup` to build.
    fn new(
        workload: &str,
        device: &Device,
        maze: &Maze,
        n: usize,
        setup: Setup,
        m: &Measured,
        units: u64,
    ) -> Self {
        let steps = m.steps * units;
        Self {
            workload: workload.into(),
            backend: device.kind().into(),
            adapter: device.name(),
            software: device.is_software(),
            maze: format!("{}x{}", maze.width(), maze.height()),
            n,
            batch_bytes: setup.bytes,
            setup_seconds: setup.seconds,
            steps,
            seconds: m.seconds,
            steps_per_second: steps as f64 / m.seconds,
            min_per_second: steps as f64 / m.slowest,
            max_per_second: steps as f64 / m.fastest,
            repeats: m.repeats,
            unit: match workload {
                w if w.starts_with("env_step") => "env-steps/s",
                w if w.starts_with("dqn") => "sample-gradients/s",
                _ => "agent-steps/s",
            }
            .into(),
        }
    }

    /// The slowest and fastest repeats' rates and the number of repeats, e.g. `2.1e8-2.6e8 (3)`.
    pub fn range(&self) -> String {
        format!("{:.1e}-{:.1e} ({})", self.min_per_second, self.max_per_second, self.repeats)
    }
}

/// A batch's build: its per-item bytes and the seconds it took.
#[derive(Clone, Copy, Debug)]
struct Setup {
    bytes: u64,
    seconds: f64,
}

/// Builds a batch with `make`, timed.
fn timed_setup<B>(bytes: u64, make: impl FnOnce() -> Result<B>) -> Result<(B, Setup)> {
    let t0 = Instant::now();
    let batch = make()?;
    Ok((batch, Setup { bytes, seconds: t0.elapsed().as_secs_f64() }))
}

/// What [`measure`] found: the steps of one timed run (the same for every repeat), and the median,
/// fastest and slowest run's seconds.
#[derive(Clone, Copy, Debug)]
struct Measured {
    steps: u64,
    seconds: f64,
    fastest: f64,
    slowest: f64,
    repeats: u32,
}

/// Times `run(k)` (k steps for each of `n` environments or agents, through completion), growing
/// `k` until one run lasts `opts.min_time`, then repeating that run to `opts.repeats` in all.
fn measure(n: usize, opts: &BenchOptions, run: impl FnMut(u32) -> Result<()>) -> Result<Measured> {
    measure_from(n, ((1u64 << 20) / n as u64).clamp(16, opts.max_steps as u64) as u32, opts, run)
}

/// [`measure`] starting from `k` steps.
fn measure_from(
    n: usize,
    mut k: u32,
    opts: &BenchOptions,
    mut run: impl FnMut(u32) -> Result<()>,
) -> Result<Measured> {
    let mut timed = |k: u32| -> Result<f64> {
        let t0 = Instant::now();
        run(k)?;
        Ok(t0.elapsed().as_secs_f64())
    };
    let first = loop {
        let dt = timed(k)?;
        if dt >= opts.min_time.as_secs_f64() || k >= opts.max_steps {
            break dt;
        }
        // Aim straight for the minimum time, at most 8x more work at a time.
        let scale = (opts.min_time.as_secs_f64() / dt.max(1e-6) * 1.2).clamp(2.0, 8.0);
        k = ((k as f64 * scale) as u64).min(opts.max_steps as u64) as u32;
    };
    let mut seconds = vec![first];
    for _ in 1..opts.repeats.max(1) {
        seconds.push(timed(k)?);
    }
    seconds.sort_by(f64::total_cmp);
    Ok(Measured {
        steps: n as u64 * k as u64,
        seconds: seconds[seconds.len() / 2],
        fastest: seconds[0],
        slowest: seconds[seconds.len() - 1],
        repeats: seconds.len() as u32,
    })
}

/// How long one measurement must last (growing the work until it does).
#[derive(Clone, Copy, Debug)]
pub struct BenchOptions {
    /// The shortest a measurement may last.
    pub min_time: Duration,
    /// Upper bound on steps per environment in one measurement.
    pub max_steps: u32,
    /// Timed runs of the measured work (at least 1); a row reports their median rate.
    pub repeats: u32,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self { min_time: Duration::from_millis(500), max_steps: 1 << 22, repeats: 3 }
    }
}

/// Random-action env stepping on `maze` for each `n` in `sizes`, on `device`. `progress` sees each
/// row as it is measured.
pub fn env_step_rows(
    maze: &Maze,
    device: &Device,
    sizes: &[usize],
    opts: &BenchOptions,
    progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>> {
    env_rows("env_step", maze, MazeSet::single(maze)?, EnvConfig::default(), device, sizes, opts, progress)
}

/// Mazes of the pool workload ([`env_pool_rows`]): `POOL_BENCH.0` generated mazes of
/// `POOL_BENCH.1 x POOL_BENCH.2`, pool seed 0.
pub const POOL_BENCH: (usize, usize, usize) = (1000, 21, 21);

/// Random-action env stepping on a pool of [`POOL_BENCH`] mazes, a new maze every episode
/// (episodes of at most 200 steps, so that every environment draws many), workload `env_step_pool`.
pub fn env_pool_rows(
    device: &Device,
    sizes: &[usize],
    opts: &BenchOptions,
    progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>> {
    let (count, w, h) = POOL_BENCH;
    let mazes = Maze::generate_pool(&crate::maze::GenOptions::new(w, h, 0), count)?;
    let config = EnvConfig { pool: count as u32, max_steps: 200, ..EnvConfig::default() };
    env_rows("env_step_pool", &mazes[0], MazeSet::new(&mazes)?, config, device, sizes, opts, progress)
}

/// Rows of `workload` on `set`, labelled with `label`'s size.
fn env_rows(
    workload: &str,
    label: &Maze,
    set: MazeSet,
    config: EnvConfig,
    device: &Device,
    sizes: &[usize],
    opts: &BenchOptions,
    mut progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>> {
    let mut rows = Vec::new();
    for &n in sizes {
        let (mut batch, setup) =
            timed_setup(n as u64 * (crate::kernels::layout::N_FIELDS as u64 * 4 + 4), || {
                EnvBatch::new(device, set.clone(), crate::env::replicate(n)?, config)
            })?;
        // Warm-up: pipeline compilation, first-touch page faults, thread-pool start.
        batch.run(Actions::Random, 64)?;
        batch.sync()?;
        let m = measure(n, opts, |k| {
            batch.run(Actions::Random, k)?;
            batch.sync()
        })?;
        let row = BenchRow::new(workload, device, label, n, setup, &m, 1);
        progress(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// The Q-learning benchmark's settings (also used by `benches/q_learning.rs`): the paper's case 8
/// (alpha 0.7, gamma 0.7, epsilon 0.3) with both adaptive rules on, starting optimistically as
/// `train q` does, with budgets large enough that no agent finishes while timed.
pub fn q_learn_workload() -> QSettings {
    QSettings {
        alpha: 0.7,
        gamma: 0.7,
        epsilon: 0.3,
        adaptive_alpha: Some(0.1),
        alpha_min: 0.05,
        adaptive_gamma: Some(0.001),
        gamma_min: 0.5,
        gamma_max: 0.99,
        episodes: 400_000,
        q_init: Some(1.0),
        max_steps: 10_000,
        ..QSettings::default()
    }
}

/// A batch of `n` agents of the Q-learning benchmark on `maze`, on `device`.
pub fn q_learn_batch(maze: &Maze, device: &Device, n: usize) -> Result<QBatch> {
    let s = q_learn_workload();
    let runs: Vec<QRun<'_>> = (0..n).map(|i| QRun { settings: &s, seed: 0, stream: i as u32 }).collect();
    QBatch::new(device, crate::settings::q::batch_data(MazeSet::single(maze)?, &runs)?)
}

/// Tabular Q-learning on `maze` for each `n` in `sizes`: the paper's case 8 (alpha 0.7, gamma
/// 0.7, epsilon 0.3) with epsilon-greedy and both adaptive rules on, agent-steps/s. Budgets are
/// large enough that no agent finishes while timed.
pub fn q_learn_rows(
    maze: &Maze,
    device: &Device,
    sizes: &[usize],
    opts: &BenchOptions,
    mut progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>> {
    let mut rows = Vec::new();
    for &n in sizes {
        let bytes = crate::qlearn::bytes_per_agent(maze.len(), batch_curve_len()) * n as u64;
        let (mut batch, setup) = timed_setup(bytes, || q_learn_batch(maze, device, n))?;
        batch.run(64)?;
        batch.states()?;
        let m = measure(n, opts, |k| {
            batch.run(k)?;
            // A readback waits for the GPU; on the CPU it is a copy of 64 bytes per agent.
            batch.states().map(|_| ())
        })?;
        let row = BenchRow::new("q_learn", device, maze, n, setup, &m, 1);
        progress(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// The learning-curve slots per agent of the bench batches (the settings' default layout).
fn batch_curve_len() -> u32 {
    crate::learn::CurveLayout::DEFAULT_LEN
}

/// The rows as an aligned text table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut out = format!(
        "{:<10} {:<8} {:<34} {:>9} {:>8} {:>10} {:>8} {:>12}  {:<19}  {}\n",
        "workload",
        "backend",
        "adapter",
        "maze",
        "n",
        "memory",
        "setup s",
        "per second",
        "range (runs)",
        "unit"
    );
    for r in rows {
        let adapter = if r.software { format!("{} (software)", r.adapter) } else { r.adapter.clone() };
        out.push_str(&format!(
            "{:<10} {:<8} {:<34} {:>9} {:>8} {:>10} {:>8.2} {:>12.3e}  {:<19}  {}\n",
            r.workload,
            r.backend,
            adapter,
            r.maze,
            r.n,
            mib(r.batch_bytes),
            r.setup_seconds,
            r.steps_per_second,
            r.range(),
            r.unit
        ));
    }
    out
}

/// `bytes` as MiB or GiB, for the table.
fn mib(bytes: u64) -> String {
    match bytes as f64 / 1048576.0 {
        m if m >= 1024.0 => format!("{:.1} GiB", m / 1024.0),
        m => format!("{m:.1} MiB"),
    }
}

/// The DQN benchmark's settings: networks of width `hidden` with the default settings, except a
/// replay of 4096 that trains from the 64th transition on, so every timed step is a gradient step.
pub fn dqn_workload(hidden: u32) -> DqnSettings {
    DqnSettings {
        hidden,
        buffer: 4096,
        holdout: 0,
        learn_start: 64,
        iterations: u32::MAX / 1024,
        max_steps: 1000,
        ..DqnSettings::default()
    }
}

/// A batch of `n` networks of the DQN benchmark of width `hidden` on `maze`, on `device`.
pub fn dqn_batch(maze: &Maze, device: &Device, n: usize, hidden: u32) -> Result<DqnBatch> {
    let s = dqn_workload(hidden);
    let runs: Vec<DqnRun<'_>> = (0..n).map(|i| DqnRun { settings: &s, seed: 0, stream: i as u32 }).collect();
    DqnBatch::new(device, crate::settings::dqn::batch_data(std::slice::from_ref(maze), &runs)?)
}

/// DQN training throughput in sample-gradients/s (minibatch samples x gradient steps per second)
/// for each `n` in `sizes` and each width in `widths`.
pub fn dqn_rows(
    maze: &Maze,
    device: &Device,
    sizes: &[usize],
    widths: &[u32],
    opts: &BenchOptions,
    mut progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>> {
    let mut rows = Vec::new();
    for &hidden in widths {
        for &n in sizes {
            let s = dqn_workload(hidden);
            let in_dim = s.encoding()?.in_dim(maze.len() as u32);
            let per = crate::dqn::bytes_per_agent(in_dim, &s.agent_params(0, 0, 0, 1), batch_curve_len());
            let (mut batch, setup) = timed_setup(per * n as u64, || dqn_batch(maze, device, n, hidden))?;
            batch.run(80)?;
            batch.states()?;
            let k0 = (4096 / n as u64).clamp(4, 256) as u32;
            let m = measure_from(n, k0, opts, |k| {
                batch.run(k)?;
                batch.states().map(|_| ())
            })?;
            let units = dqn_workload(hidden).batch_size as u64;
            let row = BenchRow::new(&format!("dqn_h{hidden}"), device, maze, n, setup, &m, units);
            progress(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}
