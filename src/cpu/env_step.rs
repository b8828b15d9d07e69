//! CPU mirror of `shaders/env_step.wgsl`: each environment loads its state, takes `k_steps` steps
//! with [`crate::env::step_one`] and stores it back — the kernel's loop, line for line. Rayon runs
//! chunks of environments in parallel; since every draw is keyed by (seed, stream, clock), the
//! result does not depend on the thread count or chunking.

use rayon::prelude::*;

use crate::env::{
    random_action, refresh_action_word, step_one, EnvLocal, EnvState, MazeSet, StepCtx,
    PARAM_SUPPLIED_ACTIONS,
};
use crate::layout::EnvParams;

/// Environments per rayon task: enough to amortise scheduling, few enough to balance 2+ cores.
const CHUNK: usize = 256;
const _: () = assert!(CHUNK % GROUP == 0);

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
    chunks.enumerate().for_each(
        |(c, ((((((((pos, t), clock), episodes), goals), flags), ret), last_ret), reward))| {
            let load = |j: usize| EnvLocal {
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
            let mut local: Vec<EnvLocal> = (0..pos.len()).map(load).collect();
            let base = c * CHUNK;
            let mut groups = local.chunks_exact_mut(GROUP);
            for (g, group) in groups.by_ref().enumerate() {
                let group: &mut [EnvLocal; GROUP] = group.try_into().expect("chunks_exact");
                run_envs(params, set, env_maze, actions, base + g * GROUP, n, group);
            }
            let rest = groups.into_remainder();
            let first = base + pos.len() - rest.len();
            for (j, s) in rest.iter_mut().enumerate() {
                run_envs::<1>(params, set, env_maze, actions, first + j, n, std::array::from_mut(s));
            }
            for (j, s) in local.iter().enumerate() {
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
        },
    );
}

/// Environments stepped side by side by one thread. One environment's step is a chain of
/// dependent loads and float adds; interleaving a few hides that latency (~1.5x here). Each
/// environment still runs exactly the kernel's loop body, so the order changes nothing.
const GROUP: usize = 4;

/// The body of the kernel invocations for environments `first..first + G`: `k_steps` steps each.
#[inline(always)]
fn run_envs<const G: usize>(
    p: &EnvParams,
    set: &MazeSet,
    env_maze: &[u32],
    actions: &[u32],
    first: usize,
    n: usize,
    s: &mut [EnvLocal; G],
) {
    let cx: [StepCtx<'_>; G] = std::array::from_fn(|g| StepCtx {
        params: p,
        desc: &set.descs[env_maze[first + g] as usize],
        trans: &set.trans,
        open: &set.open,
        stream: p.stream_offset.wrapping_add((first + g) as u32),
    });
    let supplied = p.mode & PARAM_SUPPLIED_ACTIONS != 0;
    let mut word = [0u32; G];
    for k in 0..p.k_steps {
        for g in 0..G {
            let a = if supplied {
                actions[k as usize * n + first + g]
            } else {
                word[g] = refresh_action_word(word[g], k == 0, p.seed, cx[g].stream, s[g].clock);
                random_action(word[g], s[g].clock)
            };
            step_one(&mut s[g], a, &cx[g]);
        }
    }
}
