//! Table 5 as the paper ran it: supervised full-batch regression of the maze's Q* by nine networks.
//!
//! The paper's Table 5 (El Wafi et al. 2025) prints a "Regression" to five decimals (0.84126 ...
//! 0.62031) for nine networks of 5 to 30 neurons, "2000 iterations" each, 6 to 40 s. Those are the
//! `R` of MATLAB's regression plot (Pearson's correlation of outputs and targets, not R^2) after
//! 2000 training iterations (epochs of `train`) of a regression network, not 2000 RL episodes.
//! [`table5`] runs that experiment: for each width `h` of [`FitOptions::widths`], the section 3.2
//! network `input -> h ReLU -> h ReLU -> 4 linear`, MSE loss, is fitted to Q-value targets by
//! 2000 full-batch updates, and [`FitResult`] reports R, R^2, MSE, the time, and where the
//! network's greedy policy walks. What the defaults below were chosen on (R and greedy policies
//! per encoding, width, learning rate and optimiser over ten seeds, the fits' times, how the
//! results compare with the paper's) is in `docs/performance.md`, "Table 5's supervised fit".
//!
//! # Data
//!
//! - **Samples**: every passable non-goal cell (742 on the paper maze). Goal cells are terminal:
//!   Q* is 0 there by convention and no decision is taken, so fitting them would only add 4 easy
//!   zeros per goal.
//! - **Targets**: the exact `Q*(cell, a)` of [`Maze::value_iteration`] for [`FitOptions::rewards`]
//!   (default goal +1, step 0, wall 0) and `gamma` (default 0.98, the mazerl DQN's); the 4 outputs
//!   are the actions up, down, left, right. Q* rather than Q-values from a replay: it is exact and
//!   deterministic, needs no RL run (this module depends only on the maze), and it is the function
//!   a DQN is trying to represent, so R measures representational capacity, not agreement with
//!   another learner's noisy, still-moving estimates. Targets are mapped to `[-1, 1]` by one affine
//!   map for all four outputs (MATLAB's `mapminmax`, but shared, so the argmax is unchanged); all
//!   metrics are computed back in Q* units.
//! - **R over all data** by default ([`FitOptions::holdout`] = 0): a fixed maze has no unseen
//!   states, the data set is the whole state space and the greedy walk needs every cell. R pools
//!   all `4 * 742` values, as MATLAB's regression plot does for a matrix target ("All"). MATLAB's
//!   `fitnet` would hold out 30% (`holdout = 0.3`); [`FitResult`] then also gives R over the fitted
//!   and the held-out cells.
//!
//! # Input encoding ([`Encoding`]): one-hot by default
//!
//! One-hot gives each cell a free layer-1 vector, so a network can represent any value per cell;
//! a cell whose `h` first-layer units are all negative is dead (no gradient ever reaches its row).
//! Normalised `(row, col)` is the other encoding: on the paper maze V* follows the Manhattan
//! distance to the goal closely, so coordinates fit the value ramp well even at small widths but
//! do not resolve the small gaps between the actions' Q* (the best action's is `V`, the others'
//! `gamma V` or `gamma^2 V`), which the greedy walk from the start depends on. One-hot is also the
//! mazerl DQN's default, so the two Table 5 readings compare like with like.
//!
//! # Optimiser ([`Optimizer`]): full-batch Adam, lr 0.003
//!
//! MATLAB's default `trainlm` (Levenberg-Marquardt) forms `J^T J` for the `4N x P` Jacobian
//! every iteration. With coordinates (`P = h^2 + 8h + 4`, 1144 at width 30) the nine networks
//! need `sum 4N P^2 = 9.3e9` multiply-adds per iteration, `1.9e13` for 2000 (plus `1.7e12` for
//! the Cholesky solves), against the paper's budget of seconds; one-hot (`P = 23344` at width 30)
//! would need a 2.2 GB `J^T J` per network and `1e16` multiply-adds. So the fit is first-order and
//! full-batch: Adam (one of the Deep Learning Toolbox's `trainNetwork` solvers; one iteration is
//! one epoch when the batch is the whole set) at lr 0.003, or [`Optimizer::Rprop`] (MATLAB's
//! `trainrp`, no learning rate).
//!
//! # Initialisation and determinism
//!
//! Glorot-uniform weights (MATLAB's `fullyConnectedLayer` default and the mazerl DQN's; fan-in 1
//! for one-hot inputs), zero biases, drawn from the counter RNG as `hash(seed, case, index,
//! INIT_DRAW)` (see [`INIT_DRAW`]; the two width-20 and width-15 cases differ by `case`). The
//! held-out split draws from [`HOLDOUT_DRAW`]. Each network trains on one thread with sums in a
//! fixed order and no fused multiply-adds, so the same seed gives the same bits on any thread
//! count (tested in 1- and 2-thread pools).
//!
//! # Layout
//!
//! Activations are stored feature-major (`[unit][sample]`, samples padded to 16) so every inner
//! loop runs over samples whatever the width: register blocks of 4 units x 16 samples accumulate
//! across the whole sum (as `cpu::dqn_train` does), and weight gradients transpose one operand so
//! that they are the same broadcast-times-vector products. Rayon spreads the networks, widest
//! first. `cargo test --release --lib fit::tests::timing -- --ignored --nocapture` times the nine
//! default networks.

mod net;

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::maze::{Action, Cell, Maze, Rewards, SolveOptions};
use crate::rng;
use crate::stats::{pearson, r_squared};

/// The widths of the paper's Table 5, cases 1 to 9.
pub const PAPER_WIDTHS: [u32; 9] = [20, 20, 15, 10, 25, 5, 30, 18, 15];
/// The paper's Table 5 iterations per network.
pub const PAPER_ITERATIONS: u32 = 2000;
/// Widest hidden layer accepted.
pub const MAX_WIDTH: u32 = net::HMAX as u32;
/// Most iterations accepted (2000 is the paper's; this bounds a mistyped value's run time).
pub const MAX_ITERATIONS: u32 = 1_000_000;
/// Most samples (passable non-goal cells) a fit accepts: a one-hot network of width 64 over this
/// many cells needs about 0.3 GB.
pub const MAX_SAMPLES: usize = 1 << 17;
/// The RNG draw of the initial weights: `hash(seed, case, index, INIT_DRAW)`, where `case` is the
/// network's 0-based position in [`FitOptions::widths`] and `index` the weight's index in the
/// input-major layout `w1 [inputs][h], b1, w2 [h][h], b2, w3 [h][4], b3`. The value spells "FIT"
/// and is used by no other module (`rng::draw` holds 0-6 and 64-127, sweeps `0x5357_4550`).
pub const INIT_DRAW: u32 = 0x4649_5400;
/// The RNG draw of the held-out split: cell `i` (row-major) is held out when
/// `unit_f32(hash(seed, 0, i, HOLDOUT_DRAW)) < holdout`, the same cells for every network.
pub const HOLDOUT_DRAW: u32 = 0x4649_5401;

/// What the network is fed for a cell.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// The cell's normalised `(row, col)`, each mapped to `[-1, 1]` over the fitted cells (as
    /// MATLAB's `mapminmax` does to a `fitnet` input): the network must learn the maze's value
    /// landscape as a function of position.
    Coords,
    /// One input per fitted cell (the mazerl DQN's default): layer 1 is a free vector per cell.
    #[default]
    OneHot,
}

impl Encoding {
    /// The name in results and messages: `coords` or `onehot`.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Coords => "coords",
            Encoding::OneHot => "onehot",
        }
    }
}

/// How the network's weights are fitted; every update uses the whole data set (full batch).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Optimizer {
    /// Adam (beta1 0.9, beta2 0.999, eps 1e-8) with step size [`FitOptions::lr`].
    #[default]
    Adam,
    /// Resilient backpropagation as MATLAB's `trainrp` runs it (its defaults: initial step 0.07,
    /// x1.2 while the gradient's sign holds, x0.5 when it flips, at most 50); ignores `lr`.
    Rprop,
}

impl Optimizer {
    /// The name in results and messages: `adam` or `rprop`.
    pub fn name(self) -> &'static str {
        match self {
            Optimizer::Adam => "adam",
            Optimizer::Rprop => "rprop",
        }
    }
}

/// Settings of [`table5`]. `Default` is the paper's Table 5.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Hidden width of each network, in case order (1 to [`MAX_WIDTH`]).
    pub widths: Vec<u32>,
    /// Full-batch training iterations per network (MATLAB's epochs of `train`).
    pub iterations: u32,
    /// Discount of the target Q* (in `[0, 1)`); 0.98 as the mazerl DQN.
    pub gamma: f32,
    /// Rewards of the target Q* (default: goal +1, step 0, wall 0).
    pub rewards: Rewards,
    /// What the network sees of a cell.
    pub encoding: Encoding,
    /// The optimiser.
    pub optimizer: Optimizer,
    /// Adam's step size (on targets mapped to `[-1, 1]`).
    pub lr: f32,
    /// Share of the cells left out of the loss (in `[0, 1)`; see [`HOLDOUT_DRAW`]). MATLAB's
    /// `fitnet` holds out 30% (15% validation, 15% test) by default; 0 fits every cell.
    pub holdout: f32,
    /// Seed of the initial weights and the held-out split (see [`INIT_DRAW`]).
    pub seed: u32,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            widths: PAPER_WIDTHS.to_vec(),
            iterations: PAPER_ITERATIONS,
            gamma: 0.98,
            rewards: Rewards::default(),
            encoding: Encoding::default(),
            optimizer: Optimizer::default(),
            lr: 0.003,
            holdout: 0.0,
            seed: 0,
        }
    }
}

impl FitOptions {
    /// Errors for settings that cannot run, naming the option.
    pub fn validate(&self) -> Result<()> {
        if self.widths.is_empty() {
            return Err(Error::setting("widths", "no networks: give at least one hidden width"));
        }
        if let Some(&w) = self.widths.iter().find(|&&w| !(1..=MAX_WIDTH).contains(&w)) {
            return Err(Error::setting("widths", format!("{w} must be between 1 and {MAX_WIDTH}")));
        }
        if !(1..=MAX_ITERATIONS).contains(&self.iterations) {
            return Err(Error::setting(
                "iterations",
                format!("{} must be between 1 and {MAX_ITERATIONS}", self.iterations),
            ));
        }
        if !(self.gamma >= 0.0 && self.gamma < 1.0) {
            return Err(Error::setting("gamma", format!("{} must be in [0, 1)", self.gamma)));
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(Error::setting("lr", format!("{} must be a positive finite number", self.lr)));
        }
        if !(self.holdout >= 0.0 && self.holdout < 1.0) {
            return Err(Error::setting("holdout", format!("{} must be in [0, 1)", self.holdout)));
        }
        Ok(self.rewards.validate()?)
    }
}

/// One fitted network: a row of Table 5.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitResult {
    /// 1-based case number (position in [`FitOptions::widths`]), as the paper's "1st Case".
    pub case: u32,
    /// Neurons in each of the two hidden layers.
    pub hidden: u32,
    /// Full-batch training iterations run.
    pub iterations: u32,
    /// `coords` or `onehot`.
    pub encoding: &'static str,
    /// `adam` or `rprop`.
    pub optimizer: &'static str,
    /// Trainable parameters.
    pub params: u32,
    /// Cells of the data set: every passable non-goal cell; each has 4 targets,
    /// Q*(cell, up/down/left/right).
    pub samples: u32,
    /// Of those, the cells left out of the loss ([`FitOptions::holdout`]).
    pub holdout_samples: u32,
    /// Pearson R of the network's outputs against the targets, pooled over all `4 * samples` values
    /// (MATLAB's regression plot, "All"); `None` when the outputs are all equal (a dead network).
    pub pearson_r: Option<f64>,
    /// The same over the fitted cells only (MATLAB's "Training"; equal to `pearson_r` without a
    /// holdout).
    pub pearson_r_fit: Option<f64>,
    /// The same over the held-out cells only; `None` without a holdout.
    pub pearson_r_holdout: Option<f64>,
    /// Coefficient of determination `1 - SS_res / SS_tot` over all values (0 for the mean).
    pub r2: f64,
    /// Mean squared error over all values, in Q* units, after the last update.
    pub mse: f64,
    /// The training loss (MSE over the fitted cells, in Q* units) before the first update.
    pub fit_mse_start: f64,
    /// The same after the last update.
    pub fit_mse_end: f64,
    /// Wall-clock seconds to initialise, train and evaluate this network (on one thread).
    pub seconds: f64,
    /// Share of the fitted cells where the network's greedy action (first maximum) is optimal.
    pub optimal_actions: f64,
    /// Whether the network's greedy walk from the start reaches a goal.
    pub reaches_goal: bool,
    /// Moves of that walk when it reaches the goal (`None` when it loops or bumps a wall forever).
    pub path_len: Option<u32>,
    /// The BFS shortest path from the start to a goal (93 on the paper maze).
    pub shortest_path: Option<u32>,
    /// The seed of the initial weights (the RNG stream is `case - 1`).
    pub seed: u32,
}

/// The fitted cells, their targets, and how targets map to the network's `[-1, 1]`.
struct Problem {
    /// Row-major maze index of each sample.
    cells: Vec<usize>,
    /// `Q*(cell, a)` of each sample.
    q: Vec<[f64; 4]>,
    /// Targets `t` are fed as `(t - lo) * 2 / (hi - lo) - 1`.
    lo: f64,
    hi: f64,
    data: net::Data,
}

impl Problem {
    fn new(maze: &Maze, opts: &FitOptions) -> Result<Self> {
        let sol = maze.value_iteration(&opts.rewards, f64::from(opts.gamma), &SolveOptions::default())?;
        let cells: Vec<usize> =
            (0..maze.len()).filter(|&i| matches!(maze.cells()[i], Cell::Open | Cell::Start)).collect();
        if cells.len() > MAX_SAMPLES {
            return Err(Error::TooLarge(format!(
                "the maze has {} cells to fit; Table 5's fit takes at most {MAX_SAMPLES}",
                cells.len()
            )));
        }
        let q: Vec<[f64; 4]> = cells.iter().map(|&c| sol.q[c]).collect();
        if q.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::setting("gamma", "the target Q* is not finite everywhere"));
        }
        let lo = q.iter().flatten().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().flatten().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi <= lo {
            return Err(Error::setting(
                "rewards",
                format!("every target Q-value is {lo}: there is nothing to regress"),
            ));
        }
        let n = cells.len();
        let np = n.div_ceil(net::CHUNK) * net::CHUNK;
        let mut t = vec![0.0f32; 4 * np];
        for (s, qs) in q.iter().enumerate() {
            for a in 0..4 {
                t[a * np + s] = ((qs[a] - lo) * 2.0 / (hi - lo) - 1.0) as f32;
            }
        }
        let x = match opts.encoding {
            Encoding::OneHot => Vec::new(),
            Encoding::Coords => {
                let mut x = vec![0.0f32; 2 * np];
                for dim in 0..2 {
                    let coord = |c: usize| {
                        let (r, col) = maze.coords(c);
                        (if dim == 0 { r } else { col }) as f64
                    };
                    let lo = cells.iter().map(|&c| coord(c)).fold(f64::INFINITY, f64::min);
                    let hi = cells.iter().map(|&c| coord(c)).fold(f64::NEG_INFINITY, f64::max);
                    for (s, &c) in cells.iter().enumerate() {
                        // A single row or column maps to 0, as `mapminmax` does.
                        x[dim * np + s] =
                            if hi > lo { ((coord(c) - lo) * 2.0 / (hi - lo) - 1.0) as f32 } else { 0.0 };
                    }
                }
                x
            }
        };
        let mut fit = vec![0.0f32; np];
        for (s, &c) in cells.iter().enumerate() {
            let held = rng::unit_f32(rng::hash(opts.seed, 0, c as u32, HOLDOUT_DRAW)) < opts.holdout;
            fit[s] = if held { 0.0 } else { 1.0 };
        }
        let n_fit = fit.iter().filter(|&&f| f > 0.0).count();
        if n_fit == 0 {
            return Err(Error::setting("holdout", format!("{} leaves no cell to fit", opts.holdout)));
        }
        let data = net::Data { encoding: opts.encoding, n, np, x, t, fit, n_fit };
        Ok(Self { cells, q, lo, hi, data })
    }

    /// The network's normalised outputs back in Q* units.
    fn denormalise(&self, v: f32) -> f64 {
        (f64::from(v) + 1.0) * 0.5 * (self.hi - self.lo) + self.lo
    }
}

/// First maximum of four values.
fn first_max(q: [f32; 4]) -> usize {
    let mut best = 0;
    for a in 1..4 {
        if q[a] > q[best] {
            best = a;
        }
    }
    best
}

/// Moves of the greedy walk from the start by `action[sample]` until a goal, or `None` if it
/// revisits a cell (a deterministic walk that does so loops forever).
fn greedy_walk(maze: &Maze, sample_of: &[u32], action: &[usize]) -> Option<u32> {
    let mut seen = vec![false; maze.len()];
    let mut at = maze.start();
    let mut moves = 0u32;
    loop {
        if maze.cells()[at] == Cell::Goal {
            return Some(moves);
        }
        if std::mem::replace(&mut seen[at], true) {
            return None;
        }
        let a = action[sample_of[at] as usize];
        at = maze.neighbor(at, Action::ALL[a]).unwrap_or(at);
        moves += 1;
    }
}

/// Fits one network of width `opts.widths[case]`.
fn fit_one(maze: &Maze, p: &Problem, opts: &FitOptions, case: usize, shortest: Option<u32>) -> FitResult {
    let clock = std::time::Instant::now();
    let h = opts.widths[case] as usize;
    let d = &p.data;
    let trained =
        net::train(d, h, opts.iterations, opts.optimizer, opts.lr, opts.seed, case as u32, INIT_DRAW);
    let n = d.n;
    // Outputs and targets in Q* units, of all cells, the fitted ones and the held-out ones.
    let mut all = (Vec::with_capacity(4 * n), Vec::with_capacity(4 * n));
    let mut fitted = (Vec::new(), Vec::new());
    let mut held = (Vec::new(), Vec::new());
    let mut action = Vec::with_capacity(n);
    let mut optimal = 0usize;
    for s in 0..n {
        let q = [0, 1, 2, 3].map(|a| trained.out[a * d.np + s]);
        let part = if d.fit[s] > 0.0 { &mut fitted } else { &mut held };
        for a in 0..4 {
            let (o, t) = (p.denormalise(q[a]), p.q[s][a]);
            all.0.push(o);
            all.1.push(t);
            part.0.push(o);
            part.1.push(t);
        }
        let a = first_max(q);
        let best = p.q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        optimal += usize::from(p.q[s][a] >= best - 1e-12 * (1.0 + best.abs()));
        action.push(a);
    }
    let mut sample_of = vec![u32::MAX; maze.len()];
    for (s, &c) in p.cells.iter().enumerate() {
        sample_of[c] = s as u32;
    }
    let path_len = greedy_walk(maze, &sample_of, &action);
    let units = 0.25 * (p.hi - p.lo) * (p.hi - p.lo);
    FitResult {
        case: case as u32 + 1,
        hidden: h as u32,
        iterations: opts.iterations,
        encoding: opts.encoding.name(),
        optimizer: opts.optimizer.name(),
        params: trained.params as u32,
        samples: n as u32,
        holdout_samples: (n - d.n_fit) as u32,
        pearson_r: pearson(&all.0, &all.1),
        pearson_r_fit: pearson(&fitted.0, &fitted.1),
        pearson_r_holdout: pearson(&held.0, &held.1),
        r2: r_squared(&all.0, &all.1).unwrap_or(f64::NAN),
        mse: all.0.iter().zip(&all.1).map(|(o, t)| (o - t) * (o - t)).sum::<f64>() / all.0.len() as f64,
        fit_mse_start: trained.loss_first * units,
        fit_mse_end: trained.loss_last * units,
        seconds: clock.elapsed().as_secs_f64(),
        optimal_actions: optimal as f64 / n as f64,
        reaches_goal: path_len.is_some(),
        path_len,
        shortest_path: shortest,
        seed: opts.seed,
    }
}

/// Fits one network per width of `opts` to the maze's Q* and returns them in case order. The
/// networks train in parallel on the current rayon pool (widest first); each one runs on a single
/// thread, so the results' bits do not depend on the pool's size.
pub fn table5(maze: &Maze, opts: &FitOptions) -> Result<Vec<FitResult>> {
    opts.validate()?;
    let p = Problem::new(maze, opts)?;
    let shortest = maze.shortest_path_cells().map(|c| c.len() as u32 - 1);
    let mut order: Vec<usize> = (0..opts.widths.len()).collect();
    order.sort_by_key(|&c| std::cmp::Reverse(opts.widths[c]));
    let mut done: Vec<(usize, FitResult)> =
        order.par_iter().with_max_len(1).map(|&c| (c, fit_one(maze, &p, opts, c, shortest))).collect();
    done.sort_by_key(|(c, _)| *c);
    Ok(done.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maze::ParseOptions;

    const PAPER_MAZE: &str = include_str!("../../mazes/paper-61x21.txt");

    /// 7 x 5, shortest path 6: right along the top, then down the right side.
    fn small_maze() -> Maze {
        let text = "#######\n#S....#\n#.###.#\n#...#G#\n#######\n";
        Maze::parse(text, &ParseOptions::default()).unwrap()
    }

    fn small_options(encoding: Encoding, widths: Vec<u32>, iterations: u32) -> FitOptions {
        FitOptions { widths, iterations, encoding, ..FitOptions::default() }
    }

    /// The result without its wall time, the one field that may differ between identical runs.
    fn timeless(mut r: FitResult) -> FitResult {
        r.seconds = 0.0;
        r
    }

    #[test]
    fn defaults_are_the_papers_table5() {
        let o = FitOptions::default();
        assert_eq!(o.widths, [20, 20, 15, 10, 25, 5, 30, 18, 15]);
        assert_eq!(o.iterations, 2000);
        assert_eq!((o.encoding, o.optimizer, o.holdout), (Encoding::OneHot, Optimizer::Adam, 0.0));
        o.validate().unwrap();
    }

    #[test]
    fn training_lowers_the_mse() {
        let maze = small_maze();
        for encoding in [Encoding::Coords, Encoding::OneHot] {
            for optimizer in [Optimizer::Adam, Optimizer::Rprop] {
                let opts = FitOptions { optimizer, ..small_options(encoding, vec![4, 16], 300) };
                for r in table5(&maze, &opts).unwrap() {
                    assert!(r.fit_mse_end < 0.5 * r.fit_mse_start, "{r:?}");
                    assert!((r.mse - r.fit_mse_end).abs() <= 1e-6 * r.fit_mse_start, "{r:?}");
                    assert_eq!((r.samples, r.holdout_samples), (10, 0));
                    assert_eq!(r.pearson_r, r.pearson_r_fit);
                    assert_eq!(r.pearson_r_holdout, None);
                }
            }
        }
    }

    #[test]
    fn a_wide_onehot_network_walks_the_small_maze() {
        let maze = small_maze();
        let r = table5(&maze, &small_options(Encoding::OneHot, vec![32], 2000)).unwrap().remove(0);
        assert_eq!(r.shortest_path, Some(6));
        assert!(r.reaches_goal, "{r:?}");
        assert_eq!(r.path_len, Some(6), "{r:?}");
        assert_eq!(r.optimal_actions, 1.0, "{r:?}");
        assert!(r.pearson_r.unwrap() > 0.999, "{r:?}");
        assert_eq!(
            (r.case, r.hidden, r.iterations, r.encoding, r.optimizer),
            (1, 32, 2000, "onehot", "adam")
        );
    }

    #[test]
    fn same_seed_same_bits_on_any_thread_count() {
        let maze = small_maze();
        for encoding in [Encoding::Coords, Encoding::OneHot] {
            let opts = FitOptions { holdout: 0.3, ..small_options(encoding, vec![3, 20, 9, 20], 200) };
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let rs = pool.install(|| table5(&maze, &opts)).unwrap();
                rs.into_iter().map(timeless).collect::<Vec<_>>()
            };
            let one = run(1);
            assert_eq!(one, run(2), "{encoding:?}");
            assert_eq!(one, run(1), "{encoding:?}");
            // The stream is the case: the two width-20 networks start apart.
            assert_ne!(one[1].mse, one[3].mse);
            let other = table5(&maze, &FitOptions { seed: 1, ..opts.clone() }).unwrap();
            assert_ne!(one[1].mse, other[1].mse, "another seed, other weights");
        }
        // The weights themselves, bit for bit.
        let p = Problem::new(&maze, &small_options(Encoding::OneHot, vec![8], 1)).unwrap();
        let train = || net::train(&p.data, 8, 100, Optimizer::Adam, 0.003, 5, 2, INIT_DRAW).theta;
        let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
        assert_eq!(bits(train()), bits(train()));
    }

    #[test]
    fn holdout_leaves_cells_out_of_the_loss() {
        let maze = paper_maze();
        let opts = FitOptions { holdout: 0.3, ..small_options(Encoding::OneHot, vec![8], 50) };
        let r = table5(&maze, &opts).unwrap().remove(0);
        let share = f64::from(r.holdout_samples) / f64::from(r.samples);
        assert!((0.25..0.35).contains(&share), "{share}");
        assert!(r.pearson_r_holdout.is_some() && r.pearson_r_fit.is_some());
        // One-hot rows of held-out cells are never trained: the fitted cells fit better.
        assert!(r.pearson_r_fit.unwrap() > r.pearson_r_holdout.unwrap(), "{r:?}");
    }

    #[test]
    fn bad_options_are_errors_naming_the_option() {
        let maze = small_maze();
        let cases: Vec<(&str, FitOptions)> = vec![
            ("widths", FitOptions { widths: vec![], ..FitOptions::default() }),
            ("widths", FitOptions { widths: vec![20, 0], ..FitOptions::default() }),
            ("widths", FitOptions { widths: vec![MAX_WIDTH + 1], ..FitOptions::default() }),
            ("iterations", FitOptions { iterations: 0, ..FitOptions::default() }),
            ("iterations", FitOptions { iterations: u32::MAX, ..FitOptions::default() }),
            ("lr", FitOptions { lr: f32::NAN, ..FitOptions::default() }),
            ("lr", FitOptions { lr: 0.0, ..FitOptions::default() }),
            ("lr", FitOptions { lr: f32::INFINITY, ..FitOptions::default() }),
            ("gamma", FitOptions { gamma: 1.0, ..FitOptions::default() }),
            ("gamma", FitOptions { gamma: f32::NAN, ..FitOptions::default() }),
            ("gamma", FitOptions { gamma: -0.1, ..FitOptions::default() }),
            ("holdout", FitOptions { holdout: 1.0, ..FitOptions::default() }),
            ("holdout", FitOptions { holdout: f32::NAN, ..FitOptions::default() }),
            ("holdout", FitOptions { holdout: 0.999_999, ..FitOptions::default() }),
            (
                "reward_goal",
                FitOptions {
                    rewards: Rewards { goal: f32::NAN, ..Rewards::default() },
                    ..FitOptions::default()
                },
            ),
            (
                "rewards",
                FitOptions { rewards: Rewards { goal: 0.0, ..Rewards::default() }, ..FitOptions::default() },
            ),
        ];
        for (name, opts) in cases {
            match table5(&maze, &opts) {
                Err(Error::InvalidSetting { key: got, message }) => {
                    assert_eq!(got, name, "{message}");
                    assert!(!message.is_empty());
                }
                other => panic!("{name}: expected an error, got {other:?}"),
            }
        }
    }

    fn paper_maze() -> Maze {
        Maze::parse(PAPER_MAZE, &ParseOptions::default()).unwrap()
    }

    /// Options of the ignored timing tests from the environment: `FIT_ENC=onehot|coords`,
    /// `FIT_OPT=adam|rprop`, `FIT_LR`, `FIT_ITERS`, `FIT_SEED`, `FIT_HOLDOUT`.
    fn env_options() -> FitOptions {
        let env = |k: &str| std::env::var(k).ok();
        let mut opts = FitOptions::default();
        if let Some(e) = env("FIT_ENC") {
            opts.encoding = if e == "onehot" { Encoding::OneHot } else { Encoding::Coords };
        }
        if let Some(o) = env("FIT_OPT") {
            opts.optimizer = if o == "rprop" { Optimizer::Rprop } else { Optimizer::Adam };
        }
        if let Some(v) = env("FIT_LR") {
            opts.lr = v.parse().unwrap();
        }
        if let Some(v) = env("FIT_ITERS") {
            opts.iterations = v.parse().unwrap();
        }
        if let Some(v) = env("FIT_SEED") {
            opts.seed = v.parse().unwrap();
        }
        if let Some(v) = env("FIT_HOLDOUT") {
            opts.holdout = v.parse().unwrap();
        }
        opts
    }

    /// Table 5 over seeds 0-9 (`FIT_SEEDS=n` for another count), summarised per case: `cargo test
    /// --release --lib fit::tests::seeds -- --ignored --nocapture`, options as [`env_options`].
    #[test]
    #[ignore]
    fn seeds() {
        let maze = paper_maze();
        let base = env_options();
        let n: u32 = std::env::var("FIT_SEEDS").ok().map_or(10, |v| v.parse().unwrap());
        let runs: Vec<Vec<FitResult>> =
            (0..n).map(|seed| table5(&maze, &FitOptions { seed, ..base.clone() }).unwrap()).collect();
        println!(
            "{} {} lr {} holdout {}: {n} seeds",
            base.encoding.name(),
            base.optimizer.name(),
            base.lr,
            base.holdout
        );
        println!("case width  R min   R mean  R max   R^2 mean  R(fit)  R(held)  opt.act  reach  seconds");
        for c in 0..base.widths.len() {
            let col: Vec<&FitResult> = runs.iter().map(|r| &r[c]).collect();
            let rs: Vec<f64> = col.iter().map(|r| r.pearson_r.unwrap_or(f64::NAN)).collect();
            let mean = |f: &dyn Fn(&FitResult) -> f64| col.iter().map(|r| f(r)).sum::<f64>() / n as f64;
            println!(
                "{:>4} {:>5} {:.5} {:.5} {:.5} {:>8.5} {:.5} {:>8.5} {:>8.3} {:>3}/{n} {:>8.3}",
                c + 1,
                base.widths[c],
                rs.iter().copied().fold(f64::INFINITY, f64::min),
                rs.iter().sum::<f64>() / n as f64,
                rs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                mean(&|r| r.r2),
                mean(&|r| r.pearson_r_fit.unwrap_or(f64::NAN)),
                mean(&|r| r.pearson_r_holdout.unwrap_or(f64::NAN)),
                mean(&|r| r.optimal_actions),
                col.iter().filter(|r| r.reaches_goal).count(),
                mean(&|r| r.seconds),
            );
        }
    }

    /// Prints the nine networks on the paper maze: `cargo test --release --lib fit::tests::timing
    /// -- --ignored --nocapture`; `FIT_ENC=onehot`, `FIT_OPT=rprop`, `FIT_LR=0.003`,
    /// `FIT_ITERS=2000`, `FIT_SEED=0` change the options.
    #[test]
    #[ignore]
    fn timing() {
        let maze = paper_maze();
        let opts = env_options();
        let paper_r = [0.84126, 0.74918, 0.84455, 0.90177, 0.69201, 0.62031, 0.88963, 0.88704, 0.86965];
        let paper_s = [19.0, 20.0, 13.0, 8.0, 28.0, 6.0, 40.0, 24.0, 12.0];
        let clock = std::time::Instant::now();
        let rs = table5(&maze, &opts).unwrap();
        let total = clock.elapsed().as_secs_f64();
        println!(
            "{} {} lr {} iters {} seed {} holdout {} threads {}",
            opts.encoding.name(),
            opts.optimizer.name(),
            opts.lr,
            opts.iterations,
            opts.seed,
            opts.holdout,
            rayon::current_num_threads()
        );
        println!(
            "case width     R  R(fit)  R(held)   R^2      MSE  loss0  opt.act  path  seconds | paper R  s"
        );
        for (r, (pr, ps)) in rs.iter().zip(paper_r.iter().zip(paper_s)) {
            println!(
                "{:>4} {:>5} {:>7.5} {:>7.5} {:>7.5} {:>7.4} {:>9.3e} {:>9.3e} {:>7.3} {:>5} {:>8.3} | {:.5} {:>3}",
                r.case,
                r.hidden,
                r.pearson_r.unwrap_or(f64::NAN),
                r.pearson_r_fit.unwrap_or(f64::NAN),
                r.pearson_r_holdout.unwrap_or(f64::NAN),
                r.r2,
                r.mse,
                r.fit_mse_start,
                r.optimal_actions,
                r.path_len.map_or("-".to_string(), |l| l.to_string()),
                r.seconds,
                pr,
                ps
            );
        }
        let sum: f64 = rs.iter().map(|r| r.seconds).sum();
        println!("total {total:.3} s wall, {sum:.3} s summed over networks");
    }
}
