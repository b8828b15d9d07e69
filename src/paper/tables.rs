//! What the report shows, read back from the two sweep folders (and the supervised Table 5):
//! one row per Q-learning configuration ([`QRow`]) and per Table 5 network ([`DqnRow`]), for
//! [`super::report`] to write and [`super::plots`] to draw.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::Result;
use crate::fit::FitResult;
use crate::maze::Metrics as MazeMetrics;
use crate::stats::{stats, Stats};
use crate::sweep::store::{self, RunRecord};
pub use crate::sweep::summary::mean_curve;
use crate::sweep::Spec;

/// One Q-learning configuration of the paper's sweep: a case with or without epsilon-greedy, with
/// adaptive alpha/gamma on or off, over its repeats.
#[derive(Clone, Debug)]
pub struct QRow {
    /// 1..=9.
    pub case: u32,
    /// Trained with epsilon-greedy exploration (Table 3); false: purely greedy (Table 4).
    pub epsilon_greedy: bool,
    /// Adaptive alpha or gamma was on.
    pub adaptive: bool,
    /// Runs (repeats) found for this configuration.
    pub runs: usize,
    /// Greedy path equal to the BFS shortest path at a check.
    pub converged_rate: f64,
    /// Final greedy path reaches the goal.
    pub success_rate: f64,
    /// Episodes to convergence, over the runs that converged (`None`: none did).
    pub episodes: Option<Stats>,
    /// Steps to convergence, over the runs that converged.
    pub steps: Option<Stats>,
    /// Wall time from the start of the run's batch to its convergence.
    pub seconds: Option<Stats>,
    /// Mean steps per episode over the runs, per curve window.
    pub curve: Vec<Option<f64>>,
    /// Episodes per window of `curve`.
    pub curve_every: u32,
}

/// One Table 5 network (case) over its seeds.
#[derive(Clone, Debug)]
pub struct DqnRow {
    /// Table 5 case, 1..=9.
    pub case: u32,
    /// Neurons in each of the two hidden layers.
    pub hidden: u32,
    /// Runs (seeds) found for this case.
    pub runs: usize,
    /// Fraction of runs whose greedy path equalled the BFS shortest path at a check.
    pub converged_rate: f64,
    /// Fraction of runs whose final greedy path reaches the goal.
    pub success_rate: f64,
    /// Final greedy path is a shortest path.
    pub optimal_rate: f64,
    /// Each network's own compute time (CPU backend).
    pub seconds: Option<Stats>,
    /// R^2 of Q(s, a) against the TD targets on held-out transitions, over the runs that have one.
    pub r2_targets: Option<Stats>,
    /// Pearson's R of the same pairs (what the paper's "regression" is).
    pub r_targets: Option<Stats>,
    /// R^2 of max_a Q(s, .) against value iteration's V*, over the runs that have one.
    pub r2_vstar: Option<Stats>,
    /// Episodes to convergence, over the runs that converged.
    pub iterations: Option<Stats>,
    /// Mean steps per episode over the runs, per curve window.
    pub curve: Vec<Option<f64>>,
    /// Mean minibatch loss over the runs, per curve window.
    pub loss: Vec<Option<f64>>,
    /// Episodes per window of `curve` and `loss`.
    pub curve_every: u32,
}

/// Everything the report shows.
#[derive(Clone, Debug)]
pub struct Tables {
    /// Table 2: the metrics of the paper's maze.
    pub maze: MazeMetrics,
    /// Tables 3 and 4: one row per Q-learning configuration, in config order.
    pub q: Vec<QRow>,
    /// Table 5 (RL reading): one row per network, in config order.
    pub dqn: Vec<DqnRow>,
    /// Q-learning repeats per configuration the spec asked for.
    pub q_repeats: u32,
    /// DQN seeds per network the spec asked for.
    pub dqn_seeds: u32,
    /// DQN episodes per network.
    pub dqn_iterations: u32,
    /// Q-learning episode budget per run.
    pub q_episodes: u32,
    /// Backend and adapter the runs were trained on (from runs.jsonl; one entry per distinct pair).
    pub devices: Vec<String>,
    /// Training wall time of the Q-learning sweep as runs.jsonl records it (the sum of its batches' times),
    /// so a resumed reproduction still reports what the whole training took.
    pub q_train_seconds: f64,
    /// Training wall time of the DQN sweep, summed the same way.
    pub dqn_train_seconds: f64,
    /// Mean gradient steps per DQN run (the work an RL-reading "iteration" count hides).
    pub dqn_updates_mean: Option<f64>,
    /// Table 5 as the paper ran it: the nine networks fitted to Q* ([`crate::fit::table5`]).
    pub supervised: Vec<FitResult>,
    /// Wall time of those nine fits together.
    pub supervised_seconds: f64,
}

fn rate(rs: &[&RunRecord], f: impl Fn(&RunRecord) -> bool) -> f64 {
    rs.iter().filter(|r| f(r)).count() as f64 / rs.len().max(1) as f64
}

fn stat_of(rs: &[&RunRecord], f: impl Fn(&RunRecord) -> Option<f64>) -> Option<Stats> {
    stats(&rs.iter().filter_map(|r| f(r)).collect::<Vec<_>>())
}

fn group(records: &[RunRecord]) -> BTreeMap<u32, Vec<&RunRecord>> {
    let mut by: BTreeMap<u32, Vec<&RunRecord>> = BTreeMap::new();
    for r in records {
        by.entry(r.config).or_default().push(r);
    }
    by
}

fn q_rows(records: &[RunRecord]) -> Vec<QRow> {
    let mut rows = Vec::new();
    for rs in group(records).values() {
        let Some(s) = rs[0].settings.as_q() else { continue };
        rows.push(QRow {
            case: rs[0].case.unwrap_or(0),
            epsilon_greedy: !s.no_epsilon,
            adaptive: s.adaptive_alpha.is_some() || s.adaptive_gamma.is_some(),
            runs: rs.len(),
            converged_rate: rate(rs, |r| r.outcome.converged),
            success_rate: rate(rs, |r| r.outcome.final_path_len.is_some()),
            episodes: stat_of(rs, |r| r.outcome.converged_episode.map(f64::from)),
            steps: stat_of(rs, |r| r.outcome.converged_steps.map(f64::from)),
            seconds: stat_of(rs, |r| r.outcome.converged_seconds),
            curve: mean_curve(rs.iter().map(|r| r.curve.steps.as_slice())),
            curve_every: rs[0].curve.every,
        });
    }
    rows
}

fn dqn_rows(records: &[RunRecord]) -> Vec<DqnRow> {
    let mut rows = Vec::new();
    for rs in group(records).values() {
        let Some(s) = rs[0].settings.as_dqn() else { continue };
        rows.push(DqnRow {
            case: rs[0].case.unwrap_or(0),
            hidden: s.hidden,
            runs: rs.len(),
            converged_rate: rate(rs, |r| r.outcome.converged),
            success_rate: rate(rs, |r| r.outcome.final_path_len.is_some()),
            optimal_rate: rate(rs, |r| {
                r.outcome.final_path_len.is_some() && r.outcome.final_path_len == r.outcome.shortest_path
            }),
            seconds: stat_of(rs, |r| r.outcome.agent_seconds),
            r2_targets: stat_of(rs, |r| r.outcome.r2_targets),
            r_targets: stat_of(rs, |r| r.outcome.r_targets),
            r2_vstar: stat_of(rs, |r| r.outcome.r2_vstar),
            iterations: stat_of(rs, |r| r.outcome.converged_episode.map(f64::from)),
            curve: mean_curve(rs.iter().map(|r| r.curve.steps.as_slice())),
            loss: mean_curve(rs.iter().map(|r| r.curve.loss.as_deref().unwrap_or(&[]))),
            curve_every: rs[0].curve.every,
        });
    }
    rows
}

impl Tables {
    /// Reads the two sweep folders under `out`; `supervised` is the supervised Table 5 (and the
    /// wall time it took).
    pub fn read(out: &Path, q: &Spec, d: &Spec, supervised: (Vec<FitResult>, f64)) -> Result<Self> {
        let maze = q.mazes.values().next().map(|m| m.maze.metrics()).expect("the paper spec names a maze");
        let q_episodes = q.configs.first().and_then(|c| c.settings.as_q()).map_or(0, |s| s.episodes);
        let dqn_iterations = d.configs.first().and_then(|c| c.settings.as_dqn()).map_or(0, |s| s.iterations);
        let runs = [store::read_runs(&out.join("q"), false)?.0, store::read_runs(&out.join("dqn"), false)?.0];
        let mut devices = Vec::new();
        let mut train = [0.0f64; 2];
        for (k, records) in runs.iter().enumerate() {
            for r in records {
                train[k] += r.timing.batch_seconds / r.timing.batch_runs.max(1) as f64;
                let d = format!(
                    "{} ({}{})",
                    r.timing.backend,
                    r.timing.adapter,
                    if r.timing.software_adapter {
                        ", a software adapter: timings are not GPU figures"
                    } else {
                        ""
                    }
                );
                if !devices.contains(&d) {
                    devices.push(d);
                }
            }
        }
        let updates: Vec<f64> = runs[1].iter().filter_map(|r| r.outcome.updates.map(f64::from)).collect();
        Ok(Self {
            dqn_updates_mean: (!updates.is_empty())
                .then(|| updates.iter().sum::<f64>() / updates.len() as f64),
            devices,
            q_train_seconds: train[0],
            dqn_train_seconds: train[1],
            maze,
            q: q_rows(&runs[0]),
            dqn: dqn_rows(&runs[1]),
            q_repeats: q.repeats,
            dqn_seeds: d.repeats,
            dqn_iterations,
            q_episodes,
            supervised: supervised.0,
            supervised_seconds: supervised.1,
        })
    }

    /// The row of `case` with these switches.
    pub fn q_row(&self, case: u32, epsilon_greedy: bool, adaptive: bool) -> Option<&QRow> {
        self.q.iter().find(|r| r.case == case && r.epsilon_greedy == epsilon_greedy && r.adaptive == adaptive)
    }
}
