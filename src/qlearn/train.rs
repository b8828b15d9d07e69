//! The training loop: dispatch steps until every agent has spent its episode budget (or the
//! caller asks to stop), then gather per-agent results.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;

use super::rules::{greedy_len, NEVER};
use super::{AgentConfig, QBackend};
use crate::env::MazeSet;
use crate::error::Result;
use crate::layout::{AgentState, QParams};

/// Where training stands, for a progress bar.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Progress {
    pub episodes_done: u64,
    pub episodes_total: u64,
    pub agents_done: usize,
    pub agents: usize,
    pub steps: u64,
    pub seconds: f64,
}

/// One point of a learning curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurvePoint {
    /// 0-based episode number.
    pub episode: u32,
    pub steps: u32,
    #[serde(rename = "return")]
    pub ret: f32,
}

/// What one agent did.
#[derive(Clone, Debug, Serialize)]
pub struct AgentResult {
    pub agent: usize,
    pub seed: u32,
    pub stream: u32,
    pub alpha: f32,
    pub gamma: f32,
    pub epsilon: f32,
    pub episodes: u32,
    pub goals: u32,
    /// Steps taken in all.
    pub steps: u32,
    /// Step (1-based) at which the agent first reached a goal.
    pub steps_to_first_goal: Option<u32>,
    /// The greedy path from the start equalled the BFS shortest path at a check.
    pub converged: bool,
    pub converged_episode: Option<u32>,
    pub converged_steps: Option<u32>,
    /// Wall time from the start of training to the end of the dispatch in which it converged.
    pub converged_seconds: Option<f64>,
    /// Greedy path length from the start after training (`None`: it does not reach a goal).
    pub final_path_len: Option<u32>,
    pub final_alpha: f32,
    pub final_gamma: f32,
    pub final_epsilon: f32,
    #[serde(skip)]
    pub curve: Vec<CurvePoint>,
}

/// The outcome of [`train`].
#[derive(Clone, Debug, Serialize)]
pub struct TrainResult {
    pub agents: usize,
    pub backend: String,
    pub adapter: String,
    pub software_adapter: bool,
    pub total_steps: u64,
    pub wall_seconds: f64,
    pub agent_steps_per_second: f64,
    pub converged_fraction: f64,
    /// Mean over agents whose greedy path reaches a goal.
    pub mean_final_path_len: Option<f64>,
    /// True when training was stopped before every budget was spent.
    pub interrupted: bool,
    pub rows: Vec<AgentResult>,
}

fn opt(v: u32) -> Option<u32> {
    (v != NEVER).then_some(v)
}

/// Trains `batch` to the end of every agent's budget. `set` and `configs` are the batch's mazes and
/// agents (for the result rows), `params` its shared parameters (for the curve layout). Each dispatch runs
/// `steps_per_dispatch` steps (0: chosen to take about 0.2 s). `stop` ends training early, after
/// the dispatch in flight; `progress` sees every dispatch.
pub fn train(
    batch: &mut dyn QBackend,
    set: &MazeSet,
    configs: &[AgentConfig],
    params: &QParams,
    steps_per_dispatch: u32,
    software_adapter: bool,
    stop: &AtomicBool,
    mut progress: impl FnMut(&Progress),
) -> Result<TrainResult> {
    let n = configs.len();
    let episodes_total: u64 = configs.iter().map(|c| c.episodes as u64).sum();
    let t0 = Instant::now();
    // (clock reached by every running agent, seconds) at the end of each dispatch.
    let mut marks: Vec<(u64, f64)> = Vec::new();
    let mut clock: u64 = 0;
    let mut k = if steps_per_dispatch > 0 { steps_per_dispatch } else { 256 };
    let mut states: Vec<AgentState>;
    let mut interrupted = false;
    loop {
        let t = Instant::now();
        batch.run(k)?;
        states = batch.states()?;
        clock += k as u64;
        let seconds = t0.elapsed().as_secs_f64();
        marks.push((clock, seconds));
        let agents_done = states.iter().filter(|s| s.done != 0).count();
        progress(&Progress {
            episodes_done: states.iter().map(|s| s.episodes as u64).sum(),
            episodes_total,
            agents_done,
            agents: n,
            steps: states.iter().map(|s| s.clock as u64).sum(),
            seconds,
        });
        if agents_done == n {
            break;
        }
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        if steps_per_dispatch == 0 {
            // Aim each dispatch at ~0.2 s: long enough to amortise launch and readback, short
            // enough for a live progress bar and a prompt stop.
            let dt = t.elapsed().as_secs_f64().max(1e-4);
            k = ((k as f64 * (0.2 / dt).clamp(0.5, 4.0)) as u64).clamp(64, 1 << 20) as u32;
        }
    }
    let wall_seconds = t0.elapsed().as_secs_f64();
    if interrupted {
        // Agents stopped mid-budget carry the last periodic check, a walk capped at the shortest
        // path; walk their current greedy path in full instead.
        let q = batch.q_tables()?;
        let cells = params.cells as usize;
        for (i, s) in states.iter_mut().enumerate() {
            if s.done == 0 {
                let desc = &set.descs[configs[i].maze as usize];
                s.greedy_len =
                    greedy_len(&q[i * cells..(i + 1) * cells], desc, &set.trans, configs[i].max_steps);
            }
        }
    }
    let curves = batch.curves()?;
    let curve_len = params.curve_len as usize;
    let rows: Vec<AgentResult> = (0..n)
        .map(|i| {
            let (s, c) = (&states[i], &configs[i]);
            let converged_steps = opt(s.conv_step);
            let converged_seconds = converged_steps.and_then(|cs| {
                marks.get(marks.partition_point(|(clk, _)| *clk < cs as u64)).map(|&(_, secs)| secs)
            });
            let recorded = s.episodes.min(params.curve_full) as usize
                + (s.episodes.saturating_sub(params.curve_full) as usize)
                    .div_ceil(params.curve_stride.max(1) as usize);
            let curve = (0..recorded.min(curve_len))
                .map(|slot| {
                    let episode = if (slot as u32) < params.curve_full {
                        slot as u32
                    } else {
                        params.curve_full + (slot as u32 - params.curve_full) * params.curve_stride
                    };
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
    Ok(TrainResult {
        agents: n,
        backend: batch.backend().to_string(),
        adapter: batch.device_name(),
        software_adapter,
        total_steps,
        wall_seconds,
        agent_steps_per_second: total_steps as f64 / wall_seconds.max(1e-9),
        converged_fraction: rows.iter().filter(|r| r.converged).count() as f64 / n as f64,
        mean_final_path_len: (!lens.is_empty()).then(|| lens.iter().sum::<f64>() / lens.len() as f64),
        interrupted,
        rows,
    })
}
