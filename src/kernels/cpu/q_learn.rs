//! CPU mirror of `shaders/q_learn.wgsl`: each agent runs up to `k_steps` steps of
//! [`q_step`] (stopping early once its budget is spent), as one kernel invocation does. Rayon
//! spreads groups of [`LANES`] agents over threads, and a thread steps a group in lockstep in
//! SIMD lanes (`run_group`); a group's tables (20 KiB each on 61x21) stay in cache for its whole
//! run of `k_steps`.
// SYNC: shaders/q_learn.wgsl

use crate::kernels::table::bind::q_learn::Named;
use rayon::prelude::*;

use wide::{f32x8, u32x8};

use super::common::qlearn::{q_step, q_step_drawn, QCtx};
use super::{params, CpuArgs, Tables};
use crate::kernels::layout::{
    AgentParams, AgentState, QParams, DRAW_EXPLORE, DRAW_TIE, ENTRY_BUMP, ENTRY_CELL, EPS_DECAY, EPS_LINEAR,
    EPS_NONE,
};
use crate::rng;

/// The kernel table's entry point: the bindings of `shaders/q_learn.wgsl`, in order.
pub fn run(a: &mut CpuArgs) {
    let Named { params: p, descs, trans, open_cells: open, agents, recip, state, q_table: q, curve } =
        Named::of(&mut a.bufs);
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

/// Agents stepped in lockstep by one thread (see `run_group`): one AVX2 register of 32-bit
/// lanes. Eight tables of 20 KiB (61x21) stay in L2 for a whole dispatch.
pub const LANES: usize = 8;

/// Q rows (16 bytes) in a 64-byte cache line.
const ROWS_PER_LINE: usize = 4;

type U = u32x8;
type F = f32x8;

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
            if let (Ok(st), Ok(ap)) = (st.try_into(), ap.try_into()) {
                run_group(params, set, &ctx, ap, st, q, curve);
                return;
            }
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
        });
}

/// The state of [`LANES`] agents that a lockstep step changes, one register per field.
#[derive(Clone, Copy)]
struct Lanes {
    pos: U,
    t: U,
    clock: U,
    ret: F,
    alpha: F,
    gamma: F,
    eps: F,
    dq: F,
    /// All ones while the agent has episodes left.
    live: U,
}

impl Lanes {
    fn new(st: &[AgentState; LANES]) -> Self {
        let u = |f: fn(&AgentState) -> u32| U::from(std::array::from_fn(|l| f(&st[l])));
        let f = |f: fn(&AgentState) -> f32| F::from(std::array::from_fn(|l| f(&st[l])));
        Self {
            pos: u(|s| s.pos),
            t: u(|s| s.t),
            clock: u(|s| s.clock),
            ret: f(|s| s.ret),
            alpha: f(|s| s.alpha),
            gamma: f(|s| s.gamma),
            eps: f(|s| s.epsilon),
            dq: f(|s| s.dq_sum),
            live: u(|s| if s.done == 0 { u32::MAX } else { 0 }),
        }
    }

    /// Lane `l`'s fields into `s`.
    fn save(&self, l: usize, s: &mut AgentState) {
        (s.pos, s.t, s.clock) = (self.pos.as_array()[l], self.t.as_array()[l], self.clock.as_array()[l]);
        (s.ret, s.alpha, s.gamma) =
            (self.ret.as_array()[l], self.alpha.as_array()[l], self.gamma.as_array()[l]);
        (s.epsilon, s.dq_sum) = (self.eps.as_array()[l], self.dq.as_array()[l]);
    }

    /// Lane `l`'s fields from `s`.
    fn load(&mut self, l: usize, s: &AgentState) {
        (self.pos.as_mut_array()[l], self.t.as_mut_array()[l], self.clock.as_mut_array()[l]) =
            (s.pos, s.t, s.clock);
        (self.ret.as_mut_array()[l], self.alpha.as_mut_array()[l]) = (s.ret, s.alpha);
        (self.gamma.as_mut_array()[l], self.eps.as_mut_array()[l], self.dq.as_mut_array()[l]) =
            (s.gamma, s.epsilon, s.dq_sum);
        self.live.as_mut_array()[l] = if s.done == 0 { u32::MAX } else { 0 };
    }
}

/// A `u32` mask as an `f32` mask (the same bits).
#[inline(always)]
fn fmask(m: U) -> F {
    bytemuck::cast(m)
}

/// An `f32` mask as a `u32` mask.
#[inline(always)]
fn umask(m: F) -> U {
    bytemuck::cast(m)
}

/// The four Q-values of each lane's row `q[at[l]]`, one register per action: one 128-bit load a
/// row and wide's 8x8 transpose (shuffles; the half of it that builds actions 4-7 is dead code).
/// Moving the 32 values one by one was a tenth of a lockstep step's instructions (callgrind).
#[inline(always)]
fn rows(q: &[[f32; 4]], at: &[u32; LANES]) -> [F; 4] {
    let row = |l: usize| {
        let [a, b, c, d] = q[at[l] as usize];
        F::from([a, b, c, d, 0.0, 0.0, 0.0, 0.0])
    };
    let [a0, a1, a2, a3, ..] = F::transpose(std::array::from_fn(row));
    [a0, a1, a2, a3]
}

/// [`max4`](super::common::policy::max4) of each lane: the same compares and selects
/// ([`max2`](super::common::policy::max2)), so the same bits.
#[inline(always)]
fn max4_lanes(q: &[F; 4]) -> F {
    // With AVX, wide's fast_max is `maxps`, which is exactly `a > b ? a : b` (NaN and signed zeros
    // included); the compiler does not turn the compare and select into it by itself.
    #[cfg(target_feature = "avx")]
    let max2 = |a: F, b: F| a.fast_max(b);
    #[cfg(not(target_feature = "avx"))]
    let max2 = |a: F, b: F| a.simd_gt(b).select(a, b);
    max2(max2(q[0], q[1]), max2(q[2], q[3]))
}

/// `below(word, n)` for each `n` a tie can have (1 to 4), from the word alone, so that the choice
/// among them ([`argmax_pick_lanes`]) does not wait on a multiply.
#[inline(always)]
fn tie_picks(word: U) -> [U; 3] {
    [word >> 31u32, word.mul_keep_high(U::splat(3)), word >> 30u32]
}

/// [`argmax_pick`] of each lane, branch-free: the `k`-th tied action, `k = below(tie_word,
/// ties)` (`picks` from [`tie_picks`]), found by counting the tied actions before each one.
#[inline(always)]
fn argmax_pick_lanes(q: &[F; 4], picks: &[U; 3]) -> U {
    let m = max4_lanes(q);
    let one = U::splat(1);
    let tied: [U; 4] = std::array::from_fn(|a| umask(q[a].simd_eq(m)));
    let before1 = tied[0] & one;
    let before2 = before1 + (tied[1] & one);
    let before3 = before2 + (tied[2] & one);
    let ties = before3 + (tied[3] & one);
    // below(w, 1) = 0 (also for no tie at all, which only NaN rows give).
    let k = ties
        .simd_eq(U::splat(2))
        .select(picks[0], ties.simd_eq(U::splat(3)).select(picks[1], ties.simd_eq(U::splat(4)) & picks[2]));
    let pick = |a: usize, b: U| tied[a] & k.simd_eq(b);
    (pick(1, before1) & one) | (pick(2, before2) & U::splat(2)) | (pick(3, before3) & U::splat(3))
}

/// `c as f32` for each lane (round to nearest), from two exact halves.
#[inline(always)]
fn to_f32(c: U) -> F {
    let hi = F::from_i32x8(bytemuck::cast(c >> 16u32));
    let lo = F::from_i32x8(bytemuck::cast(c & U::splat(0xffff)));
    hi * F::splat(65536.0) + lo
}

/// `params.k_steps` steps of the [`LANES`] agents `ap` (states `st`, tables `q` and curves
/// `curve`, agent after agent), in lockstep.
///
/// The lanes' state lives in registers ([`Lanes`]) for the whole dispatch, and a lockstep step is
/// [`q_step_drawn`]'s arithmetic for a move that does not end the episode, op by op in SIMD lanes,
/// in the same order, so the same bits: only each lane's two row reads, its transition read and
/// its one table write are per-lane loads and stores. A lane whose move reaches a goal or the step
/// cap (one step in tens to thousands) takes the step through [`q_step_drawn`] itself, on its
/// [`AgentState`]: its state before the step is saved first, and loaded back after. So the lockstep
/// step sets every lane's fields without masks; only the table write is masked (a lane that
/// commits nothing writes back the value it read). A lane that is done is never saved again.
fn run_group<'a>(
    params: &QParams,
    set: &Tables<'a>,
    ctx: &impl Fn(&'a AgentParams) -> QCtx<'a>,
    ap: &'a [AgentParams; LANES],
    st: &mut [AgentState; LANES],
    q: &mut [[f32; 4]],
    curve: &mut [[u32; 2]],
) {
    let cells = params.cells as usize;
    let curve_len = params.curve_len as usize;
    let trans = set.trans;
    assert!(cells > 0 && q.len() == LANES * cells && !trans.is_empty(), "q_learn: a group's buffers");
    let seed = ap.map(|a| a.seed);
    let stream = ap.map(|a| a.stream);
    let explore_key = rng::LaneKeys::new(seed, stream, DRAW_EXPLORE);
    let tie_key = rng::LaneKeys::new(seed, stream, DRAW_TIE);
    let per_agent = |f: fn(&AgentParams) -> u32| U::from(ap.map(|a| f(&a)));
    let per_agent_f = |f: fn(&AgentParams) -> f32| F::from(ap.map(|a| f(&a)));
    // Indices are clamped into the buffers, which a valid batch never needs (positions are cells of
    // the agent's maze, transition entries name cells of it).
    let q_last = U::splat((q.len() - 1) as u32);
    let trans_last = U::splat((trans.len() - 1) as u32);
    let q_base = U::from(std::array::from_fn(|l| (l * cells) as u32));
    let trans_base = per_agent(|a| a.maze).to_array().map(|m| set.descs[m as usize].trans_offset);
    let trans_base = U::from(trans_base);
    let max_steps = per_agent(|a| a.max_steps);
    let mode = per_agent(|a| a.eps_mode);
    let explores = !mode.simd_eq(U::splat(EPS_NONE));
    let (decay, linear) =
        (fmask(mode.simd_eq(U::splat(EPS_DECAY))), fmask(mode.simd_eq(U::splat(EPS_LINEAR))));
    let (eps0, eps_param, eps_min) =
        (per_agent_f(|a| a.epsilon), per_agent_f(|a| a.eps_param), per_agent_f(|a| a.eps_min));
    let (reward_step, reward_wall) = (F::splat(params.reward_step), F::splat(params.reward_wall));
    let one = U::splat(1);

    // The tables come in from DRAM at the start of a dispatch when the batch's tables outgrow the
    // caches (4096 agents on 61x21: 84 MB). A sequential pass over them, one read a cache line,
    // streams them in at the memory's bandwidth, where the steps would fetch them one random miss
    // at a time. Only when the dispatch is long enough to touch as many lines as the pass reads:
    // on a large maze (401x201: 1.3 MB a table) a short dispatch touches a few hundred rows, and
    // streaming whole tables each time cost 96% of the run.
    if params.k_steps as usize * ROWS_PER_LINE >= cells {
        std::hint::black_box(q.iter().step_by(ROWS_PER_LINE).fold(0u32, |acc, row| acc ^ row[0].to_bits()));
    }
    let mut s = Lanes::new(st);
    for _ in 0..params.k_steps {
        if !s.live.any() {
            break;
        }
        let clock = s.clock.to_array();
        let word = U::from(explore_key.hash(clock));
        let tie_word = U::from(tie_key.hash(clock));
        let qi = (q_base + s.pos).min(q_last).to_array();
        let qs = rows(q, &qi);
        let unit = F::from_i32x8(bytemuck::cast(word >> 8u32)) * F::splat(1.0 / 16_777_216.0);
        let explore = explores & umask(unit.simd_lt(s.eps));
        let a = explore.select(word & U::splat(3), argmax_pick_lanes(&qs, &tie_picks(tie_word)));
        let ti = (trans_base + (s.pos << 2u32) + a).min(trans_last).to_array();
        let mut entry = [0; LANES];
        for l in 0..LANES {
            entry[l] = trans[ti[l] as usize];
        }
        let entry = U::from(entry);
        let t1 = s.t + one;
        let goal = (entry >> 31u32).simd_eq(one);
        let event = s.live & (goal | t1.simd_ge(max_steps));
        let commit = s.live & !event;
        // A lane whose episode ends takes the whole step on its AgentState, from the state before
        // the step, saved here; the lanes' fields are then overwritten for every lane alike, and
        // such a lane's are loaded back afterwards. A lane that is done is never saved again (see
        // the end), so what its fields become does not matter.
        let any_event = event.any();
        if any_event {
            for l in (0..LANES).filter(|&l| event.as_array()[l] != 0) {
                s.save(l, &mut st[l]);
            }
        }
        // q_step_drawn for a move that neither reaches a goal nor hits the step cap.
        let next = entry & U::splat(ENTRY_CELL);
        let bump = fmask((entry & U::splat(ENTRY_BUMP)).simd_eq(U::splat(ENTRY_BUMP)));
        let r = bump.select(reward_wall, reward_step);
        let ni = (q_base + next).min(q_last).to_array();
        let max_next = max4_lanes(&rows(q, &ni));
        let is = |b: u32| fmask(a.simd_eq(U::splat(b)));
        let qa = is(0).select(qs[0], is(1).select(qs[1], is(2).select(qs[2], qs[3])));
        let change = s.alpha * ((s.gamma * max_next + r) - qa);
        // A lane that commits nothing writes back the value it read.
        let new = fmask(commit).select(qa + change, qa).to_array();
        let a_l = a.to_array();
        for l in 0..LANES {
            q[qi[l] as usize][(a_l[l] & 3) as usize] = new[l];
        }
        let clock1 = s.clock + one;
        // epsilon_after_step, every schedule, then each lane's.
        let decayed = (s.eps * eps_param).max(eps_min);
        let linear_eps = (eps0 - eps_param * to_f32(clock1)).max(eps_min);
        s.eps = decay.select(decayed, linear.select(linear_eps, s.eps));
        s.dq += change.abs();
        s.ret += r;
        s.t = t1;
        // Every step advances the clock, an episode's last one too: a clock that does not wait
        // for the step's outcome lets the next step's draws start early.
        s.clock = clock1;
        s.pos = next;
        if any_event {
            let (word, tie_word) = (word.to_array(), tie_word.to_array());
            for l in (0..LANES).filter(|&l| event.as_array()[l] != 0) {
                let q = &mut q[l * cells..(l + 1) * cells];
                let curve = &mut curve[l * curve_len..(l + 1) * curve_len];
                q_step_drawn(&mut st[l], q, curve, &ctx(&ap[l]), word[l], tie_word[l]);
                s.load(l, &st[l]);
            }
        }
    }
    for (l, st) in st.iter_mut().enumerate() {
        if s.live.as_array()[l] != 0 {
            s.save(l, st);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::cpu::common::policy::{argmax_pick, max4};

    /// Rows of every tie pattern, signed zeros and NaN among them, and words at the edges.
    fn cases() -> (Vec<[f32; 4]>, Vec<u32>) {
        let mut rows: Vec<[f32; 4]> = (0u32..16)
            .map(|mask| std::array::from_fn(|a| if mask & (1 << a) != 0 { 2.0 } else { 1.0 }))
            .collect();
        rows.extend([
            [0.0, -0.0, 0.0, -0.0],
            [-0.0, 0.0, -0.0, 0.0],
            [f32::NAN, 1.0, 2.0, 2.0],
            [1.0, f32::NAN, 3.0, 3.0],
        ]);
        rows.extend([[2.0, 2.0, f32::NAN, 1.0], [2.0, f32::NAN, 1.0, 1.0], [3.0, f32::NAN, f32::NAN, 1.0]]);
        let words = (0..40u32)
            .map(|i| rng::hash(3, i, 7, 9))
            .chain([0, 1, u32::MAX, 0x8000_0000, 0x5555_5555])
            .collect();
        (rows, words)
    }

    /// The lanes' max and greedy choice against the scalar `max4` and `argmax_pick`, bit for bit,
    /// on every tie pattern and on signed zeros and NaN (where a lane and the scalar tail of a batch
    /// must still agree).
    #[test]
    fn lane_max_and_greedy_pick_equal_the_scalar_rules() {
        let (rows, words) = cases();
        for chunk in rows.chunks(LANES).flat_map(|c| words.chunks(LANES).map(move |w| (c, w))) {
            let (rs, ws) = chunk;
            let row: [[f32; 4]; LANES] = std::array::from_fn(|l| rs[l % rs.len()]);
            let word: [u32; LANES] = std::array::from_fn(|l| ws[l % ws.len()]);
            let q: [F; 4] = std::array::from_fn(|a| F::from(row.map(|r| r[a])));
            let m = max4_lanes(&q).to_array();
            let pick = argmax_pick_lanes(&q, &tie_picks(U::from(word))).to_array();
            for l in 0..LANES {
                assert_eq!(m[l].to_bits(), max4(row[l]).to_bits(), "max4 of {:?}", row[l]);
                assert_eq!(
                    pick[l],
                    argmax_pick(row[l], word[l]),
                    "pick of {:?}, word {:#x}",
                    row[l],
                    word[l]
                );
            }
        }
    }

    #[test]
    fn lane_u32_to_f32_rounds_as_a_cast() {
        let values: Vec<u32> = (0..4000u32)
            .map(|i| rng::hash(1, 2, i, 3))
            .chain([0, 1, 16_777_217, 16_777_219, 0x7fff_ffff, 0x8000_0000, u32::MAX - 64, u32::MAX])
            .collect();
        for c in values.chunks(LANES) {
            let v: [u32; LANES] = std::array::from_fn(|l| c[l % c.len()]);
            let got = to_f32(U::from(v)).to_array();
            for l in 0..LANES {
                assert_eq!(got[l].to_bits(), (v[l] as f32).to_bits(), "{}", v[l]);
            }
        }
    }
}
