//! The environment rules of one step, the mirror of `shaders/common/env.wgsl` (see `crate::env`
//! for the rules in prose): which maze of a pool an episode runs on, where it starts, the random
//! action of a clock, the reward of a move, and [`step_one`].
// SYNC: shaders/common/env.wgsl

use crate::kernels::layout::{
    EnvParams, MazeDesc, DRAW_ACTION, DRAW_MAZE, DRAW_START, ENTRY_BUMP, ENTRY_CELL, ENTRY_GOAL, FLAG_BUMPED,
    FLAG_NEEDS_RESET, FLAG_TERMINATED, FLAG_TRUNCATED, PARAM_POOL, PARAM_RANDOM_START, PARAM_SAME_STEP,
};
use crate::rng;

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
        let word = rng::hash(seed, stream, episode, DRAW_START);
        set_open[(desc.open_offset + rng::below(word, desc.n_open)) as usize]
    } else {
        desc.start
    }
}

/// The maze of episode `episode` of the environment with RNG stream `stream` on a pool of `pool`
/// mazes (maze indices `0..pool` of the set).
// SYNC: shaders/common/env.wgsl (pool_maze)
#[inline(always)]
pub fn pool_maze(pool: u32, seed: u32, stream: u32, episode: u32) -> u32 {
    rng::below(rng::hash(seed, stream, episode, DRAW_MAZE), pool)
}

/// One environment's state while a stepper works on it (registers, not buffers).
// SYNC: shaders/common/env.wgsl (struct EnvLocal)
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnvLocal {
    /// Current cell (row-major index `row * width + col`); state field `FIELD_POS`.
    pub pos: u32,
    /// Steps taken in the current episode (0 right after a reset); state field `FIELD_T`.
    pub t: u32,
    /// Steps of this environment, reset steps included: the counter of random action draws
    /// (wraps at `u32::MAX`); state field `FIELD_CLOCK`.
    pub clock: u32,
    /// Episodes ended so far, by goal or truncation (wraps); state field `FIELD_EPISODES`.
    pub episodes: u32,
    /// Episodes that ended on a goal (wraps); state field `FIELD_GOALS`.
    pub goals: u32,
    /// `FLAG_*` bits of the last step (terminated, truncated, bumped, needs reset); state field
    /// `FIELD_FLAGS`.
    pub flags: u32,
    /// Sum of the rewards of the current episode so far; state field `FIELD_RET`.
    pub ret: f32,
    /// Return of the last ended episode (0 before the first ends); state field `FIELD_LAST_RET`.
    pub last_ret: f32,
    /// Reward of the last step (0 after a reset step); state field `FIELD_REWARD`.
    pub reward: f32,
    /// The current episode's maze (an index into the set); state field `FIELD_MAZE`.
    pub maze: u32,
}

/// The tables a step reads: the batch's shared mazes plus one env's stream.
#[derive(Clone, Copy, Debug)]
pub struct StepCtx<'a> {
    /// The dispatch's parameters: rewards, step cap, seed, pool size and the `PARAM_*` mode bits.
    pub params: &'a EnvParams,
    /// Every maze's descriptor (its table offsets, start cell and size), indexed by `EnvLocal::maze`.
    pub descs: &'a [MazeDesc],
    /// Every maze's transition table: 4 `ENTRY_*` words per cell, indexed from
    /// `desc.trans_offset` by `cell * 4 + action`.
    pub trans: &'a [u32],
    /// Every maze's start candidates (passable, non-goal cells), indexed from `desc.open_offset`.
    pub open: &'a [u32],
    /// This environment's RNG stream: the dispatch's `stream_offset` plus its index in the batch.
    pub stream: u32,
}

/// The random action of an environment at `clock`, from a cached word: each word of
/// `hash(seed, stream, clock / 16, DRAW_ACTION)` carries 16 two-bit actions. `word` must hold the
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
        rng::hash(seed, stream, clock >> 4, DRAW_ACTION)
    } else {
        word
    }
}

/// The reward of a move given its transition entry: `goal` when it enters a goal, else `wall` for
/// a bump, else `step`.
// SYNC: shaders/common/env.wgsl (env_step_one's select chain), shaders/common/qlearn.wgsl (q_step's)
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

/// Puts `s` on the first cell of the episode numbered `s.episodes`: on a pool (`PARAM_POOL`) that
/// episode's maze is drawn first.
// SYNC: shaders/common/env.wgsl (begin_episode)
#[inline(always)]
pub fn begin_episode(s: &mut EnvLocal, cx: &StepCtx<'_>) {
    let p = cx.params;
    if p.mode & PARAM_POOL != 0 {
        s.maze = pool_maze(p.pool, p.seed, cx.stream, s.episodes);
    }
    let desc = &cx.descs[s.maze as usize];
    s.pos = episode_start(cx.open, desc, p.mode & PARAM_RANDOM_START != 0, p.seed, cx.stream, s.episodes);
}

/// One step of one environment under the rules in the module docs.
// SYNC: shaders/common/env.wgsl (env_step_one)
#[inline(always)]
pub fn step_one(s: &mut EnvLocal, action: u32, cx: &StepCtx<'_>) {
    let p = cx.params;
    s.clock = s.clock.wrapping_add(1);
    if s.flags & FLAG_NEEDS_RESET != 0 {
        begin_episode(s, cx);
        s.t = 0;
        s.ret = 0.0;
        s.reward = 0.0;
        s.flags = 0;
        return;
    }
    let desc = &cx.descs[s.maze as usize];
    let entry = cx.trans[(desc.trans_offset + s.pos * 4 + (action & 3)) as usize];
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
            begin_episode(s, cx);
            s.t = 0;
            s.ret = 0.0;
        } else {
            s.flags |= FLAG_NEEDS_RESET;
        }
    }
}
