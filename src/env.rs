//! Environment rules shared by every stepper.
//!
//! - Actions: 0 up, 1 down, 2 left, 3 right ([`crate::maze::Action`]). A move into a wall or off
//!   the grid leaves the agent in place (a *bump*).
//! - Rewards ([`Rewards`]): `goal` when the move enters a goal cell, else `wall` for a bump, else
//!   `step`. Defaults: goal +1, step 0, wall 0 — see [`Rewards`] for why.
//! - Reaching a goal *terminates* the episode; reaching `max_steps` steps without a goal
//!   *truncates* it. The two are distinct flags ([`FLAG_TERMINATED`], [`FLAG_TRUNCATED`]); a step
//!   that reaches the goal exactly at the cap is terminated, not truncated.
//! - Starts ([`StartMode`]): the maze's start cell, or a uniformly random passable non-goal cell
//!   drawn with `rng::hash(seed, stream, episode, draw::START)`.
//! - Auto-reset ([`AutoReset`]): `NextStep` (as Gymnasium's default): the step that ends an episode
//!   leaves the agent on its final cell with [`FLAG_NEEDS_RESET`] set, and the next step ignores its
//!   action, moves to the new start, gives reward 0 and clears the flags. `SameStep`: the step that
//!   ends an episode also moves the agent to the new start; its flags still say how the episode ended.
//!
//! The tables here ([`MazeSet`]) are what both steppers read: per maze, a transition table of
//! `cells * 4` words, entry `cell * 4 + action` = landing cell | [`ENTRY_GOAL`] | [`ENTRY_BUMP`].

use crate::error::{Error, Result};
use crate::layout::{EnvParams, MazeDesc};
use crate::maze::{Action, Cell, Maze};
use crate::rng;

/// Landing cell bits of a transition entry.
pub const ENTRY_CELL: u32 = 0x00ff_ffff;
/// Set when the landing cell is a goal.
pub const ENTRY_GOAL: u32 = 1 << 31;
/// Set when the move bumps (wall or grid edge) and the agent stays.
pub const ENTRY_BUMP: u32 = 1 << 30;

/// The last step reached a goal.
pub const FLAG_TERMINATED: u32 = 1;
/// The last step hit the per-episode step cap without reaching a goal.
pub const FLAG_TRUNCATED: u32 = 2;
/// The last step bumped into a wall or the grid edge.
pub const FLAG_BUMPED: u32 = 4;
/// Next-step auto-reset: the next step resets instead of moving.
pub const FLAG_NEEDS_RESET: u32 = 8;

/// [`EnvParams::mode`] bit: random start cells.
pub const PARAM_RANDOM_START: u32 = 1;
/// [`EnvParams::mode`] bit: same-step auto-reset (else next-step).
pub const PARAM_SAME_STEP: u32 = 2;
/// [`EnvParams::mode`] bit: actions come from a supplied buffer (else from the RNG).
pub const PARAM_SUPPLIED_ACTIONS: u32 = 4;

// Env state fields, structure of arrays: field f of env i at f * n + i.
// SYNC: shaders/common/layout.wgsl (FIELD_* constants)
pub const FIELD_POS: usize = 0;
pub const FIELD_T: usize = 1;
pub const FIELD_CLOCK: usize = 2;
pub const FIELD_EPISODES: usize = 3;
pub const FIELD_GOALS: usize = 4;
pub const FIELD_FLAGS: usize = 5;
pub const FIELD_RET: usize = 6;
pub const FIELD_LAST_RET: usize = 7;
pub const FIELD_REWARD: usize = 8;
pub const N_FIELDS: usize = 9;

/// Smallest non-zero reward magnitude (above f32 subnormals, which a GPU may flush to zero).
pub const MIN_REWARD: f32 = 1e-30;
/// Largest reward magnitude (so returns over millions of steps stay finite).
pub const MAX_REWARD: f32 = 1e30;

/// Reward options. Defaults: goal +1, step 0, wall bump 0.
///
/// Why no step penalty by default: with a discount, Q*(s, a) is then `gamma^d` (d the distance
/// to the goal after the move), so neighbouring cells differ by a factor of gamma and a greedy
/// policy in f32 finds the shortest path even 93 steps out at the paper's gamma = 0.5. With a step
/// penalty of -0.1 the values near the start are `-0.1 / (1 - gamma) + 10 gamma^d`, and at
/// gamma = 0.7 the goal term (~1e-13) vanishes below f32's resolution of the penalty term: every
/// action ties and no learner can find the path. Penalties remain an option.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rewards {
    /// For the move that enters a goal cell.
    pub goal: f32,
    /// For any other move that changes cell.
    pub step: f32,
    /// For a move into a wall or off the grid (the agent stays in place).
    pub wall: f32,
}

impl Default for Rewards {
    fn default() -> Self {
        Self { goal: 1.0, step: 0.0, wall: 0.0 }
    }
}

impl Rewards {
    /// Errors for non-finite rewards, naming the option.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in
            [("--reward-goal", self.goal), ("--reward-step", self.step), ("--reward-wall", self.wall)]
        {
            if !v.is_finite() {
                return Err(Error::setting(name, format!("{v} is not a finite number")));
            }
            // GPUs may flush subnormals to zero and need not handle infinities; keep rewards where
            // both backends compute the same sums.
            if v != 0.0 && !(MIN_REWARD..=MAX_REWARD).contains(&v.abs()) {
                return Err(Error::setting(
                    name,
                    format!("{v} is outside the supported magnitude [{MIN_REWARD:e}, {MAX_REWARD:e}] (or 0)"),
                ));
            }
        }
        Ok(())
    }
}

/// Where episodes start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StartMode {
    /// The maze's start cell.
    #[default]
    Fixed,
    /// A uniformly random passable, non-goal cell, drawn per episode.
    RandomOpen,
}

/// What happens after an episode ends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AutoReset {
    /// The next step resets (its action is ignored, its reward is 0).
    #[default]
    NextStep,
    /// The ending step moves the agent to the new start at once.
    SameStep,
}

/// Settings of a batch of environments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvConfig {
    pub rewards: Rewards,
    pub start: StartMode,
    pub autoreset: AutoReset,
    /// Per-episode step cap; an episode that reaches it without a goal is truncated.
    pub max_steps: u32,
    /// Seed of every random draw (starts, random actions).
    pub seed: u32,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            rewards: Rewards::default(),
            start: StartMode::Fixed,
            autoreset: AutoReset::NextStep,
            max_steps: 10_000,
            seed: 0,
        }
    }
}

impl EnvConfig {
    /// Errors for settings that make no sense, naming the option and the fix.
    pub fn validate(&self) -> Result<()> {
        self.rewards.validate()?;
        if self.max_steps == 0 {
            return Err(Error::setting("--max-steps", "must be at least 1"));
        }
        Ok(())
    }

    /// The uniform block for a dispatch of `k_steps` steps over `n_envs` environments.
    pub fn params(&self, n_envs: u32, k_steps: u32, supplied_actions: bool) -> EnvParams {
        let mut mode = 0;
        if self.start == StartMode::RandomOpen {
            mode |= PARAM_RANDOM_START;
        }
        if self.autoreset == AutoReset::SameStep {
            mode |= PARAM_SAME_STEP;
        }
        if supplied_actions {
            mode |= PARAM_SUPPLIED_ACTIONS;
        }
        EnvParams {
            n_envs,
            k_steps,
            seed: self.seed,
            max_steps: self.max_steps,
            reward_goal: self.rewards.goal,
            reward_step: self.rewards.step,
            reward_wall: self.rewards.wall,
            mode,
            ..EnvParams::default()
        }
    }
}

/// The transition table of one maze: `cells * 4` entries (see the module docs).
pub fn transition_table(maze: &Maze) -> Vec<u32> {
    let mut table = Vec::with_capacity(maze.len() * 4);
    for cell in 0..maze.len() {
        for action in Action::ALL {
            let entry = match maze.neighbor(cell, action) {
                Some(next) if maze.cells()[next] == Cell::Goal => next as u32 | ENTRY_GOAL,
                Some(next) => next as u32,
                None => cell as u32 | ENTRY_BUMP,
            };
            table.push(entry);
        }
    }
    table
}

/// Several mazes packed for the steppers: descriptors, one shared transition buffer and one
/// shared buffer of start candidates. Mazes may differ in size.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MazeSet {
    pub descs: Vec<MazeDesc>,
    pub trans: Vec<u32>,
    pub open: Vec<u32>,
}

impl MazeSet {
    /// Packs `mazes` in order; maze `m` of the set is `mazes[m]`.
    pub fn new(mazes: &[Maze]) -> Result<Self> {
        if mazes.is_empty() {
            return Err(Error::setting("mazes", "at least one maze is needed"));
        }
        let mut set = MazeSet::default();
        for maze in mazes {
            let open: Vec<u32> = (0..maze.len())
                .filter(|&i| maze.cells()[i].is_passable() && maze.cells()[i] != Cell::Goal)
                .map(|i| i as u32)
                .collect();
            if set.trans.len() as u64 + 4 * maze.len() as u64 > u32::MAX as u64 {
                return Err(Error::TooLarge(
                    "the mazes together pass 2^32 transition entries; use fewer or smaller mazes".into(),
                ));
            }
            let desc = MazeDesc {
                trans_offset: set.trans.len() as u32,
                open_offset: set.open.len() as u32,
                n_open: open.len() as u32,
                start: maze.start() as u32,
                cells: maze.len() as u32,
                width: maze.width() as u32,
                height: maze.height() as u32,
                shortest: maze.distance_to_goal()[maze.start()].unwrap_or(u32::MAX),
            };
            set.trans.extend(transition_table(maze));
            set.open.extend(open);
            set.descs.push(desc);
        }
        Ok(set)
    }

    /// One maze, for a batch that replicates it.
    pub fn single(maze: &Maze) -> Result<Self> {
        Self::new(std::slice::from_ref(maze))
    }

    pub fn len(&self) -> usize {
        self.descs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.descs.is_empty()
    }
}

/// The start cell of episode `episode` of the environment with RNG stream `stream`.
// SYNC: shaders/common/env.wgsl (episode_start)
#[inline(always)]
pub fn episode_start(
    set_open: &[u32],
    desc: &MazeDesc,
    random: bool,
    seed: u32,
    stream: u32,
    episode: u32,
) -> u32 {
    if random {
        let word = rng::hash(seed, stream, episode, rng::draw::START);
        set_open[(desc.open_offset + rng::below(word, desc.n_open)) as usize]
    } else {
        desc.start
    }
}

/// Host copy of a batch's env state, structure of arrays (see `FIELD_*`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EnvState {
    /// Current cell (row-major index in the env's maze).
    pub pos: Vec<u32>,
    /// Steps taken in the current episode.
    pub t: Vec<u32>,
    /// Steps taken since reset, reset steps included: the counter of random action draws.
    pub clock: Vec<u32>,
    /// Episodes ended (terminated or truncated).
    pub episodes: Vec<u32>,
    /// Episodes that reached a goal.
    pub goals: Vec<u32>,
    /// `FLAG_*` bits of the last step.
    pub flags: Vec<u32>,
    /// Return of the current episode so far.
    pub ret: Vec<f32>,
    /// Return of the last ended episode.
    pub last_ret: Vec<f32>,
    /// Reward of the last step.
    pub reward: Vec<f32>,
}

impl EnvState {
    /// Number of environments.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The state right after reset: each env on the start of its episode 0.
    pub fn initial(set: &MazeSet, env_maze: &[u32], config: &EnvConfig, stream_offset: u32) -> Self {
        let n = env_maze.len();
        let random = config.start == StartMode::RandomOpen;
        let pos = env_maze
            .iter()
            .enumerate()
            .map(|(i, &m)| {
                let stream = stream_offset.wrapping_add(i as u32);
                episode_start(&set.open, &set.descs[m as usize], random, config.seed, stream, 0)
            })
            .collect();
        Self {
            pos,
            t: vec![0; n],
            clock: vec![0; n],
            episodes: vec![0; n],
            goals: vec![0; n],
            flags: vec![0; n],
            ret: vec![0.0; n],
            last_ret: vec![0.0; n],
            reward: vec![0.0; n],
        }
    }

    /// The state as the GPU buffer holds it: `N_FIELDS * n` words, field-major.
    pub fn to_words(&self) -> Vec<u32> {
        let mut words = Vec::with_capacity(N_FIELDS * self.len());
        words.extend_from_slice(&self.pos);
        words.extend_from_slice(&self.t);
        words.extend_from_slice(&self.clock);
        words.extend_from_slice(&self.episodes);
        words.extend_from_slice(&self.goals);
        words.extend_from_slice(&self.flags);
        words.extend(self.ret.iter().map(|x| x.to_bits()));
        words.extend(self.last_ret.iter().map(|x| x.to_bits()));
        words.extend(self.reward.iter().map(|x| x.to_bits()));
        words
    }

    /// Inverse of [`Self::to_words`]; `words.len()` must be a multiple of `N_FIELDS`.
    pub fn from_words(words: &[u32]) -> Self {
        let n = words.len() / N_FIELDS;
        let field = |f: usize| &words[f * n..(f + 1) * n];
        let floats = |f: usize| field(f).iter().map(|&w| f32::from_bits(w)).collect();
        Self {
            pos: field(FIELD_POS).to_vec(),
            t: field(FIELD_T).to_vec(),
            clock: field(FIELD_CLOCK).to_vec(),
            episodes: field(FIELD_EPISODES).to_vec(),
            goals: field(FIELD_GOALS).to_vec(),
            flags: field(FIELD_FLAGS).to_vec(),
            ret: floats(FIELD_RET),
            last_ret: floats(FIELD_LAST_RET),
            reward: floats(FIELD_REWARD),
        }
    }

    /// First environment whose state differs from `other` bit for bit, with the field name.
    pub fn first_difference(&self, other: &Self) -> Option<(usize, &'static str)> {
        let a = self.to_words();
        let b = other.to_words();
        if a.len() != b.len() {
            return Some((0, "length"));
        }
        let n = self.len();
        const NAMES: [&str; N_FIELDS] =
            ["pos", "t", "clock", "episodes", "goals", "flags", "ret", "last_ret", "reward"];
        a.iter().zip(&b).position(|(x, y)| x != y).map(|k| (k % n, NAMES[k / n]))
    }
}

/// One environment's state while a stepper works on it (registers, not buffers).
// SYNC: shaders/common/env.wgsl (struct EnvLocal)
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnvLocal {
    pub pos: u32,
    pub t: u32,
    pub clock: u32,
    pub episodes: u32,
    pub goals: u32,
    pub flags: u32,
    pub ret: f32,
    pub last_ret: f32,
    pub reward: f32,
}

/// The tables a step reads: the batch's shared mazes plus one env's descriptor and stream.
#[derive(Clone, Copy, Debug)]
pub struct StepCtx<'a> {
    pub params: &'a EnvParams,
    pub desc: &'a MazeDesc,
    pub trans: &'a [u32],
    pub open: &'a [u32],
    pub stream: u32,
}

/// The random action of an environment at `clock`, from a cached word: each word of
/// `hash(seed, stream, clock / 16, draw::ACTION)` carries 16 two-bit actions. `word` must hold the
/// word for `clock / 16`; [`refresh_action_word`] keeps it so.
// SYNC: shaders/common/env.wgsl (random_action)
#[inline(always)]
pub fn random_action(word: u32, clock: u32) -> u32 {
    (word >> ((clock & 15) * 2)) & 3
}

/// Recomputes the action word when `clock` enters a new group of 16 (or on the first step).
// SYNC: shaders/common/env.wgsl (refresh_action_word)
#[inline(always)]
pub fn refresh_action_word(word: u32, first: bool, seed: u32, stream: u32, clock: u32) -> u32 {
    if first || (clock & 15) == 0 {
        rng::hash(seed, stream, clock >> 4, rng::draw::ACTION)
    } else {
        word
    }
}

/// The reward of a move given its transition entry: `goal` when it enters a goal, else `wall` for
/// a bump, else `step`.
// SYNC: shaders/common/env.wgsl, shaders/common/qlearn.wgsl (the select chains)
#[inline(always)]
pub fn reward_of(entry: u32, goal: f32, step: f32, wall: f32) -> f32 {
    if entry & ENTRY_GOAL != 0 {
        goal
    } else if entry & ENTRY_BUMP != 0 {
        wall
    } else {
        step
    }
}

/// One step of one environment under the rules in the module docs.
// SYNC: shaders/common/env.wgsl (env_step_one)
#[inline(always)]
pub fn step_one(s: &mut EnvLocal, action: u32, cx: &StepCtx<'_>) {
    let p = cx.params;
    s.clock = s.clock.wrapping_add(1);
    if s.flags & FLAG_NEEDS_RESET != 0 {
        s.pos =
            episode_start(cx.open, cx.desc, p.mode & PARAM_RANDOM_START != 0, p.seed, cx.stream, s.episodes);
        s.t = 0;
        s.ret = 0.0;
        s.reward = 0.0;
        s.flags = 0;
        return;
    }
    let entry = cx.trans[(cx.desc.trans_offset + s.pos * 4 + (action & 3)) as usize];
    let goal = entry & ENTRY_GOAL != 0;
    let bump = entry & ENTRY_BUMP != 0;
    let r = reward_of(entry, p.reward_goal, p.reward_step, p.reward_wall);
    s.pos = entry & ENTRY_CELL;
    s.t += 1;
    s.reward = r;
    s.ret += r;
    let truncated = !goal && s.t >= p.max_steps;
    s.flags =
        (goal as u32 * FLAG_TERMINATED) | (truncated as u32 * FLAG_TRUNCATED) | (bump as u32 * FLAG_BUMPED);
    if goal || truncated {
        s.episodes = s.episodes.wrapping_add(1);
        s.goals = s.goals.wrapping_add(goal as u32);
        s.last_ret = s.ret;
        if p.mode & PARAM_SAME_STEP != 0 {
            s.pos = episode_start(
                cx.open,
                cx.desc,
                p.mode & PARAM_RANDOM_START != 0,
                p.seed,
                cx.stream,
                s.episodes,
            );
            s.t = 0;
            s.ret = 0.0;
        } else {
            s.flags |= FLAG_NEEDS_RESET;
        }
    }
}
