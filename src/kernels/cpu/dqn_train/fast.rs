//! The fast path of the DQN kernel on the CPU (see the parent module's docs): the same bits as
//! [`super::mirror`], with less work. A minibatch's forward and backward passes run as small
//! register-blocked matrix products over its samples, the online network passes each distinct
//! input of a minibatch once, and the target network's Q-values are cached per cell until the
//! target network changes (the kernel recomputes them).

use wide::f32x8;

use super::{input, next_cell, Acts, DqnCtx, Input, NetLayout, NetOps, HMAX, REPLAY_WORDS};
use crate::kernels::cpu::common::env::reward_of;
use crate::kernels::cpu::common::policy::{argmax_first, max4, mulb, walk_len};
use crate::kernels::layout::{
    DqnAgentParams, DqnAgentState, DqnParams, DRAW_SAMPLE, ENC_ONEHOT, ENTRY_CELL, ENTRY_GOAL, ENTRY_LAST,
    FLAG_DOUBLE_Q, LOSS_HUBER, MAX_BATCH, OPT_ADAM,
};
use crate::nn::lanes::*;
use crate::nn::{update, PaddedNet, Step};
use crate::rng;

#[inline(always)]
fn relu(z: f32) -> f32 {
    if z > 0.0 {
        z
    } else {
        0.0
    }
}

/// One forward pass of the network `th` (laid out by `l`) on input `x`.
// SYNC: shaders/dqn_train.wgsl (forward)
#[inline(always)]
pub fn forward(th: &[f32], l: &NetLayout, x: Input<'_>, acts: &mut Acts) {
    let h = l.h;
    let z1 = &mut acts.z1[..h];
    match x {
        Input::OneHot(c) => {
            let row = &th[l.w1 + c * h..l.w1 + (c + 1) * h];
            for ((z, &b), &w) in z1.iter_mut().zip(&th[l.b1..l.b1 + h]).zip(row) {
                *z = b + w;
            }
        }
        Input::Dense(x) => affine(&th[l.w1..], h, x, &th[l.b1..], z1),
    }
    for j in 0..h {
        acts.a1[j] = relu(acts.z1[j]);
    }
    affine(&th[l.w2..], h, &acts.a1[..h], &th[l.b2..], &mut acts.z2[..h]);
    for j in 0..h {
        acts.a2[j] = relu(acts.z2[j]);
    }
    affine(&th[l.w3..], 4, &acts.a2[..h], &th[l.b3..], &mut acts.q);
}

/// Activations of a batch of forward passes, one row per sample: the input (dense encodings),
/// both hidden layers after ReLU, and the four Q-values. The backward pass needs no
/// pre-activations: `relu(z) > 0` exactly when `z > 0`.
#[derive(Clone, Debug)]
struct BatchActs {
    x: Rows,
    a1: Rows,
    a2: Rows,
    q: Rows,
}

impl BatchActs {
    fn new(b: usize) -> Self {
        let rows = || vec![[0.0f32; HMAX]; b];
        Self { x: rows(), a1: rows(), a2: rows(), q: rows() }
    }
}

/// Which slots were marked in the current generation: a set emptied in O(1) by starting a new
/// generation (the one-hot rows updated in a gradient step, the cells the target cache holds).
#[derive(Clone, Debug)]
struct Stamps {
    /// The generation each slot was last marked in.
    stamp: Vec<u32>,
    generation: u32,
}

impl Default for Stamps {
    fn default() -> Self {
        Self { stamp: Vec::new(), generation: 1 }
    }
}

impl Stamps {
    /// Unmarks every slot.
    fn clear(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.fill(0);
            self.generation = 1;
        }
    }

    /// Room for `len` slots (new ones unmarked).
    fn reserve(&mut self, len: usize) {
        if self.stamp.len() < len {
            self.stamp.resize(len, 0);
        }
    }

    /// The stamps and the current generation, for a loop that marks many slots: `stamp[slot] !=
    /// generation` is unmarked; marking is `stamp[slot] = generation` (through a plain slice the
    /// compiler keeps both in registers).
    fn slots(&mut self) -> (&mut [u32], u32) {
        (&mut self.stamp, self.generation)
    }

    /// Marks `slot`; whether it was unmarked.
    fn mark(&mut self, slot: usize) -> bool {
        let fresh = self.stamp[slot] != self.generation;
        self.stamp[slot] = self.generation;
        fresh
    }
}

/// The target network's Q-values of the cells bootstrapped from so far (the marked slots), valid
/// until the target network changes. A pass of the same network on the same input gives the same
/// bits whatever else is in its batch, so a cached row is exactly what a new pass would give.
#[derive(Clone, Debug, Default)]
struct TargetCache {
    q: Vec<[f32; 4]>,
    held: Stamps,
}

/// Per-agent scratch memory (the GPU's workgroup memory, plus per-sample activations: the CPU
/// runs a minibatch's forward and backward passes as small matrix products, and accumulates each
/// gradient entry over the samples in one pass; every entry still sees its sums in the kernel's
/// order). One per thread, reused from agent to agent.
///
/// It caches the target network's Q-values: after changing an agent's target network, or
/// before using the scratch for another agent, call [`Scratch::forget_target`].
#[derive(Clone, Debug)]
pub struct Scratch {
    acts: Acts,
    /// Replay indices of the minibatch in flight.
    pub cells: Vec<u32>,
    /// The online and the target network, padded (see [`PaddedNet`]).
    online: PaddedNet,
    target: PaddedNet,
    /// `W2` transposed (row `j`, lane `k`: `W2[k][j]`) and `W3`'s columns (row `a`, lane `k`), for
    /// the backward pass.
    w2t: Rows,
    w3t: [Row; 4],
    /// The one-hot `W1` rows sampled in this gradient step, each once, in order of first sample.
    rows: Vec<usize>,
    /// The target network's passes over the bootstrap states missing from `cache`.
    boot: BatchActs,
    cache: TargetCache,
    dz2: Rows,
    da1: Rows,
    dz1: Rows,
    /// The `W2` gradient (row `k`, lane `j`).
    g2: Rows,
    /// Per sample: the action, the input (one-hot cell, or the feature row's offset), the
    /// partial n-step return and its discount, and which bootstrap row (if any) completes it.
    act: Vec<usize>,
    at: Vec<usize>,
    ret: Vec<f32>,
    disc: Vec<f32>,
    boot_of: Vec<Option<usize>>,
    /// (maze, cell) of the online passes (samples, then bootstrap states), of the bootstrap
    /// states, and of the cache misses among them (with their cache slots).
    inputs: Vec<(u32, u32)>,
    boot_inputs: Vec<(u32, u32)>,
    miss_inputs: Vec<(u32, u32)>,
    miss_slots: Vec<usize>,
    /// The target Q-values of each bootstrap state.
    boot_q: Vec<[f32; 4]>,
    /// The one-hot `W1` rows seen so far in this gradient step (see `rows`).
    rows_done: Stamps,
    /// The online passes' distinct inputs (`uniq`, each once, passed into `uniq_acts`), which of
    /// them each pass is (`pass_of`), and the first pass of each input slot (`first`, `seen`).
    uniq: Vec<(u32, u32)>,
    uniq_acts: BatchActs,
    pass_of: Vec<usize>,
    first: Vec<usize>,
    seen: Stamps,
}

impl Default for Scratch {
    fn default() -> Self {
        let b = MAX_BATCH as usize;
        let rows = |n: usize| vec![[0.0f32; HMAX]; n];
        Self {
            acts: Acts::default(),
            cells: Vec::with_capacity(b),
            online: PaddedNet::default(),
            target: PaddedNet::default(),
            w2t: rows(HMAX),
            w3t: [[0.0; HMAX]; 4],
            rows: Vec::with_capacity(b),
            boot: BatchActs::new(b),
            cache: TargetCache::default(),
            dz2: rows(b),
            da1: rows(b),
            dz1: rows(b),
            g2: rows(HMAX),
            act: vec![0; b],
            at: vec![0; b],
            ret: vec![0.0; b],
            disc: vec![0.0; b],
            boot_of: vec![None; b],
            inputs: Vec::with_capacity(2 * b),
            boot_inputs: Vec::with_capacity(b),
            miss_inputs: Vec::with_capacity(b),
            miss_slots: Vec::with_capacity(b),
            boot_q: Vec::with_capacity(b),
            rows_done: Stamps::default(),
            uniq: Vec::with_capacity(2 * b),
            uniq_acts: BatchActs::new(2 * b),
            pass_of: Vec::with_capacity(2 * b),
            first: Vec::new(),
            seen: Stamps::default(),
        }
    }
}

impl Scratch {
    /// Drops the cached target-network Q-values (see [`Scratch`]).
    pub fn forget_target(&mut self) {
        self.cache.held.clear();
    }
}

/// [`forward`] of the padded network `pn` (`th` for the one-hot `W1` rows) for a batch of inputs
/// `(maze, cell)`, into `ba` (rows `0..inputs.len()`).
fn forward_batch(
    pn: &PaddedNet,
    th: &[f32],
    l: &NetLayout,
    p: &DqnParams,
    feat: &[f32],
    inputs: &[(u32, u32)],
    ba: &mut BatchActs,
) {
    let (h, n) = (l.h, inputs.len());
    if n == 0 {
        return;
    }
    let hp = padded(h);
    if p.encoding == ENC_ONEHOT {
        for (a1, &(_, cell)) in ba.a1.iter_mut().zip(inputs) {
            let at = l.w1 + cell as usize * h;
            for j in (0..hp).step_by(LANES) {
                let z = lanes(&pn.b1, j) + row_block(th, at, h, j);
                a1[j..j + LANES].copy_from_slice(&relu8(z).to_array());
            }
        }
    } else {
        let d = p.in_dim as usize;
        for (s, &(maze, cell)) in inputs.iter().enumerate() {
            let at = (maze as usize * p.cells as usize + cell as usize) * d;
            ba.x[s][..d].copy_from_slice(&feat[at..at + d]);
        }
        gemm::<true>(&pn.w1, &ba.x[..n], &pn.b1, hp, &mut ba.a1);
    }
    gemm::<true>(&pn.w2[..h], &ba.a1[..n], &pn.b2, hp, &mut ba.a2);
    gemm::<false>(&pn.w3[..h], &ba.a2[..n], &pn.b3, LANES, &mut ba.q);
}

fn q4(row: &[f32; HMAX]) -> [f32; 4] {
    [row[0], row[1], row[2], row[3]]
}

/// Greedy (first-max) path length from `desc`'s start under network `th`, or `NEVER` when it
/// bumps or needs more than `limit` steps (at most the maze's cell count).
// SYNC: shaders/dqn_train.wgsl (greedy_walk)
pub fn greedy_walk(th: &[f32], cx: &DqnCtx<'_>, maze: u32, limit: u32, acts: &mut Acts) -> u32 {
    walk_len(&cx.set.descs[maze as usize], cx.set.trans, limit, |cell| {
        forward(th, &cx.l, input(cx.p, cx.feat, maze, cell), acts);
        argmax_first(acts.q)
    })
}

/// The optimiser on the parameters `from..to` of the agent's region `net` (online, target,
/// gradient, m, v; `pn` each): clip, weight decay, then SGD or Adam (`lr_t` is Adam's
/// bias-corrected step size). Element-wise, so it runs in blocks of eight lanes
/// ([`opt_range_with`]); the common case (no clip, no decay) gets a loop of its own.
// SYNC: shaders/dqn_train.wgsl (opt_update)
#[inline(always)]
fn opt_range(net: &mut [f32], pn: usize, from: usize, to: usize, ap: &DqnAgentParams, lr_t: f32) {
    let (clip, wd) = (ap.grad_clip, ap.weight_decay);
    let adam = ap.optimizer == OPT_ADAM;
    if clip > 0.0 || wd > 0.0 {
        let (lo, hi, wdv) = (f32x8::splat(-clip), f32x8::splat(clip), f32x8::splat(wd));
        let prep = |g: f32x8, t: f32x8| {
            // wide's max and min return the other operand for a NaN lane, as f32's do.
            let g = if clip > 0.0 { g.max(lo).min(hi) } else { g };
            if wd > 0.0 {
                g + wdv * t
            } else {
                g
            }
        };
        if adam {
            opt_range_with::<true>(net, pn, from, to, ap, lr_t, prep);
        } else {
            opt_range_with::<false>(net, pn, from, to, ap, lr_t, prep);
        }
    } else if adam {
        opt_range_with::<true>(net, pn, from, to, ap, lr_t, |g, _| g);
    } else {
        opt_range_with::<false>(net, pn, from, to, ap, lr_t, |g, _| g);
    }
}

/// [`opt_range`] with the gradient's preparation `prep(g, theta)` (clip, decay), Adam when `ADAM`
/// (else SGD), in blocks of eight lanes ([`in_blocks`]: each lane's new values come from its old
/// ones alone).
#[inline(always)]
fn opt_range_with<const ADAM: bool>(
    net: &mut [f32],
    pn: usize,
    from: usize,
    to: usize,
    ap: &DqnAgentParams,
    lr_t: f32,
    prep: impl Fn(f32x8, f32x8) -> f32x8,
) {
    let (th, rest) = net.split_at_mut(pn);
    let (_, rest) = rest.split_at_mut(pn);
    let (grad, rest) = rest.split_at_mut(pn);
    let (th, grad) = (&mut th[from..to], &grad[from..to]);
    let (m, v) = if ADAM { rest.split_at_mut(pn) } else { (&mut [][..], &mut [][..]) };
    let (m, v) = if ADAM { (&mut m[from..to], &mut v[from..to]) } else { (m, v) };
    let step = if ADAM {
        Step::adam(lr_t, (ap.beta1, 1.0 - ap.beta1), (ap.beta2, 1.0 - ap.beta2), ap.adam_eps, 1.0)
    } else {
        Step::sgd(lr_t)
    };
    update::<ADAM, false>(&step, th, grad, m, v, prep);
}

/// The n-step part of the TD target of stored transition `idx` (see the module docs of
/// `crate::dqn`): up to `n_step` rewards along the agent's own later transitions. Returns the
/// discounted reward sum, the discount of the bootstrap term, and the `(maze, cell)` to bootstrap
/// from (`None` when a goal ended the chain).
// SYNC: shaders/dqn_train.wgsl (td_target)
#[inline(always)]
fn td_chain(replay: &[u32], cx: &DqnCtx<'_>, idx: usize) -> (f32, f32, Option<(u32, u32)>) {
    let (p, ap) = (cx.p, cx.ap);
    let cap = ap.capacity as usize;
    let mut cur = idx;
    let mut y = 0.0f32;
    let mut disc = 1.0f32;
    let mut k = 0;
    loop {
        let entry = replay[REPLAY_WORDS * cur + 1];
        let r = reward_of(entry, p.reward_goal, p.reward_step, p.reward_wall);
        y += mulb(disc, r);
        if entry & ENTRY_GOAL != 0 {
            return (y, disc, None);
        }
        disc *= ap.gamma;
        k += 1;
        // Follow into the transition stored at the next clock, if it continues this episode.
        let nxt = if cur + 1 == cap { 0 } else { cur + 1 };
        let chained = k < ap.n_step
            && entry & ENTRY_LAST == 0
            && replay[REPLAY_WORDS * nxt + 2] == replay[REPLAY_WORDS * cur + 2].wrapping_add(1);
        if !chained {
            let maze = ap.maze + (entry & ENTRY_CELL);
            return (y, disc, Some((maze, next_cell(&cx.set, maze, replay[REPLAY_WORDS * cur]))));
        }
        cur = nxt;
    }
}

/// The gradient of the minibatch `sc.cells` (replay indices) into the gradient region of `net`
/// (zeroed first: the dense part whole, `W1` only on sampled rows when one-hot); returns the
/// minibatch's summed loss (`inv_batch` times it is the mean). The target network's Q-values come
/// from `sc`'s cache where present (see [`Scratch`]).
// SYNC: shaders/dqn_train.wgsl (minibatch_grad)
pub fn minibatch_grad(net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>, sc: &mut Scratch) -> f32 {
    let (p, ap, l) = (cx.p, cx.ap, cx.l);
    let (h, pn) = (l.h, l.len);
    let hp = padded(h);
    let onehot = p.encoding == ENC_ONEHOT;
    let double_q = ap.flags & FLAG_DOUBLE_Q != 0;
    let b = sc.cells.len();
    let d_in = p.in_dim as usize;
    let d_dense = if onehot { 0 } else { d_in };
    // The targets: n-step reward sums, then the bootstrap states' target Q-values (the online
    // network picks the action for double DQN).
    sc.inputs.clear();
    sc.boot_inputs.clear();
    // The sampled transitions are random reads of a replay that outgrows L2 at the default 50,000
    // transitions (600 KB an agent): one pass that only reads them lets the misses overlap, where
    // the loop below would wait for each in turn behind the previous sample's n-step chain.
    std::hint::black_box(
        sc.cells[..b].iter().fold(0u32, |acc, &c| acc ^ replay[REPLAY_WORDS * c as usize + 1]),
    );
    for i in 0..b {
        let idx = sc.cells[i] as usize;
        let rec = replay[REPLAY_WORDS * idx];
        let (ret, disc, boot) = td_chain(replay, cx, idx);
        sc.ret[i] = ret;
        sc.disc[i] = disc;
        sc.boot_of[i] = boot.map(|bi| {
            sc.boot_inputs.push(bi);
            sc.boot_inputs.len() - 1
        });
        sc.inputs.push((ap.maze + (replay[REPLAY_WORDS * idx + 1] & ENTRY_CELL), rec & ENTRY_CELL));
        sc.act[i] = ((rec >> 24) & 3) as usize;
    }
    target_q(&net[pn..2 * pn], cx, sc);
    // One online pass over the samples and, for double DQN, the bootstrap states after them.
    if double_q {
        sc.inputs.extend_from_slice(&sc.boot_inputs);
    }
    sc.online.load(&net[..pn], &l, d_dense);
    online_passes(&net[..pn], cx, sc);
    // W3's columns and W2 transposed, for the backward pass.
    transpose_rows(&sc.online.w3, h, hp, LANES, &mut sc.w3t);
    transpose_rows(&sc.online.w2, h, hp, hp, &mut sc.w2t);
    let nv = hp / LANES;
    let zero = f32x8::ZERO;
    // Gradients, each entry summed over the samples in order from zero, as the kernel adds them.
    let mut batch_loss = 0.0f32;
    let mut gb3 = [0.0f32; 4];
    let mut g3t = [[zero; HMAX / LANES]; 4];
    let (mut gb2, mut gb1) = ([zero; HMAX / LANES], [zero; HMAX / LANES]);
    for i in 0..b {
        let y = match sc.boot_of[i] {
            None => sc.ret[i],
            Some(bi) => {
                let qt = sc.boot_q[bi];
                let qn = if double_q {
                    qt[argmax_first(q4(&sc.uniq_acts.q[sc.pass_of[b + bi]])) as usize]
                } else {
                    max4(qt)
                };
                sc.ret[i] + mulb(sc.disc[i], qn)
            }
        };
        let a = sc.act[i];
        let u = sc.pass_of[i];
        let e = sc.uniq_acts.q[u][a] - y;
        let g = if ap.loss == LOSS_HUBER {
            let ae = e.abs();
            // Both sides and a select: which side an error falls on is unpredictable early on.
            let (quad, lin) = (mulb(0.5 * e, e), mulb(ap.huber_delta, ae - 0.5 * ap.huber_delta));
            batch_loss += std::hint::select_unpredictable(ae <= ap.huber_delta, quad, lin);
            e.max(-ap.huber_delta).min(ap.huber_delta) * ap.inv_batch
        } else {
            batch_loss += mulb(e, e);
            (e + e) * ap.inv_batch
        };
        // dz2[k] = W3[k][a] g where z2[k] > 0; the gradients of b3, W3's column a and b2.
        gb3[a] += g;
        let (a2, w3a, gv) = (&sc.uniq_acts.a2[u], &sc.w3t[a], f32x8::splat(g));
        for v in 0..nv {
            let a2v = lanes(a2, v * LANES);
            let dz = a2v.simd_gt(zero).select(lanes(w3a, v * LANES) * gv, zero);
            sc.dz2[i][v * LANES..(v + 1) * LANES].copy_from_slice(&dz.to_array());
            g3t[a][v] += a2v * gv;
            gb2[v] += dz;
        }
        let (maze, cell) = sc.inputs[i];
        sc.at[i] =
            if onehot { cell as usize } else { (maze as usize * p.cells as usize + cell as usize) * d_in };
    }
    // da1[k] = sum_j W2[k][j] dz2[j], through W2 transposed; dz1 = da1 where z1 > 0.
    gemm::<false>(&sc.w2t[..h], &sc.dz2[..b], &[0.0; HMAX], hp, &mut sc.da1);
    for i in 0..b {
        let a1 = &sc.uniq_acts.a1[sc.pass_of[i]];
        for v in 0..nv {
            let dz = lanes(a1, v * LANES).simd_gt(zero).select(lanes(&sc.da1[i], v * LANES), zero);
            sc.dz1[i][v * LANES..(v + 1) * LANES].copy_from_slice(&dz.to_array());
            gb1[v] += dz;
        }
    }
    // W2[k][j] = sum_i a1[i][k] dz2[i][j]: a product of a1 transposed and dz2.
    gemm_xt(&sc.dz2[..b], &sc.uniq_acts.a1, &sc.pass_of[..b], h, hp, &mut sc.g2);
    let grad = &mut net[2 * pn..3 * pn];
    // The first `hp` lanes of a row of vectors.
    let flat = |v: &[f32x8; HMAX / LANES]| -> Row {
        let mut row = [0.0; HMAX];
        for (lanes, x) in row[..hp].chunks_exact_mut(LANES).zip(v) {
            lanes.copy_from_slice(&x.to_array());
        }
        row
    };
    copy_lanes(&mut grad[l.b1..l.b1 + h], &flat(&gb1));
    copy_lanes(&mut grad[l.b2..l.b2 + h], &flat(&gb2));
    grad[l.b3..l.b3 + 4].copy_from_slice(&gb3);
    let g3t = [flat(&g3t[0]), flat(&g3t[1]), flat(&g3t[2]), flat(&g3t[3])];
    for k in 0..h {
        copy_lanes(&mut grad[l.w2 + k * h..l.w2 + (k + 1) * h], &sc.g2[k]);
        for a in 0..4 {
            grad[l.w3 + k * 4 + a] = g3t[a][k];
        }
    }
    if onehot {
        // Each sampled row of W1: zero, then its samples' dz1 added in order. `sc.rows` lists the
        // rows once each, for the optimiser.
        sc.rows.resize(b, 0);
        sc.rows_done.reserve(d_in);
        sc.rows_done.clear();
        let (stamp, generation) = sc.rows_done.slots();
        let mut len = 0;
        for (&c, dz1) in sc.at[..b].iter().zip(&sc.dz1) {
            let fresh = stamp[c] != generation;
            stamp[c] = generation;
            sc.rows[len] = c;
            len += fresh as usize;
            add_row(&mut grad[c * h..(c + 1) * h], dz1, fresh);
        }
        sc.rows.truncate(len);
    } else {
        grad[..l.b1].fill(0.0);
        for i in 0..b {
            for d in 0..d_in {
                let xd = cx.feat[sc.at[i] + d];
                let row = &mut grad[l.w1 + d * h..l.w1 + (d + 1) * h];
                for (gw, &dz) in row.iter_mut().zip(&sc.dz1[i][..h]) {
                    *gw += mulb(xd, dz);
                }
            }
        }
    }
    batch_loss
}

/// The slots of an agent's inputs: one per cell of each of its mazes.
fn input_slots(cx: &DqnCtx<'_>) -> usize {
    (cx.ap.maze_count * cx.p.cells) as usize
}

/// The slot of input `(maze, cell)` (an absolute maze index, one of the agent's) in
/// `0..input_slots(cx)`.
#[inline(always)]
fn input_slot(cx: &DqnCtx<'_>, (maze, cell): (u32, u32)) -> usize {
    ((maze - cx.ap.maze) * cx.p.cells + cell) as usize
}

/// The online network's passes over `sc.inputs` (the samples, then the bootstrap states): each
/// distinct input passed once, into `sc.uniq_acts`, and `sc.pass_of[i]` its row there for pass `i`.
/// A pass of one network on one input gives the same bits whatever else is in its batch, so this
/// changes no bit; a minibatch repeats about a third of its inputs (a sample's state is often
/// another's bootstrap state).
fn online_passes(th: &[f32], cx: &DqnCtx<'_>, sc: &mut Scratch) {
    let p = cx.p;
    let slots = input_slots(cx);
    if sc.first.len() < slots {
        sc.first.resize(slots, 0);
    }
    sc.seen.reserve(slots);
    sc.seen.clear();
    let n = sc.inputs.len();
    sc.uniq.resize(n, (0, 0));
    sc.pass_of.resize(n, 0);
    // Without a branch on whether an input is new (a third of them repeat, unpredictably): each
    // input is written at the end of `uniq`, which grows past it only if it is new.
    // Plain slices, so that the loop keeps their addresses in registers (through `sc` the
    // compiler reloads them after every store).
    let (uniq, first) = (&mut sc.uniq[..], &mut sc.first[..]);
    let (stamp, generation) = sc.seen.slots();
    let mut len = 0;
    for (&input, pass) in sc.inputs.iter().zip(&mut sc.pass_of) {
        let slot = input_slot(cx, input);
        let fresh = stamp[slot] != generation;
        stamp[slot] = generation;
        uniq[len] = input;
        let k = std::hint::select_unpredictable(fresh, len, first[slot]);
        first[slot] = k;
        *pass = k;
        len += fresh as usize;
    }
    sc.uniq.truncate(len);
    forward_batch(&sc.online, th, &cx.l, p, cx.feat, &sc.uniq, &mut sc.uniq_acts);
}

/// The target network `th`'s Q-values of `sc.boot_inputs` into `sc.boot_q`: from the cache, and
/// one batched pass over the states it lacks (each once).
fn target_q(th: &[f32], cx: &DqnCtx<'_>, sc: &mut Scratch) {
    let p = cx.p;
    let slots = input_slots(cx);
    let cache = &mut sc.cache;
    if cache.q.len() < slots {
        cache.q.resize(slots, [0.0; 4]);
    }
    cache.held.reserve(slots);
    let slot_of = |input| input_slot(cx, input);
    sc.miss_inputs.clear();
    sc.miss_slots.clear();
    for &bi in &sc.boot_inputs {
        let slot = slot_of(bi);
        // Marked now, so that a state bootstrapped from twice is passed once.
        if cache.held.mark(slot) {
            sc.miss_inputs.push(bi);
            sc.miss_slots.push(slot);
        }
    }
    if !sc.miss_inputs.is_empty() {
        let d_dense = if p.encoding == ENC_ONEHOT { 0 } else { p.in_dim as usize };
        sc.target.load(th, &cx.l, d_dense);
        forward_batch(&sc.target, th, &cx.l, p, cx.feat, &sc.miss_inputs, &mut sc.boot);
        for (m, &slot) in sc.miss_slots.iter().enumerate() {
            cache.q[slot] = q4(&sc.boot.q[m]);
        }
    }
    sc.boot_q.clear();
    sc.boot_q.extend(sc.boot_inputs.iter().map(|&bi| cache.q[slot_of(bi)]));
}

/// One minibatch gradient step (see the module docs of `crate::dqn` for the rule).
// SYNC: shaders/dqn_train.wgsl (train_step)
fn train_step(s: &mut DqnAgentState, net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>, sc: &mut Scratch) {
    let (p, ap, l) = (cx.p, cx.ap, cx.l);
    let (h, pn) = (l.h, l.len);
    let onehot = p.encoding == ENC_ONEHOT;
    let n = s.stored.min(ap.capacity);
    let b = ap.batch as usize;
    sc.cells.clear();
    // hash(seed, stream, updates, DRAW_SAMPLE + i) for sample i, eight at a time.
    for i in (0..b).step_by(LANES) {
        let words = rng::hash_draws::<LANES>(ap.seed, ap.stream, s.updates, DRAW_SAMPLE + i as u32);
        let take = (b - i).min(LANES);
        sc.cells.extend(words[..take].iter().map(|&w| rng::below(w, n)));
    }
    let batch_loss = minibatch_grad(net, replay, cx, sc);
    let dense_from = if onehot { l.b1 } else { 0 };
    // The optimiser on every parameter with a gradient.
    let lr_t = super::mirror::step_size(s, ap);
    opt_range(net, pn, dense_from, pn, ap, lr_t);
    if onehot {
        // Each sampled row once (listed by minibatch_grad).
        for &c in &sc.rows {
            let row = l.w1 + c * h;
            opt_range(net, pn, row, row + h, ap, lr_t);
        }
    }
    s.updates = s.updates.wrapping_add(1);
    s.loss_sum += mulb(batch_loss, ap.inv_batch);
    s.ep_updates += 1;
    // The target network.
    if ap.target_every > 0 {
        if s.updates % ap.target_every == 0 {
            let (online, rest) = net.split_at_mut(pn);
            rest[..pn].copy_from_slice(online);
            sc.forget_target();
        }
    } else {
        let (online, rest) = net.split_at_mut(pn);
        for (t, &o) in rest[..pn].iter_mut().zip(online.iter()) {
            *t += mulb(ap.tau, o - *t);
        }
        sc.forget_target();
    }
}

impl NetOps for Scratch {
    fn start(&mut self) {
        self.forget_target();
    }

    fn q(&mut self, th: &[f32], cx: &DqnCtx<'_>, maze: u32, cell: u32) -> [f32; 4] {
        forward(th, &cx.l, input(cx.p, cx.feat, maze, cell), &mut self.acts);
        self.acts.q
    }

    fn train_step(&mut self, s: &mut DqnAgentState, net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>) {
        train_step(s, net, replay, cx, self);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::kernels::cpu::dqn_train::mirror::opt_update;

    /// [`opt_range`]'s blocks of eight lanes (the overlapping last block, the padded short range)
    /// give every parameter of the range the mirror's scalar rule's bits and leave the rest alone, for
    /// every range length and start, with and without clip and decay, NaN gradients included.
    #[test]
    fn opt_range_equals_the_scalar_rule() {
        let pn = 48;
        let word = |i: usize, k: u32| rng::unit_f32(rng::hash(7, k, i as u32, 0)) - 0.5;
        for (optimizer, clip, wd) in
            [(OPT_ADAM, 0.0, 0.0), (OPT_ADAM, 0.05, 1e-2), (0, 0.0, 0.0), (0, 0.1, 0.0), (0, 0.0, 1e-2)]
        {
            let ap = DqnAgentParams {
                optimizer,
                grad_clip: clip,
                weight_decay: wd,
                beta1: 0.9,
                beta2: 0.999,
                adam_eps: 1e-8,
                ..DqnAgentParams::default()
            };
            let copies = if optimizer == OPT_ADAM { 5 } else { 3 };
            for from in 0..9 {
                for to in from + 1..=pn {
                    let mut net: Vec<f32> = (0..copies * pn).map(|i| word(i, 1)).collect();
                    for x in &mut net[3 * pn..] {
                        *x = x.abs() * 1e-3;
                    }
                    net[2 * pn + (from + to) / 2] = f32::NAN;
                    let mut want = net.clone();
                    for i in from..to {
                        opt_update(&mut want, i, pn, &ap, 1e-2);
                    }
                    opt_range(&mut net, pn, from, to, &ap, 1e-2);
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(&net),
                        bits(&want),
                        "optimizer {optimizer} clip {clip} wd {wd}: {from}..{to}"
                    );
                }
            }
        }
    }

    /// Adam's moments of a weight whose gradient stays 0 decay to exactly 0 without ever being
    /// subnormal ([`flush`], the WGSL's rule too), while a weight with a gradient is stepped.
    #[test]
    fn adam_moments_never_go_subnormal() {
        let pn = 8;
        let ap = DqnAgentParams {
            optimizer: OPT_ADAM,
            beta1: 0.9,
            beta2: 0.999,
            adam_eps: 1e-8,
            ..DqnAgentParams::default()
        };
        let mut net = vec![0.5f32; 5 * pn];
        // Lane 0: small moments and no gradient; lane 1: a gradient every step.
        net[3 * pn..5 * pn].fill(0.0);
        (net[3 * pn], net[4 * pn]) = (1e-30, 1e-37);
        for _ in 0..3000 {
            net[2 * pn..3 * pn].fill(0.0);
            net[2 * pn + 1] = 1e-3;
            opt_range(&mut net, pn, 0, pn, &ap, 1e-3);
            for (i, x) in net[3 * pn..5 * pn].iter().enumerate() {
                assert!(*x == 0.0 || x.is_normal(), "moment {i} is {x:e}");
            }
        }
        assert_eq!((net[3 * pn], net[4 * pn]), (0.0, 0.0), "lane 0's moments decayed to 0");
        assert_eq!(net[0], 0.5, "a weight without a gradient stays");
        assert!(net[1] < 0.5 && net[3 * pn + 1] > 0.0, "a weight with a gradient is stepped");
    }
}
