//! The DQN training loop: dispatch steps until every agent has spent its iteration budget (or the
//! caller asks to stop), then measure every network on the host ([`super::metrics`]).

use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::metrics::{self, Oracle};
use super::DqnBatch;
use crate::error::Result;
use crate::kernels::cpu::dqn_train::{net_region_len, NetLayout};
use crate::kernels::layout::{DqnAgentState, NEVER};
use crate::learn::{dispatch_loop, opt, seconds_at, CurveLayout, Snapshot};
use crate::maze::Maze;
use crate::stats::mean;

/// One point of a DQN learning curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DqnCurvePoint {
    /// 0-based iteration (episode).
    pub episode: u32,
    /// Environment steps the episode took.
    pub steps: u32,
    /// The episode's return (undiscounted sum of rewards); `return` in `curves.csv`.
    #[serde(rename = "return")]
    pub ret: f32,
    /// Mean minibatch loss over the episode's gradient steps (`None`: no step yet).
    pub loss: Option<f32>,
}

/// What one network did.
#[derive(Clone, Debug, Serialize)]
pub struct DqnAgentResult {
    /// Index of the network in its batch (row order of `agents.csv`).
    pub agent: usize,
    /// RNG seed the network trained with.
    pub seed: u32,
    /// RNG stream (the agent's id in its run or sweep).
    pub stream: u32,
    /// Neurons in each of the two hidden layers.
    pub hidden: u32,
    /// Discount of the TD target.
    pub gamma: f32,
    /// Initial learning rate.
    pub lr: f32,
    /// Minibatch size.
    pub batch_size: u32,
    /// Episodes completed (the budget, unless training was interrupted or stopped at convergence).
    pub episodes: u32,
    /// Episodes that reached a goal.
    pub goals: u32,
    /// Environment steps taken.
    pub steps: u32,
    /// Gradient steps taken.
    pub updates: u32,
    /// Environment steps taken when the first goal was reached (`None`: never).
    pub steps_to_first_goal: Option<u32>,
    /// The greedy path from the start equalled the BFS shortest path at a check.
    pub converged: bool,
    /// Episodes completed at the check where the greedy path first was a shortest path.
    pub converged_episode: Option<u32>,
    /// Environment steps taken at that check.
    pub converged_steps: Option<u32>,
    /// Wall seconds from the start of training to the end of the dispatch in which the network converged.
    pub converged_seconds: Option<f64>,
    /// Greedy path length from the start after training (`None`: it does not reach a goal).
    pub final_path_len: Option<u32>,
    /// The final greedy path reaches a goal.
    pub success: bool,
    /// The final greedy path is a shortest path.
    pub optimal: bool,
    /// Exploration rate at the end of training.
    pub final_epsilon: f32,
    /// Mean loss over the last recorded episode with gradient steps.
    pub final_loss: Option<f32>,
    /// R^2 of Q(s, a) against the TD targets on the held-out transitions (the paper's "regression").
    pub r2_targets: Option<f64>,
    /// Pearson's R of the same pairs: what MATLAB's regression plot, and the paper's Table 5, print.
    pub r_targets: Option<f64>,
    /// R^2 of max_a Q(s, .) against value iteration's V* over every cell that reaches a goal.
    pub r2_vstar: Option<f64>,
    /// Success rate of the greedy policy on the evaluation mazes (`None`: none given).
    pub eval_success: Option<f64>,
    /// Time this agent's own computation took (CPU backend; `None` on the GPU, where agents share
    /// every dispatch).
    pub agent_seconds: Option<f64>,
    /// The recorded episodes of the learning curve (all up to the curve's `full` count, then every
    /// `stride`-th); written to `curves.csv`, not to `agents.csv`.
    #[serde(skip)]
    pub curve: Vec<DqnCurvePoint>,
}

/// The outcome of [`DqnBatch::train`].
#[derive(Clone, Debug, Serialize)]
pub struct DqnTrainResult {
    /// Networks trained.
    pub agents: usize,
    /// Where it ran: `cpu` or `gpu`.
    pub backend: String,
    /// The GPU adapter's name, or the CPU path's (`cpu (N threads)`).
    pub adapter: String,
    /// True when the adapter is a software one (llvmpipe/lavapipe): its timings are not a GPU's.
    pub software_adapter: bool,
    /// State encoding of the inputs: `onehot`, `coords` or `sensors`.
    pub encoding: String,
    /// Environment steps over all networks.
    pub total_steps: u64,
    /// Gradient steps over all networks.
    pub total_updates: u64,
    /// Seconds from the first dispatch to the end of training (measuring not included).
    pub wall_seconds: f64,
    /// Wall time over the largest iteration budget.
    pub seconds_per_iteration: f64,
    /// Environment steps over all networks per wall second.
    pub agent_steps_per_second: f64,
    /// Minibatch samples x gradient steps per second, over all agents.
    pub sample_gradients_per_second: f64,
    /// Fraction of networks that converged ([`DqnAgentResult::converged`]).
    pub converged_fraction: f64,
    /// Fraction whose final greedy path reaches a goal.
    pub success_fraction: f64,
    /// Fraction whose final greedy path is a shortest path.
    pub optimal_fraction: f64,
    /// Mean final greedy path length over the networks that reach a goal (`None`: none do).
    pub mean_final_path_len: Option<f64>,
    /// Mean over networks of [`DqnAgentResult::r2_targets`] (`None`: no network has one).
    pub r2_targets_mean: Option<f64>,
    /// Mean over networks of [`DqnAgentResult::r_targets`].
    pub r_targets_mean: Option<f64>,
    /// Mean over networks of [`DqnAgentResult::r2_vstar`].
    pub r2_vstar_mean: Option<f64>,
    /// Mean over networks of [`DqnAgentResult::eval_success`] (`None`: no evaluation mazes).
    pub eval_success_mean: Option<f64>,
    /// True when the stop flag (Ctrl-C) ended training before every budget was spent.
    pub interrupted: bool,
    /// One row per network, in batch order.
    pub rows: Vec<DqnAgentResult>,
}

/// Trains `batch` and measures it (see [`DqnBatch::train`]).
pub(super) fn train(
    batch: &mut DqnBatch,
    mazes: &[Maze],
    eval: &[Maze],
    steps_per_dispatch: u32,
    stop: &AtomicBool,
    mut progress: impl FnMut(&Snapshot),
) -> Result<DqnTrainResult> {
    let data = batch.layout.clone();
    let agents = &data.agents;
    let n = agents.len();
    let p = &data.params;
    let episodes_total: u64 = agents.iter().map(|c| c.episodes as u64).sum();
    let d = dispatch_loop(
        |k| {
            batch.run(k)?;
            batch.states()
        },
        |st: &[DqnAgentState]| {
            (
                st.iter().map(|s| s.episodes as u64).sum(),
                st.iter().filter(|s| s.done != 0).count(),
                st.iter().map(|s| s.clock as u64).sum(),
            )
        },
        episodes_total,
        steps_per_dispatch,
        (16, 16),
        stop,
        &mut progress,
    )?;
    let (states, marks, interrupted, wall_seconds) = (d.states, d.marks, d.interrupted, d.wall_seconds);
    let nets = batch.nets()?;
    let replay = batch.replay()?;
    let curves = batch.curves()?;
    let agent_seconds = batch.agent_seconds();
    let oracle = Oracle::new(mazes, agents, &data.set, p, &data.feat)?;
    let eval_set = metrics::EvalSet::new(eval, p)?;
    let curve_len = p.curve_len as usize;
    let layout = CurveLayout { len: p.curve_len, full: p.curve_full, stride: p.curve_stride };
    let rows: Vec<DqnAgentResult> = (0..n)
        .map(|i| {
            let (s, ap) = (&states[i], &agents[i]);
            let l = NetLayout::new(p.in_dim, ap.hidden);
            let region = &nets[ap.net_offset as usize..][..net_region_len(p, ap)];
            let m = oracle.measure(region, &l, ap, s, &replay);
            let converged_steps = opt(s.conv_step);
            let converged_seconds = converged_steps.and_then(|cs| seconds_at(&marks, cs));
            let curve: Vec<DqnCurvePoint> = layout
                .slots(s.episodes)
                .map(|(slot, episode)| {
                    let [steps, ret, loss, updates] = curves[i * curve_len + slot];
                    DqnCurvePoint {
                        episode,
                        steps,
                        ret: f32::from_bits(ret),
                        loss: (updates > 0).then(|| f32::from_bits(loss) / updates as f32),
                    }
                })
                .collect();
            let shortest = data.set.descs[ap.maze as usize].shortest;
            DqnAgentResult {
                agent: i,
                seed: ap.seed,
                stream: ap.stream,
                hidden: ap.hidden,
                gamma: ap.gamma,
                lr: ap.lr,
                batch_size: ap.batch,
                episodes: s.episodes,
                goals: s.goals,
                steps: s.clock,
                updates: s.updates,
                steps_to_first_goal: opt(s.first_goal_step),
                converged: s.conv_episode != NEVER,
                converged_episode: opt(s.conv_episode),
                converged_steps,
                converged_seconds,
                final_path_len: opt(m.path_len),
                success: m.path_len != NEVER,
                optimal: m.path_len != NEVER && m.path_len == shortest,
                final_epsilon: s.epsilon,
                final_loss: curve.iter().rev().find_map(|pt| pt.loss),
                r2_targets: m.r2_targets,
                r_targets: m.r_targets,
                r2_vstar: m.r2_vstar,
                eval_success: eval_set.as_ref().map(|e| e.success(region, &l, p)),
                agent_seconds: agent_seconds.as_ref().map(|t| t[i]),
                curve,
            }
        })
        .collect();
    let total_steps: u64 = states.iter().map(|s| s.clock as u64).sum();
    let total_updates: u64 = states.iter().map(|s| s.updates as u64).sum();
    let samples: u64 = states.iter().zip(agents).map(|(s, c)| s.updates as u64 * c.batch as u64).sum();
    let max_episodes = states.iter().map(|s| s.episodes).max().unwrap_or(0).max(1);
    let frac = |f: &dyn Fn(&DqnAgentResult) -> bool| rows.iter().filter(|r| f(r)).count() as f64 / n as f64;
    Ok(DqnTrainResult {
        agents: n,
        backend: batch.device().kind().to_string(),
        adapter: batch.device().name(),
        software_adapter: batch.device().is_software(),
        encoding: crate::env::encoding::Encoding::from_code(p.encoding).name().to_string(),
        total_steps,
        total_updates,
        wall_seconds,
        seconds_per_iteration: wall_seconds / max_episodes as f64,
        agent_steps_per_second: total_steps as f64 / wall_seconds.max(1e-9),
        sample_gradients_per_second: samples as f64 / wall_seconds.max(1e-9),
        converged_fraction: frac(&|r| r.converged),
        success_fraction: frac(&|r| r.success),
        optimal_fraction: frac(&|r| r.optimal),
        mean_final_path_len: mean(rows.iter().filter_map(|r| r.final_path_len.map(|l| l as f64))),
        r2_targets_mean: mean(rows.iter().filter_map(|r| r.r2_targets)),
        r_targets_mean: mean(rows.iter().filter_map(|r| r.r_targets)),
        r2_vstar_mean: mean(rows.iter().filter_map(|r| r.r2_vstar)),
        eval_success_mean: mean(rows.iter().filter_map(|r| r.eval_success)),
        interrupted,
        rows,
    })
}

/// One row of `curves.csv`.
#[derive(Serialize)]
struct CurveRow {
    agent: usize,
    episode: u32,
    steps: u32,
    #[serde(rename = "return")]
    ret: f32,
    loss: Option<f32>,
}

impl DqnTrainResult {
    /// Writes `agents.csv` (one row per network), `curves.csv` (agent, episode, steps, return,
    /// loss) and `summary.json` (this result with its rows) into `dir`, making it if needed.
    pub fn write_outputs(&self, dir: &std::path::Path) -> Result<()> {
        crate::io::make_dir(dir)?;
        crate::io::write_csv(&dir.join("agents.csv"), &self.rows)?;
        let curves = self.rows.iter().flat_map(|r| {
            r.curve.iter().map(|p| CurveRow {
                agent: r.agent,
                episode: p.episode,
                steps: p.steps,
                ret: p.ret,
                loss: p.loss,
            })
        });
        crate::io::write_csv(&dir.join("curves.csv"), curves)?;
        crate::io::write_json(&dir.join("summary.json"), self)
    }
}
