//! What a trained network is measured by, on the host, from its read-back weights (the same
//! numbers for both backends):
//!
//! - **R^2 against the TD targets** on the held-out transitions (never trained on):
//!   `1 - sum (Q(s,a) - y)^2 / sum (y - mean y)^2`, `y` the one-step target of the final networks
//!   (target network, double DQN if on; held-out transitions are single steps, so no n-step sum),
//!   and Pearson's R of the same pairs, which is what MATLAB's regression plot of outputs against
//!   targets, and so the paper's Table 5, prints. This is the RL reading of the paper's
//!   "regression"; `crate::fit` is the supervised one.
//! - **R^2 against V\***: `max_a Q(s, .)` against value iteration's exact V* over every
//!   non-goal cell that reaches a goal — an oracle no sample can flatter.
//! - The **greedy path** (first-max actions) from the start, at most `min(max_steps, cells)` steps.
//! - **Generalisation**: the greedy policy's success rate on mazes the network never saw, and its
//!   path length against the shortest path there, beside a random policy's.

use std::collections::HashMap;

use crate::env::encoding::{feature_table, Encoding};
use crate::error::{Error, Result};
use crate::kernels::cpu::common::env::reward_of;
use crate::kernels::cpu::common::policy::{argmax_first, max4};
use crate::kernels::cpu::dqn_train::{
    forward, greedy_walk, input, next_cell, Acts, DqnCtx, NetLayout, REPLAY_WORDS,
};
use crate::kernels::layout::{
    DqnAgentParams, DqnAgentState, DqnParams, ENTRY_CELL, ENTRY_GOAL, FLAG_DOUBLE_Q, NEVER,
};
use crate::kernels::MazeSet;
use crate::maze::{Cell, Maze, Rewards, SolveOptions};
use crate::rng::Stream;
use crate::stats::{pearson, r_squared};

/// Q-values of every cell of maze `maze` under network `th` (walls included, as the network sees
/// them), row-major: the `--save-q` layout.
pub fn q_values(
    th: &[f32],
    l: &NetLayout,
    p: &DqnParams,
    feat: &[f32],
    maze: u32,
    cells: u32,
) -> Vec<[f32; 4]> {
    let mut acts = Acts::default();
    (0..cells)
        .map(|c| {
            forward(th, l, input(p, feat, maze, c), &mut acts);
            acts.q
        })
        .collect()
}

/// One network's measurements.
#[derive(Clone, Copy, Debug)]
pub struct Measured {
    /// Greedy path length from the start after training (`NEVER`: it does not reach a goal within
    /// `max_steps`).
    pub path_len: u32,
    /// R^2 of Q(s, a) against the TD targets on the held-out transitions (`None`: no held-out transitions,
    /// constant targets or a non-finite value).
    pub r2_targets: Option<f64>,
    /// Pearson's R of the same pairs (what MATLAB's regression plot, and the paper, print).
    pub r_targets: Option<f64>,
    /// R^2 of max_a Q(s, .) against value iteration's V* over every cell that reaches a goal.
    pub r2_vstar: Option<f64>,
}

/// The exact values of the batch's mazes, per discount, and what measuring needs.
#[derive(Debug)]
pub struct Oracle<'a> {
    set: &'a MazeSet,
    feat: &'a [f32],
    p: DqnParams,
    rewards: Rewards,
    /// (maze, gamma bits) -> (cell, V*) over non-goal cells that reach a goal.
    vstar: HashMap<(u32, u32), Vec<(u32, f64)>>,
}

impl<'a> Oracle<'a> {
    /// The oracle of `agents` (each agent's maze and gamma) on the batch's `mazes`.
    pub fn new(
        mazes: &[Maze],
        configs: &[DqnAgentParams],
        set: &'a MazeSet,
        p: &DqnParams,
        feat: &'a [f32],
    ) -> Result<Self> {
        let rewards = Rewards { goal: p.reward_goal, step: p.reward_step, wall: p.reward_wall };
        let mut vstar = HashMap::new();
        for c in configs {
            let key = (c.maze, c.gamma.to_bits());
            if c.maze_count != 1 || vstar.contains_key(&key) {
                continue;
            }
            let maze = &mazes[c.maze as usize];
            // gamma = 1 with non-negative rewards has no finite V*: no oracle then.
            let Ok(sol) = maze.value_iteration(&rewards, c.gamma as f64, &SolveOptions::default()) else {
                continue;
            };
            let cells = (0..maze.len())
                .filter(|&i| {
                    maze.cells()[i].is_passable() && maze.cells()[i] != Cell::Goal && sol.v[i].is_finite()
                })
                .map(|i| (i as u32, sol.v[i]))
                .collect();
            vstar.insert(key, cells);
        }
        Ok(Self { set, feat, p: *p, rewards, vstar })
    }

    /// Measures the network region `net` (online, then target, ...) of agent `ap`.
    pub fn measure(
        &self,
        net: &[f32],
        l: &NetLayout,
        ap: &DqnAgentParams,
        s: &DqnAgentState,
        replay: &[u32],
    ) -> Measured {
        let p = &self.p;
        let (online, target) = (&net[..l.len], &net[l.len..2 * l.len]);
        let cx = DqnCtx { p, ap, set: self.set.tables(), feat: self.feat, l: *l };
        let mut acts = Acts::default();
        let path_len = greedy_walk(online, &cx, ap.maze, ap.max_steps, &mut acts);
        let r2_vstar = self.vstar.get(&(ap.maze, ap.gamma.to_bits())).and_then(|cells| {
            let (pred, want): (Vec<f64>, Vec<f64>) = cells
                .iter()
                .map(|&(c, v)| {
                    forward(online, l, input(p, self.feat, ap.maze, c), &mut acts);
                    (max4(acts.q) as f64, v)
                })
                .unzip();
            r_squared(&pred, &want)
        });
        let held = s.held.min(ap.holdout) as usize;
        let base = (ap.replay_offset + ap.capacity) as usize;
        let mut pred = Vec::with_capacity(held);
        let mut want = Vec::with_capacity(held);
        for i in 0..held {
            let rec = replay[REPLAY_WORDS * (base + i)];
            let entry = replay[REPLAY_WORDS * (base + i) + 1];
            let maze = ap.maze + (entry & ENTRY_CELL);
            let r = reward_of(entry, self.rewards.goal, self.rewards.step, self.rewards.wall);
            let y = if entry & ENTRY_GOAL != 0 {
                r as f64
            } else {
                let x = input(p, self.feat, maze, next_cell(&cx.set, maze, rec));
                forward(target, l, x, &mut acts);
                let qt = acts.q;
                let qn = if ap.flags & FLAG_DOUBLE_Q != 0 {
                    forward(online, l, x, &mut acts);
                    qt[argmax_first(acts.q) as usize]
                } else {
                    max4(qt)
                };
                r as f64 + ap.gamma as f64 * qn as f64
            };
            forward(online, l, input(p, self.feat, maze, rec & ENTRY_CELL), &mut acts);
            pred.push(acts.q[((rec >> 24) & 3) as usize] as f64);
            want.push(y);
        }
        Measured { path_len, r2_targets: r_squared(&pred, &want), r_targets: pearson(&pred, &want), r2_vstar }
    }
}

/// Mazes a network is evaluated on after training, with their own feature table.
#[derive(Debug)]
pub struct EvalSet {
    set: MazeSet,
    feat: Vec<f32>,
}

impl EvalSet {
    /// `None` when `mazes` is empty. Errors when the encoding cannot describe them (one-hot inputs
    /// are cells of the training mazes: a larger maze has no input for its extra cells).
    pub fn new(mazes: &[Maze], p: &DqnParams) -> Result<Option<Self>> {
        if mazes.is_empty() {
            return Ok(None);
        }
        let enc = Encoding::from_code(p.encoding);
        if let Some(m) = mazes.iter().find(|m| m.len() as u32 > p.cells) {
            if enc == Encoding::OneHot {
                return Err(Error::setting(
                    "eval_mazes",
                    format!(
                        "an evaluation maze has {} cells, the one-hot networks only {} inputs; use the sensors encoding \
                         (one-hot networks cannot carry to another maze anyway)",
                        m.len(),
                        p.cells
                    ),
                ));
            }
        }
        let set = MazeSet::new(mazes)?;
        // The training batch's stride (p.cells) keeps `input` valid for every maze up to it; the
        // evaluation table uses its own largest maze.
        let cells = set.descs.iter().map(|d| d.cells).max().unwrap_or(1).max(p.cells);
        Ok(Some(Self { feat: feature_table(mazes, enc, cells), set }))
    }

    /// The policy of network `net` from each maze's start: greedy (first-max actions, at most
    /// a maze's cell count of steps; a bump ends it) when `ap.eval_epsilon` is 0, else
    /// epsilon-greedy with that epsilon for at most `ap.max_steps` steps, one walk a maze, its
    /// draws `hash(seed, stream, t, EXPLORE)` of a per-maze seed from the agent's.
    pub fn score(
        &self,
        net: &[f32],
        l: &NetLayout,
        p: &DqnParams,
        ap: &DqnAgentParams,
        epsilon: f32,
    ) -> Score {
        let cells = self.set.descs.iter().map(|d| d.cells).max().unwrap_or(1).max(p.cells);
        let p = DqnParams { cells, ..*p };
        let cx = DqnCtx { p: &p, ap, set: self.set.tables(), feat: &self.feat, l: *l };
        let mut acts = Acts::default();
        let th = &net[..l.len];
        if epsilon <= 0.0 {
            return Score::of(&self.set, |m| greedy_walk(th, &cx, m, u32::MAX, &mut acts));
        }
        let set = &self.set;
        Score::of(set, |m| {
            let d = &set.descs[m as usize];
            let seed = crate::rng::hash(ap.seed, ap.stream, m, crate::rng::draw::HOST);
            let mut cell = d.start;
            for t in 0..ap.max_steps {
                let word = crate::rng::hash(seed, ap.stream, t, crate::rng::draw::EXPLORE);
                let a = if crate::rng::unit_f32(word) < epsilon {
                    word & 3
                } else {
                    forward(th, l, input(&p, &self.feat, m, cell), &mut acts);
                    argmax_first(acts.q)
                };
                let entry = set.trans[(d.trans_offset + cell * 4 + a) as usize];
                if entry & ENTRY_GOAL != 0 {
                    return t + 1;
                }
                cell = entry & ENTRY_CELL;
            }
            NEVER
        })
    }

    /// A uniformly random policy from each maze's start, `walks` walks a maze of at most
    /// `max_steps` steps each (actions from the counter RNG of `seed`, stream the maze and walk):
    /// what a network's score is to be read against.
    pub fn random_policy(&self, walks: u32, max_steps: u32, seed: u32) -> Score {
        let set = &self.set;
        let (mut reached, mut ratio) = (0u64, 0.0f64);
        for (m, d) in set.descs.iter().enumerate() {
            for w in 0..walks {
                let mut rng = Stream::new(crate::rng::hash(seed, w, 0, crate::rng::draw::HOST), m as u32);
                let mut cell = d.start;
                for t in 1..=max_steps {
                    let entry = set.trans[(d.trans_offset + cell * 4 + rng.below(4)) as usize];
                    if entry & ENTRY_GOAL != 0 {
                        reached += 1;
                        ratio += t as f64 / d.shortest.max(1) as f64;
                        break;
                    }
                    cell = entry & ENTRY_CELL;
                }
            }
        }
        Score {
            success: reached as f64 / (set.len() as f64 * walks.max(1) as f64),
            path_ratio: (reached > 0).then(|| ratio / reached as f64),
        }
    }
}

/// How a policy did on a set of mazes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    /// Fraction of the mazes where it reached a goal from the start.
    pub success: f64,
    /// Mean over those mazes of its path length over the BFS shortest path (`None`: it reached
    /// none).
    pub path_ratio: Option<f64>,
}

impl Score {
    /// The score of `path(m)`, the path length on each maze `m` of `set` (`NEVER`: no goal).
    fn of(set: &MazeSet, mut path: impl FnMut(u32) -> u32) -> Self {
        let (mut reached, mut ratio) = (0u32, 0.0f64);
        for m in 0..set.len() as u32 {
            let len = path(m);
            let shortest = set.descs[m as usize].shortest;
            if len != NEVER && shortest != NEVER {
                reached += 1;
                ratio += len as f64 / shortest.max(1) as f64;
            }
        }
        Self {
            success: reached as f64 / set.len().max(1) as f64,
            path_ratio: (reached > 0).then(|| ratio / reached as f64),
        }
    }
}
