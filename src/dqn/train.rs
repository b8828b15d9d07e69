//! Training a [`DqnBatch`] in steps: advance every network to a boundary (an iteration count, or
//! the end of its budget), measure each one's [`Outcome`] on the host ([`super::metrics`]), save
//! every network's whole state (weights, target, optimiser moments, replay) and restore it into
//! another batch, and continue. [`DqnBatch::train`] is one advance to the end of the budget.

use std::sync::atomic::AtomicBool;

use super::metrics::{self, Oracle};
use super::DqnBatch;
use crate::env::encoding::Encoding;
use crate::error::{Error, Result};
use crate::kernels::cpu::dqn_train::{net_region_len, NetLayout, REPLAY_WORDS};
use crate::kernels::dqn_train::DqnTrainData;
use crate::kernels::layout::{DqnAgentParams, DqnAgentState, FLAG_STOP_CONVERGED, NEVER};
use crate::learn::{
    dispatch_loop, opt, seconds_at, Advanced, AgentRow, Algorithm, CurveLayout, CurvePoint, DqnTotals,
    Outcome, RandomScore, Saved, Shown, Snapshot, TrainResult, Window,
};
use crate::maze::Maze;
use crate::stats::mean;

/// Words of a [`DqnAgentState`].
/// Random walks a maze of the random-policy baseline on the evaluation mazes.
pub const RANDOM_WALKS: u32 = 20;

const STATE_WORDS: usize = std::mem::size_of::<DqnAgentState>() / 4;

/// True when agent `s` has stopped for good: its budget `budget` is spent, or it converged with
/// early stopping on.
fn finished(s: &DqnAgentState, ap: &DqnAgentParams) -> bool {
    s.episodes >= ap.episodes || (ap.flags & FLAG_STOP_CONVERGED != 0 && s.conv_episode != NEVER)
}

impl DqnBatch {
    /// Trains every network until it has completed `until` iterations (its own budget at most),
    /// or until `stop` is set (after the dispatch in flight); see [`crate::qlearn::QBatch::advance`],
    /// whose rules it follows (a boundary below the budget is a multiple of `check_every`).
    pub fn advance(
        &mut self,
        until: u32,
        steps_per_dispatch: u32,
        stop: &AtomicBool,
        mut progress: impl FnMut(&Snapshot),
    ) -> Result<Advanced> {
        let mut states = self.kernel.states()?;
        self.window = Window::of(states.iter().map(|s| (s.episodes, s.clock)));
        let agents = &self.layout.agents;
        let check = self.layout.params.check_every;
        if agents.iter().any(|a| until < a.episodes) && (check == 0 || until % check != 0) {
            return Err(Error::invalid(
                "boundary",
                format!("{until} iterations is not a multiple of check_every {check}: a batch pauses only at checks"),
            ));
        }
        let paused: Vec<DqnAgentParams> =
            agents.iter().map(|a| DqnAgentParams { episodes: a.episodes.min(until), ..*a }).collect();
        if paused != self.running {
            self.kernel.write_agents(&paused)?;
            self.running = paused;
        }
        let mut woken = false;
        for ((s, a), whole) in states.iter_mut().zip(&self.running).zip(agents) {
            if s.done != 0 && s.episodes < a.episodes && !finished(s, whole) {
                s.done = 0;
                woken = true;
            }
        }
        if woken {
            self.kernel.write_states(&states)?;
        }
        let episodes_total: u64 = self.running.iter().map(|c| c.episodes as u64).sum();
        let d = dispatch_loop(
            |k| {
                self.kernel.run(k)?;
                self.kernel.states()
            },
            episodes_total,
            steps_per_dispatch,
            (16, 16),
            stop,
            &mut progress,
        )?;
        self.marks = d.marks;
        Ok(Advanced { interrupted: d.interrupted, wall_seconds: d.wall_seconds })
    }

    /// Each network's outcome now, measured on the host: greedy path, R and R^2 against held-out
    /// TD targets and against V* on `mazes` (the batch's mazes), success on `eval` (mazes it never
    /// saw; may be empty). The window runs from the start of the last [`Self::advance`].
    pub fn outcomes(&self, mazes: &[Maze], eval: &[Maze]) -> Result<Vec<Outcome>> {
        let data = &self.layout;
        let p = &data.params;
        let states = self.kernel.states()?;
        let nets = self.kernel.nets()?;
        let replay = self.kernel.replay()?;
        let curves = self.kernel.curves()?;
        let agent_seconds = self.kernel.agent_seconds();
        let oracle = Oracle::new(mazes, &data.agents, &data.set, p, &data.feat)?;
        let eval_set = metrics::EvalSet::new(eval, p)?;
        let layout = CurveLayout { len: p.curve_len, full: p.curve_full, stride: p.curve_stride };
        Ok(states
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let ap = &data.agents[i];
                let l = NetLayout::new(p.in_dim, ap.hidden);
                let region = &nets[ap.net_offset as usize..][..net_region_len(p, ap)];
                let m = oracle.measure(region, &l, ap, s, &replay);
                let score = eval_set.as_ref().map(|e| e.score(region, &l, p, ap, self.eval_epsilon));
                let curve = &curves[i * p.curve_len as usize..][..p.curve_len as usize];
                let (from_episode, from_clock) = self.window.start(i);
                let returns: Vec<f64> = layout
                    .slots(s.episodes)
                    .filter(|&(_, e)| e >= from_episode)
                    .map(|(slot, _)| f32::from_bits(curve[slot][1]) as f64)
                    .collect();
                let final_loss =
                    layout.slots(s.episodes).collect::<Vec<_>>().into_iter().rev().find_map(|(slot, _)| {
                        let [_, _, loss, updates] = curve[slot];
                        (updates > 0).then(|| f32::from_bits(loss) / updates as f32)
                    });
                let shortest = data.set.descs[ap.maze as usize].shortest;
                let converged_steps = opt(s.conv_step);
                Outcome {
                    episodes: s.episodes,
                    goals: s.goals,
                    steps: s.clock,
                    updates: Some(s.updates),
                    steps_to_first_goal: opt(s.first_goal_step),
                    converged: s.conv_episode != NEVER,
                    converged_episode: opt(s.conv_episode),
                    converged_steps,
                    converged_seconds: converged_steps
                        .filter(|&c| c > from_clock)
                        .and_then(|c| seconds_at(&self.marks, c - from_clock)),
                    final_path_len: opt(m.path_len),
                    shortest_path: opt(shortest),
                    success: m.path_len != NEVER,
                    optimal: m.path_len != NEVER && m.path_len == shortest,
                    final_epsilon: s.epsilon,
                    final_loss,
                    r2_targets: m.r2_targets,
                    r_targets: m.r_targets,
                    r2_vstar: m.r2_vstar,
                    eval_success: score.map(|e| e.success),
                    eval_path_ratio: score.and_then(|e| e.path_ratio),
                    agent_seconds: agent_seconds.as_ref().map(|t| t[i]),
                    mean_steps: (s.episodes > from_episode)
                        .then(|| (s.clock - from_clock) as f64 / (s.episodes - from_episode) as f64),
                    mean_return: mean(returns),
                    ..Outcome::default()
                }
            })
            .collect())
    }

    /// The recorded points of every network's learning curve (with the mean loss).
    pub fn curve_points(&self) -> Result<Vec<Vec<CurvePoint>>> {
        let p = &self.layout.params;
        let states = self.kernel.states()?;
        let curves = self.kernel.curves()?;
        let layout = CurveLayout { len: p.curve_len, full: p.curve_full, stride: p.curve_stride };
        Ok(states
            .iter()
            .enumerate()
            .map(|(i, s)| {
                layout
                    .slots(s.episodes)
                    .map(|(slot, episode)| {
                        let [steps, ret, loss, updates] = curves[i * p.curve_len as usize + slot];
                        CurvePoint {
                            episode,
                            steps,
                            ret: f32::from_bits(ret),
                            loss: (updates > 0).then(|| f32::from_bits(loss) / updates as f32),
                        }
                    })
                    .collect()
            })
            .collect())
    }

    /// Every network's whole state (agent state; online and target networks and optimiser
    /// moments; replay and held-out memory; learning curve), to continue it later in another
    /// batch of the same settings and mazes ([`restore`]).
    pub fn save(&self) -> Result<Vec<Saved>> {
        let d = &self.layout;
        let (states, nets, replay, curves) =
            (self.kernel.states()?, self.kernel.nets()?, self.kernel.replay()?, self.kernel.curves()?);
        let len = d.params.curve_len as usize;
        Ok(d.agents
            .iter()
            .enumerate()
            .map(|(i, ap)| {
                let net = &nets[ap.net_offset as usize..][..net_region_len(&d.params, ap)];
                let mem = &replay[ap.replay_offset as usize * REPLAY_WORDS..]
                    [..(ap.capacity + ap.holdout) as usize * REPLAY_WORDS];
                let mut words = Vec::with_capacity(STATE_WORDS + net.len() + mem.len() + len * 4);
                words.extend_from_slice(bytemuck::cast_slice(&states[i..i + 1]));
                words.extend_from_slice(bytemuck::cast_slice(net));
                words.extend_from_slice(mem);
                words.extend_from_slice(bytemuck::cast_slice(&curves[i * len..(i + 1) * len]));
                Saved { words }
            })
            .collect())
    }

    /// Population-based training's exploit step: network `dst` becomes a copy of network `src`
    /// for every `(src, dst)` of `pairs` — its online and target networks and optimiser moments
    /// (on the device), Adam's bias corrections, its running epsilon and last return, and its
    /// settings — keeping its own seed, stream, replay memory, counters and history. Call it at
    /// a boundary; no network is both a source and a destination.
    pub fn copy_agents(&mut self, pairs: &[(usize, usize)]) -> Result<()> {
        self.kernel.copy_nets(pairs)?;
        let mut states = self.kernel.states()?;
        let mut agents = self.layout.agents.clone();
        for &(src, dst) in pairs {
            let (from, a, own) = (states[src], agents[src], agents[dst]);
            let to = &mut states[dst];
            (to.beta1_t, to.beta2_t, to.epsilon, to.prev_ret) =
                (from.beta1_t, from.beta2_t, from.epsilon, from.prev_ret);
            agents[dst] = DqnAgentParams {
                seed: own.seed,
                stream: own.stream,
                net_offset: own.net_offset,
                replay_offset: own.replay_offset,
                ..a
            };
        }
        self.kernel.write_states(&states)?;
        self.set_params(agents)
    }

    /// New settings for some networks (population-based training's explore step): `(network,
    /// params)` pairs, each `params` made from the network's new settings (its offsets are kept).
    /// The running epsilon moves by the ratio of the new setting to the old.
    pub fn set_agents(&mut self, changes: &[(usize, DqnAgentParams)]) -> Result<()> {
        let mut states = self.kernel.states()?;
        let mut agents = self.layout.agents.clone();
        for &(i, new) in changes {
            let old = agents[i];
            let s = &mut states[i];
            s.epsilon = crate::qlearn::rescaled(s.epsilon, old.epsilon, new.epsilon).clamp(0.0, 1.0);
            agents[i] =
                DqnAgentParams { net_offset: old.net_offset, replay_offset: old.replay_offset, ..new };
        }
        self.kernel.write_states(&states)?;
        self.set_params(agents)
    }

    /// Replaces every network's whole-budget parameters, keeping the current boundary's budgets.
    fn set_params(&mut self, agents: Vec<DqnAgentParams>) -> Result<()> {
        let running: Vec<DqnAgentParams> = agents
            .iter()
            .zip(&self.running)
            .map(|(a, r)| DqnAgentParams { episodes: a.episodes.min(r.episodes), ..*a })
            .collect();
        self.kernel.write_agents(&running)?;
        (self.layout.agents, self.running) = (agents, running);
        Ok(())
    }

    /// The result of training so far: every network's row and the batch's totals.
    pub fn result(&self, mazes: &[Maze], eval: &[Maze], advanced: &Advanced) -> Result<TrainResult> {
        let outcomes = self.outcomes(mazes, eval)?;
        let curves = self.curve_points()?;
        let d = &self.layout;
        let n = d.agents.len();
        let states = self.kernel.states()?;
        let wall = advanced.wall_seconds;
        let total_updates: u64 = states.iter().map(|s| s.updates as u64).sum();
        let samples: u64 = states.iter().zip(&d.agents).map(|(s, c)| s.updates as u64 * c.batch as u64).sum();
        let max_episodes = states.iter().map(|s| s.episodes).max().unwrap_or(0).max(1);
        let frac = |f: &dyn Fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count() as f64 / n as f64;
        let totals = DqnTotals {
            encoding: Encoding::from_code(d.params.encoding).name().to_string(),
            total_updates,
            seconds_per_iteration: wall / max_episodes as f64,
            sample_gradients_per_second: samples as f64 / wall.max(1e-9),
            success_fraction: frac(&|o| o.success),
            optimal_fraction: frac(&|o| o.optimal),
            r2_targets_mean: mean(outcomes.iter().filter_map(|o| o.r2_targets)),
            r_targets_mean: mean(outcomes.iter().filter_map(|o| o.r_targets)),
            r2_vstar_mean: mean(outcomes.iter().filter_map(|o| o.r2_vstar)),
            eval_success_mean: mean(outcomes.iter().filter_map(|o| o.eval_success)),
            eval_path_ratio_mean: mean(outcomes.iter().filter_map(|o| o.eval_path_ratio)),
            eval_random: metrics::EvalSet::new(eval, &d.params)?.map(|e| {
                let max_steps = d.agents.iter().map(|a| a.max_steps).max().unwrap_or(1);
                let r = e.random_policy(RANDOM_WALKS, max_steps, 0);
                RandomScore { walks: RANDOM_WALKS, max_steps, success: r.success, path_ratio: r.path_ratio }
            }),
        };
        let rows = AgentRow::rows(Algorithm::Dqn, outcomes, curves, |i| {
            let a = &d.agents[i];
            let shown = vec![
                ("hidden", Shown::U32(a.hidden)),
                ("gamma", Shown::F32(a.gamma)),
                ("lr", Shown::F32(a.lr)),
                ("batch_size", Shown::U32(a.batch)),
            ];
            (a.seed, a.stream, shown)
        });
        Ok(TrainResult::new(Algorithm::Dqn, self.device(), rows, wall, advanced.interrupted, Some(totals)))
    }

    /// Trains to the end of every network's budget, then measures every network; `mazes` are the
    /// batch's mazes, `eval` mazes the networks never saw (may be empty). `steps_per_dispatch` 0
    /// chooses dispatches of about 0.2 s. `stop` ends training early, after the dispatch in
    /// flight; `progress` sees every dispatch.
    pub fn train(
        &mut self,
        mazes: &[Maze],
        eval: &[Maze],
        steps_per_dispatch: u32,
        stop: &AtomicBool,
        progress: impl FnMut(&Snapshot),
    ) -> Result<TrainResult> {
        let advanced = self.advance(u32::MAX, steps_per_dispatch, stop, progress)?;
        self.result(mazes, eval, &advanced)
    }
}

/// `data` with network `i`'s whole state replaced by `saved[i]` where it is `Some` (states
/// [`DqnBatch::save`] wrote from a batch of the same settings and mazes).
pub fn restore(mut data: DqnTrainData, saved: &[Option<&Saved>]) -> Result<DqnTrainData> {
    let len = data.params.curve_len as usize;
    for (i, s) in saved.iter().enumerate() {
        let Some(s) = s else { continue };
        let Some(ap) = data.agents.get(i).copied() else {
            return Err(Error::invalid("saved state", format!("agent {i} is not in this batch")));
        };
        let net_len = net_region_len(&data.params, &ap);
        let mem_len = (ap.capacity + ap.holdout) as usize * REPLAY_WORDS;
        let want = STATE_WORDS + net_len + mem_len + len * 4;
        if s.words.len() != want {
            return Err(Error::invalid(
                "saved state",
                format!(
                    "network {i}'s saved state has {} words, a network of this batch has {want}: it was saved \
                     from other settings or mazes",
                    s.words.len()
                ),
            ));
        }
        let (state, rest) = s.words.split_at(STATE_WORDS);
        let (net, rest) = rest.split_at(net_len);
        let (mem, curve) = rest.split_at(mem_len);
        data.state[i] = bytemuck::pod_read_unaligned::<DqnAgentState>(bytemuck::cast_slice(state));
        data.net[ap.net_offset as usize..][..net_len].copy_from_slice(bytemuck::cast_slice(net));
        data.replay[ap.replay_offset as usize * REPLAY_WORDS..][..mem_len].copy_from_slice(mem);
        data.curve[i * len..(i + 1) * len].copy_from_slice(bytemuck::cast_slice(curve));
    }
    Ok(data)
}
