//! CPU mirror of `shaders/env_step.wgsl`: each environment loads its state, takes `k_steps` steps
//! with [`crate::env::step_one`] and stores it back — the kernel's loop, line for line. Rayon runs
//! chunks of environments in parallel; since every draw is keyed by (seed, stream, clock), the
//! result does not depend on the thread count or chunking.

use rayon::prelude::*;

use crate::env::{refresh_action_word, random_action, step_one, EnvLocal, EnvState, MazeSet, StepCtx, PARAM_SUPPLIED_ACTIONS};
use crate::layout::EnvParams;

/// Environments per rayon task: enough to amortise scheduling, few enough to balance 2+ cores.
const CHUNK: usize = 256;

/// Runs `params.k_steps` steps of every environment of `state` (all `params.n_envs` of them).
/// `actions` is step-major (`actions[k * n + i]`) when `params.mode` has
/// [`PARAM_SUPPLIED_ACTIONS`], and ignored otherwise.
pub fn env_step(params: &EnvParams, set: &MazeSet, env_maze: &[u32], actions: &[u32], state: &mut EnvState) {
    let n = state.len();
    debug_assert_eq!(n, params.n_envs as usize);
    debug_assert_eq!(env_maze.len(), n);
    let chunks = state
        .pos
        .par_chunks_mut(CHUNK)
        .zip(state.t.par_chunks_mut(CHUNK))
        .zip(state.clock.par_chunks_mut(CHUNK))
        .zip(state.episodes.par_chunks_mut(CHUNK))
        .zip(state.goals.par_chunks_mut(CHUNK))
        .zip(state.flags.par_chunks_mut(CHUNK))
        .zip(state.ret.par_chunks_mut(CHUNK))
        .zip(state.last_ret.par_chunks_mut(CHUNK))
        .zip(state.reward.par_chunks_mut(CHUNK));
    chunks.enumerate().for_each(|(c, ((((((((pos, t), clock), episodes), goals), flags), ret), last_ret), reward))| {
        for j in 0..pos.len() {
            let i = c * CHUNK + j;
            let mut s = EnvLocal {
                pos: pos[j],
                t: t[j],
                clock: clock[j],
                episodes: episodes[j],
                goals: goals[j],
                flags: flags[j],
                ret: ret[j],
                last_ret: last_ret[j],
                reward: reward[j],
            };
            run_env(params, set, env_maze[i], actions, i, n, &mut s);
            pos[j] = s.pos;
            t[j] = s.t;
            clock[j] = s.clock;
            episodes[j] = s.episodes;
            goals[j] = s.goals;
            flags[j] = s.flags;
            ret[j] = s.ret;
            last_ret[j] = s.last_ret;
            reward[j] = s.reward;
        }
    });
}

/// The body of one kernel invocation: `k_steps` steps of environment `i`.
#[inline(always)]
fn run_env(p: &EnvParams, set: &MazeSet, maze: u32, actions: &[u32], i: usize, n: usize, s: &mut EnvLocal) {
    let desc = &set.descs[maze as usize];
    let stream = p.stream_offset.wrapping_add(i as u32);
    let cx = StepCtx { params: p, desc, trans: &set.trans, open: &set.open, stream };
    let supplied = p.mode & PARAM_SUPPLIED_ACTIONS != 0;
    let mut word = 0u32;
    for k in 0..p.k_steps {
        let a = if supplied {
            actions[k as usize * n + i]
        } else {
            word = refresh_action_word(word, k == 0, p.seed, stream, s.clock);
            random_action(word, s.clock)
        };
        step_one(s, a, &cx);
    }
}
