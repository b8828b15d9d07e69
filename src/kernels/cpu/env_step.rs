//! CPU mirror of `shaders/env_step.wgsl`: each environment loads its state, takes `k_steps` steps
//! by the rules of [`step_one`] and stores it back, as one kernel invocation does.
//! Rayon runs chunks of environments in parallel; every draw is keyed by (seed, stream, clock),
//! so the result does not depend on the thread count or chunking.
//!
//! Speed: a thread steps [`LANES`] environments in lockstep, structure of arrays. Each lockstep
//! step first tries the common case (every lane makes an ordinary move: no pending reset, no goal,
//! no step cap) as straight-line code the compiler can vectorise; if any lane has an event, that
//! step falls back to [`step_one`] lane by lane. The fast path is `step_one` specialised to its
//! common case, so the results are bit-identical (the parity tests compare with the GPU). It reads
//! each move from the maze's move bytes ([`crate::kernels::maze_set::moves`], one byte a cell) instead
//! of its transition entries (16 bytes a cell): on a pool of many mazes the bytes stay in cache.
// SYNC: shaders/env_step.wgsl

use crate::kernels::table::bind::env_step::Named;
use rayon::prelude::*;
use wide::{f32x8, u32x8};

use super::common::env::{random_action, refresh_action_word, step_one, EnvLocal, StepCtx};
use super::{params, CpuArgs, Tables};
use crate::kernels::layout::{
    EnvParams, MazeDesc, FLAG_BUMPED, FLAG_NEEDS_RESET, N_FIELDS, PARAM_ENV_SEEDS, PARAM_SUPPLIED_ACTIONS,
};
use crate::kernels::maze_set::{move_target, moves, MOVE_GOAL_SHIFT};

/// Environments a thread steps side by side. One environment's step is a chain of dependent
/// loads and float adds; several in lockstep hide the latency and let the compiler use SIMD.
pub const LANES: usize = 8;

/// What every environment of a dispatch reads: its parameters, the maze tables and move bytes, the
/// supplied actions (step-major) and the per-environment seeds.
#[derive(Clone, Copy)]
struct Inputs<'a> {
    p: &'a EnvParams,
    set: &'a Tables<'a>,
    moves: &'a [u8],
    actions: &'a [u32],
    env_seed: &'a [u32],
    n: usize,
}

/// Mutable views of one chunk of every state field.
struct Fields<'a> {
    pos: &'a mut [u32],
    t: &'a mut [u32],
    clock: &'a mut [u32],
    episodes: &'a mut [u32],
    goals: &'a mut [u32],
    flags: &'a mut [u32],
    ret: &'a mut [f32],
    last_ret: &'a mut [f32],
    reward: &'a mut [f32],
    maze: &'a mut [u32],
}

/// The kernel table's entry point: the bindings of `shaders/env_step.wgsl`, in order.
pub fn run(a: &mut CpuArgs) {
    let Named { params: p, descs, trans, open_cells: open, actions, state, env_seed } =
        Named::of(&mut a.bufs);
    let p: EnvParams = params(p);
    env_step(&p, bytemuck::cast_slice(descs), trans, open, actions, state, env_seed);
}

/// Runs `params.k_steps` steps of every environment of `state` (all `params.n_envs` of them; the
/// state is field-major, field `f` of env `i` at `f * n + i`; each runs on the maze its `FIELD_MAZE`
/// names, drawn anew at each episode start on a pool). `actions` is step-major
/// (`actions[k * n + i]`) when `params.mode` has [`PARAM_SUPPLIED_ACTIONS`], and ignored otherwise;
/// `env_seed` (one seed per environment) is read when it has [`PARAM_ENV_SEEDS`].
pub fn env_step(
    params: &EnvParams,
    descs: &[MazeDesc],
    trans: &[u32],
    open: &[u32],
    actions: &[u32],
    state: &mut [u32],
    env_seed: &[u32],
) {
    let n = params.n_envs as usize;
    debug_assert_eq!(state.len(), N_FIELDS as usize * n);
    // A few chunks per thread for balance, each a whole number of lane groups.
    let threads = rayon::current_num_threads().max(1);
    let chunk = (n.div_ceil(threads * 4)).next_multiple_of(LANES).clamp(LANES, 4096);
    let (pos, rest) = state.split_at_mut(n);
    let (t, rest) = rest.split_at_mut(n);
    let (clock, rest) = rest.split_at_mut(n);
    let (episodes, rest) = rest.split_at_mut(n);
    let (goals, rest) = rest.split_at_mut(n);
    let (flags, rest) = rest.split_at_mut(n);
    let (ret, rest) = rest.split_at_mut(n);
    let (last_ret, rest) = rest.split_at_mut(n);
    let (reward, maze) = rest.split_at_mut(n);
    let (ret, last_ret, reward): (&mut [f32], &mut [f32], &mut [f32]) =
        (bytemuck::cast_slice_mut(ret), bytemuck::cast_slice_mut(last_ret), bytemuck::cast_slice_mut(reward));
    let set = Tables { descs, trans, open };
    let moves = moves(descs, trans);
    assert!(
        !moves.is_empty(),
        "env_step: the transition buffer lacks its move bytes (build it with MazeSet::new)"
    );
    let x = Inputs { p: params, set: &set, moves, actions, env_seed, n };
    let run = |first: usize, mut f: Fields<'_>| {
        let len = f.pos.len();
        if params.k_steps == 1 && params.mode & PARAM_SUPPLIED_ACTIONS != 0 {
            return one_supplied_step(&x, first, &mut f);
        }
        let mut j = 0;
        while j + LANES <= len {
            run_lanes::<LANES>(&x, first + j, &mut f, j);
            j += LANES;
        }
        while j < len {
            run_lanes::<1>(&x, first + j, &mut f, j);
            j += 1;
        }
    };
    // Waking the other threads costs about as much as a few thousand environment steps: small
    // dispatches (one step of a few envs, as a Python VectorEnv.step makes) run on the calling
    // thread, without rayon (whose parallel loops, called from outside its pool, hand the work to
    // a worker and wait for it even when there is one chunk).
    if !splits(n, params.k_steps) {
        return run(0, Fields { pos, t, clock, episodes, goals, flags, ret, last_ret, reward, maze });
    }
    pos.par_chunks_mut(chunk)
        .zip(t.par_chunks_mut(chunk))
        .zip(clock.par_chunks_mut(chunk))
        .zip(episodes.par_chunks_mut(chunk))
        .zip(goals.par_chunks_mut(chunk))
        .zip(flags.par_chunks_mut(chunk))
        .zip(ret.par_chunks_mut(chunk))
        .zip(last_ret.par_chunks_mut(chunk))
        .zip(reward.par_chunks_mut(chunk))
        .zip(maze.par_chunks_mut(chunk))
        .enumerate()
        .for_each(
            |(c, (((((((((pos, t), clock), episodes), goals), flags), ret), last_ret), reward), maze))| {
                run(c * chunk, Fields { pos, t, clock, episodes, goals, flags, ret, last_ret, reward, maze })
            },
        );
}

/// One step with supplied actions of environments `first..first + f.pos.len()`, in place: what a
/// Python `VectorEnv.step` asks for. Lockstep lanes would only add copies in and out for one step
/// (and loads of fields the common case does not touch), so each group of [`LANES`] environments
/// first tries [`plain_group`], the common case of every lane at once; a group with an event (a
/// reset, a goal, the step cap), and the last few environments, go one by one through a lane of
/// one ([`run_lanes`]).
fn one_supplied_step(x: &Inputs<'_>, first: usize, f: &mut Fields<'_>) {
    let Inputs { p, set, moves, actions, .. } = *x;
    let len = f.pos.len();
    let one = if let [one] = set.descs { Some(*one) } else { None };
    let mut j = 0;
    while j + LANES <= len {
        if !plain_group(p, set.descs, moves, one, &actions[first + j..][..LANES], f, j) {
            for g in j..j + LANES {
                run_lanes::<1>(x, first + g, f, g);
            }
        }
        j += LANES;
    }
    for g in j..len {
        run_lanes::<1>(x, first + g, f, g);
    }
}

/// The step of [`LANES`] environments at `f[j..j + LANES]` when none of them has an event: each
/// makes a [`plain_move`], in SIMD lanes. Returns false, changing nothing, when one of them has an
/// event. `one`: the descriptor of every lane when the batch has one maze.
#[inline(always)]
fn plain_group(
    p: &EnvParams,
    descs: &[MazeDesc],
    moves: &[u8],
    one: Option<MazeDesc>,
    actions: &[u32],
    f: &mut Fields<'_>,
    j: usize,
) -> bool {
    fn group<T>(s: &mut [T], j: usize) -> &mut [T; LANES] {
        (&mut s[j..j + LANES]).try_into().expect("lane slice")
    }
    let actions: &[u32; LANES] = actions.try_into().expect("lane slice");
    let a = u32x8::from(*actions) & u32x8::splat(3);
    // Each lane's move bytes start at `trans_offset / 4`; `width` gives the neighbours.
    let (base, width) = match one {
        Some(d) => (u32x8::splat(d.trans_offset >> 2), u32x8::splat(d.width)),
        None => {
            let m: &[u32; LANES] = group(f.maze, j);
            let d = m.map(|m| descs[m as usize]);
            (u32x8::from(d.map(|d| d.trans_offset >> 2)), u32x8::from(d.map(|d| d.width)))
        }
    };
    let (pos, t, flags) = (group(f.pos, j), group(f.t, j), group(f.flags, j));
    let (pos_v, t_v, flags_v) = (u32x8::from(*pos), u32x8::from(*t), u32x8::from(*flags));
    let mi = (base + pos_v).to_array();
    let byte = u32x8::from(mi.map(|i| moves[i as usize] as u32));
    // The byte's bump and goal bits of each lane's action, at bits 0 and MOVE_GOAL_SHIFT.
    let bits = byte >> a;
    let t1 = t_v + u32x8::splat(1);
    // (`any` tests each lane's top bit: a mask, not a bit pattern.)
    let flagged = ((flags_v & u32x8::splat(FLAG_NEEDS_RESET)) | (bits & u32x8::splat(1 << MOVE_GOAL_SHIFT)))
        .simd_ne(u32x8::ZERO);
    if (flagged | t1.simd_ge(u32x8::splat(p.max_steps))).any() {
        return false;
    }
    // plain_move, in lanes; the landing cell as move_target computes it.
    let bump = (bits & u32x8::splat(1)).simd_eq(u32x8::splat(1));
    let step = a.simd_lt(u32x8::splat(2)).select(width, u32x8::splat(1));
    let up = (a & u32x8::splat(1)).simd_eq(u32x8::ZERO);
    let moved = up.select(pos_v - step, pos_v + step);
    let r = f32x8::from_bits(bump).select(f32x8::splat(p.reward_wall), f32x8::splat(p.reward_step));
    *pos = bump.select(pos_v, moved).to_array();
    *t = t1.to_array();
    *flags = (bump & u32x8::splat(FLAG_BUMPED)).to_array();
    let clock = group(f.clock, j);
    *clock = (u32x8::from(*clock) + u32x8::splat(1)).to_array();
    let ret = group(f.ret, j);
    *ret = (f32x8::from(*ret) + r).to_array();
    *group(f.reward, j) = r.to_array();
    true
}

/// The common case of [`step_one`]: a move that neither resets nor ends an episode, from the move
/// byte of the cell `pos` (of a maze `width` wide). Returns the new cell, the reward and the flags.
#[inline(always)]
fn plain_move(byte: u32, pos: u32, action: u32, width: u32, p: &EnvParams) -> (u32, f32, u32) {
    let bump = (byte >> action) & 1 != 0;
    let cell = move_target(byte, pos, action, width);
    (cell, if bump { p.reward_wall } else { p.reward_step }, bump as u32 * FLAG_BUMPED)
}

/// Below this many environment steps in one dispatch, the calling thread takes them all. Handing
/// work to rayon's pool and waiting for it costs 10-15 us on the 2-core VM of docs/performance.md,
/// where one thread takes about 3.5 ns an environment step; one step of 4096 environments took
/// 15-18 us there on the calling thread and 30-36 us through the pool, and the two were level at
/// 16384. Half that keeps machines with more cores (a cheaper split) from waiting long.
pub const SERIAL_STEPS: u64 = 8192;

/// Whether a dispatch of `k_steps` steps of `n_envs` environments splits them across rayon's
/// threads (at least [`SERIAL_STEPS`] environment steps), or runs on the calling thread.
pub fn splits(n_envs: usize, k_steps: u32) -> bool {
    n_envs as u64 * k_steps.max(1) as u64 >= SERIAL_STEPS
}

/// `k_steps` steps of environments `first..first + G` (global ids), held at `f[j..j + G]`.
#[inline(always)]
fn run_lanes<const G: usize>(x: &Inputs<'_>, first: usize, f: &mut Fields<'_>, j: usize) {
    let Inputs { p, set, moves, actions, env_seed, n } = *x;
    // Each lane's seed and stream: the batch's seed and its index, or its own seed (stream 0)
    // under PARAM_ENV_SEEDS. The full step context is built only for a step with an event.
    let own_seeds = p.mode & PARAM_ENV_SEEDS != 0;
    let seed: [u32; G] = std::array::from_fn(|g| if own_seeds { env_seed[first + g] } else { p.seed });
    let stream: [u32; G] =
        std::array::from_fn(|g| if own_seeds { 0 } else { p.stream_offset.wrapping_add((first + g) as u32) });
    let mut maze: [u32; G] = f.maze[j..j + G].try_into().expect("lane slice");
    // Each lane's move bytes (at trans_offset / 4) and width.
    let mut base: [u32; G] = std::array::from_fn(|g| set.descs[maze[g] as usize].trans_offset >> 2);
    let mut width: [u32; G] = std::array::from_fn(|g| set.descs[maze[g] as usize].width);
    let mut pos: [u32; G] = f.pos[j..j + G].try_into().expect("lane slice");
    let mut t: [u32; G] = f.t[j..j + G].try_into().expect("lane slice");
    let mut clock: [u32; G] = f.clock[j..j + G].try_into().expect("lane slice");
    let mut episodes: [u32; G] = f.episodes[j..j + G].try_into().expect("lane slice");
    let mut goals: [u32; G] = f.goals[j..j + G].try_into().expect("lane slice");
    let mut flags: [u32; G] = f.flags[j..j + G].try_into().expect("lane slice");
    let mut ret: [f32; G] = f.ret[j..j + G].try_into().expect("lane slice");
    let mut last_ret: [f32; G] = f.last_ret[j..j + G].try_into().expect("lane slice");
    let mut reward: [f32; G] = f.reward[j..j + G].try_into().expect("lane slice");

    let supplied = p.mode & PARAM_SUPPLIED_ACTIONS != 0;
    let trans = set.trans;
    let mut word = [0u32; G];
    for k in 0..p.k_steps {
        let mut a = [0u32; G];
        for g in 0..G {
            a[g] = if supplied {
                actions[k as usize * n + first + g] & 3
            } else {
                word[g] = refresh_action_word(word[g], k == 0, seed[g], stream[g], clock[g]);
                random_action(word[g], clock[g])
            };
        }
        let mut byte = [0u32; G];
        let mut event = false;
        for g in 0..G {
            byte[g] = moves[(base[g] + pos[g]) as usize] as u32;
            event |= (flags[g] & FLAG_NEEDS_RESET != 0)
                | ((byte[g] >> (MOVE_GOAL_SHIFT + a[g])) & 1 != 0)
                | (t[g].wrapping_add(1) >= p.max_steps);
        }
        if !event {
            // step_one when the move neither resets nor ends an episode.
            for g in 0..G {
                let (cell, r, f) = plain_move(byte[g], pos[g], a[g], width[g], p);
                clock[g] = clock[g].wrapping_add(1);
                pos[g] = cell;
                t[g] += 1;
                reward[g] = r;
                ret[g] += r;
                flags[g] = f;
            }
        } else {
            for g in 0..G {
                let lane_p = EnvParams { seed: seed[g], ..*p };
                let cx =
                    StepCtx { params: &lane_p, descs: set.descs, trans, open: set.open, stream: stream[g] };
                let mut s = EnvLocal {
                    pos: pos[g],
                    t: t[g],
                    clock: clock[g],
                    episodes: episodes[g],
                    goals: goals[g],
                    flags: flags[g],
                    ret: ret[g],
                    last_ret: last_ret[g],
                    reward: reward[g],
                    maze: maze[g],
                };
                step_one(&mut s, a[g], &cx);
                if s.maze != maze[g] {
                    maze[g] = s.maze;
                    base[g] = set.descs[s.maze as usize].trans_offset >> 2;
                    width[g] = set.descs[s.maze as usize].width;
                }
                (pos[g], t[g], clock[g], episodes[g], goals[g]) = (s.pos, s.t, s.clock, s.episodes, s.goals);
                (flags[g], ret[g], last_ret[g], reward[g]) = (s.flags, s.ret, s.last_ret, s.reward);
            }
        }
    }
    f.pos[j..j + G].copy_from_slice(&pos);
    f.t[j..j + G].copy_from_slice(&t);
    f.clock[j..j + G].copy_from_slice(&clock);
    f.episodes[j..j + G].copy_from_slice(&episodes);
    f.goals[j..j + G].copy_from_slice(&goals);
    f.flags[j..j + G].copy_from_slice(&flags);
    f.ret[j..j + G].copy_from_slice(&ret);
    f.last_ret[j..j + G].copy_from_slice(&last_ret);
    f.reward[j..j + G].copy_from_slice(&reward);
    f.maze[j..j + G].copy_from_slice(&maze);
}
