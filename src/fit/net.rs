//! The regression network of [`super`] and its full-batch training, `one-hot cell -> h ReLU -> h
//! ReLU -> 4`, on the small-network core ([`crate::nn`]) as the DQN CPU path runs its minibatches:
//! one row of lanes per sample, the layers as register-blocked products over all samples at once,
//! and Adam in blocks of eight lanes. The parameters are laid out as a DQN network's
//! ([`NetLayout`], input-major, one `W1` row per cell).
//!
//! Every sum runs in one fixed order (products of `k` in order; a bias gradient's samples in eight
//! interleaved partial sums reduced in a fixed tree), products and adds are never fused, and one
//! network runs on one thread: the bits depend on the seed and the data only.

use wide::f32x8;

use crate::nn::lanes::{
    copy_lanes, gemm, gemm_xt, lanes, padded, relu8, row_block, transpose_rows, Row, Rows, LANES,
};
use crate::nn::{update, NetLayout, PaddedNet, Step};
use crate::rng;

/// The training data, shared by all networks.
#[derive(Clone, Debug)]
pub(super) struct Data {
    /// Samples (cells; the input of sample `s` is one-hot `s`).
    pub n: usize,
    /// The normalised targets, one row per sample (lanes 0-3, the actions).
    pub t: Rows,
}

/// What training one network produced.
#[derive(Clone, Debug)]
pub(super) struct Trained {
    /// The final network's normalised outputs, one row per sample (lanes 0-3).
    pub out: Rows,
    /// Normalised MSE before the first and after the last update.
    pub loss_first: f64,
    pub loss_last: f64,
    pub params: usize,
    /// The final parameters (for the determinism test).
    #[cfg_attr(not(test), allow(dead_code))]
    pub theta: Vec<f32>,
}

/// Per-sample rows of one pass: both hidden layers after ReLU (the backward pass masks by them:
/// `relu(z) > 0` exactly when `z > 0`), the outputs, and the backward pass's errors and deltas.
struct Passes {
    a1: Rows,
    a2: Rows,
    q: Rows,
    e: Rows,
    d2: Rows,
    d1: Rows,
}

/// Adam (beta1 0.9, beta2 0.999, eps 1e-8), full batch.
const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const ADAM_EPS: f32 = 1e-8;

/// Trains a width-`h` network on `data` for `iterations` full-batch Adam updates of step size
/// `lr` and returns its outputs; weights are drawn from `hash(seed, stream, index, draw)`.
pub(super) fn train(
    data: &Data,
    h: usize,
    iterations: u32,
    lr: f32,
    seed: u32,
    stream: u32,
    draw: u32,
) -> Trained {
    let n = data.n;
    let l = NetLayout::new(n as u32, h as u32);
    let mut theta = init(&l, seed, stream, draw);
    let (mut grad, mut m, mut v) = (vec![0.0f32; l.len], vec![0.0f32; l.len], vec![0.0f32; l.len]);
    let rows = || vec![[0.0f32; crate::nn::HMAX]; n];
    let mut ps = Passes { a1: rows(), a2: rows(), q: rows(), e: rows(), d2: rows(), d1: rows() };
    let mut pn = PaddedNet::default();
    // d(mean of 4 n squared errors)/d(output) = 2 (q - t) / (4 n).
    let scale = (2.0 / (4 * n) as f64) as f32;
    let mut loss_first = f64::NAN;
    for it in 0..iterations {
        pn.load(&theta, &l, 0);
        forward(&theta, &l, &pn, &mut ps);
        let loss = errors(data, scale, &mut ps);
        if it == 0 {
            loss_first = loss;
        }
        backward(&l, &pn, &mut ps, &mut grad);
        let t = f64::from(it) + 1.0;
        // lr / (1 - beta1^t) and 1 / (1 - beta2^t), folded once per update.
        let step = Step::adam(
            (f64::from(lr) / (1.0 - BETA1.powf(t))) as f32,
            (BETA1 as f32, (1.0 - BETA1) as f32),
            (BETA2 as f32, (1.0 - BETA2) as f32),
            ADAM_EPS,
            (1.0 / (1.0 - BETA2.powf(t))) as f32,
        );
        update::<true, true>(&step, &mut theta, &grad, &mut m, &mut v, |g, _| g);
    }
    pn.load(&theta, &l, 0);
    forward(&theta, &l, &pn, &mut ps);
    let loss_last = errors(data, scale, &mut ps);
    if iterations == 0 {
        loss_first = loss_last;
    }
    Trained { out: ps.q, loss_first, loss_last, params: l.len, theta }
}

/// Glorot-uniform weights (fan-in 1 for the one-hot inputs: one input is active), zero biases. The
/// counter of a weight is its index in the layout.
fn init(l: &NetLayout, seed: u32, stream: u32, draw: u32) -> Vec<f32> {
    let mut th = vec![0.0f32; l.len];
    let glorot = |fan_in: usize, fan_out: usize| (6.0 / (fan_in + fan_out) as f64).sqrt();
    let mut fill = |range: std::ops::Range<usize>, limit: f64| {
        for i in range {
            let u = rng::unit_f32(rng::hash(seed, stream, i as u32, draw)) as f64;
            th[i] = ((2.0 * u - 1.0) * limit) as f32;
        }
    };
    fill(l.w1..l.b1, glorot(1, l.h));
    fill(l.w2..l.b2, glorot(l.h, l.h));
    fill(l.w3..l.b3, glorot(l.h, 4));
    th
}

/// The network's pass over every sample: `a1`, `a2` and `q` of `ps`.
fn forward(th: &[f32], l: &NetLayout, pn: &PaddedNet, ps: &mut Passes) {
    let (h, hp) = (l.h, padded(l.h));
    // z1 = b1 + W1's row of the sample's cell.
    for (s, a1) in ps.a1.iter_mut().enumerate() {
        for j in (0..hp).step_by(LANES) {
            let z = lanes(&pn.b1, j) + row_block(th, l.w1 + s * h, h, j);
            a1[j..j + LANES].copy_from_slice(&relu8(z).to_array());
        }
    }
    gemm::<true>(&pn.w2[..h], &ps.a1, &pn.b2, hp, &mut ps.a2);
    gemm::<false>(&pn.w3[..h], &ps.a2, &pn.b3, LANES, &mut ps.q);
}

/// `e = scale (q - t)`; returns the mean squared error of `q`.
fn errors(data: &Data, scale: f32, ps: &mut Passes) -> f64 {
    let mut sum = 0.0f64;
    for o in 0..4 {
        for ((e, q), t) in ps.e.iter_mut().zip(&ps.q).zip(&data.t) {
            let d = q[o] - t[o];
            sum += f64::from(d) * f64::from(d);
            e[o] = scale * d;
        }
    }
    sum / (4 * data.n) as f64
}

/// The gradient of the loss into `g` (laid out by `l`) from the errors `ps.e`.
fn backward(l: &NetLayout, pn: &PaddedNet, ps: &mut Passes, g: &mut [f32]) {
    let (h, hp, n) = (l.h, padded(l.h), ps.e.len());
    let every: Vec<usize> = (0..n).collect();
    let mut t: Rows = vec![[0.0; crate::nn::HMAX]; h.max(4)];
    let mut out: Rows = vec![[0.0; crate::nn::HMAX]; h];
    // W3[k][o] = sum_s a2[s][k] e[s][o]; b3 the errors' sums.
    gemm_xt(&ps.e, &ps.a2, &every, h, LANES, &mut out);
    for (k, row) in out.iter().enumerate() {
        copy_lanes(&mut g[l.w3 + 4 * k..l.w3 + 4 * k + 4], row);
    }
    copy_lanes(&mut g[l.b3..l.b3 + 4], &tree_sums(&ps.e, LANES));
    // d2[s][k] = sum_o W3[k][o] e[s][o] (W3's columns: its rows transposed), where a2 > 0.
    transpose_rows(&pn.w3, h, padded(h), LANES, &mut t[..4]);
    gemm::<false>(&t[..4], &ps.e, &[0.0; crate::nn::HMAX], hp, &mut ps.d2);
    mask(&mut ps.d2, &ps.a2, hp);
    gemm_xt(&ps.d2, &ps.a1, &every, h, hp, &mut out);
    for (k, row) in out.iter().enumerate() {
        copy_lanes(&mut g[l.w2 + k * h..l.w2 + (k + 1) * h], row);
    }
    copy_lanes(&mut g[l.b2..l.b2 + h], &tree_sums(&ps.d2, hp));
    // d1[s][k] = sum_j W2[k][j] d2[s][j], where a1 > 0: W1's gradient, row by row (one-hot).
    transpose_rows(&pn.w2, h, hp, hp, &mut t[..h]);
    gemm::<false>(&t[..h], &ps.d2, &[0.0; crate::nn::HMAX], hp, &mut ps.d1);
    mask(&mut ps.d1, &ps.a1, hp);
    for (s, row) in ps.d1.iter().enumerate() {
        copy_lanes(&mut g[l.w1 + s * h..l.w1 + (s + 1) * h], row);
    }
    copy_lanes(&mut g[l.b1..l.b1 + h], &tree_sums(&ps.d1, hp));
}

/// `d = d where a > 0, else 0`, the ReLU's derivative read off its output `a`, lanes `0..hp`.
fn mask(d: &mut [Row], a: &[Row], hp: usize) {
    for (d, a) in d.iter_mut().zip(a) {
        for j in (0..hp).step_by(LANES) {
            let keep = lanes(a, j).simd_gt(f32x8::ZERO).select(lanes(d, j), f32x8::ZERO);
            d[j..j + LANES].copy_from_slice(&keep.to_array());
        }
    }
}

/// `out[j] = sum_s rows[s][j]` for the lanes `j < hp`: sample `s` adds to the partial sum `s % 8`
/// (in order), and the eight partials are reduced in a fixed tree.
fn tree_sums(rows: &[Row], hp: usize) -> Row {
    let mut out = [0.0; crate::nn::HMAX];
    for j in (0..hp).step_by(LANES) {
        let mut acc = [f32x8::ZERO; 8];
        for (s, row) in rows.iter().enumerate() {
            acc[s % 8] += lanes(row, j);
        }
        let v = ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]));
        out[j..j + LANES].copy_from_slice(&v.to_array());
    }
    out
}
