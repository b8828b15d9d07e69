//! The Q-learning step of one agent, the mirror of `shaders/common/qlearn.wgsl`, written so both
//! give the same bits (see [`super::policy`] for the rules: no fused multiply-add, no division,
//! a polynomial `exp`):
//!
//! - no division on the device: `mean|dQ|` multiplies by a host-computed reciprocal table, and the
//!   linear epsilon schedule by a host-computed slope;
//! - `exp` is [`exp_neg`], a polynomial of [`mulb`] products and adds with bit-exact constants.
//!
//! One step, for an agent on cell `s`:
//! 1. `w = hash(seed, stream, clock, DRAW_EXPLORE)`; explore when `unit_f32(w) < epsilon` (never
//!    in mode [`EPS_NONE`]), taking action `w & 3` (the low bits, disjoint from the 24 high bits of
//!    the coin); otherwise the greedy action, ties broken uniformly by
//!    `hash(seed, stream, clock, DRAW_TIE)` ([`argmax_tie`](super::policy::argmax_tie)).
//! 2. Move by the environment rules ([`super::env`]); `target = r` on reaching a goal (terminal),
//!    else `r + gamma * max_a Q(s', a)` (a truncated episode still bootstraps).
//! 3. `Q(s,a) <- Q(s,a) + alpha * (target - Q(s,a))`; `|alpha * (target - Q)|` adds to the
//!    episode's `dq_sum`.
//! 4. Per-step epsilon schedules; at an episode's end the adaptive rules (see [`end_episode`]),
//!    the learning curve, the convergence check, and a same-step reset to the next start.
// SYNC: shaders/common/qlearn.wgsl

use super::env::{episode_start, reward_of};
use super::policy::{
    argmax_first, argmax_pick, curve_slot_of, epsilon_after_episode, epsilon_after_step, max4, mulb, walk_len,
};
use crate::kernels::layout::{
    AgentParams, AgentState, MazeDesc, QParams, DRAW_EXPLORE, DRAW_TIE, ENTRY_CELL, ENTRY_GOAL, EPS_NONE,
    NEVER, PARAM_RANDOM_START,
};
use crate::rng;

// exp_neg constants, as bits so both languages read the same f32.
const LOG2E: u32 = 0x3fb8_aa3b;
const LN2_HI: u32 = 0x3f31_7200;
const LN2_LO: u32 = 0x35bf_be8e;
const C6: u32 = 0x3ab6_0b61; // 1/720
const C5: u32 = 0x3c08_8889; // 1/120
const C4: u32 = 0x3d2a_aaab; // 1/24
const C3: u32 = 0x3e2a_aaab; // 1/6

/// `e^-x` for `x >= 0` (0 for `x >= 87` and for NaN): Cody-Waite reduction by ln 2 and a
/// degree-6 Taylor polynomial in Horner form, every product through [`mulb`]; relative error below
/// 4e-7.
// SYNC: shaders/common/qlearn.wgsl (exp_neg)
#[inline(always)]
pub fn exp_neg(x: f32) -> f32 {
    // Also true for NaN: NaN < 87 is false.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(x < 87.0) {
        return 0.0;
    }
    let y = -x;
    let n = (mulb(y, f32::from_bits(LOG2E)) + 0.5).floor();
    // n * LN2_HI is exact (LN2_HI has 12 significant bits, |n| <= 126).
    let r = mulb(-n, f32::from_bits(LN2_HI)) + y;
    let r = mulb(-n, f32::from_bits(LN2_LO)) + r;
    let mut p = f32::from_bits(C6);
    p = mulb(p, r) + f32::from_bits(C5);
    p = mulb(p, r) + f32::from_bits(C4);
    p = mulb(p, r) + f32::from_bits(C3);
    p = mulb(p, r) + 0.5;
    p = mulb(p, r) + 1.0;
    p = mulb(p, r) + 1.0;
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// Length of the greedy path (first-max actions) from the maze's start to a goal, or [`NEVER`]
/// when it bumps or needs more than `limit` steps. A path longer than the maze has cells must
/// loop, so the walk stops there at the latest (on llvmpipe a loop past 65535 iterations is
/// aborted together with the step loop around it, so the bound matters for correctness too).
// SYNC: shaders/common/qlearn.wgsl (greedy_len)
pub fn greedy_len(q: &[[f32; 4]], desc: &MazeDesc, trans: &[u32], limit: u32) -> u32 {
    walk_len(desc, trans, limit, |cell| argmax_first(q[cell as usize]))
}

/// The learning-curve slot of episode `e` (0-based), or `None` when it is not recorded: episodes
/// below `curve_full` each get a slot, then every `curve_stride`-th one until the curve is full.
#[inline(always)]
pub fn curve_slot(p: &QParams, e: u32) -> Option<u32> {
    curve_slot_of(e, p.curve_full, p.curve_stride, p.curve_len)
}

/// Everything one agent's step reads besides its own state and table.
#[derive(Clone, Copy, Debug)]
pub struct QCtx<'a> {
    /// The dispatch's shared parameters (rewards, mode, check interval, curve layout).
    pub p: &'a QParams,
    /// This agent's own settings (rates, schedules, seed and stream, budget).
    pub ap: &'a AgentParams,
    /// The agent's maze: size, start, BFS shortest path, offsets into `trans` and `open`.
    pub desc: &'a MazeDesc,
    /// Transition entries of every maze of the batch, four per cell (see `ENTRY_*`).
    pub trans: &'a [u32],
    /// Open non-goal cells of every maze (random episode starts draw from them).
    pub open: &'a [u32],
    /// `recip[t] = 1 / t` (host-computed), `t` up to the largest `max_steps`.
    pub recip: &'a [f32],
}

/// One Q-learning step of one agent (see the module docs). `q` is the agent's table, one `[f32; 4]`
/// per cell; `curve` its learning-curve slots, `[steps, return bits]`.
// SYNC: shaders/common/qlearn.wgsl (q_step)
#[inline(always)]
pub fn q_step(s: &mut AgentState, q: &mut [[f32; 4]], curve: &mut [[u32; 2]], cx: &QCtx<'_>) {
    let [word, tie_word] = step_words(cx.ap, s.clock);
    q_step_drawn(s, q, curve, cx, word, tie_word);
}

/// The two random words of the step at `clock`: the explore coin and the tie-breaker.
#[inline(always)]
pub fn step_words(ap: &AgentParams, clock: u32) -> [u32; 2] {
    [rng::hash(ap.seed, ap.stream, clock, DRAW_EXPLORE), rng::hash(ap.seed, ap.stream, clock, DRAW_TIE)]
}

/// [`q_step`] with the step's words ([`step_words`]) already drawn, so that a group of agents
/// stepped in lockstep draws its words together in SIMD lanes (see `kernels/cpu/q_learn.rs`).
#[inline(always)]
pub fn q_step_drawn(
    s: &mut AgentState,
    q: &mut [[f32; 4]],
    curve: &mut [[u32; 2]],
    cx: &QCtx<'_>,
    word: u32,
    tie_word: u32,
) {
    let (p, ap) = (cx.p, cx.ap);
    let cell = s.pos;
    let qs = q[cell as usize];
    let explore = ap.eps_mode != EPS_NONE && rng::unit_f32(word) < s.epsilon;
    // Both candidates, then a select: the explore coin is unpredictable, a branch on it is not.
    let greedy = argmax_pick(qs, tie_word);
    let a = if explore { word & 3 } else { greedy };
    let entry = cx.trans[(cx.desc.trans_offset + cell * 4 + a) as usize];
    let goal = entry & ENTRY_GOAL != 0;
    let r = reward_of(entry, p.reward_goal, p.reward_step, p.reward_wall);
    let next = entry & ENTRY_CELL;
    let t1 = s.t + 1;
    let truncated = !goal && t1 >= ap.max_steps;
    let max_next = if goal { 0.0 } else { max4(q[next as usize]) };
    let target = mulb(s.gamma, max_next) + r;
    let change = mulb(s.alpha, target - qs[a as usize]);
    q[cell as usize][a as usize] = qs[a as usize] + change;
    s.dq_sum += change.abs();
    s.ret += r;
    s.t = t1;
    s.clock = s.clock.wrapping_add(1);
    s.epsilon = epsilon_after_step(s.epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, s.clock);
    if goal && s.first_goal_step == NEVER {
        s.first_goal_step = s.clock;
    }
    if goal || truncated {
        end_episode(s, q, curve, cx, goal);
    } else {
        s.pos = next;
    }
}

/// The end of an episode: learning curve, adaptive alpha/gamma/epsilon, counters, convergence
/// check, budget, and the same-step reset to the next episode's start.
///
/// - alpha: `alpha <- clamp(alpha * exp(-beta * mean|dQ|), alpha_min, 1)`. The paper prints
///   `exp(+beta |dQ|)` while saying alpha decreases as Q stabilises; we use the decreasing form.
/// - gamma: `gamma +/- eta` as the return rose over the previous episode's or not, kept in
///   `[gamma_min, gamma_max]`. The first episode counts as a rise.
/// - epsilon ([`EPS_ADAPTIVE`](crate::kernels::layout::EPS_ADAPTIVE)): see the constant.
// SYNC: shaders/common/qlearn.wgsl (end_episode)
#[inline(never)]
pub fn end_episode(s: &mut AgentState, q: &[[f32; 4]], curve: &mut [[u32; 2]], cx: &QCtx<'_>, goal: bool) {
    let (p, ap) = (cx.p, cx.ap);
    if let Some(slot) = curve_slot(p, s.episodes) {
        curve[slot as usize] = [s.t, s.ret.to_bits()];
    }
    if ap.alpha_beta > 0.0 {
        let mean = s.dq_sum * cx.recip[s.t as usize];
        s.alpha = (s.alpha * exp_neg(ap.alpha_beta * mean)).max(ap.alpha_min).min(1.0);
    }
    let rose = s.ret > s.prev_ret;
    if ap.gamma_eta > 0.0 {
        let g = if rose { s.gamma + ap.gamma_eta } else { s.gamma - ap.gamma_eta };
        s.gamma = g.max(ap.gamma_min).min(ap.gamma_max);
    }
    s.epsilon = epsilon_after_episode(s.epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, rose);
    s.prev_ret = s.ret;
    s.episodes += 1;
    s.goals += goal as u32;
    s.t = 0;
    s.ret = 0.0;
    s.dq_sum = 0.0;
    s.pos = episode_start(cx.open, cx.desc, p.mode & PARAM_RANDOM_START != 0, ap.seed, ap.stream, s.episodes);
    if p.check_every > 0
        && cx.desc.shortest != NEVER
        && s.conv_episode == NEVER
        && s.episodes % p.check_every == 0
    {
        s.greedy_len = greedy_len(q, cx.desc, cx.trans, cx.desc.shortest);
        if s.greedy_len == cx.desc.shortest {
            s.conv_episode = s.episodes;
            s.conv_step = s.clock;
        }
    }
    if s.episodes >= ap.episodes {
        s.done = 1;
        s.greedy_len = greedy_len(q, cx.desc, cx.trans, ap.max_steps);
        // The last episode counts for convergence even between checks.
        if cx.desc.shortest != NEVER && s.conv_episode == NEVER && s.greedy_len == cx.desc.shortest {
            s.conv_episode = s.episodes;
            s.conv_step = s.clock;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::cpu::common::policy::argmax_tie;

    #[test]
    fn exp_neg_is_accurate() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            let x = i as f32 * (87.0 / 200_000.0);
            let want = (-(x as f64)).exp();
            let got = exp_neg(x) as f64;
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 4e-7, "worst relative error {worst:e}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(100.0), 0.0);
        assert_eq!(exp_neg(f32::NAN), 0.0);
    }

    #[test]
    fn argmax_rules() {
        assert_eq!(argmax_first([1.0, 3.0, 3.0, 2.0]), 1);
        assert_eq!(argmax_tie([1.0, 3.0, 0.0, 2.0], 0, 0, 0), 1);
        // Ties: each tied action chosen, never another.
        let mut seen = [0u32; 4];
        for clock in 0..4000 {
            seen[argmax_tie([5.0, 0.0, 5.0, 5.0], 1, 2, clock) as usize] += 1;
        }
        assert_eq!(seen[1], 0);
        for a in [0, 2, 3] {
            assert!((seen[a] as f64 / 4000.0 - 1.0 / 3.0).abs() < 0.03, "{seen:?}");
        }
    }

    /// `argmax_pick` (a table) against the WGSL's loop over the tied actions, for every tie mask.
    #[test]
    fn argmax_pick_is_the_kth_tied_action() {
        for mask in 0u32..16 {
            let q: [f32; 4] = std::array::from_fn(|a| if mask & (1 << a) != 0 { 2.0 } else { 1.0 });
            let tied = if mask == 0 { 15 } else { mask }; // all equal: every action ties
            for w in (0..64u32).map(|i| crate::rng::hash(9, mask, i, 0)).chain([0, u32::MAX]) {
                let mut k = crate::rng::below(w, tied.count_ones());
                let mut want = 0;
                for a in 0..4 {
                    if tied & (1 << a) != 0 {
                        if k == 0 {
                            want = a;
                            break;
                        }
                        k -= 1;
                    }
                }
                assert_eq!(argmax_pick(q, w), want, "mask {mask:04b} word {w:#x}");
            }
        }
    }

    #[test]
    fn curve_slots() {
        let p = QParams { curve_len: 6, curve_full: 3, curve_stride: 4, ..QParams::default() };
        let slots: Vec<Option<u32>> = (0..20).map(|e| curve_slot(&p, e)).collect();
        assert_eq!(&slots[..4], &[Some(0), Some(1), Some(2), Some(3)]);
        assert_eq!(slots[4], None);
        assert_eq!(slots[7], Some(4));
        assert_eq!(slots[11], Some(5));
        assert_eq!(slots[15], None, "curve full");
    }
}
