//! The small-network core: the arithmetic that the DQN kernel's CPU fast path
//! (`kernels/cpu/dqn_train/fast.rs`) and Table 5's supervised fit ([`crate::fit`]) both run on.
//! Per-sample vectors are rows of [`HMAX`] lanes worked in blocks of eight (wide's `f32x8`,
//! [`lanes`]): register-blocked products over a batch of samples, ReLU, padded and masked loads,
//! transposes, and the optimisers ([`update`]: SGD, and Adam with its subnormal flush, [`flush8`]).
//!
//! Every product is rounded on its own before its add (wide's multiplies and adds are separate
//! instructions; nothing here is fused), and every sum runs in one fixed order, documented per
//! function, so that a result's bits depend on its inputs alone: the DQN fast path gets the bits of
//! the kernel's plain mirror (and so of the no-fma WGSL), the fit the same bits on any thread count.

pub mod lanes;

use wide::f32x8;

use lanes::{get8, in_blocks, pad_row, padded, put8, Row, Rows, LANES};

/// Widest hidden layer, and so the lanes of a [`lanes::Row`] (the DQN kernel's `HMAX`).
pub const HMAX: usize = 64;

/// Offsets (in f32s) of the parameters of a network with `d` inputs and `h` hidden neurons.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NetLayout {
    /// Inputs.
    pub d: usize,
    /// Neurons per hidden layer.
    pub h: usize,
    /// `W1[d][h]`, input-major.
    pub w1: usize,
    /// `b1[h]`.
    pub b1: usize,
    /// `W2[h][h]`, input-major.
    pub w2: usize,
    /// `b2[h]`.
    pub b2: usize,
    /// `W3[h][4]`, input-major.
    pub w3: usize,
    /// `b3[4]`.
    pub b3: usize,
    /// Parameters in all.
    pub len: usize,
}

impl NetLayout {
    /// The layout of a network with `d` inputs and `h` neurons per hidden layer.
    // SYNC: shaders/dqn_train.wgsl (net_layout)
    pub fn new(d: u32, h: u32) -> Self {
        let (d, h) = (d as usize, h as usize);
        let b1 = d * h;
        let w2 = b1 + h;
        let b2 = w2 + h * h;
        let w3 = b2 + h;
        let b3 = w3 + 4 * h;
        Self { d, h, w1: 0, b1, w2, b2, w3, b3, len: b3 + 4 }
    }
}

/// A network's dense layers copied into rows of `HMAX` lanes, zero from the layer's width to the
/// next multiple of eight lanes (no pass reads further), so that every register block of a batched
/// pass reads whole rows of this network alone.
#[derive(Clone, Debug)]
pub struct PaddedNet {
    /// `W1`, one row per input (dense encodings only).
    pub w1: Rows,
    pub b1: Row,
    /// `W2`, one row per input neuron.
    pub w2: Rows,
    pub b2: Row,
    /// `W3`, one row per input neuron (four lanes used).
    pub w3: Rows,
    pub b3: Row,
}

impl Default for PaddedNet {
    fn default() -> Self {
        let rows = || vec![[0.0f32; HMAX]; HMAX];
        Self { w1: Vec::new(), b1: [0.0; HMAX], w2: rows(), b2: [0.0; HMAX], w3: rows(), b3: [0.0; HMAX] }
    }
}

impl PaddedNet {
    /// Copies network `th` (laid out by `l`, `d_dense` dense inputs or 0 for one-hot): the rows
    /// of each layer, each zero from its width to the next multiple of eight lanes.
    pub fn load(&mut self, th: &[f32], l: &NetLayout, d_dense: usize) {
        let (h, hp) = (l.h, padded(l.h));
        self.w1.resize(d_dense, [0.0; HMAX]);
        for (k, row) in self.w1.iter_mut().enumerate() {
            pad_row(row, th, l.w1 + k * h, h, hp);
        }
        pad_row(&mut self.b1, th, l.b1, h, hp);
        for (k, row) in self.w2[..h].iter_mut().enumerate() {
            pad_row(row, th, l.w2 + k * h, h, hp);
        }
        pad_row(&mut self.b2, th, l.b2, h, hp);
        for (k, row) in self.w3[..h].iter_mut().enumerate() {
            pad_row(row, th, l.w3 + k * 4, 4, LANES);
        }
        pad_row(&mut self.b3, th, l.b3, 4, LANES);
    }
}

/// Subnormals to zero, in each lane: the rule of the DQN kernel's `flush`
/// (`kernels::cpu::dqn_train::mirror::flush`, which says why). Adam's moments of a weight whose
/// gradient stays 0 (a dead ReLU's, a one-hot row not sampled) decay geometrically into the
/// subnormal range, where every x86 operation on them takes a microcode assist.
#[inline(always)]
pub fn flush8(x: f32x8) -> f32x8 {
    x.abs().simd_lt(f32x8::splat(f32::MIN_POSITIVE)).select(f32x8::ZERO, x)
}

/// The constants of one optimiser step, each in eight lanes. `lr` is the step size of SGD, or
/// Adam's (bias-corrected by the caller for `beta1`).
#[derive(Clone, Copy, Debug)]
pub struct Step {
    lr: f32x8,
    b1: f32x8,
    c1: f32x8,
    b2: f32x8,
    c2: f32x8,
    eps: f32x8,
    bc2: f32x8,
}

impl Step {
    /// SGD: `theta -= lr g`.
    pub fn sgd(lr: f32) -> Self {
        let z = f32x8::ZERO;
        Self { lr: f32x8::splat(lr), b1: z, c1: z, b2: z, c2: z, eps: z, bc2: z }
    }

    /// Adam: `m = flush(b1 m + c1 g)`, `v = flush(b2 v + c2 g^2)`, then `theta -= lr m / (sqrt(v)
    /// + eps)`, or `sqrt(v bc2)` with [`update`]'s `BC2` (the second moment's bias correction as a
    /// factor). `c1` and `c2` are `1 - b1` and `1 - b2` as the caller rounds them.
    pub fn adam(lr: f32, (b1, c1): (f32, f32), (b2, c2): (f32, f32), eps: f32, bc2: f32) -> Self {
        let sp = f32x8::splat;
        Self { lr: sp(lr), b1: sp(b1), c1: sp(c1), b2: sp(b2), c2: sp(c2), eps: sp(eps), bc2: sp(bc2) }
    }
}

/// One optimiser step of the parameters `theta` with gradients `grad` (as long), prepared by
/// `prep(g, theta)` (clipping, weight decay; `|g, _| g` for none): Adam on the moments `m` and `v`
/// when `ADAM` (then as long as `theta`; SGD ignores them), with `v` scaled by the step's `bc2`
/// under the square root when `BC2`. Element-wise, in blocks of eight lanes ([`in_blocks`]): each
/// parameter's new values come from its own old ones alone, in the scalar rule's operations.
#[inline(always)]
pub fn update<const ADAM: bool, const BC2: bool>(
    s: &Step,
    theta: &mut [f32],
    grad: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    prep: impl Fn(f32x8, f32x8) -> f32x8,
) {
    let n = theta.len();
    debug_assert!(grad.len() == n && (!ADAM || (m.len() == n && v.len() == n)));
    // The new weight, m and v of lanes `at..at + len`.
    let step = |(th, m, v): &(&mut [f32], &mut [f32], &mut [f32]), at: usize, len: usize| -> [f32x8; 3] {
        let t = get8(th, at, len);
        let g = prep(get8(grad, at, len), t);
        if ADAM {
            let m = flush8(s.b1 * get8(m, at, len) + s.c1 * g);
            let v = flush8(s.b2 * get8(v, at, len) + s.c2 * (g * g));
            let root = if BC2 { (v * s.bc2).sqrt() } else { v.sqrt() };
            [t - s.lr * m / (root + s.eps), m, v]
        } else {
            [t - s.lr * g, t, t]
        }
    };
    let put =
        |(th, m, v): &mut (&mut [f32], &mut [f32], &mut [f32]), at: usize, len: usize, new: [f32x8; 3]| {
            put8(th, at, len, new[0]);
            if ADAM {
                put8(m, at, len, new[1]);
                put8(v, at, len, new[2]);
            }
        };
    in_blocks(&mut (theta, m, v), n, step, put);
}
