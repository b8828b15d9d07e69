//! The training loop: dispatch steps until every agent has spent its episode budget (or the
//! caller asks to stop), then gather per-agent results.

use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::QBatch;
use crate::error::Result;
use crate::kernels::cpu::common::qlearn::greedy_len;
use crate::kernels::layout::{AgentState, NEVER};
use crate::learn::{dispatch_loop, opt, seconds_at, CurveLayout, Snapshot};

/// One point of a learning curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurvePoint {
    /// 0-based episode number.
    pub episode: u32,
    /// Steps the episode took.
    pub steps: u32,
    /// The episode's return (undiscounted sum of rewards); `return` in `curves.csv`.
    #[serde(rename = "return")]
    pub ret: f32,
}

/// What one agent did.
#[derive(Clone, Debug, Serialize)]
pub struct AgentResult {
    /// Index of the agent in its batch (row order of `agents.csv`).
    pub agent: usize,
    /// RNG seed the agent trained with.
    pub seed: u32,
    /// RNG stream (the agent's id in its run or sweep).
    pub stream: u32,
    /// Initial learning rate.
    pub alpha: f32,
    /// Initial discount.
    pub gamma: f32,
    /// Initial exploration rate.
    pub epsilon: f32,
    /// Episodes completed (the budget, unless training was interrupted).
    pub episodes: u32,
    /// Episodes that reached a goal.
    pub goals: u32,
    /// Steps taken in all.
    pub steps: u32,
    /// Step (1-based) at which the agent first reached a goal.
    pub steps_to_first_goal: Option<u32>,
    /// The greedy path from the start equalled the BFS shortest path at a check.
    pub converged: bool,
    /// Episodes completed at the check where the greedy path first was a shortest path.
    pub converged_episode: Option<u32>,
    /// Steps taken at that check.
    pub converged_steps: Option<u32>,
    /// Wall time from the start of training to the end of the dispatch in which it converged.
    pub converged_seconds: Option<f64>,
    /// Greedy path length from the start after training (`None`: it does not reach a goal).
    pub final_path_len: Option<u32>,
    /// Learning rate at the end of training (differs from `alpha` only with adaptive alpha).
    pub final_alpha: f32,
    /// Discount at the end of training (differs from `gamma` only with adaptive gamma).
    pub final_gamma: f32,
    /// Exploration rate at the end of training.
    pub final_epsilon: f32,
    /// The recorded episodes of the learning curve (all up to the curve's `full` count, then every
    /// `stride`-th); written to `curves.csv`, not to `agents.csv`.
    #[serde(skip)]
    pub curve: Vec<CurvePoint>,
}

/// The outcome of [`QBatch::train`].
#[derive(Clone, Debug, Serialize)]
pub struct TrainResult {
    /// Agents trained.
    pub agents: usize,
    /// Where it ran: `cpu` or `gpu`.
    pub backend: String,
    /// The GPU adapter's name, or the CPU path's (`cpu (N threads)`).
    pub adapter: String,
    /// True when the adapter is a software one (llvmpipe/lavapipe): its timings are not a GPU's.
    pub software_adapter: bool,
    /// Steps over all agents.
    pub total_steps: u64,
    /// Seconds from the first dispatch to the end of training.
    pub wall_seconds: f64,
    /// Steps over all agents per wall second.
    pub agent_steps_per_second: f64,
    /// Fraction of agents that converged ([`AgentResult::converged`]).
    pub converged_fraction: f64,
    /// Mean over agents whose greedy path reaches a goal.
    pub mean_final_path_len: Option<f64>,
    /// True when training was stopped before every budget was spent.
    pub interrupted: bool,
    /// One row per agent, in batch order.
    pub rows: Vec<AgentResult>,
}

/// Trains `batch` to the end of every agent's budget (see [`QBatch::train`]).
pub(super) fn train(
    batch: &mut QBatch,
    steps_per_dispatch: u32,
    stop: &AtomicBool,
    mut progress: impl FnMut(&Snapshot),
) -> Result<TrainResult> {
    let n = batch.agents.len();
    let params = batch.params;
    let episodes_total: u64 = batch.agents.iter().map(|c| c.episodes as u64).sum();
    let d = dispatch_loop(
        |k| {
            batch.run(k)?;
            batch.states()
        },
        |st: &[AgentState]| {
            (
                st.iter().map(|s| s.episodes as u64).sum(),
                st.iter().filter(|s| s.done != 0).count(),
                st.iter().map(|s| s.clock as u64).sum(),
            )
        },
        episodes_total,
        steps_per_dispatch,
        (256, 64),
        stop,
        &mut progress,
    )?;
    let (mut states, marks, interrupted, wall_seconds) = (d.states, d.marks, d.interrupted, d.wall_seconds);
    let (set, agents) = (&batch.set, &batch.agents);
    if interrupted {
        // Agents stopped mid-budget carry the last periodic check, a walk capped at the shortest
        // path; walk their current greedy path in full instead.
        let q = batch.q_tables()?;
        let cells = params.cells as usize;
        for (i, s) in states.iter_mut().enumerate() {
            if s.done == 0 {
                let desc = &set.descs[agents[i].maze as usize];
                s.greedy_len =
                    greedy_len(&q[i * cells..(i + 1) * cells], desc, &set.trans, agents[i].max_steps);
            }
        }
    }
    let curves = batch.curves()?;
    let layout = CurveLayout { len: params.curve_len, full: params.curve_full, stride: params.curve_stride };
    let curve_len = params.curve_len as usize;
    let rows: Vec<AgentResult> = (0..n)
        .map(|i| {
            let (s, c) = (&states[i], &agents[i]);
            let converged_steps = opt(s.conv_step);
            let converged_seconds = converged_steps.and_then(|cs| seconds_at(&marks, cs));
            let curve = layout
                .slots(s.episodes)
                .map(|(slot, episode)| {
                    let [steps, ret] = curves[i * curve_len + slot];
                    CurvePoint { episode, steps, ret: f32::from_bits(ret) }
                })
                .collect();
            AgentResult {
                agent: i,
                seed: c.seed,
                stream: c.stream,
                alpha: c.alpha,
                gamma: c.gamma,
                epsilon: c.epsilon,
                episodes: s.episodes,
                goals: s.goals,
                steps: s.clock,
                steps_to_first_goal: opt(s.first_goal_step),
                converged: s.conv_episode != NEVER,
                converged_episode: opt(s.conv_episode),
                converged_steps,
                converged_seconds,
                final_path_len: opt(s.greedy_len),
                final_alpha: s.alpha,
                final_gamma: s.gamma,
                final_epsilon: s.epsilon,
                curve,
            }
        })
        .collect();
    let total_steps: u64 = states.iter().map(|s| s.clock as u64).sum();
    let lens: Vec<f64> = rows.iter().filter_map(|r| r.final_path_len.map(|l| l as f64)).collect();
    let device = batch.device();
    Ok(TrainResult {
        agents: n,
        backend: device.kind().to_string(),
        adapter: device.name(),
        software_adapter: device.is_software(),
        total_steps,
        wall_seconds,
        agent_steps_per_second: total_steps as f64 / wall_seconds.max(1e-9),
        converged_fraction: rows.iter().filter(|r| r.converged).count() as f64 / n as f64,
        mean_final_path_len: (!lens.is_empty()).then(|| lens.iter().sum::<f64>() / lens.len() as f64),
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
}

impl TrainResult {
    /// Writes `agents.csv` (one row per agent), `curves.csv` (agent, episode, steps, return) and
    /// `summary.json` (this result with its rows) into `dir`, making it if needed.
    pub fn write_outputs(&self, dir: &std::path::Path) -> Result<()> {
        crate::io::make_dir(dir)?;
        crate::io::write_csv(&dir.join("agents.csv"), &self.rows)?;
        let curves = self.rows.iter().flat_map(|r| {
            r.curve.iter().map(|p| CurveRow {
                agent: r.agent,
                episode: p.episode,
                steps: p.steps,
                ret: p.ret,
            })
        });
        crate::io::write_csv(&dir.join("curves.csv"), curves)?;
        crate::io::write_json(&dir.join("summary.json"), self)
    }
}
