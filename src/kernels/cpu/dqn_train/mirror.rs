//! The plain mirror of `shaders/dqn_train.wgsl`, function for function and loop for loop: each
//! phase between two of the kernel's barriers is one loop over its items (the kernel shares them
//! out among its threads, `for (t = lid; t < n; t += DQN_THREADS)`; here `for t in 0..n`), and
//! each item's sums run in the kernel's order. Items of one phase never read what another writes,
//! so their order does not matter. Its buffers are the agent's own regions (network, replay,
//! curve), so the kernel's `on` and `ro` offsets are 0 here, and barriers have no counterpart.
//!
//! The environment side of a step ([`dqn_step`], [`end_episode`], [`greedy_walk`]) is generic over
//! [`NetOps`], the network arithmetic: [`Workgroup`] (this file) computes it as the kernel does,
//! the fast path ([`super::Scratch`]) with the same bits, and both share the rest of the step.
// SYNC: shaders/dqn_train.wgsl

use super::{episode_maze, next_cell, random_start, DqnCtx, NetOps, REPLAY_WORDS};
use crate::kernels::cpu::common::env::{episode_start, reward_of};
use crate::kernels::cpu::common::policy::{
    argmax_first, argmax_tie, curve_slot_of, epsilon_after_episode, epsilon_after_step, max4, mulb,
};
use crate::kernels::layout::{
    DqnAgentParams, DqnAgentState, DQN_PASSES, DQN_ROWS, DQN_THREADS, DRAW_EXPLORE, DRAW_SAMPLE, ENC_ONEHOT,
    ENTRY_BUMP, ENTRY_CELL, ENTRY_GOAL, ENTRY_LAST, EPS_NONE, FLAG_DOUBLE_Q, FLAG_STOP_CONVERGED, LOSS_HUBER,
    MAX_BATCH, NEVER, OPT_ADAM, PASS_TARGET,
};
use crate::rng;

const B: usize = MAX_BATCH as usize;
const ROWS: usize = DQN_ROWS as usize;
const PASSES: usize = DQN_PASSES as usize;

/// The kernel's workgroup memory (see the WGSL): the passes in flight (`act1`, `act2`, `dz2`, `h`
/// values each, in blocks of four passes: `[(r / 4) * h + k][r % 4]` is row `r`'s neuron `k`),
/// every pass's input and Q-values, and the per-sample values.
#[derive(Clone, Debug)]
pub struct Workgroup {
    act1: Vec<V4>,
    act2: Vec<V4>,
    dz2: Vec<V4>,
    pin: Vec<u32>,
    pq: Vec<f32>,
    samp: [u32; B],
    sact: [u32; B],
    sret: [f32; B],
    sdisc: [f32; B],
    sg: [f32; B],
    sloss: [f32; B],
    sprev: [u32; B],
    snext: [u32; B],
}

impl Default for Workgroup {
    fn default() -> Self {
        Self {
            act1: vec![[0.0; 4]; ROWS / 4],
            act2: vec![[0.0; 4]; ROWS / 4],
            dz2: vec![[0.0; 4]; ROWS / 4],
            pin: vec![0; PASSES],
            pq: vec![0.0; 4 * PASSES],
            samp: [0; B],
            sact: [0; B],
            sret: [0.0; B],
            sdisc: [0.0; B],
            sg: [0.0; B],
            sloss: [0.0; B],
            sprev: [0; B],
            snext: [0; B],
        }
    }
}

impl Workgroup {
    /// Workgroup memory holding the minibatch `samples` (replay indices), as the kernel's
    /// `train_step` leaves it for `minibatch_grad`.
    pub fn with_samples(samples: &[u32]) -> Self {
        let mut wg = Self::default();
        wg.samp[..samples.len()].copy_from_slice(samples);
        wg
    }
}

impl NetOps for Workgroup {
    fn start(&mut self) {}

    fn q(&mut self, net: &[f32], cx: &DqnCtx<'_>, maze: u32, cell: u32) -> [f32; 4] {
        forward_one(self, net, cx, maze, cell)
    }

    fn train_step(&mut self, s: &mut DqnAgentState, net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>) {
        train_step(s, self, net, replay, cx);
    }
}

fn relu(z: f32) -> f32 {
    if z > 0.0 {
        z
    } else {
        0.0
    }
}

fn relu4(z: V4) -> V4 {
    z.map(relu)
}

/// The input of cell `cell` of maze `m` as a pass input (the cell for one-hot, else the feature
/// row's offset).
fn input_of(cx: &DqnCtx<'_>, m: u32, cell: u32) -> u32 {
    let p = cx.p;
    if p.encoding == ENC_ONEHOT {
        return cell;
    }
    (m * p.cells + cell) * p.in_dim
}

/// The network of a pass input: the online one at 0, the target one at `len`.
fn net_of(x: u32, len: usize) -> usize {
    if x & PASS_TARGET != 0 {
        len
    } else {
        0
    }
}

/// Four lanes.
type V4 = [f32; 4];

/// `a * b` lane by lane, each rounded on its own ([`mulb`]).
fn mulb4(a: V4, b: f32) -> V4 {
    a.map(|x| mulb(x, b))
}

fn add4(a: V4, b: V4) -> V4 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

/// `[c(0), c(1), c(2), c(3)]` where `c` reads lane `i`.
fn gather4(c: [usize; 4], f: impl Fn(usize) -> f32) -> V4 {
    c.map(f)
}

/// Indices `i0 .. i0 + 3`, the ones from `n` on replaced by `n - 1` (a tile's last block reads
/// lanes it does not store).
fn lanes4(i0: usize, n: usize) -> [usize; 4] {
    [i0, i0 + 1, i0 + 2, i0 + 3].map(|i| i.min(n - 1))
}

fn net4(net: &[f32], at: usize, c: [usize; 4]) -> V4 {
    gather4(c, |i| net[at + i])
}

/// The network of the passes of a block of four (aligned blocks never mix networks).
fn pass_net(wg: &Workgroup, l: &super::NetLayout, p: usize) -> usize {
    net_of(wg.pin[p], l.len)
}

/// Forward passes `p0 .. p0 + cn` (`p0` a multiple of 4): for each layer, items of 4 x 4 outputs
/// (four passes, four neurons or the four actions), each output summed over its inputs in order.
/// Block `r / 4` of act1/act2 holds passes `p0 + r`, the Q-values go to pq.
// SYNC: shaders/dqn_train.wgsl (forward_passes)
fn forward_passes(wg: &mut Workgroup, net: &[f32], cx: &DqnCtx<'_>, p0: usize, cn: usize) {
    let (p, l) = (cx.p, &cx.l);
    let h = l.h;
    let nj = h.div_ceil(4);
    let nr = cn.div_ceil(4);
    for t in 0..nr * nj {
        let r0 = (t / nj) * 4;
        let j0 = (t % nj) * 4;
        let rc = lanes4(r0, cn);
        let jc = lanes4(j0, h);
        let th = pass_net(wg, l, p0 + r0);
        let bias = net4(net, th + l.b1, jc);
        let mut z = [bias; 4];
        for q in 0..4 {
            let x = (wg.pin[p0 + rc[q]] & !PASS_TARGET) as usize;
            if p.encoding == ENC_ONEHOT {
                z[q] = add4(z[q], net4(net, th + l.w1 + x * h, jc));
            } else {
                for d in 0..p.in_dim as usize {
                    z[q] = add4(z[q], mulb4(net4(net, th + l.w1 + d * h, jc), cx.feat[x + d]));
                }
            }
        }
        for c in 0..4 {
            if j0 + c < h {
                wg.act1[(r0 / 4) * h + j0 + c] = relu4([z[0][c], z[1][c], z[2][c], z[3][c]]);
            }
        }
    }
    for t in 0..nr * nj {
        let r0 = (t / nj) * 4;
        let j0 = (t % nj) * 4;
        let jc = lanes4(j0, h);
        let th = pass_net(wg, l, p0 + r0);
        let bias = net4(net, th + l.b2, jc);
        let mut z = [bias; 4];
        for k in 0..h {
            let w = net4(net, th + l.w2 + k * h, jc);
            let a = wg.act1[(r0 / 4) * h + k];
            for q in 0..4 {
                z[q] = add4(z[q], mulb4(w, a[q]));
            }
        }
        for c in 0..4 {
            if j0 + c < h {
                wg.act2[(r0 / 4) * h + j0 + c] = relu4([z[0][c], z[1][c], z[2][c], z[3][c]]);
            }
        }
    }
    for t in 0..nr {
        let r0 = t * 4;
        let ac = [0, 1, 2, 3];
        let th = pass_net(wg, l, p0 + r0);
        let bias = net4(net, th + l.b3, ac);
        let mut z = [bias; 4];
        for k in 0..h {
            let w = net4(net, th + l.w3 + k * 4, ac);
            let a = wg.act2[t * h + k];
            for q in 0..4 {
                z[q] = add4(z[q], mulb4(w, a[q]));
            }
        }
        for q in 0..4 {
            if r0 + q < cn {
                for c in 0..4 {
                    wg.pq[(p0 + r0 + q) * 4 + c] = z[q][c];
                }
            }
        }
    }
}

/// One forward pass of the online network on cell `cell` of maze `m`: its Q-values.
fn forward_one(wg: &mut Workgroup, net: &[f32], cx: &DqnCtx<'_>, m: u32, cell: u32) -> [f32; 4] {
    wg.pin[0] = input_of(cx, m, cell);
    forward_passes(wg, net, cx, 0, 1);
    [wg.pq[0], wg.pq[1], wg.pq[2], wg.pq[3]]
}

/// Greedy (first-max) path length from the start of maze `m` under the online network, or
/// [`NEVER`] when it bumps or needs more than `limit` steps (at most the maze's cell count).
// SYNC: shaders/dqn_train.wgsl (greedy_walk)
pub fn greedy_walk<A: NetOps>(ops: &mut A, net: &[f32], cx: &DqnCtx<'_>, m: u32, limit: u32) -> u32 {
    let desc = &cx.set.descs[m as usize];
    let mut cell = desc.start;
    let mut len = NEVER;
    let steps = limit.min(desc.cells);
    for i in 0..steps {
        let q = ops.q(net, cx, m, cell);
        let entry = cx.set.trans[(desc.trans_offset + cell * 4 + argmax_first(q)) as usize];
        if entry & ENTRY_BUMP != 0 {
            break;
        }
        if entry & ENTRY_GOAL != 0 {
            len = i + 1;
            break;
        }
        cell = entry & ENTRY_CELL;
    }
    len
}

/// Adam's moments with subnormals flushed to zero. The moments of a weight whose gradient stays 0
/// (a dead ReLU's, a one-hot row never sampled again) decay by `beta` each step, and `m` (beta1
/// 0.9) spends about 150 steps in the subnormal range on its way to 0, where every x86 f32
/// operation that touches it takes a microcode assist (docs/performance.md). GPUs may flush
/// subnormals themselves (WGSL and Vulkan leave it to the driver), so the rule is written out, the
/// same on every path. The step a flushed `m` would have made, `lr_t * m / (sqrt(v) + eps)` with
/// `|m| < 2^-126`, is below the last place of any weight larger than about 1e-20.
// SYNC: shaders/dqn_train.wgsl (flush)
pub fn flush(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE {
        0.0
    } else {
        x
    }
}

/// The optimiser on parameter `i` of the agent's region `net` (online, target, gradient, m, v;
/// `pn` each): clip, weight decay, then SGD or Adam (`lr_t`: Adam's bias-corrected step size).
// SYNC: shaders/dqn_train.wgsl (opt_update)
pub fn opt_update(net: &mut [f32], i: usize, pn: usize, ap: &DqnAgentParams, lr_t: f32) {
    let th = net[i];
    let mut g = net[2 * pn + i];
    if ap.grad_clip > 0.0 {
        g = g.max(-ap.grad_clip).min(ap.grad_clip);
    }
    if ap.weight_decay > 0.0 {
        g += mulb(ap.weight_decay, th);
    }
    if ap.optimizer == OPT_ADAM {
        let m = flush(mulb(ap.beta1, net[3 * pn + i]) + mulb(1.0 - ap.beta1, g));
        let v = flush(mulb(ap.beta2, net[4 * pn + i]) + mulb(1.0 - ap.beta2, g * g));
        net[3 * pn + i] = m;
        net[4 * pn + i] = v;
        net[i] = th - lr_t * m / (v.sqrt() + ap.adam_eps);
    } else {
        net[i] = th - mulb(lr_t, g);
    }
}

/// Sample `i`'s n-step return along the agent's own later transitions (see the module docs of
/// `crate::dqn`), its passes' inputs (slots: see [`minibatch_grad`]), and whether and with what
/// discount its target bootstraps.
// SYNC: shaders/dqn_train.wgsl (td_chain)
fn td_chain(wg: &mut Workgroup, i: usize, cx: &DqnCtx<'_>, replay: &[u32], bp: usize, sp: usize) {
    let (p, ap) = (cx.p, cx.ap);
    let idx = wg.samp[i] as usize;
    let rec = replay[REPLAY_WORDS * idx];
    let a = (rec >> 24) & 3;
    wg.pin[sp + i] = input_of(cx, ap.maze + (replay[REPLAY_WORDS * idx + 1] & ENTRY_CELL), rec & ENTRY_CELL);
    let mut cur = idx;
    let mut y = 0.0f32;
    let mut disc = 1.0f32;
    let mut boot = false;
    let mut next = wg.pin[sp + i];
    for k in 1..=ap.n_step {
        let entry = replay[REPLAY_WORDS * cur + 1];
        let r = reward_of(entry, p.reward_goal, p.reward_step, p.reward_wall);
        y += mulb(disc, r);
        if entry & ENTRY_GOAL != 0 {
            break;
        }
        disc *= ap.gamma;
        let nxt = if cur + 1 == ap.capacity as usize { 0 } else { cur + 1 };
        let chained = k < ap.n_step
            && entry & ENTRY_LAST == 0
            && replay[REPLAY_WORDS * nxt + 2] == replay[REPLAY_WORDS * cur + 2].wrapping_add(1);
        if !chained {
            boot = true;
            let m = ap.maze + (entry & ENTRY_CELL);
            next = input_of(cx, m, next_cell(&cx.set, m, replay[REPLAY_WORDS * cur]));
            break;
        }
        cur = nxt;
    }
    // A sample that does not bootstrap passes its own input (the result is not read).
    wg.pin[i] = next | PASS_TARGET;
    if ap.flags & FLAG_DOUBLE_Q != 0 {
        wg.pin[bp + i] = next;
    }
    wg.sact[i] = a | if boot { 4 } else { 0 };
    wg.sret[i] = y;
    wg.sdisc[i] = disc;
}

fn q_of(wg: &Workgroup, pass: usize) -> [f32; 4] {
    let o = pass * 4;
    [wg.pq[o], wg.pq[o + 1], wg.pq[o + 2], wg.pq[o + 3]]
}

/// Samples `s0 .. s0 + cn`: the TD target (the bootstrap's Q-values are in pq), the error, the
/// loss term and dLoss/dQ(s, a).
// SYNC: shaders/dqn_train.wgsl (sample_errors)
fn sample_errors(wg: &mut Workgroup, cx: &DqnCtx<'_>, s0: usize, cn: usize, bp: usize, sp: usize) {
    let ap = cx.ap;
    for i in s0..s0 + cn {
        let mut y = wg.sret[i];
        if wg.sact[i] & 4 != 0 {
            let tq = q_of(wg, i);
            let qn = if ap.flags & FLAG_DOUBLE_Q != 0 {
                tq[argmax_first(q_of(wg, bp + i)) as usize]
            } else {
                max4(tq)
            };
            y += mulb(wg.sdisc[i], qn);
        }
        let e = wg.pq[(sp + i) * 4 + (wg.sact[i] & 3) as usize] - y;
        if ap.loss == LOSS_HUBER {
            let ae = e.abs();
            wg.sloss[i] = if ae <= ap.huber_delta {
                mulb(0.5 * e, e)
            } else {
                mulb(ap.huber_delta, ae - 0.5 * ap.huber_delta)
            };
            wg.sg[i] = e.max(-ap.huber_delta).min(ap.huber_delta) * ap.inv_batch;
        } else {
            wg.sloss[i] = mulb(e, e);
            wg.sg[i] = (e + e) * ap.inv_batch;
        }
    }
}

/// Row `r`'s neurons `kc` of act2.
fn act2_4(wg: &Workgroup, r: usize, h: usize, kc: [usize; 4]) -> V4 {
    gather4(kc, |k| wg.act2[(r / 4) * h + k][r % 4])
}

/// Four lanes of `v` where `hit`, else +0.
fn keep4(v: V4, hit: [bool; 4]) -> V4 {
    [0, 1, 2, 3].map(|a| if hit[a] { v[a] } else { 0.0 })
}

/// Lane `q` of each of four vectors.
fn lane_of(v: [V4; 4], q: usize) -> V4 {
    [v[0][q], v[1][q], v[2][q], v[3][q]]
}

/// Whether the gradients of W2 and b2 go in tiles of four rows (else one): where that takes no
/// more rounds of the kernel's threads per row of the tiles.
fn w2_rows4(h: usize) -> bool {
    let (nk, th) = (h.div_ceil(4), DQN_THREADS as usize);
    ((h + 4) / 4 * nk).div_ceil(th) * 4 <= ((h + 1) * nk).div_ceil(th)
}

/// The backward pass of samples `s0 .. s0 + cn`, whose passes are rows `a0 .. a0 + cn` of
/// act1/act2 (`a0` a multiple of 4), added to the gradient region (which the first chunk of
/// samples starts from zero): dz2 per (sample, neuron); 4 x 4 tiles of dz1 (samples x neurons);
/// the weight gradients in tiles of one or four rows x four columns, each entry summed over the
/// chunk's samples in order. A sample whose action is not `a`'s adds +0 to `W3[.][a]`'s entries,
/// which changes no sum: one started from +0 never reaches -0.
// SYNC: shaders/dqn_train.wgsl (backward)
fn backward(
    wg: &mut Workgroup,
    net: &mut [f32],
    cx: &DqnCtx<'_>,
    s0: usize,
    cn: usize,
    a0: usize,
    sp: usize,
) {
    let (p, l) = (cx.p, &cx.l);
    let h = l.h;
    let gr = 2 * l.len;
    let first = s0 == 0;
    let nk = h.div_ceil(4);
    let nr = cn.div_ceil(4);
    let ab = a0 / 4;
    let ac = [0, 1, 2, 3];
    for t in 0..cn * h {
        let r = t / h;
        let k = t - r * h;
        let a = (wg.sact[s0 + r] & 3) as usize;
        let z2 = wg.act2[(ab + r / 4) * h + k][r % 4];
        wg.dz2[(r / 4) * h + k][r % 4] = if z2 > 0.0 { net[l.w3 + k * 4 + a] * wg.sg[s0 + r] } else { 0.0 };
    }
    for k in 0..=h {
        let mut acc = if first { [0.0; 4] } else { net4(net, gr + l.w3 + k * 4, ac) };
        let kk = k.min(h - 1);
        for r in (0..cn).step_by(4) {
            let a2 = wg.act2[(ab + r / 4) * h + kk];
            for q in 0..4 {
                if r + q < cn {
                    let g = wg.sg[s0 + r + q];
                    let hit = ac.map(|a| a as u32 == wg.sact[s0 + r + q] & 3);
                    // Row h is b3 (the gradient g itself).
                    let v = if k == h { g } else { mulb(a2[q], g) };
                    acc = add4(acc, keep4([v; 4], hit));
                }
            }
        }
        for a in 0..4 {
            net[gr + l.w3 + k * 4 + a] = acc[a];
        }
    }
    for t in 0..nr * nk {
        let rb = t / nk;
        let k0 = (t % nk) * 4;
        let kc = lanes4(k0, h);
        let mut da = [[0.0f32; 4]; 4];
        for j in 0..h {
            let w = gather4(kc, |k| net[l.w2 + k * h + j]);
            let d = wg.dz2[rb * h + j];
            for q in 0..4 {
                da[q] = add4(da[q], mulb4(w, d[q]));
            }
        }
        for c in 0..4 {
            if k0 + c < h {
                let at = (ab + rb) * h + k0 + c;
                let m = wg.act1[at];
                wg.act2[at] = [0, 1, 2, 3].map(|q| if m[q] > 0.0 { da[q][c] } else { 0.0 });
            }
        }
    }
    let rows4 = w2_rows4(h);
    for t in 0..if rows4 { 0 } else { (h + 1) * nk } {
        let k = t / nk;
        let j0 = (t - k * nk) * 4;
        let jc = lanes4(j0, h);
        let kk = k.min(h - 1);
        let mut acc = if first { [0.0; 4] } else { net4(net, gr + l.w2 + k * h, jc) };
        for r in (0..cn).step_by(4) {
            let o = (r / 4) * h;
            let d4 = jc.map(|j| wg.dz2[o + j]);
            let a1 = wg.act1[(ab + r / 4) * h + kk];
            for q in 0..4 {
                if r + q < cn {
                    let d = lane_of(d4, q);
                    acc = add4(acc, if k == h { d } else { mulb4(d, a1[q]) });
                }
            }
        }
        for e in 0..4 {
            if j0 + e < h {
                net[gr + l.w2 + k * h + j0 + e] = acc[e];
            }
        }
    }
    for t in 0..if rows4 { (h + 4) / 4 * nk } else { 0 } {
        let k0 = (t / nk) * 4;
        let j0 = (t % nk) * 4;
        let kc = lanes4(k0, h + 1);
        let jc = lanes4(j0, h);
        let mut acc = [[0.0f32; 4]; 4];
        for c in 0..4 {
            acc[c] = if first { [0.0; 4] } else { net4(net, gr + l.w2 + kc[c] * h, jc) };
        }
        for r in (0..cn).step_by(4) {
            let o = (r / 4) * h;
            let d4 = jc.map(|j| wg.dz2[o + j]);
            let oa = (ab + r / 4) * h;
            let a1 = kc.map(|k| wg.act1[oa + k.min(h - 1)]);
            for q in 0..4 {
                if r + q < cn {
                    let d = lane_of(d4, q);
                    for c in 0..4 {
                        acc[c] = add4(acc[c], if kc[c] == h { d } else { mulb4(d, a1[c][q]) });
                    }
                }
            }
        }
        for c in 0..4 {
            for e in 0..4 {
                if k0 + c <= h && j0 + e < h {
                    net[gr + l.w2 + (k0 + c) * h + j0 + e] = acc[c][e];
                }
            }
        }
    }
    for t in 0..nk {
        let k0 = t * 4;
        let kc = lanes4(k0, h);
        let mut acc = if first { [0.0; 4] } else { net4(net, gr + l.b1, kc) };
        for r in (0..cn).step_by(4) {
            let o = (ab + r / 4) * h;
            let v4 = kc.map(|k| wg.act2[o + k]);
            for q in 0..4 {
                if r + q < cn {
                    acc = add4(acc, lane_of(v4, q));
                }
            }
        }
        for c in 0..4 {
            if k0 + c < h {
                net[gr + l.b1 + k0 + c] = acc[c];
            }
        }
    }
    for t in 0..if p.encoding == ENC_ONEHOT { cn * nk } else { 0 } {
        let r = t / nk;
        let k0 = (t - r * nk) * 4;
        let kc = lanes4(k0, h);
        let i = s0 + r;
        let prev = wg.sprev[i];
        if prev == NEVER || (prev as usize) < s0 {
            let at = gr + l.w1 + wg.pin[sp + i] as usize * h;
            let mut acc = if prev == NEVER { [0.0; 4] } else { net4(net, at, kc) };
            let mut j = i as u32;
            while j != NEVER && (j as usize) < s0 + cn {
                acc = add4(acc, act2_4(wg, a0 + j as usize - s0, h, kc));
                j = wg.snext[j as usize];
            }
            for c in 0..4 {
                if k0 + c < h {
                    net[at + k0 + c] = acc[c];
                }
            }
        }
    }
    let d_in = p.in_dim as usize;
    let nd = if p.encoding == ENC_ONEHOT { 0 } else { d_in.div_ceil(4) };
    for t in 0..nd * nk {
        let d0 = (t / nk) * 4;
        let k0 = (t % nk) * 4;
        let dc = lanes4(d0, d_in);
        let kc = lanes4(k0, h);
        let mut acc = [[0.0f32; 4]; 4];
        for e in 0..4 {
            acc[e] = if first { [0.0; 4] } else { net4(net, gr + l.w1 + dc[e] * h, kc) };
        }
        for r in 0..cn {
            let x = wg.pin[sp + s0 + r] as usize;
            let dz = act2_4(wg, a0 + r, h, kc);
            for e in 0..4 {
                acc[e] = add4(acc[e], mulb4(dz, cx.feat[x + dc[e]]));
            }
        }
        for e in 0..4 {
            for c in 0..4 {
                if d0 + e < d_in && k0 + c < h {
                    net[gr + l.w1 + (d0 + e) * h + k0 + c] = acc[e][c];
                }
            }
        }
    }
}

/// The slots of the passes of a minibatch of `b` (see the WGSL): the bootstrap states on the
/// target network from 0, for double DQN on the online network from `bp`, then the samples from
/// `sp`, each segment padded to a multiple of four.
fn pass_slots(ap: &DqnAgentParams) -> (usize, usize) {
    let bp = (ap.batch as usize).div_ceil(4) * 4;
    (bp, if ap.flags & FLAG_DOUBLE_Q != 0 { 2 } else { 1 } * bp)
}

/// Passes per chunk of a gradient step's `np` passes: as few chunks as workgroup memory allows
/// (`DQN_ROWS / h` passes, a multiple of 4, each), of equal size (rounded up to a multiple of 4).
// SYNC: shaders/dqn_train.wgsl (chunk_passes)
pub fn chunk_passes(np: usize, h: usize) -> usize {
    let most = ROWS / h / 4 * 4;
    let chunks = np.div_ceil(most);
    np.div_ceil(chunks).div_ceil(4) * 4
}

/// The gradient of the minibatch in `wg` (its replay indices, `samp`) into the gradient region of
/// `net`; returns the summed loss (`inv_batch` times it is the mean).
// SYNC: shaders/dqn_train.wgsl (minibatch_grad)
pub fn minibatch_grad(wg: &mut Workgroup, net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>) -> f32 {
    let (p, ap, l) = (cx.p, cx.ap, &cx.l);
    let h = l.h;
    let b = ap.batch as usize;
    let (bp, sp) = pass_slots(ap);
    for i in 0..bp {
        wg.pin[i] = PASS_TARGET;
        wg.pin[bp + i] = 0;
        wg.pin[sp + i] = 0;
        if i < b {
            td_chain(wg, i, cx, replay, bp, sp);
        }
    }
    for i in 0..if p.encoding == ENC_ONEHOT { b } else { 0 } {
        let x = wg.pin[sp + i];
        let mut prev = NEVER;
        let mut next = NEVER;
        for j in 0..b {
            if wg.pin[sp + j] == x {
                if j < i {
                    prev = j as u32;
                } else if j > i && next == NEVER {
                    next = j as u32;
                }
            }
        }
        wg.sprev[i] = prev;
        wg.snext[i] = next;
    }
    let np = sp + bp;
    let per = chunk_passes(np, h);
    for p0 in (0..np).step_by(per) {
        let p1 = (p0 + per).min(np);
        forward_passes(wg, net, cx, p0, p1 - p0);
        let s0 = p0.max(sp) - sp;
        let cn = (p1.saturating_sub(sp)).min(b).saturating_sub(s0.min(b));
        if p1 > sp && cn > 0 {
            sample_errors(wg, cx, s0, cn, bp, sp);
            backward(wg, net, cx, s0, cn, sp + s0 - p0, sp);
        }
    }
    let mut batch_loss = 0.0f32;
    for i in 0..b {
        batch_loss += wg.sloss[i];
    }
    batch_loss
}

/// The step size of the agent's next gradient step: the scheduled rate (a linear decay to
/// `lr_min`), bias-corrected for Adam (whose running `beta^t` it advances).
// SYNC: shaders/dqn_train.wgsl (train_step)
pub fn step_size(s: &mut DqnAgentState, ap: &DqnAgentParams) -> f32 {
    let lr = (ap.lr - mulb(ap.lr_slope, s.updates as f32)).max(ap.lr_min);
    let mut lr_t = lr;
    if ap.optimizer == OPT_ADAM {
        s.beta1_t *= ap.beta1;
        s.beta2_t *= ap.beta2;
        lr_t = lr * (1.0 - s.beta2_t).sqrt() / (1.0 - s.beta1_t);
    }
    lr_t
}

/// One minibatch gradient step (see the module docs of `crate::dqn` for the rule).
// SYNC: shaders/dqn_train.wgsl (train_step)
fn train_step(s: &mut DqnAgentState, wg: &mut Workgroup, net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>) {
    let (p, ap, l) = (cx.p, cx.ap, cx.l);
    let (h, pn) = (l.h, l.len);
    let n = s.stored.min(ap.capacity);
    let b = ap.batch as usize;
    let onehot = p.encoding == ENC_ONEHOT;
    for i in 0..b {
        wg.samp[i] = rng::below(rng::hash(ap.seed, ap.stream, s.updates, DRAW_SAMPLE + i as u32), n);
    }
    let batch_loss = minibatch_grad(wg, net, replay, cx);
    let dense_from = if onehot { l.b1 } else { 0 };
    let lr_t = step_size(s, ap);
    // Every parameter with a gradient: the dense ones, then (one-hot) each sampled W1 row once.
    for i in dense_from..pn {
        opt_update(net, i, pn, ap, lr_t);
    }
    let (_, sp) = pass_slots(ap);
    for t in 0..if onehot { b * h } else { 0 } {
        let i = t / h;
        if wg.sprev[i] == NEVER {
            opt_update(net, l.w1 + wg.pin[sp + i] as usize * h + (t - i * h), pn, ap, lr_t);
        }
    }
    s.updates = s.updates.wrapping_add(1);
    s.loss_sum += mulb(batch_loss, ap.inv_batch);
    s.ep_updates += 1;
    if ap.target_every > 0 {
        if s.updates % ap.target_every == 0 {
            for i in 0..pn {
                net[pn + i] = net[i];
            }
        }
    } else {
        for i in 0..pn {
            let t = net[pn + i];
            net[pn + i] = t + mulb(ap.tau, net[i] - t);
        }
    }
}

/// The end of an episode: learning curve, adaptive epsilon, counters, the next episode's maze and
/// start, the convergence check.
// SYNC: shaders/dqn_train.wgsl (end_episode)
pub fn end_episode<A: NetOps>(
    s: &mut DqnAgentState,
    ops: &mut A,
    net: &[f32],
    curve: &mut [[u32; 4]],
    cx: &DqnCtx<'_>,
    goal: bool,
) {
    let (p, ap) = (cx.p, cx.ap);
    if let Some(slot) = curve_slot_of(s.episodes, p.curve_full, p.curve_stride, p.curve_len) {
        curve[slot as usize] = [s.t, s.ret.to_bits(), s.loss_sum.to_bits(), s.ep_updates];
    }
    let rose = s.ret > s.prev_ret;
    s.epsilon = epsilon_after_episode(s.epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, rose);
    s.prev_ret = s.ret;
    s.episodes += 1;
    s.goals += goal as u32;
    s.t = 0;
    s.ret = 0.0;
    s.loss_sum = 0.0;
    s.ep_updates = 0;
    s.maze_cur = episode_maze(p.mode, ap, s.episodes);
    let random = random_start(p.mode, s.episodes, ap.fixed_from);
    s.pos = episode_start(
        cx.set.open,
        &cx.set.descs[s.maze_cur as usize],
        random,
        ap.seed,
        ap.stream,
        s.episodes,
    );
    let home = &cx.set.descs[ap.maze as usize];
    if p.check_every > 0
        && ap.maze_count == 1
        && home.shortest != NEVER
        && s.conv_episode == NEVER
        && (s.episodes % p.check_every == 0 || s.episodes >= ap.episodes)
    {
        s.greedy_len = greedy_walk(ops, &net[..cx.l.len], cx, ap.maze, home.shortest);
        if s.greedy_len == home.shortest {
            s.conv_episode = s.episodes;
            s.conv_step = s.clock;
            if ap.flags & FLAG_STOP_CONVERGED != 0 {
                s.done = 1;
            }
        }
    }
    if s.episodes >= ap.episodes {
        s.done = 1;
    }
}

/// One environment step of one agent: act epsilon-greedily on the online network, store the
/// transition, train every `train_every` steps once `learn_start` transitions are stored, and end
/// the episode on a goal or the step cap.
// SYNC: shaders/dqn_train.wgsl (dqn_step)
pub fn dqn_step<A: NetOps>(
    s: &mut DqnAgentState,
    ops: &mut A,
    net: &mut [f32],
    replay: &mut [u32],
    curve: &mut [[u32; 4]],
    cx: &DqnCtx<'_>,
) {
    let (p, ap) = (cx.p, cx.ap);
    let desc = &cx.set.descs[s.maze_cur as usize];
    let cell = s.pos;
    let q = ops.q(&net[..cx.l.len], cx, s.maze_cur, cell);
    let word = rng::hash(ap.seed, ap.stream, s.clock, DRAW_EXPLORE);
    let explore = ap.eps_mode != EPS_NONE && rng::unit_f32(word) < s.epsilon;
    let greedy = argmax_tie(q, ap.seed, ap.stream, s.clock);
    let a = if explore { word & 3 } else { greedy };
    let entry = cx.set.trans[(desc.trans_offset + cell * 4 + a) as usize];
    let goal = entry & ENTRY_GOAL != 0;
    let r = reward_of(entry, p.reward_goal, p.reward_step, p.reward_wall);
    let t1 = s.t + 1;
    let truncated = !goal && t1 >= ap.max_steps;
    let rec = cell | a << 24;
    let slot = if ap.holdout > 0 && s.clock % p.holdout_every == p.holdout_every - 1 {
        s.held += 1;
        ap.capacity + (s.held - 1) % ap.holdout
    } else {
        s.stored += 1;
        (s.stored - 1) % ap.capacity
    };
    let at = REPLAY_WORDS * slot as usize;
    replay[at] = rec;
    replay[at + 1] = (s.maze_cur - ap.maze) | (entry & !ENTRY_CELL) | if truncated { ENTRY_LAST } else { 0 };
    replay[at + 2] = s.clock;
    s.ret += r;
    s.t = t1;
    s.clock = s.clock.wrapping_add(1);
    s.epsilon = epsilon_after_step(s.epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, s.clock);
    if s.stored >= ap.learn_start && s.clock % ap.train_every == 0 {
        for _ in 0..ap.updates_per_step {
            ops.train_step(s, net, replay, cx);
        }
    }
    if goal && s.first_goal_step == NEVER {
        s.first_goal_step = s.clock;
    }
    if goal || truncated {
        end_episode(s, ops, net, curve, cx, goal);
    } else {
        s.pos = entry & ENTRY_CELL;
    }
}

/// The kernel's `main` for one agent: up to `k_steps` environment steps, while it has episodes
/// left.
pub fn agent_steps<A: NetOps>(
    s: &mut DqnAgentState,
    ops: &mut A,
    net: &mut [f32],
    replay: &mut [u32],
    curve: &mut [[u32; 4]],
    cx: &DqnCtx<'_>,
) {
    ops.start();
    for _ in 0..cx.p.k_steps {
        if s.done != 0 {
            break;
        }
        dqn_step(s, ops, net, replay, curve, cx);
    }
}
