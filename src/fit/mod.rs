//! Table 5 as the paper ran it: supervised full-batch regression of the maze's Q* by nine networks.
//!
//! The paper's Table 5 (El Wafi et al. 2025) prints a "Regression" to five decimals (0.84126 ...
//! 0.62031) for nine networks of 5 to 30 neurons, "2000 iterations" each, 6 to 40 s. Those are the
//! `R` of MATLAB's regression plot (Pearson's correlation of outputs and targets, not R^2) after
//! 2000 training iterations (epochs of `train`) of a regression network, not 2000 RL episodes.
//! [`table5`] runs that experiment: for each width `h` of [`FitOptions::widths`], the section 3.2
//! network `one-hot cell -> h ReLU -> h ReLU -> 4 linear`, MSE loss, is fitted to Q-value targets
//! by 2000 full-batch Adam updates (lr [`LR`]), and [`FitResult`] reports R, R^2, MSE, the time,
//! and where the network's greedy policy walks. What these choices were made on (R and greedy
//! policies per encoding, width, learning rate and optimiser over ten seeds, a 30% holdout, the
//! fits' times, how the results compare with the paper's) is in `docs/performance.md`, "Table 5's
//! supervised fit".
//!
//! # Data
//!
//! - **Samples**: every passable non-goal cell (742 on the paper maze). Goal cells are terminal:
//!   Q* is 0 there by convention and no decision is taken, so fitting them would only add 4 easy
//!   zeros per goal.
//! - **Targets**: the exact `Q*(cell, a)` of [`Maze::value_iteration`] for the default rewards
//!   (goal +1, step 0, wall 0) and [`GAMMA`] (the mazerl DQN's); the 4 outputs are the actions up,
//!   down, left, right. Q* rather than Q-values from a replay: it is exact and deterministic, needs
//!   no RL run (this module depends only on the maze), and it is the function a DQN is trying to
//!   represent, so R measures representational capacity, not agreement with another learner's
//!   noisy, still-moving estimates. Targets are mapped to `[-1, 1]` by one affine map for all four
//!   outputs (MATLAB's `mapminmax`, but shared, so the argmax is unchanged); all metrics are
//!   computed back in Q* units.
//! - **R over all data**: a fixed maze has no unseen states, the data set is the whole state space
//!   and the greedy walk needs every cell. R pools all `4 * 742` values, as MATLAB's regression
//!   plot does for a matrix target ("All").
//! - **One-hot input**: each cell gets a free layer-1 vector, so a network can represent any value
//!   per cell; a cell whose `h` first-layer units are all negative is dead (no gradient ever
//!   reaches its row). It is also the mazerl DQN's default, so the two Table 5 readings compare
//!   like with like.
//!
//! # Initialisation and determinism
//!
//! Glorot-uniform weights (MATLAB's `fullyConnectedLayer` default and the mazerl DQN's; fan-in 1
//! for one-hot inputs), zero biases, drawn from the counter RNG as `hash(seed, case, index,
//! INIT_DRAW)` (see [`INIT_DRAW`]; the two width-20 and width-15 cases differ by `case`). Each
//! network trains on one thread on the small-network core the DQN CPU path uses (`src/nn/`:
//! sums in a fixed order, no fused multiply-adds), so the same seed gives the same bits on any
//! thread count (tested in 1- and 2-thread pools). Rayon spreads the networks, widest first.
//! `cargo test --release --lib fit::tests::timing -- --ignored --nocapture` times the nine default
//! networks.

mod net;

use rayon::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::maze::{Action, Cell, Maze, Rewards, SolveOptions};
use crate::stats::{pearson, r_squared};

/// The widths of the paper's Table 5, cases 1 to 9.
pub const PAPER_WIDTHS: [u32; 9] = [20, 20, 15, 10, 25, 5, 30, 18, 15];
/// The paper's Table 5 iterations per network.
pub const PAPER_ITERATIONS: u32 = 2000;
/// Widest hidden layer accepted.
pub const MAX_WIDTH: u32 = crate::nn::HMAX as u32;
/// Most iterations accepted (2000 is the paper's; this bounds a mistyped value's run time).
pub const MAX_ITERATIONS: u32 = 1_000_000;
/// Most samples (passable non-goal cells) a fit accepts: a one-hot network of width 64 over this
/// many cells needs about 0.3 GB.
pub const MAX_SAMPLES: usize = 1 << 17;
/// The discount of the target Q*, the mazerl DQN's.
pub const GAMMA: f32 = 0.98;
/// Adam's step size (on targets mapped to `[-1, 1]`; beta1 0.9, beta2 0.999, eps 1e-8).
pub const LR: f32 = 0.003;
/// The RNG draw of the initial weights: `hash(seed, case, index, INIT_DRAW)`, where `case` is the
/// network's 0-based position in [`FitOptions::widths`] and `index` the weight's index in the
/// input-major layout `w1 [cells][h], b1, w2 [h][h], b2, w3 [h][4], b3`. The value spells "FIT"
/// and is used by no other module (`rng::draw` holds 0-6 and 64-127, sweeps `0x5357_4550`).
pub const INIT_DRAW: u32 = 0x4649_5400;

/// Settings of [`table5`]. `Default` is the paper's Table 5.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Hidden width of each network, in case order (1 to [`MAX_WIDTH`]).
    pub widths: Vec<u32>,
    /// Full-batch training iterations per network (MATLAB's epochs of `train`).
    pub iterations: u32,
    /// Seed of the initial weights (see [`INIT_DRAW`]).
    pub seed: u32,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self { widths: PAPER_WIDTHS.to_vec(), iterations: PAPER_ITERATIONS, seed: 0 }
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
        Ok(())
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
    /// The input encoding, `onehot`.
    pub encoding: &'static str,
    /// The optimiser, `adam`.
    pub optimizer: &'static str,
    /// Trainable parameters.
    pub params: u32,
    /// Cells of the data set: every passable non-goal cell; each has 4 targets,
    /// Q*(cell, up/down/left/right).
    pub samples: u32,
    /// Pearson R of the network's outputs against the targets, pooled over all `4 * samples` values
    /// (MATLAB's regression plot, "All"); `None` when the outputs are all equal (a dead network).
    pub pearson_r: Option<f64>,
    /// Coefficient of determination `1 - SS_res / SS_tot` over all values (0 for the mean).
    pub r2: f64,
    /// Mean squared error over all values, in Q* units, after the last update.
    pub mse: f64,
    /// The training loss (the same MSE, as training computes it) before the first update.
    pub fit_mse_start: f64,
    /// The same after the last update.
    pub fit_mse_end: f64,
    /// Wall-clock seconds to initialise, train and evaluate this network (on one thread).
    pub seconds: f64,
    /// Share of the cells where the network's greedy action (first maximum) is optimal.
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
    fn new(maze: &Maze) -> Result<Self> {
        let sol = maze.value_iteration(&Rewards::default(), f64::from(GAMMA), &SolveOptions::default())?;
        let cells: Vec<usize> =
            (0..maze.len()).filter(|&i| matches!(maze.cells()[i], Cell::Open | Cell::Start)).collect();
        if cells.len() > MAX_SAMPLES {
            return Err(Error::TooLarge(format!(
                "the maze has {} cells to fit; Table 5's fit takes at most {MAX_SAMPLES}",
                cells.len()
            )));
        }
        let q: Vec<[f64; 4]> = cells.iter().map(|&c| sol.q[c]).collect();
        let lo = q.iter().flatten().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().flatten().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi <= lo {
            return Err(Error::setting(
                "maze",
                format!("every target Q-value is {lo} (no goal is reachable): there is nothing to regress"),
            ));
        }
        let t = q
            .iter()
            .map(|qs| {
                let mut row = [0.0f32; crate::nn::HMAX];
                for a in 0..4 {
                    row[a] = ((qs[a] - lo) * 2.0 / (hi - lo) - 1.0) as f32;
                }
                row
            })
            .collect();
        let data = net::Data { n: cells.len(), t };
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
    let trained = net::train(d, h, opts.iterations, LR, opts.seed, case as u32, INIT_DRAW);
    let n = d.n;
    // Outputs and targets in Q* units.
    let mut all = (Vec::with_capacity(4 * n), Vec::with_capacity(4 * n));
    let mut action = Vec::with_capacity(n);
    let mut optimal = 0usize;
    for (s, out) in trained.out.iter().enumerate() {
        let q = [out[0], out[1], out[2], out[3]];
        for a in 0..4 {
            all.0.push(p.denormalise(q[a]));
            all.1.push(p.q[s][a]);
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
        encoding: "onehot",
        optimizer: "adam",
        params: trained.params as u32,
        samples: n as u32,
        pearson_r: pearson(&all.0, &all.1),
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
    let p = Problem::new(maze)?;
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

    fn small_options(widths: Vec<u32>, iterations: u32) -> FitOptions {
        FitOptions { widths, iterations, ..FitOptions::default() }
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
        o.validate().unwrap();
    }

    #[test]
    fn training_lowers_the_mse() {
        let maze = small_maze();
        for r in table5(&maze, &small_options(vec![4, 16], 300)).unwrap() {
            assert!(r.fit_mse_end < 0.5 * r.fit_mse_start, "{r:?}");
            assert!((r.mse - r.fit_mse_end).abs() <= 1e-6 * r.fit_mse_start, "{r:?}");
            assert_eq!(r.samples, 10);
        }
    }

    #[test]
    fn a_wide_network_walks_the_small_maze() {
        let maze = small_maze();
        let r = table5(&maze, &small_options(vec![32], 2000)).unwrap().remove(0);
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
        let opts = small_options(vec![3, 20, 9, 20], 200);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let rs = pool.install(|| table5(&maze, &opts)).unwrap();
            rs.into_iter().map(timeless).collect::<Vec<_>>()
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(1));
        // The stream is the case: the two width-20 networks start apart.
        assert_ne!(one[1].mse, one[3].mse);
        let other = table5(&maze, &FitOptions { seed: 1, ..opts.clone() }).unwrap();
        assert_ne!(one[1].mse, other[1].mse, "another seed, other weights");
        // The weights themselves, bit for bit.
        let p = Problem::new(&maze).unwrap();
        let train = || net::train(&p.data, 8, 100, LR, 5, 2, INIT_DRAW).theta;
        let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
        assert_eq!(bits(train()), bits(train()));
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

    /// Prints the nine networks on the paper maze: `cargo test --release --lib fit::tests::timing
    /// -- --ignored --nocapture`; `FIT_ITERS=2000` and `FIT_SEED=0` change the options.
    #[test]
    #[ignore]
    fn timing() {
        let maze = Maze::parse(PAPER_MAZE, &ParseOptions::default()).unwrap();
        let env = |k: &str| std::env::var(k).ok().map(|v| v.parse().unwrap());
        let base = FitOptions::default();
        let opts = FitOptions {
            iterations: env("FIT_ITERS").unwrap_or(base.iterations),
            seed: env("FIT_SEED").unwrap_or(base.seed),
            ..base
        };
        let paper_r = [0.84126, 0.74918, 0.84455, 0.90177, 0.69201, 0.62031, 0.88963, 0.88704, 0.86965];
        let paper_s = [19.0, 20.0, 13.0, 8.0, 28.0, 6.0, 40.0, 24.0, 12.0];
        let clock = std::time::Instant::now();
        let rs = table5(&maze, &opts).unwrap();
        let total = clock.elapsed().as_secs_f64();
        println!("iters {} seed {} threads {}", opts.iterations, opts.seed, rayon::current_num_threads());
        println!("case width       R     R^2       MSE     loss0  opt.act  path  seconds | paper R  s");
        for (r, (pr, ps)) in rs.iter().zip(paper_r.iter().zip(paper_s)) {
            println!(
                "{:>4} {:>5} {:>7.5} {:>7.4} {:>9.3e} {:>9.3e} {:>7.3} {:>5} {:>8.3} | {:.5} {:>3}",
                r.case,
                r.hidden,
                r.pearson_r.unwrap_or(f64::NAN),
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
