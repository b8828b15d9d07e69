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

/// How a dispatch loop went: the last states, `(clock, seconds)` at the end of each dispatch, and
/// whether it was stopped early.
pub(crate) struct Dispatched<S> {
    pub states: Vec<S>,
    pub marks: Vec<(u64, f64)>,
    pub interrupted: bool,
    pub wall_seconds: f64,
}

/// Runs `run(k)` (k steps of every agent, returning the states) until `count` says every agent is
/// done or `stop` is set. `count` gives (episodes done, agents done, steps) of a state vector.
/// With `steps_per_dispatch` 0, `k` starts at `k_start` and adapts so a dispatch takes ~0.2 s
/// (long enough to amortise launch and readback, short enough for a live progress bar and a
/// prompt stop), never below `k_min`.
pub(crate) fn dispatch_loop<S>(
    mut run: impl FnMut(u32) -> Result<Vec<S>>,
    count: impl Fn(&[S]) -> (u64, usize, u64),
    episodes_total: u64,
    steps_per_dispatch: u32,
    (k_start, k_min): (u32, u32),
    stop: &AtomicBool,
    progress: &mut impl FnMut(&Progress),
) -> Result<Dispatched<S>> {
    let t0 = Instant::now();
    let mut marks = Vec::new();
    let mut clock: u64 = 0;
    let mut k = if steps_per_dispatch > 0 { steps_per_dispatch } else { k_start };
    loop {
        let t = Instant::now();
        let states = run(k)?;
        clock += k as u64;
        let seconds = t0.elapsed().as_secs_f64();
        marks.push((clock, seconds));
        let (episodes_done, agents_done, steps) = count(&states);
        progress(&Progress {
            episodes_done,
            episodes_total,
            agents_done,
            agents: states.len(),
            steps,
            seconds,
        });
        let interrupted = agents_done < states.len() && stop.load(Ordering::Relaxed);
        if agents_done == states.len() || interrupted {
            return Ok(Dispatched { states, marks, interrupted, wall_seconds: t0.elapsed().as_secs_f64() });
        }
        if steps_per_dispatch == 0 {
            let dt = t.elapsed().as_secs_f64().max(1e-4);
            k = ((k as f64 * (0.2 / dt).clamp(0.5, 4.0)) as u64).clamp(k_min as u64, 1 << 20) as u32;
        }
    }
}

/// Wall time at the end of the dispatch in which the clock passed `step`.
pub(crate) fn seconds_at(marks: &[(u64, f64)], step: u32) -> Option<f64> {
    marks.get(marks.partition_point(|(clk, _)| *clk < step as u64)).map(|&(_, secs)| secs)
}

/// Curve slots filled after `episodes` episodes, and the episode each slot holds (see
/// [`super::rules::curve_slot_of`]).
pub(crate) fn curve_slots(
    episodes: u32,
    full: u32,
    stride: u32,
    len: u32,
) -> impl Iterator<Item = (usize, u32)> {
    let recorded = episodes.min(full) as usize
        + (episodes.saturating_sub(full) as usize).div_ceil(stride.max(1) as usize);
    (0..recorded.min(len as usize)).map(move |slot| {
        let episode = if (slot as u32) < full { slot as u32 } else { full + (slot as u32 - full) * stride };
        (slot, episode)
    })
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
            let converged_seconds = converged_steps.and_then(|cs| seconds_at(&marks, cs));
            let curve = curve_slots(s.episodes, params.curve_full, params.curve_stride, params.curve_len)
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
