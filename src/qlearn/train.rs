//! Training a [`QBatch`] in steps: advance every agent to a boundary (an episode count, or the end
//! of its budget), read each agent's [`Outcome`], save every agent's whole state and restore it
//! into another batch, and continue. [`QBatch::train`] is one advance to the end of the budget.

use std::sync::atomic::AtomicBool;

use super::QBatch;
use crate::error::{Error, Result};
use crate::kernels::cpu::common::qlearn::greedy_len;
use crate::kernels::layout::{AgentParams, AgentState, NEVER};
use crate::kernels::q_learn::QLearnData;
use crate::learn::{
    dispatch_loop, opt, seconds_at, Advanced, AgentRow, Algorithm, CurveLayout, CurvePoint, Outcome, Saved,
    Shown, Snapshot, TrainResult, Window,
};

/// Words of one agent's [`Saved`] state: its state, Q-table and learning curve.
fn saved_words(cells: u32, curve_len: u32) -> usize {
    16 + cells as usize * 4 + curve_len as usize * 2
}

impl QBatch {
    /// Trains every agent until it has completed `until` episodes (its own budget at most), or
    /// until `stop` is set (after the dispatch in flight). Each dispatch runs `steps_per_dispatch`
    /// steps (0: chosen to take about 0.2 s); `progress` sees every dispatch. The agents' draws
    /// depend only on their own state, so advancing in several steps gives the same bits as one.
    ///
    /// A boundary below the budget must be a multiple of `check_every` (the settings' check
    /// interval): an agent that stops at a boundary takes the end-of-budget check there, which is
    /// the periodic check of that episode only when the boundary is one.
    pub fn advance(
        &mut self,
        until: u32,
        steps_per_dispatch: u32,
        stop: &AtomicBool,
        mut progress: impl FnMut(&Snapshot),
    ) -> Result<Advanced> {
        let mut states = self.kernel.states()?;
        self.window = Window::of(states.iter().map(|s| (s.episodes, s.clock)));
        let check = self.params.check_every;
        if self.agents.iter().any(|a| until < a.episodes) && (check == 0 || until % check != 0) {
            return Err(Error::invalid(
                "boundary",
                format!("{until} episodes is not a multiple of check_every {check}: a batch pauses only at checks"),
            ));
        }
        // The kernel stops an agent at its `episodes`: a pause is a lower budget, lifted again for
        // the next boundary (an agent is `done` once it reaches the budget it was given).
        let paused: Vec<AgentParams> =
            self.agents.iter().map(|a| AgentParams { episodes: a.episodes.min(until), ..*a }).collect();
        if paused != self.running {
            self.kernel.write_agents(&paused)?;
            self.running = paused;
        }
        let mut woken = false;
        for (s, a) in states.iter_mut().zip(&self.running) {
            if s.done != 0 && s.episodes < a.episodes {
                s.done = 0;
                woken = true;
            }
        }
        if woken {
            self.kernel.write_states(&states)?;
        }
        let episodes_total: u64 = self.running.iter().map(|a| a.episodes as u64).sum();
        let d = dispatch_loop(
            |k| {
                self.kernel.run(k)?;
                self.kernel.states()
            },
            episodes_total,
            steps_per_dispatch,
            (256, 64),
            stop,
            &mut progress,
        )?;
        self.marks = d.marks;
        Ok(Advanced { interrupted: d.interrupted, wall_seconds: d.wall_seconds })
    }

    /// Each agent's outcome now (its window: since the start of the last [`Self::advance`]). An
    /// agent stopped between boundaries (by `stop`) reports its whole current greedy path.
    pub fn outcomes(&self) -> Result<Vec<Outcome>> {
        let states = self.kernel.states()?;
        let curves = self.kernel.curves()?;
        let q = self.kernel.q_tables()?;
        let p = &self.params;
        let layout = CurveLayout { len: p.curve_len, full: p.curve_full, stride: p.curve_stride };
        let cells = p.cells as usize;
        Ok(states
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let (ap, desc) = (&self.agents[i], &self.set.descs[self.agents[i].maze as usize]);
                // An agent at a boundary carries the full walk of its last episode's end; one
                // stopped mid-way carries the last periodic check, a walk capped at the shortest path.
                let path = if s.done != 0 {
                    s.greedy_len
                } else {
                    greedy_len(&q[i * cells..(i + 1) * cells], desc, &self.set.trans, ap.max_steps)
                };
                let curve = &curves[i * p.curve_len as usize..][..p.curve_len as usize];
                let (from_episode, from_clock) = self.window.start(i);
                let returns: Vec<f64> = layout
                    .slots(s.episodes)
                    .filter(|&(_, e)| e >= from_episode)
                    .map(|(slot, _)| f32::from_bits(curve[slot][1]) as f64)
                    .collect();
                let converged_steps = opt(s.conv_step);
                Outcome {
                    episodes: s.episodes,
                    goals: s.goals,
                    steps: s.clock,
                    steps_to_first_goal: opt(s.first_goal_step),
                    converged: s.conv_episode != NEVER,
                    converged_episode: opt(s.conv_episode),
                    converged_steps,
                    converged_seconds: converged_steps
                        .filter(|&c| c > from_clock)
                        .and_then(|c| seconds_at(&self.marks, c - from_clock)),
                    final_path_len: opt(path),
                    shortest_path: opt(desc.shortest),
                    final_alpha: Some(s.alpha),
                    final_gamma: Some(s.gamma),
                    final_epsilon: s.epsilon,
                    mean_steps: (s.episodes > from_episode)
                        .then(|| (s.clock - from_clock) as f64 / (s.episodes - from_episode) as f64),
                    mean_return: crate::stats::mean(returns),
                    ..Outcome::default()
                }
            })
            .collect())
    }

    /// The recorded points of every agent's learning curve.
    pub fn curve_points(&self) -> Result<Vec<Vec<CurvePoint>>> {
        let states = self.kernel.states()?;
        let curves = self.kernel.curves()?;
        let p = &self.params;
        let layout = CurveLayout { len: p.curve_len, full: p.curve_full, stride: p.curve_stride };
        Ok(states
            .iter()
            .enumerate()
            .map(|(i, s)| {
                layout
                    .slots(s.episodes)
                    .map(|(slot, episode)| {
                        let [steps, ret] = curves[i * p.curve_len as usize + slot];
                        CurvePoint { episode, steps, ret: f32::from_bits(ret), loss: None }
                    })
                    .collect()
            })
            .collect())
    }

    /// Every agent's whole state (agent state, Q-table, learning curve), to continue it later in
    /// another batch of the same settings ([`restore`]).
    pub fn save(&self) -> Result<Vec<Saved>> {
        let states = self.kernel.states()?;
        let q = self.kernel.q_tables()?;
        let curves = self.kernel.curves()?;
        let (cells, len) = (self.params.cells as usize, self.params.curve_len as usize);
        Ok((0..states.len())
            .map(|i| {
                let mut words = Vec::with_capacity(saved_words(self.params.cells, self.params.curve_len));
                words.extend_from_slice(bytemuck::cast_slice(&states[i..i + 1]));
                words.extend_from_slice(bytemuck::cast_slice(&q[i * cells..(i + 1) * cells]));
                words.extend_from_slice(bytemuck::cast_slice(&curves[i * len..(i + 1) * len]));
                Saved { words }
            })
            .collect())
    }

    /// Population-based training's exploit step: agent `dst` becomes a copy of agent `src` for
    /// every `(src, dst)` of `pairs` — its Q-table (on the device), its running alpha, gamma,
    /// epsilon and last return, and its settings — keeping its own seed, stream, clock and history
    /// (episodes, goals, convergence). Call it at a boundary; no agent is both a source and a
    /// destination.
    pub fn copy_agents(&mut self, pairs: &[(usize, usize)]) -> Result<()> {
        self.kernel.copy_tables(pairs)?;
        let mut states = self.kernel.states()?;
        let mut agents = self.agents.clone();
        for &(src, dst) in pairs {
            let (from, a) = (states[src], agents[src]);
            let to = &mut states[dst];
            (to.alpha, to.gamma, to.epsilon, to.prev_ret) =
                (from.alpha, from.gamma, from.epsilon, from.prev_ret);
            agents[dst] = AgentParams { seed: agents[dst].seed, stream: agents[dst].stream, ..a };
        }
        self.kernel.write_states(&states)?;
        self.set_params(agents)
    }

    /// New settings for some agents (population-based training's explore step): `(agent, params)`
    /// pairs, each `params` made from the agent's new settings. The running alpha, gamma and
    /// epsilon move by the ratio of the new setting to the old (to the new value when the old
    /// one is 0).
    pub fn set_agents(&mut self, changes: &[(usize, AgentParams)]) -> Result<()> {
        let mut states = self.kernel.states()?;
        let mut agents = self.agents.clone();
        for &(i, new) in changes {
            let (old, s) = (agents[i], &mut states[i]);
            s.alpha = rescaled(s.alpha, old.alpha, new.alpha).clamp(f32::MIN_POSITIVE, 1.0);
            s.gamma = rescaled(s.gamma, old.gamma, new.gamma).clamp(0.0, 1.0);
            s.epsilon = rescaled(s.epsilon, old.epsilon, new.epsilon).clamp(0.0, 1.0);
            agents[i] = new;
        }
        self.kernel.write_states(&states)?;
        self.set_params(agents)
    }

    /// Replaces every agent's whole-budget parameters, keeping the current boundary's budgets.
    fn set_params(&mut self, agents: Vec<AgentParams>) -> Result<()> {
        let running: Vec<AgentParams> = agents
            .iter()
            .zip(&self.running)
            .map(|(a, r)| AgentParams { episodes: a.episodes.min(r.episodes), ..*a })
            .collect();
        self.kernel.write_agents(&running)?;
        (self.agents, self.running) = (agents, running);
        Ok(())
    }

    /// The result of training so far: every agent's row and the batch's totals; `wall_seconds`
    /// and `interrupted` as the last advance reported them.
    pub fn result(&self, advanced: &Advanced) -> Result<TrainResult> {
        let outcomes = self.outcomes()?;
        let curves = self.curve_points()?;
        let rows = AgentRow::rows(Algorithm::Q, outcomes, curves, |i| {
            let a = &self.agents[i];
            let shown = vec![
                ("alpha", Shown::F32(a.alpha)),
                ("gamma", Shown::F32(a.gamma)),
                ("epsilon", Shown::F32(a.epsilon)),
            ];
            (a.seed, a.stream, shown)
        });
        Ok(TrainResult::new(
            Algorithm::Q,
            self.device(),
            rows,
            advanced.wall_seconds,
            advanced.interrupted,
            None,
        ))
    }

    /// Trains to the end of every agent's budget ([`Self::advance`] past it) and reports the
    /// result. `stop` ends training early, after the dispatch in flight.
    pub fn train(
        &mut self,
        steps_per_dispatch: u32,
        stop: &AtomicBool,
        progress: impl FnMut(&Snapshot),
    ) -> Result<TrainResult> {
        let advanced = self.advance(u32::MAX, steps_per_dispatch, stop, progress)?;
        self.result(&advanced)
    }
}

/// `running` moved by the ratio `new / old` of a setting (to `new` when `old` is 0).
pub fn rescaled(running: f32, old: f32, new: f32) -> f32 {
    if old == new {
        running
    } else if old == 0.0 {
        new
    } else {
        (running as f64 * (new as f64 / old as f64)) as f32
    }
}

/// `data` with agent `i`'s state, Q-table and curve replaced by `saved[i]` where it is `Some`
/// (states [`QBatch::save`] wrote from a batch of the same settings and maze).
pub fn restore(mut data: QLearnData, saved: &[Option<&Saved>]) -> Result<QLearnData> {
    let (cells, len) = (data.params.cells as usize, data.params.curve_len as usize);
    let want = saved_words(data.params.cells, data.params.curve_len);
    for (i, s) in saved.iter().enumerate() {
        let Some(s) = s else { continue };
        if s.words.len() != want || i >= data.state.len() {
            return Err(Error::invalid(
                "saved state",
                format!(
                    "agent {i}'s saved state has {} words, a Q-learning agent of this batch has {want}: it was \
                     saved from other settings or another maze",
                    s.words.len()
                ),
            ));
        }
        let (state, rest) = s.words.split_at(16);
        let (q, curve) = rest.split_at(cells * 4);
        data.state[i] = bytemuck::pod_read_unaligned::<AgentState>(bytemuck::cast_slice(state));
        data.q[i * cells..(i + 1) * cells].copy_from_slice(bytemuck::cast_slice(q));
        data.curve[i * len..(i + 1) * len].copy_from_slice(bytemuck::cast_slice(curve));
    }
    Ok(data)
}
