//! CPU mirror of `shaders/q_learn.wgsl`: each agent runs up to `k_steps` steps of
//! [`q_step`] (stopping early once its budget is spent), as one kernel invocation does. Rayon
//! spreads agents over threads; an agent's table (20 KiB on 61x21) stays in cache for its whole run
//! of `k_steps`.
// SYNC: shaders/q_learn.wgsl

use rayon::prelude::*;

use super::common::qlearn::{q_step, q_step_drawn, QCtx};
use super::{params, CpuArgs, Tables};
use crate::kernels::layout::{AgentParams, AgentState, QParams, DRAW_EXPLORE, DRAW_TIE};
use crate::rng;

/// The kernel table's entry point: the bindings of `shaders/q_learn.wgsl`, in order.
pub fn run(a: &mut CpuArgs) {
    let [p, descs, trans, open, agents, recip, state, q, curve] = &mut a.bufs[..] else {
        unreachable!("q_learn has 9 bindings")
    };
    let p: QParams = params(p);
    let tables = Tables { descs: bytemuck::cast_slice(descs), trans, open };
    q_learn(
        &p,
        &tables,
        bytemuck::cast_slice(agents),
        bytemuck::cast_slice(recip),
        bytemuck::cast_slice_mut(state),
        bytemuck::cast_slice_mut(q),
        bytemuck::cast_slice_mut(curve),
    );
}

/// Agents stepped in lockstep by one thread: their steps' random words are drawn together (SIMD
/// lanes: each word is a chain of eleven dependent multiplies), and their serial chains of loads
/// (Q row, transition, next row) overlap instead of waiting on each other. Eight tables of 20 KiB
/// (61x21) stay in L2.
pub const LANES: usize = 8;

/// `params.k_steps` steps of every agent. `q` holds `params.cells` `[f32; 4]` per agent and
/// `curve` `params.curve_len` slots per agent, agent-major, as the GPU buffers do.
///
/// Each agent's steps are exactly those of [`q_step`] in sequence (the invocation of
/// `shaders/q_learn.wgsl`): agents are independent, so stepping [`LANES`] of them in lockstep
/// changes no bit.
pub fn q_learn(
    params: &QParams,
    set: &Tables<'_>,
    agents: &[AgentParams],
    recip: &[f32],
    state: &mut [AgentState],
    q: &mut [[f32; 4]],
    curve: &mut [[u32; 2]],
) {
    let cells = params.cells as usize;
    let curve_len = params.curve_len as usize;
    debug_assert_eq!(state.len(), agents.len());
    debug_assert_eq!(q.len(), agents.len() * cells);
    debug_assert_eq!(curve.len(), agents.len() * curve_len);
    assert!(curve_len > 0, "q_learn: curve_len is at least 1 (qlearn::batch_data checks)");
    let ctx = |ap| QCtx {
        p: params,
        ap,
        desc: &set.descs[ap.maze as usize],
        trans: set.trans,
        open: set.open,
        recip,
    };
    state
        .par_chunks_mut(LANES)
        .zip(q.par_chunks_mut(cells * LANES))
        .zip(curve.par_chunks_mut(curve_len * LANES))
        .zip(agents.par_chunks(LANES))
        .for_each(|(((st, q), curve), ap)| {
            if st.len() < LANES {
                // The last, partial group: one agent at a time.
                for (((s, q), curve), ap) in
                    st.iter_mut().zip(q.chunks_mut(cells)).zip(curve.chunks_mut(curve_len)).zip(ap)
                {
                    let cx = ctx(ap);
                    for _ in 0..params.k_steps {
                        if s.done != 0 {
                            break;
                        }
                        q_step(s, q, curve, &cx);
                    }
                }
                return;
            }
            let cx: [QCtx<'_>; LANES] = std::array::from_fn(|l| ctx(&ap[l]));
            let seed: [u32; LANES] = std::array::from_fn(|l| ap[l].seed);
            let stream: [u32; LANES] = std::array::from_fn(|l| ap[l].stream);
            let mut qs = q.chunks_mut(cells);
            let q: [&mut [[f32; 4]]; LANES] = std::array::from_fn(|_| qs.next().expect("a full group"));
            let mut cs = curve.chunks_mut(curve_len);
            let curve: [&mut [[u32; 2]]; LANES] = std::array::from_fn(|_| cs.next().expect("a full group"));
            for _ in 0..params.k_steps {
                let clock: [u32; LANES] = std::array::from_fn(|l| st[l].clock);
                let explore = rng::hash_lanes(seed, stream, clock, DRAW_EXPLORE);
                let tie = rng::hash_lanes(seed, stream, clock, DRAW_TIE);
                let mut live = false;
                for l in 0..LANES {
                    if st[l].done == 0 {
                        live = true;
                        q_step_drawn(&mut st[l], q[l], curve[l], &cx[l], explore[l], tie[l]);
                    }
                }
                if !live {
                    break;
                }
            }
        });
}
