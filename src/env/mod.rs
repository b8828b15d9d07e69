//! Batched environments: the rules every stepper follows, their settings, and [`EnvBatch`], N
//! mazes stepped at once on either device with bit-identical state.
//!
//! - Actions: 0 up, 1 down, 2 left, 3 right ([`crate::maze::Action`]). A move into a wall or off
//!   the grid leaves the agent in place (a *bump*).
//! - Rewards ([`Rewards`]): `goal` when the move enters a goal cell, else `wall` for a bump, else
//!   `step`. Defaults: goal +1, step 0, wall 0 — see [`Rewards`] for why.
//! - Reaching a goal *terminates* the episode; reaching `max_steps` steps without a goal
//!   *truncates* it. The two are distinct flags ([`FLAG_TERMINATED`], [`FLAG_TRUNCATED`]); a step
//!   that reaches the goal exactly at the cap is terminated, not truncated.
//! - Mazes: each environment runs on one maze of the batch's [`MazeSet`], or on a *pool*
//!   ([`EnvConfig::pool`]): each episode's maze is drawn from the set's first `pool` mazes with
//!   `rng::hash(seed, stream, episode, DRAW_MAZE)` (seed and stream as for starts, below), so an
//!   environment's sequence of mazes depends on its seed alone. The state's `maze` field names the
//!   current episode's maze.
//! - Starts ([`StartMode`]): the maze's start cell, or a uniformly random passable non-goal cell
//!   drawn with `rng::hash(seed, stream, episode, DRAW_START)`: the batch's seed on stream `i` for
//!   environment `i`, or, after [`EnvBatch::reset_each`], the environment's own seed on stream 0,
//!   so that an environment's draws depend on its seed alone, not on its place in the batch.
//! - Auto-reset ([`AutoReset`]): `NextStep` (as Gymnasium's default): the step that ends an episode
//!   leaves the agent on its final cell with [`FLAG_NEEDS_RESET`] set, and the next step ignores its
//!   action, moves to the new start, gives reward 0 and clears the flags. `SameStep`: the step that
//!   ends an episode also moves the agent to the new start; its flags still say how the episode ended.
//!
//! The code of one step is the kernels' ([`crate::kernels::cpu::common::env::step_one`], mirrored
//! by `shaders/common/env.wgsl`); the tables it reads are a [`MazeSet`]: per maze, a transition
//! table of `cells * 4` words, entry `cell * 4 + action` = landing cell | [`ENTRY_GOAL`] |
//! [`ENTRY_BUMP`].

mod batch;
pub mod encoding;
pub mod obs;

pub use crate::kernels::layout::{
    ENTRY_BUMP, ENTRY_CELL, ENTRY_GOAL, FLAG_BUMPED, FLAG_NEEDS_RESET, FLAG_TERMINATED, FLAG_TRUNCATED,
    N_FIELDS,
};
pub use crate::kernels::MazeSet;
pub use crate::maze::Rewards;
pub use batch::{check_actions, replicate, Actions, EnvBatch, MAX_ENVS};
pub use encoding::{feature_table, Encoding};
pub use obs::{ObsKind, Observer};

use crate::error::{Error, Result};
use crate::kernels::cpu::common::env::{episode_start, pool_maze};
use crate::kernels::layout::{
    EnvParams, FIELD_CLOCK, FIELD_EPISODES, FIELD_FLAGS, FIELD_GOALS, FIELD_LAST_RET, FIELD_MAZE, FIELD_POS,
    FIELD_RET, FIELD_REWARD, FIELD_T, PARAM_POOL, PARAM_RANDOM_START, PARAM_SAME_STEP,
    PARAM_SUPPLIED_ACTIONS,
};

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
    /// What a move pays.
    pub rewards: Rewards,
    /// Where episodes start.
    pub start: StartMode,
    /// What happens after an episode ends.
    pub autoreset: AutoReset,
    /// Per-episode step cap; an episode that reaches it without a goal is truncated.
    pub max_steps: u32,
    /// Seed of every random draw (starts, random actions, pool mazes).
    pub seed: u32,
    /// 0: each environment keeps the maze it was given. `k > 0`: a pool, each episode's maze drawn
    /// from the set's first `k` mazes (see the module docs).
    pub pool: u32,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            rewards: Rewards::default(),
            start: StartMode::Fixed,
            autoreset: AutoReset::NextStep,
            max_steps: 10_000,
            seed: 0,
            pool: 0,
        }
    }
}

impl EnvConfig {
    /// Errors for settings that make no sense, naming the option and the fix.
    pub fn validate(&self) -> Result<()> {
        self.rewards.validate()?;
        if self.max_steps == 0 {
            return Err(Error::setting("max_steps", "must be at least 1"));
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
        if self.pool > 0 {
            mode |= PARAM_POOL;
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
            pool: self.pool,
            ..EnvParams::default()
        }
    }
}

/// A batch's env state as borrowed views of its device words (see [`EnvBatch::with_state`]).
#[derive(Clone, Copy, Debug)]
pub struct StateView<'a> {
    /// Current cell of every environment.
    pub pos: &'a [u32],
    /// Steps taken in the current episode.
    pub t: &'a [u32],
    /// Episodes ended.
    pub episodes: &'a [u32],
    /// `FLAG_*` bits of the last step.
    pub flags: &'a [u32],
    /// Return of the current episode so far.
    pub ret: &'a [f32],
    /// Reward of the last step.
    pub reward: &'a [f32],
    /// The current episode's maze.
    pub maze: &'a [u32],
}

impl<'a> StateView<'a> {
    /// The views of `words`, the state as the device holds it (`N_FIELDS * n` words, field-major).
    pub fn new(words: &'a [u32]) -> Self {
        let n = words.len() / (N_FIELDS as usize);
        let field = |f: u32| &words[f as usize * n..(f as usize + 1) * n];
        Self {
            pos: field(FIELD_POS),
            t: field(FIELD_T),
            episodes: field(FIELD_EPISODES),
            flags: field(FIELD_FLAGS),
            ret: bytemuck::cast_slice(field(FIELD_RET)),
            reward: bytemuck::cast_slice(field(FIELD_REWARD)),
            maze: field(FIELD_MAZE),
        }
    }
}

/// Host copy of a batch's env state, structure of arrays (the device holds it field-major in
/// one word buffer, see [`Self::to_words`]).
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
    /// The current episode's maze (an index into the batch's set).
    pub maze: Vec<u32>,
}

impl EnvState {
    /// Number of environments.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True for a state without environments.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The state right after reset: each env on the start of its episode 0 (on a pool, of the maze
    /// drawn for it; else of maze `env_maze[i]`).
    pub fn initial(set: &MazeSet, env_maze: &[u32], config: &EnvConfig, stream_offset: u32) -> Self {
        let n = env_maze.len();
        let random = config.start == StartMode::RandomOpen;
        let maze: Vec<u32> = env_maze
            .iter()
            .enumerate()
            .map(|(i, &m)| match config.pool {
                0 => m,
                k => pool_maze(k, config.seed, stream_offset.wrapping_add(i as u32), 0),
            })
            .collect();
        let pos = maze
            .iter()
            .enumerate()
            .map(|(i, &m)| {
                let stream = stream_offset.wrapping_add(i as u32);
                episode_start(&set.open, &set.descs[m as usize], random, config.seed, stream, 0)
            })
            .collect();
        Self {
            maze,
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
        let mut words = Vec::with_capacity((N_FIELDS as usize) * self.len());
        words.extend_from_slice(&self.pos);
        words.extend_from_slice(&self.t);
        words.extend_from_slice(&self.clock);
        words.extend_from_slice(&self.episodes);
        words.extend_from_slice(&self.goals);
        words.extend_from_slice(&self.flags);
        words.extend(self.ret.iter().map(|x| x.to_bits()));
        words.extend(self.last_ret.iter().map(|x| x.to_bits()));
        words.extend(self.reward.iter().map(|x| x.to_bits()));
        words.extend_from_slice(&self.maze);
        words
    }

    /// Inverse of [`Self::to_words`]; `words.len()` must be a multiple of `N_FIELDS`.
    pub fn from_words(words: &[u32]) -> Self {
        let n = words.len() / (N_FIELDS as usize);
        let field = |f: usize| &words[f * n..(f + 1) * n];
        let floats = |f: usize| field(f).iter().map(|&w| f32::from_bits(w)).collect();
        Self {
            pos: field(FIELD_POS as usize).to_vec(),
            t: field(FIELD_T as usize).to_vec(),
            clock: field(FIELD_CLOCK as usize).to_vec(),
            episodes: field(FIELD_EPISODES as usize).to_vec(),
            goals: field(FIELD_GOALS as usize).to_vec(),
            flags: field(FIELD_FLAGS as usize).to_vec(),
            ret: floats(FIELD_RET as usize),
            last_ret: floats(FIELD_LAST_RET as usize),
            reward: floats(FIELD_REWARD as usize),
            maze: field(FIELD_MAZE as usize).to_vec(),
        }
    }

    /// The state of every environment at the start of episode `episodes[i]`, each drawing with its
    /// own seed `seeds[i]` on stream 0 (see [`EnvBatch::reset_each`]); `episodes` is kept as the
    /// count of ended episodes, every other counter is zero.
    pub fn start_each(
        set: &MazeSet,
        env_maze: &[u32],
        config: &EnvConfig,
        seeds: &[u32],
        episodes: &[u32],
    ) -> Self {
        let random = config.start == StartMode::RandomOpen;
        let n = env_maze.len();
        let mut s =
            Self::initial(set, env_maze, &EnvConfig { start: StartMode::Fixed, pool: 0, ..*config }, 0);
        for i in 0..n {
            if config.pool > 0 {
                s.maze[i] = pool_maze(config.pool, seeds[i], 0, episodes[i]);
            }
            let desc = &set.descs[s.maze[i] as usize];
            s.pos[i] = episode_start(&set.open, desc, random, seeds[i], 0, episodes[i]);
        }
        s.episodes.copy_from_slice(episodes);
        s
    }

    /// Puts environment `from`'s state of `other` in place of environment `i`'s.
    pub fn copy_env(&mut self, i: usize, other: &Self, from: usize) {
        self.pos[i] = other.pos[from];
        self.t[i] = other.t[from];
        self.clock[i] = other.clock[from];
        self.episodes[i] = other.episodes[from];
        self.goals[i] = other.goals[from];
        self.flags[i] = other.flags[from];
        self.ret[i] = other.ret[from];
        self.last_ret[i] = other.last_ret[from];
        self.reward[i] = other.reward[from];
        self.maze[i] = other.maze[from];
    }

    /// First environment whose state differs from `other` bit for bit, with the field name.
    pub fn first_difference(&self, other: &Self) -> Option<(usize, &'static str)> {
        let a = self.to_words();
        let b = other.to_words();
        if a.len() != b.len() {
            return Some((0, "length"));
        }
        let n = self.len();
        const NAMES: [&str; N_FIELDS as usize] =
            ["pos", "t", "clock", "episodes", "goals", "flags", "ret", "last_ret", "reward", "maze"];
        a.iter().zip(&b).position(|(x, y)| x != y).map(|k| (k % n, NAMES[k / n]))
    }
}
