//! CPU mirror of `shaders/q_learn.wgsl`: each agent runs up to `k_steps` steps of
//! [`q_step`] (stopping early once its budget is spent), as one kernel invocation does. Rayon
//! spreads agents over threads; an agent's table (20 KiB on 61x21) stays in cache for its whole run
//! of `k_steps`.
// SYNC: shaders/q_learn.wgsl

use rayon::prelude::*;

use super::common::qlearn::{q_step, QCtx};
use super::{params, CpuArgs, Tables};
use crate::kernels::layout::{AgentParams, AgentState, QParams};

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

/// `params.k_steps` steps of every agent. `q` holds `params.cells` `[f32; 4]` per agent and
/// `curve` `params.curve_len` slots per agent, agent-major, as the GPU buffers do.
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
    state
        .par_iter_mut()
        .zip(q.par_chunks_mut(cells))
        .zip(curve.par_chunks_mut(curve_len.max(1)))
        .zip(agents.par_iter())
        .with_min_len(4)
        .for_each(|(((s, q), curve), ap)| {
            let cx = QCtx {
                p: params,
                ap,
                desc: &set.descs[ap.maze as usize],
                trans: set.trans,
                open: set.open,
                recip,
            };
            for _ in 0..params.k_steps {
                if s.done != 0 {
                    break;
                }
                q_step(s, q, curve, &cx);
            }
        });
}
