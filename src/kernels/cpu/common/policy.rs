//! What both learners share on the device: the contraction barrier [`mulb`], the epsilon
//! schedules, the greedy choices, the greedy walk and the learning-curve slots. Mirror of
//! `shaders/common/policy.wgsl`.
//!
//! How the kernels give the same bits on the CPU and on a GPU:
//!
//! - no fused multiply-add anywhere. Vulkan lets a driver contract `a * b + c` into an fma (naga
//!   never marks SPIR-V `NoContraction`), and lets WGSL's `fma()` itself round twice: llvmpipe does
//!   (measured: `fma(1+2^-12, 1+2^-12, -(1+2^-11))` gives 0 there, 2^-24 fused). So every product
//!   that feeds an add goes through [`mulb`]: in WGSL the product's bits are XORed with a uniform
//!   that is always 0 (the `zero` field of the dispatch parameters), which the compiler cannot see
//!   through, so the product is rounded on its own, as Rust (which never contracts) rounds it;
//! - no division on the device: host-computed reciprocals and slopes instead;
//! - `exp` is a polynomial of [`mulb`] products and adds with bit-exact constants
//!   ([`super::qlearn::exp_neg`]), identical on both sides (WGSL's `exp` only has bounded precision);
//! - min/max only ever see finite numbers (rewards are validated finite).
// SYNC: shaders/common/policy.wgsl

use crate::kernels::layout::{
    MazeDesc, DRAW_TIE, ENTRY_BUMP, ENTRY_CELL, ENTRY_GOAL, EPS_ADAPTIVE, EPS_DECAY, EPS_LINEAR, NEVER,
};
use crate::rng;

/// A product that is rounded on its own, never fused into a following add (see the module docs;
/// the WGSL twin XORs the bits with the runtime zero `params.zero`).
// SYNC: shaders/common/policy.wgsl (mulb)
#[inline(always)]
pub fn mulb(a: f32, b: f32) -> f32 {
    a * b
}

/// Epsilon after one step: the per-step schedules ([`EPS_DECAY`], [`EPS_LINEAR`]); `clock` is the
/// step count after the step, `eps0` the start value.
// SYNC: shaders/common/policy.wgsl (epsilon_after_step)
#[inline(always)]
pub fn epsilon_after_step(eps: f32, eps0: f32, mode: u32, param: f32, min: f32, clock: u32) -> f32 {
    if mode == EPS_DECAY {
        (eps * param).max(min)
    } else if mode == EPS_LINEAR {
        (eps0 - mulb(param, clock as f32)).max(min)
    } else {
        eps
    }
}

/// Epsilon after an episode: the [`EPS_ADAPTIVE`] rule (`rose`: the return rose).
// SYNC: shaders/common/policy.wgsl (epsilon_after_episode)
#[inline(always)]
pub fn epsilon_after_episode(eps: f32, eps0: f32, mode: u32, param: f32, min: f32, rose: bool) -> f32 {
    if mode != EPS_ADAPTIVE {
        eps
    } else if rose {
        (eps * (1.0 - param)).max(min)
    } else {
        (eps + mulb(param, eps0 - eps)).min(eps0)
    }
}

/// `max(max(q0, q1), max(q2, q3))`, with `max(a, b) = if a > b { a } else { b }` ([`max2`]).
#[inline(always)]
pub fn max4(q: [f32; 4]) -> f32 {
    max2(max2(q[0], q[1]), max2(q[2], q[3]))
}

/// `if a > b { a } else { b }`: one compare and a select, which is one SIMD instruction on x86
/// (`maxps`), so the CPU path's SIMD lanes (`kernels/cpu/q_learn.rs`) compute exactly this. It is
/// `f32::max` for every pair of numbers but `+0` against `-0` (it returns `b`); with a NaN it
/// returns `b`. (WGSL's `max` leaves both cases to the implementation, and neither arises: rewards
/// are finite and Q-values start from finite values.)
#[inline(always)]
pub fn max2(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// The first action with the largest value (the greedy path rule).
// SYNC: shaders/common/policy.wgsl (argmax_first)
#[inline(always)]
pub fn argmax_first(q: [f32; 4]) -> u32 {
    let m = max4(q);
    // Selects from the last action back rather than branches: which action is first is
    // unpredictable (a DQN minibatch picks the bootstrap action of 64 states in a row).
    let pick = |c: bool, a: u32, b: u32| std::hint::select_unpredictable(c, a, b);
    pick(q[0] == m, 0, pick(q[1] == m, 1, pick(q[2] == m, 2, 3)))
}

/// The greedy action, ties broken uniformly: the `k`-th of the tied actions (in index order),
/// `k = below(hash(seed, stream, clock, DRAW_TIE), ties)`. The WGSL twin draws the hash only on a
/// tie; here it is always drawn (`below(w, 1)` is 0 for any `w`, so the bits are the same) and
/// [`argmax_pick`] makes the choice without a branch.
// SYNC: shaders/common/policy.wgsl (argmax_tie)
#[inline(always)]
pub fn argmax_tie(q: [f32; 4], seed: u32, stream: u32, clock: u32) -> u32 {
    argmax_pick(q, rng::hash(seed, stream, clock, DRAW_TIE))
}

/// `TIE_PICK[mask * 4 + k]`: the `k`-th set bit of the 4-bit `mask` (0 for `mask == 0`).
const TIE_PICK: [u8; 64] = {
    let mut t = [0u8; 64];
    let mut mask = 0;
    while mask < 16 {
        let (mut k, mut a) = (0, 0);
        while a < 4 {
            if mask & (1 << a) != 0 {
                t[mask * 4 + k] = a as u8;
                k += 1;
            }
            a += 1;
        }
        mask += 1;
    }
    t
};

/// [`argmax_tie`] with its tie word `tie_word = hash(seed, stream, clock, DRAW_TIE)` already
/// drawn (so a batch of agents can draw theirs together), branch-free: the tied actions' mask and
/// `k = below(tie_word, ties)` index a 64-entry table.
#[inline(always)]
pub fn argmax_pick(q: [f32; 4], tie_word: u32) -> u32 {
    let m = max4(q);
    let mask = (q[0] == m) as u32
        | ((q[1] == m) as u32) << 1
        | ((q[2] == m) as u32) << 2
        | ((q[3] == m) as u32) << 3;
    let k = rng::below(tie_word, mask.count_ones().max(1));
    TIE_PICK[(mask * 4 + k) as usize] as u32
}

/// Length of the walk from the maze's start that takes `action(cell)` at each cell, as
/// [`super::qlearn::greedy_len`] measures it (shared by the tabular and the network learners).
#[inline(always)]
pub fn walk_len(desc: &MazeDesc, trans: &[u32], limit: u32, mut action: impl FnMut(u32) -> u32) -> u32 {
    let mut cell = desc.start;
    for i in 0..limit.min(desc.cells) {
        let entry = trans[(desc.trans_offset + cell * 4 + action(cell)) as usize];
        if entry & ENTRY_BUMP != 0 {
            return NEVER;
        }
        if entry & ENTRY_GOAL != 0 {
            return i + 1;
        }
        cell = entry & ENTRY_CELL;
    }
    NEVER
}

/// The learning-curve slot of episode `e` (0-based), or `None` when it is not recorded: episodes
/// below `curve_full` each get a slot, then every `curve_stride`-th one until the curve is full.
// SYNC: shaders/common/policy.wgsl (curve_slot_of)
#[inline(always)]
pub fn curve_slot_of(e: u32, curve_full: u32, curve_stride: u32, curve_len: u32) -> Option<u32> {
    let slot = if e < curve_full {
        e
    } else if (e - curve_full) % curve_stride == 0 {
        curve_full + (e - curve_full) / curve_stride
    } else {
        return None;
    };
    (slot < curve_len).then_some(slot)
}
