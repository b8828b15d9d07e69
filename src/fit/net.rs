//! The regression network of [`super`] and its full-batch training: `x -> h ReLU -> h ReLU -> 4`,
//! activations stored feature-major (`[feature][sample]`, samples padded to a multiple of
//! [`CHUNK`]) so that every inner loop runs over samples, whatever the width.
//!
//! Every sum runs in one fixed order (products of `k` in order, then lane partials reduced in a
//! fixed tree), products and adds are never fused, and one network runs on one thread: the bits
//! depend on the seed and the data only.

use super::{Encoding, Optimizer};
use crate::rng;

/// Samples per register block of [`lincomb`]: two 8-lane vectors.
pub(super) const CHUNK: usize = 16;
/// Lanes of the partial sums of [`row_sums`].
const LANES: usize = 8;
/// Widest hidden layer (and so the longest `k` loop of [`lincomb`]).
pub(super) const HMAX: usize = 64;

/// Offsets of the parameter blocks in the flat parameter vector.
#[derive(Clone, Copy, Debug)]
struct Layout {
    /// Inputs: 2 for coordinates; the number of samples for one-hot.
    d: usize,
    h: usize,
    /// Padded samples (one-hot `w1` is stored `[h][np]`).
    np: usize,
    onehot: bool,
    w1: usize,
    b1: usize,
    w2: usize,
    b2: usize,
    w3: usize,
    b3: usize,
    len: usize,
}

impl Layout {
    fn new(encoding: Encoding, n: usize, np: usize, h: usize) -> Self {
        let onehot = encoding == Encoding::OneHot;
        let d = if onehot { n } else { 2 };
        let w1 = 0;
        let b1 = w1 + if onehot { h * np } else { d * h };
        let w2 = b1 + h;
        let b2 = w2 + h * h;
        let w3 = b2 + h;
        let b3 = w3 + h * 4;
        Self { d, h, np, onehot, w1, b1, w2, b2, w3, b3, len: b3 + 4 }
    }

    /// Trainable parameters (without the one-hot padding columns).
    fn params(&self) -> usize {
        self.d * self.h + self.h + self.h * self.h + self.h + self.h * 4 + 4
    }
}

/// The training data, shared by all networks: inputs and targets feature-major, padded with zeros.
#[derive(Clone, Debug)]
pub(super) struct Data {
    pub encoding: Encoding,
    /// Samples.
    pub n: usize,
    /// Samples padded to a multiple of [`CHUNK`].
    pub np: usize,
    /// `[2][np]` coordinates (empty for one-hot).
    pub x: Vec<f32>,
    /// `[4][np]` normalised targets.
    pub t: Vec<f32>,
    /// `[np]`: 1 on the samples the loss fits, 0 on held-out samples and on the padding.
    pub fit: Vec<f32>,
    /// Samples the loss fits (the 1s of `fit`).
    pub n_fit: usize,
}

/// What training one network produced.
#[derive(Clone, Debug)]
pub(super) struct Trained {
    /// `[4][np]` normalised outputs of the final network.
    pub out: Vec<f32>,
    /// Normalised MSE over the fitted samples before the first and after the last update.
    pub loss_first: f64,
    pub loss_last: f64,
    pub params: usize,
    /// The final parameters (for the determinism test).
    #[cfg_attr(not(test), allow(dead_code))]
    pub theta: Vec<f32>,
}

/// Activations. The pre-activations are not kept: `relu(z) > 0` exactly when `z > 0`, so the
/// backward pass masks by the activations (a smaller working set: two networks share this
/// machine's caches).
struct Acts {
    a1: Vec<f32>,
    a2: Vec<f32>,
    q: Vec<f32>,
}

/// Trains a width-`h` network on `data` for `iterations` full-batch updates and returns its
/// outputs; weights are drawn from `hash(seed, stream, index, draw)`.
pub(super) fn train(
    data: &Data,
    h: usize,
    iterations: u32,
    optimizer: Optimizer,
    lr: f32,
    seed: u32,
    stream: u32,
    draw: u32,
) -> Trained {
    let (n, np) = (data.n, data.np);
    debug_assert!(data.n_fit > 0);
    let l = Layout::new(data.encoding, n, np, h);
    let mut theta = init(&l, seed, stream, draw);
    let mut grad = vec![0.0f32; l.len];
    let mut opt = OptState::new(optimizer, l.len);
    let mut acts = Acts { a1: vec![0.0; h * np], a2: vec![0.0; h * np], q: vec![0.0; 4 * np] };
    let mut e = vec![0.0f32; 4 * np];
    let mut d2 = vec![0.0f32; h * np];
    let mut d1 = vec![0.0f32; h * np];
    let mut bt = Vec::with_capacity(np * HMAX);
    // d(mean of 4 n_fit squared errors)/d(output) = 2 (q - t) / (4 n_fit).
    let scale = (2.0 / (4 * data.n_fit) as f64) as f32;
    let mut loss_first = f64::NAN;
    for it in 0..iterations {
        forward(&theta, &l, data, &mut acts);
        let loss = errors(&acts.q, data, scale, &mut e);
        if it == 0 {
            loss_first = loss;
        }
        backward(&theta, &l, data, &acts, &e, &mut d2, &mut d1, &mut bt, &mut grad);
        if l.onehot {
            // The gradient of one-hot w1 ([h][np]) is d1 itself.
            let (w1, rest) = theta.split_at_mut(l.b1);
            opt.step(0, w1, &d1, lr, it);
            opt.step(l.b1, rest, &grad[l.b1..], lr, it);
        } else {
            opt.step(0, &mut theta, &grad, lr, it);
        }
    }
    forward(&theta, &l, data, &mut acts);
    let loss_last = errors(&acts.q, data, scale, &mut e);
    if iterations == 0 {
        loss_first = loss_last;
    }
    Trained { out: acts.q, loss_first, loss_last, params: l.params(), theta }
}

/// Glorot-uniform weights (fan-in 1 for one-hot inputs: one input is active), zero biases. The
/// counter of a weight is its index in the input-major layout `w1 [d][h], b1, w2 [h][h], b2,
/// w3 [h][4], b3`, whatever the padding.
fn init(l: &Layout, seed: u32, stream: u32, draw: u32) -> Vec<f32> {
    let h = l.h;
    let mut th = vec![0.0f32; l.len];
    let glorot = |fan_in: usize, fan_out: usize| (6.0 / (fan_in + fan_out) as f64).sqrt();
    let draw_w = |counter: usize, limit: f64| {
        let u = rng::unit_f32(rng::hash(seed, stream, counter as u32, draw)) as f64;
        ((2.0 * u - 1.0) * limit) as f32
    };
    // Logical offsets (input-major, unpadded) of w2 and w3.
    let (lw2, lw3) = (l.d * h + h, l.d * h + h + h * h + h);
    let lim1 = glorot(if l.onehot { 1 } else { l.d }, h);
    for i in 0..l.d {
        for j in 0..h {
            let w = draw_w(i * h + j, lim1);
            if l.onehot {
                th[l.w1 + j * l.np + i] = w;
            } else {
                th[l.w1 + i * h + j] = w;
            }
        }
    }
    let lim2 = glorot(h, h);
    for k in 0..h * h {
        th[l.w2 + k] = draw_w(lw2 + k, lim2);
    }
    let lim3 = glorot(h, 4);
    for k in 0..h * 4 {
        th[l.w3 + k] = draw_w(lw3 + k, lim3);
    }
    th
}

fn forward(th: &[f32], l: &Layout, data: &Data, a: &mut Acts) {
    let (h, np) = (l.h, l.np);
    if l.onehot {
        // z1[j][n] = b1[j] + w1[j][n]: input n is sample n's one-hot.
        for j in 0..h {
            let b = th[l.b1 + j];
            let w = &th[l.w1 + j * np..l.w1 + (j + 1) * np];
            for (z, &w) in a.a1[j * np..(j + 1) * np].iter_mut().zip(w) {
                *z = b + w;
            }
        }
    } else {
        lincomb(&mut a.a1, h, &th[l.w1..l.b1], 1, h, Some(&th[l.b1..l.w2]), &data.x, l.d, np);
    }
    relu(&mut a.a1);
    lincomb(&mut a.a2, h, &th[l.w2..l.b2], 1, h, Some(&th[l.b2..l.w3]), &a.a1, h, np);
    relu(&mut a.a2);
    lincomb(&mut a.q, 4, &th[l.w3..l.b3], 1, 4, Some(&th[l.b3..l.len]), &a.a2, h, np);
}

/// `e = scale (q - t)` on the fitted samples (0 on held-out ones and the padding); returns their
/// mean squared error.
fn errors(q: &[f32], data: &Data, scale: f32, e: &mut [f32]) -> f64 {
    let (n, np) = (data.n, data.np);
    let mut sum = 0.0f64;
    for o in 0..4 {
        let row = o * np..o * np + n;
        let (q, t, e) = (&q[row.clone()], &data.t[row.clone()], &mut e[row]);
        for (((e, &q), &t), &f) in e.iter_mut().zip(q).zip(t).zip(&data.fit) {
            let d = (q - t) * f;
            sum += f64::from(d) * f64::from(d);
            *e = scale * d;
        }
    }
    sum / (4 * data.n_fit) as f64
}

fn backward(
    th: &[f32],
    l: &Layout,
    data: &Data,
    a: &Acts,
    e: &[f32],
    d2: &mut [f32],
    d1: &mut [f32],
    bt: &mut Vec<f32>,
    g: &mut [f32],
) {
    let (h, np) = (l.h, l.np);
    // Output layer: w3[j][o] at j * 4 + o.
    gram(&a.a2, h, e, 4, np, bt, &mut g[l.w3..l.b3]);
    row_sums(e, np, &mut g[l.b3..l.len]);
    // d2[j] = sum_o w3[j][o] e[o], then the ReLU's mask.
    lincomb(d2, h, &th[l.w3..l.b3], 4, 1, None, e, 4, np);
    mask(d2, &a.a2);
    gram(&a.a1, h, d2, h, np, bt, &mut g[l.w2..l.b2]);
    row_sums(d2, np, &mut g[l.b2..l.w3]);
    // d1[k] = sum_j w2[k][j] d2[j].
    lincomb(d1, h, &th[l.w2..l.b2], h, 1, None, d2, h, np);
    mask(d1, &a.a1);
    // (One-hot w1's gradient is d1 itself: `train` hands it to the optimiser.)
    if !l.onehot {
        gram(&data.x, l.d, d1, h, np, bt, &mut g[l.w1..l.b1]);
    }
    row_sums(d1, np, &mut g[l.b1..l.w2]);
}

/// ReLU in place, as `select(0, z, z > 0)` (so `-0` never leaks out).
#[inline(always)]
fn relu(z: &mut [f32]) {
    for z in z.iter_mut() {
        *z = if *z > 0.0 { *z } else { 0.0 };
    }
}

/// `d *= (a > 0)`, the ReLU's derivative read off its output `a`.
#[inline(always)]
fn mask(d: &mut [f32], a: &[f32]) {
    for (d, &a) in d.iter_mut().zip(a) {
        *d = if a > 0.0 { *d } else { 0.0 };
    }
}

/// `out[r][s] = bias[r] + sum_k coef[r * rs + k * ks] inp[k][s]` for `rows` rows of `np` samples,
/// the sum in order of `k` (`kdim <= HMAX`). Blocks of 4 rows by [`CHUNK`] samples stay in registers
/// across the whole `k` loop.
fn lincomb(
    out: &mut [f32],
    rows: usize,
    coef: &[f32],
    rs: usize,
    ks: usize,
    bias: Option<&[f32]>,
    inp: &[f32],
    kdim: usize,
    np: usize,
) {
    debug_assert!(kdim <= HMAX && np % CHUNK == 0);
    let mut r = 0;
    while r < rows {
        let rb = (rows - r).min(4);
        let out = &mut out[r * np..(r + rb) * np];
        match rb {
            4 => lincomb_block::<4>(out, r, coef, rs, ks, bias, inp, kdim, np),
            3 => lincomb_block::<3>(out, r, coef, rs, ks, bias, inp, kdim, np),
            2 => lincomb_block::<2>(out, r, coef, rs, ks, bias, inp, kdim, np),
            _ => lincomb_block::<1>(out, r, coef, rs, ks, bias, inp, kdim, np),
        }
        r += rb;
    }
}

#[inline(always)]
fn lincomb_block<const RB: usize>(
    out: &mut [f32],
    r0: usize,
    coef: &[f32],
    rs: usize,
    ks: usize,
    bias: Option<&[f32]>,
    inp: &[f32],
    kdim: usize,
    np: usize,
) {
    // This block's coefficients, gathered once: w[k][i] = coef[(r0 + i) rs + k ks].
    let mut w = [[0.0f32; RB]; HMAX];
    for (k, wk) in w.iter_mut().enumerate().take(kdim) {
        for (i, wki) in wk.iter_mut().enumerate() {
            *wki = coef[(r0 + i) * rs + k * ks];
        }
    }
    let mut b = [0.0f32; RB];
    if let Some(bias) = bias {
        b.copy_from_slice(&bias[r0..r0 + RB]);
    }
    let inp = &inp[..kdim * np];
    for c in (0..np).step_by(CHUNK) {
        let mut acc = [[0.0f32; CHUNK]; RB];
        for i in 0..RB {
            acc[i] = [b[i]; CHUNK];
        }
        for (k, wk) in w.iter().enumerate().take(kdim) {
            let x: &[f32; CHUNK] = inp[k * np + c..k * np + c + CHUNK].try_into().expect("CHUNK");
            for i in 0..RB {
                for s in 0..CHUNK {
                    acc[i][s] += wk[i] * x[s];
                }
            }
        }
        for i in 0..RB {
            out[i * np + c..i * np + c + CHUNK].copy_from_slice(&acc[i]);
        }
    }
}

/// `out[r * cols + c] = sum_s a[r][s] b[c][s]` over `np` samples, each sum in order of `s`.
/// `b` is first transposed into `bt` (`[np][cols rounded up to 8]`), so that the products are
/// broadcasts of `a[r][s]` times vectors of `bt[s]`, like [`lincomb`]'s: blocks of 4 rows by 16
/// (or 8) columns stay in registers across the whole `s` loop. (The dot-product form, lanes of `s`
/// reduced at the end, is what LLVM's SLP vectoriser mangles into shuffles: measured 2.3x slower
/// per product than `lincomb`.)
fn gram(a: &[f32], rows: usize, b: &[f32], cols: usize, np: usize, bt: &mut Vec<f32>, out: &mut [f32]) {
    let cp = cols.div_ceil(8) * 8;
    bt.clear();
    bt.resize(np * cp, 0.0);
    // In 8 x 8 tiles (a scalar strided copy took a third of the kernel's time).
    for s0 in (0..np).step_by(8) {
        for c0 in (0..cols).step_by(8) {
            let mut tile = [[0.0f32; 8]; 8];
            for (ci, row) in tile.iter_mut().enumerate().take(cols - c0) {
                let at = (c0 + ci) * np + s0;
                row.copy_from_slice(&b[at..at + 8]);
            }
            for si in 0..8 {
                let dst: &mut [f32; 8] =
                    (&mut bt[(s0 + si) * cp + c0..(s0 + si) * cp + c0 + 8]).try_into().expect("8");
                for ci in 0..8 {
                    dst[ci] = tile[ci][si];
                }
            }
        }
    }
    let mut r = 0;
    while r < rows {
        let rb = (rows - r).min(4);
        let mut c = 0;
        while c < cols {
            let at = (r, c, cols, cp);
            let wide = c + 16 <= cp;
            match (rb, wide) {
                (4, true) => gram_block::<4, 16>(a, bt, np, at, out),
                (4, false) => gram_block::<4, 8>(a, bt, np, at, out),
                (3, true) => gram_block::<3, 16>(a, bt, np, at, out),
                (3, false) => gram_block::<3, 8>(a, bt, np, at, out),
                (2, true) => gram_block::<2, 16>(a, bt, np, at, out),
                (2, false) => gram_block::<2, 8>(a, bt, np, at, out),
                (_, true) => gram_block::<1, 16>(a, bt, np, at, out),
                (_, false) => gram_block::<1, 8>(a, bt, np, at, out),
            }
            c += if wide { 16 } else { 8 };
        }
        r += rb;
    }
}

#[inline(always)]
fn gram_block<const RB: usize, const W: usize>(
    a: &[f32],
    bt: &[f32],
    np: usize,
    (r0, c0, cols, cp): (usize, usize, usize, usize),
    out: &mut [f32],
) {
    let ar: [&[f32]; RB] = std::array::from_fn(|i| &a[(r0 + i) * np..(r0 + i + 1) * np]);
    let bt = &bt[..np * cp];
    let mut acc = [[0.0f32; W]; RB];
    for s in 0..np {
        let y: &[f32; W] = bt[s * cp + c0..s * cp + c0 + W].try_into().expect("W");
        for i in 0..RB {
            let x = ar[i][s];
            for l in 0..W {
                acc[i][l] += x * y[l];
            }
        }
    }
    let w = W.min(cols - c0);
    for i in 0..RB {
        out[(r0 + i) * cols + c0..(r0 + i) * cols + c0 + w].copy_from_slice(&acc[i][..w]);
    }
}

/// `out[r] = sum_s m[r][s]`, for as many rows as `out` has.
fn row_sums(m: &[f32], np: usize, out: &mut [f32]) {
    for (r, o) in out.iter_mut().enumerate() {
        let mut acc = [0.0f32; LANES];
        for chunk in m[r * np..(r + 1) * np].chunks_exact(LANES) {
            for l in 0..LANES {
                acc[l] += chunk[l];
            }
        }
        *o = reduce(&acc);
    }
}

/// The lanes' sum in a fixed tree.
#[inline(always)]
fn reduce(v: &[f32; LANES]) -> f32 {
    ((v[0] + v[4]) + (v[2] + v[6])) + ((v[1] + v[5]) + (v[3] + v[7]))
}

/// Optimiser state, one entry per parameter.
enum OptState {
    /// Full-batch Adam (beta1 0.9, beta2 0.999, eps 1e-8): first and second moments.
    Adam { m: Vec<f32>, v: Vec<f32> },
    /// MATLAB's `trainrp`: per-parameter steps and the previous gradient.
    Rprop { delta: Vec<f32>, prev: Vec<f32> },
}

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const ADAM_EPS: f32 = 1e-8;
/// `trainrp`'s defaults: `delta0`, `delt_inc`, `delt_dec`, `deltamax`.
const RP_DELTA0: f32 = 0.07;
const RP_INC: f32 = 1.2;
const RP_DEC: f32 = 0.5;
const RP_MAX: f32 = 50.0;

impl OptState {
    fn new(optimizer: Optimizer, len: usize) -> Self {
        match optimizer {
            Optimizer::Adam => OptState::Adam { m: vec![0.0; len], v: vec![0.0; len] },
            Optimizer::Rprop => OptState::Rprop { delta: vec![RP_DELTA0; len], prev: vec![0.0; len] },
        }
    }

    /// Update `it` (0-based) of the parameters `th`, which start at index `from`.
    fn step(&mut self, from: usize, th: &mut [f32], g: &[f32], lr: f32, it: u32) {
        let at = from..from + th.len();
        match self {
            OptState::Adam { m, v } => {
                let (m, v) = (&mut m[at.clone()], &mut v[at]);
                let t = f64::from(it) + 1.0;
                // lr / (1 - beta1^t) and 1 / (1 - beta2^t), folded once per update.
                let step = (f64::from(lr) / (1.0 - BETA1.powf(t))) as f32;
                let bc2 = (1.0 / (1.0 - BETA2.powf(t))) as f32;
                let (b1, b2) = (BETA1 as f32, BETA2 as f32);
                let (c1, c2) = ((1.0 - BETA1) as f32, (1.0 - BETA2) as f32);
                for (((p, &g), m), v) in th.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                    *m = flush(b1 * *m + c1 * g);
                    *v = flush(b2 * *v + c2 * (g * g));
                    *p -= step * *m / ((*v * bc2).sqrt() + ADAM_EPS);
                }
            }
            OptState::Rprop { delta, prev } => {
                let (delta, prev) = (&mut delta[at.clone()], &mut prev[at]);
                for (((p, &g), d), gp) in th.iter_mut().zip(g).zip(delta.iter_mut()).zip(prev.iter_mut()) {
                    let gg = g * *gp;
                    let f = if gg > 0.0 {
                        RP_INC
                    } else if gg < 0.0 {
                        RP_DEC
                    } else {
                        1.0
                    };
                    *d = flush((*d * f).min(RP_MAX));
                    let sign = if g > 0.0 {
                        1.0
                    } else if g < 0.0 {
                        -1.0
                    } else {
                        0.0
                    };
                    *p -= sign * *d;
                    *gp = g;
                }
            }
        }
    }
}

/// Subnormals to zero. The moments of a parameter whose gradient stays 0 (a dead ReLU's weights, a
/// one-hot row of a held-out cell) decay geometrically into the subnormal range, where x86
/// arithmetic is ~100 times slower: flushing cut the optimiser's share of one-hot training from 44%
/// to 10% of the run time (perf, the nine paper networks).
#[inline(always)]
fn flush(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE {
        0.0
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocked kernels against plain loops, over every block shape and tail.
    #[test]
    fn kernels_match_plain_loops() {
        let np = 2 * CHUNK;
        let val = |i: usize| ((i * 37 % 101) as f32 - 50.0) / 25.0;
        for rows in 1..=9 {
            for kdim in [1, 2, 4, 7] {
                let inp: Vec<f32> = (0..kdim * np).map(val).collect();
                let coef: Vec<f32> = (0..rows * kdim).map(|i| val(i + 5)).collect();
                let bias: Vec<f32> = (0..rows).map(|i| val(i + 9)).collect();
                let mut out = vec![0.0f32; rows * np];
                lincomb(&mut out, rows, &coef, 1, rows, Some(&bias), &inp, kdim, np);
                let mut g = vec![0.0f32; rows * kdim];
                gram(&out, rows, &inp, kdim, np, &mut Vec::new(), &mut g);
                for r in 0..rows {
                    for s in 0..np {
                        let want: f64 = f64::from(bias[r])
                            + (0..kdim)
                                .map(|k| f64::from(coef[k * rows + r]) * f64::from(inp[k * np + s]))
                                .sum::<f64>();
                        assert!((f64::from(out[r * np + s]) - want).abs() < 1e-4, "lincomb {rows} {kdim}");
                    }
                    for k in 0..kdim {
                        let want: f64 =
                            (0..np).map(|s| f64::from(out[r * np + s]) * f64::from(inp[k * np + s])).sum();
                        assert!((f64::from(g[r * kdim + k]) - want).abs() < 1e-3 * (1.0 + want.abs()));
                    }
                }
            }
        }
    }
}
