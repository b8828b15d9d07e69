//! The exact optimal values of the maze MDP ([`Maze::value_iteration`]): the oracle that learned
//! Q-tables are checked against.
//!
//! The MDP is the env's (see `crate::env`): from a passable non-goal cell each action moves to the
//! neighbour (reward `step`), or enters a goal (reward `goal`, then the episode ends), or bumps
//! into a wall or the grid edge and stays (reward `wall`). Goal cells are terminal.
//!
//! Because moves are deterministic, a fixed policy's values can be computed exactly in one pass:
//! each cell has one successor, so following successors either ends in a goal (values are
//! discounted sums back along the chain) or enters a cycle of length `L` with discounted reward
//! sum `S`, whose cells are worth `S / (1 - gamma^L)`. So the solver runs policy iteration with
//! exact evaluation, starting from the policy that walks a BFS shortest path to the nearest goal
//! (optimal for the usual rewards, so typically one improvement round confirms it). The result is
//! the fixed point value iteration converges to, without its tolerance. An action only replaces
//! the current one when it is better by more than `1e-12` relative, so ties keep the earlier action
//! and rounding cannot make the iteration cycle.
//!
//! Conventions: walls have `v = NaN` and `q = [NaN; 4]`; goals have `v = 0` and `q = [0; 4]`.
//! With `gamma = 1` (allowed only when `step < 0` and `wall < 0`, so that every cycle loses),
//! cells from which no goal can be reached have `v = -inf`.

use super::Rewards;
use super::{Action, Cell, Maze, MazeError};

/// Options of [`Maze::value_iteration`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SolveOptions {
    /// Most policy-improvement rounds before giving up (then `converged` is false).
    pub max_iterations: usize,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self { max_iterations: 10_000 }
    }
}

/// Optimal values of every cell; indices are row-major cell indices.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// V*(cell).
    pub v: Vec<f64>,
    /// Q*(cell, action), actions in the order up, down, left, right.
    pub q: Vec<[f64; 4]>,
    /// A greedy optimal action per cell (the first best in action order); `None` on walls and goals.
    pub policy: Vec<Option<Action>>,
    /// Policy-improvement rounds run.
    pub iterations: usize,
    /// Whether the policy stopped changing within `max_iterations`.
    pub converged: bool,
}

impl Solution {
    /// The greedy path under the policy from `maze`'s start, as far as it goes (each cell at most
    /// once), and whether it ends on a goal.
    pub fn greedy_path(&self, maze: &Maze) -> (Vec<usize>, bool) {
        let mut path = vec![maze.start()];
        let mut seen = vec![false; maze.len()];
        seen[maze.start()] = true;
        let mut at = maze.start();
        while maze.cells()[at] != Cell::Goal {
            let Some(next) = self.policy[at].and_then(|act| maze.neighbor(at, act)) else { break };
            if seen[next] {
                break;
            }
            seen[next] = true;
            path.push(next);
            at = next;
        }
        let reached = maze.cells()[at] == Cell::Goal;
        (path, reached)
    }
}

/// Where an action leads: another non-goal cell, or a goal (the episode ends).
#[derive(Clone, Copy, PartialEq)]
enum Next {
    Cell(usize),
    End,
}

struct Mdp<'a> {
    maze: &'a Maze,
    goal: f64,
    step: f64,
    wall: f64,
    gamma: f64,
}

impl Mdp<'_> {
    fn transition(&self, s: usize, a: Action) -> (Next, f64) {
        match self.maze.neighbor(s, a) {
            Some(n) if self.maze.cells()[n] == Cell::Goal => (Next::End, self.goal),
            Some(n) => (Next::Cell(n), self.step),
            None => (Next::Cell(s), self.wall),
        }
    }

    fn q(&self, v: &[f64], s: usize, a: Action) -> f64 {
        match self.transition(s, a) {
            (Next::End, r) => r,
            (Next::Cell(n), r) => r + self.gamma * v[n],
        }
    }

    fn is_state(&self, s: usize) -> bool {
        matches!(self.maze.cells()[s], Cell::Open | Cell::Start)
    }

    /// Exact values of `policy` (see the module docs); non-states are left at 0.
    fn evaluate(&self, policy: &[Action]) -> Vec<f64> {
        const NEW: u8 = 0;
        const ON_PATH: u8 = 1;
        const DONE: u8 = 2;
        let n = self.maze.len();
        let mut v = vec![0.0; n];
        let mut mark = vec![NEW; n];
        let mut path: Vec<usize> = Vec::new();
        let mut path_pos = vec![0usize; n];
        for s in 0..n {
            if !self.is_state(s) || mark[s] != NEW {
                continue;
            }
            path.clear();
            let mut cur = s;
            loop {
                if mark[cur] == DONE {
                    break;
                }
                if mark[cur] == ON_PATH {
                    let cycle_start = path_pos[cur];
                    let (mut sum, mut disc) = (0.0, 1.0);
                    for &c in &path[cycle_start..] {
                        sum += disc * self.transition(c, policy[c]).1;
                        disc *= self.gamma;
                    }
                    v[cur] = if disc < 1.0 {
                        sum / (1.0 - disc)
                    } else if sum < 0.0 {
                        f64::NEG_INFINITY
                    } else if sum > 0.0 {
                        f64::INFINITY
                    } else {
                        0.0
                    };
                    mark[cur] = DONE;
                    // The rest of the cycle, back to front, hangs off `cur`.
                    for i in (cycle_start + 1..path.len()).rev() {
                        let c = path[i];
                        v[c] = self.q(&v, c, policy[c]);
                        mark[c] = DONE;
                    }
                    path.truncate(cycle_start);
                    break;
                }
                mark[cur] = ON_PATH;
                path_pos[cur] = path.len();
                path.push(cur);
                match self.transition(cur, policy[cur]).0 {
                    Next::End => break,
                    Next::Cell(next) => cur = next,
                }
            }
            for &c in path.iter().rev() {
                if mark[c] != DONE {
                    v[c] = self.q(&v, c, policy[c]);
                    mark[c] = DONE;
                }
            }
        }
        v
    }

    /// The first action along a BFS shortest path to a goal; elsewhere the best immediate reward.
    fn initial_policy(&self) -> Vec<Action> {
        let dist = self.maze.goal_distances_raw();
        (0..self.maze.len())
            .map(|s| {
                if !self.is_state(s) {
                    return Action::Up;
                }
                let toward = Action::ALL.into_iter().find(|&a| {
                    self.maze.neighbor(s, a).is_some_and(|n| dist[n] != u32::MAX && dist[n] + 1 == dist[s])
                });
                toward.unwrap_or_else(|| {
                    let mut best = Action::Up;
                    for a in Action::ALL {
                        if self.transition(s, a).1 > self.transition(s, best).1 {
                            best = a;
                        }
                    }
                    best
                })
            })
            .collect()
    }
}

impl Maze {
    /// V* and Q* of this maze's MDP for `rewards` and discount `gamma` (see the module docs of
    /// `maze::solve` for the method and the conventions on walls, goals and `gamma = 1`).
    pub fn value_iteration(
        &self,
        rewards: &Rewards,
        gamma: f64,
        opts: &SolveOptions,
    ) -> Result<Solution, MazeError> {
        if !(0.0..=1.0).contains(&gamma) {
            return Err(MazeError::option("gamma", format!("{gamma} must be in [0, 1]")));
        }
        // Finite is all value iteration needs (f64); the kernels' magnitude limits are for
        // `Rewards::validate`.
        for (name, r) in
            [("reward_goal", rewards.goal), ("reward_step", rewards.step), ("reward_wall", rewards.wall)]
        {
            if !r.is_finite() {
                return Err(MazeError::option(name, format!("{r} is not a finite number")));
            }
        }
        if gamma == 1.0 && !(rewards.step < 0.0 && rewards.wall < 0.0) {
            return Err(MazeError::option(
                "gamma",
                "1 diverges unless every move costs (reward_step and reward_wall below 0); use gamma < 1",
            ));
        }
        let mdp = Mdp {
            maze: self,
            goal: f64::from(rewards.goal),
            step: f64::from(rewards.step),
            wall: f64::from(rewards.wall),
            gamma,
        };
        let mut policy = mdp.initial_policy();
        let mut v = mdp.evaluate(&policy);
        let mut iterations = 0;
        let mut converged = false;
        while iterations < opts.max_iterations {
            iterations += 1;
            let mut changed = false;
            for s in (0..self.len()).filter(|&s| mdp.is_state(s)) {
                let cur = mdp.q(&v, s, policy[s]);
                let (mut best_a, mut best) = (policy[s], cur);
                for a in Action::ALL {
                    let q = mdp.q(&v, s, a);
                    if q > best {
                        (best_a, best) = (a, q);
                    }
                }
                let improves =
                    if cur.is_finite() { best > cur + 1e-12 * (1.0 + cur.abs()) } else { best > cur };
                if improves {
                    // Among equally good actions take the first, so the policy is deterministic.
                    policy[s] = Action::ALL.into_iter().find(|&a| mdp.q(&v, s, a) >= best).unwrap_or(best_a);
                    changed = true;
                }
            }
            if !changed {
                converged = true;
                break;
            }
            v = mdp.evaluate(&policy);
        }

        let n = self.len();
        let mut out_v = vec![f64::NAN; n];
        let mut out_q = vec![[f64::NAN; 4]; n];
        let mut out_policy = vec![None; n];
        for s in 0..n {
            match self.cells()[s] {
                Cell::Wall => {}
                Cell::Goal => {
                    out_v[s] = 0.0;
                    out_q[s] = [0.0; 4];
                }
                Cell::Open | Cell::Start => {
                    let q = Action::ALL.map(|a| mdp.q(&v, s, a));
                    let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    out_v[s] = v[s];
                    out_q[s] = q;
                    out_policy[s] = Action::ALL.into_iter().find(|&a| q[a as usize] >= best);
                }
            }
        }
        Ok(Solution { v: out_v, q: out_q, policy: out_policy, iterations, converged })
    }
}
