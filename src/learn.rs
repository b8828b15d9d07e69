//! What the learners share: epsilon schedules and their device form, the dispatch loop that
//! trains a batch to a boundary (or until the caller stops it), what one agent did ([`Outcome`],
//! with [`METRICS`], the table of its fields) and a trained batch's rows ([`TrainResult`]), an
//! agent's saved state ([`Saved`]), and the layout of the learning curves the kernels record. The
//! fit measures (Pearson R, R^2) are in [`crate::stats`].

pub mod outcome;
mod result;

pub use outcome::{metric, Algorithm, Direction, Learners, Metric, Outcome, Place, METRICS};
pub use result::{AgentRow, CurvePoint, DqnTotals, RandomScore, Shown, TrainResult};

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::kernels::layout::{
    AgentState, DqnAgentState, EPS_ADAPTIVE, EPS_DECAY, EPS_FIXED, EPS_LINEAR, EPS_NONE, NEVER,
};

/// How epsilon changes during training.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EpsilonSchedule {
    /// Constant epsilon.
    Fixed,
    /// Pure greedy (the paper's "without epsilon-greedy"); epsilon is ignored.
    None,
    /// `epsilon <- max(min, epsilon * (1 - decay))` every step (MATLAB's rule).
    Decay {
        /// The fraction epsilon loses each step.
        decay: f32,
        /// The floor.
        min: f32,
    },
    /// From epsilon down to `min` linearly over `steps` steps, then `min`.
    Linear {
        /// Steps of the ramp.
        steps: u32,
        /// The floor.
        min: f32,
    },
    /// Per episode: `epsilon * (1 - rate)` when the return rose, back toward the start value by
    /// `rate` of the gap when it fell; within `[min, epsilon_0]`.
    Adaptive {
        /// The adaptation rate.
        rate: f32,
        /// The floor.
        min: f32,
    },
}

fn unit(v: f32) -> bool {
    v.is_finite() && (0.0..=1.0).contains(&v)
}

impl EpsilonSchedule {
    /// Errors for a schedule that makes no sense with the start value `epsilon`, naming the
    /// setting (`epsilon_decay`, `epsilon_linear`, `adaptive_epsilon`, `epsilon_min`).
    pub fn validate(self, epsilon: f32) -> Result<()> {
        let min_ok = |min: f32| {
            if unit(min) && min <= epsilon {
                Ok(())
            } else {
                Err(Error::setting("epsilon_min", format!("{min} must be in [0, epsilon]")))
            }
        };
        match self {
            EpsilonSchedule::Fixed | EpsilonSchedule::None => Ok(()),
            EpsilonSchedule::Decay { decay, min } => {
                if !(decay.is_finite() && decay > 0.0 && decay < 1.0) {
                    return Err(Error::setting("epsilon_decay", format!("{decay} must be in (0, 1)")));
                }
                min_ok(min)
            }
            EpsilonSchedule::Linear { steps, min } => {
                if steps < 1 {
                    return Err(Error::setting("epsilon_linear", "must be at least 1 step"));
                }
                min_ok(min)
            }
            EpsilonSchedule::Adaptive { rate, min } => {
                if !(rate.is_finite() && rate > 0.0 && rate <= 1.0) {
                    return Err(Error::setting("adaptive_epsilon", format!("{rate} must be in (0, 1]")));
                }
                min_ok(min)
            }
        }
    }

    /// The device form with start value `epsilon`: `(eps_mode, eps_param, eps_min)`.
    pub fn params(self, epsilon: f32) -> (u32, f32, f32) {
        match self {
            EpsilonSchedule::Fixed => (EPS_FIXED, 0.0, 0.0),
            EpsilonSchedule::None => (EPS_NONE, 0.0, 0.0),
            EpsilonSchedule::Decay { decay, min } => (EPS_DECAY, 1.0 - decay, min),
            EpsilonSchedule::Linear { steps, min } => {
                (EPS_LINEAR, ((epsilon - min).max(0.0) as f64 / steps as f64) as f32, min)
            }
            EpsilonSchedule::Adaptive { rate, min } => (EPS_ADAPTIVE, rate, min),
        }
    }
}

/// Where training stands after a dispatch, for a progress bar.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Snapshot {
    /// Episodes finished, over all agents.
    pub episodes_done: u64,
    /// Episodes of every agent's budget together.
    pub episodes_total: u64,
    /// Agents whose budget is spent.
    pub agents_done: usize,
    /// Agents in the batch.
    pub agents: usize,
    /// Environment steps taken, over all agents.
    pub steps: u64,
    /// Seconds since training began.
    pub seconds: f64,
}

/// How an advance to a boundary went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Advanced {
    /// True when `stop` ended it before every agent reached the boundary.
    pub interrupted: bool,
    /// Seconds from its first dispatch to its end.
    pub wall_seconds: f64,
}

/// One agent's whole training state as words, in its learner's layout (Q-learning: state,
/// Q-table, curve; DQN: state, networks and optimiser moments, replay memory, curve): what a
/// batch saves at a boundary and restores into another batch of the same settings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Saved {
    /// The words.
    pub words: Vec<u32>,
}

/// Where each agent of a batch stood when its last advance began: `(episodes, clock)`. An
/// outcome's window (its `mean_steps`, `mean_return`) runs from there.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Window(Vec<(u32, u32)>);

impl Window {
    /// The window starting at each agent's `(episodes, clock)`.
    pub fn of(starts: impl Iterator<Item = (u32, u32)>) -> Self {
        Self(starts.collect())
    }

    /// Agent `i`'s `(episodes, clock)` at the start (`(0, 0)` past the end).
    pub fn start(&self, i: usize) -> (u32, u32) {
        self.0.get(i).copied().unwrap_or((0, 0))
    }
}

/// How a dispatch loop went: the last states, `(clock, seconds)` at the end of each dispatch, and
/// whether it was stopped early.
#[derive(Debug)]
pub struct Dispatched<S> {
    /// The agents' states after the last dispatch.
    pub states: Vec<S>,
    /// `(steps per agent so far, seconds)` at the end of each dispatch.
    pub marks: Vec<(u64, f64)>,
    /// True when `stop` ended training before every budget was spent.
    pub interrupted: bool,
    /// Seconds from the first dispatch to the end.
    pub wall_seconds: f64,
}

/// What the dispatch loop reads of an agent's state: episodes completed, whether it is done, and
/// the steps it has taken.
pub trait Counters {
    /// `(episodes, done, clock)`.
    fn counters(&self) -> (u32, bool, u32);
}

impl Counters for AgentState {
    fn counters(&self) -> (u32, bool, u32) {
        (self.episodes, self.done != 0, self.clock)
    }
}

impl Counters for DqnAgentState {
    fn counters(&self) -> (u32, bool, u32) {
        (self.episodes, self.done != 0, self.clock)
    }
}

/// Runs `run(k)` (k steps of every agent, returning the states) until every agent is done or
/// `stop` is set.
/// With `steps_per_dispatch` 0, `k` starts at `k_start` and adapts so a dispatch takes ~0.2 s
/// (long enough to amortise launch and readback, short enough for a live progress bar and a
/// prompt stop), never below `k_min`.
pub fn dispatch_loop<S: Counters>(
    mut run: impl FnMut(u32) -> Result<Vec<S>>,
    episodes_total: u64,
    steps_per_dispatch: u32,
    (k_start, k_min): (u32, u32),
    stop: &AtomicBool,
    progress: &mut impl FnMut(&Snapshot),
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
        let (mut episodes_done, mut agents_done, mut steps) = (0u64, 0usize, 0u64);
        for (episodes, done, clock) in states.iter().map(Counters::counters) {
            episodes_done += u64::from(episodes);
            agents_done += usize::from(done);
            steps += u64::from(clock);
        }
        progress(&Snapshot {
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
pub fn seconds_at(marks: &[(u64, f64)], step: u32) -> Option<f64> {
    marks.get(marks.partition_point(|(clk, _)| *clk < step as u64)).map(|&(_, secs)| secs)
}

/// The learning-curve layout of a batch: `len` slots per agent, episodes below `full` each
/// recorded, then every `stride`-th (see [`crate::kernels::cpu::common::policy::curve_slot_of`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CurveLayout {
    /// Slots per agent.
    pub len: u32,
    /// Episodes recorded one by one.
    pub full: u32,
    /// Then every this many episodes.
    pub stride: u32,
}

impl CurveLayout {
    /// Slots per agent by default, and how many of them record episodes one by one.
    pub const DEFAULT_LEN: u32 = 512;
    /// Episodes recorded one by one by default.
    pub const DEFAULT_FULL: u32 = 256;

    /// `len` slots, the first `full` one per episode, for a batch whose largest budget is
    /// `max_episodes` episodes: the stride spreads the other slots over the rest of the budget.
    pub fn new(len: u32, full: u32, max_episodes: u32) -> Self {
        let full = full.min(len);
        let rest = (len - full).max(1);
        Self { len, full, stride: max_episodes.saturating_sub(full).div_ceil(rest).max(1) }
    }

    /// The default layout ([`Self::DEFAULT_LEN`], [`Self::DEFAULT_FULL`]) for `max_episodes`.
    pub fn for_budget(max_episodes: u32) -> Self {
        Self::new(Self::DEFAULT_LEN, Self::DEFAULT_FULL, max_episodes)
    }

    /// Curve slots filled after `episodes` episodes, and the episode each slot holds.
    pub fn slots(&self, episodes: u32) -> impl Iterator<Item = (usize, u32)> {
        let (full, stride, len) = (self.full, self.stride, self.len);
        let recorded = episodes.min(full) as usize
            + (episodes.saturating_sub(full) as usize).div_ceil(stride.max(1) as usize);
        (0..recorded.min(len as usize)).map(move |slot| {
            let episode =
                if (slot as u32) < full { slot as u32 } else { full + (slot as u32 - full) * stride };
            (slot, episode)
        })
    }
}

/// `v`, or `None` for the "not yet" marker [`NEVER`].
pub fn opt(v: u32) -> Option<u32> {
    (v != NEVER).then_some(v)
}
