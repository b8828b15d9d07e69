//! The plain mirror of `shaders/dqn_train.wgsl`, function for function and loop for loop: each
//! phase between two of the kernel's barriers is a loop over the threads (`lid`) that run it, in
//! thread order, so every sum sees its terms in the kernel's order. Its buffers are the agent's
//! own regions (network, replay, curve), so the kernel's `on` and `ro` offsets are 0 here.
//!
//! The environment side of a step ([`dqn_step`], [`end_episode`], [`greedy_walk`]) is generic over
//! [`NetOps`], the network arithmetic: [`Workgroup`] (this file) computes it as the kernel does,
//! the fast path ([`super::Scratch`]) with the same bits, and both share the rest of the step.
// SYNC: shaders/dqn_train.wgsl

use super::{random_start, DqnCtx, NetOps, HMAX, REPLAY_WORDS};
use crate::kernels::cpu::common::env::{episode_start, reward_of};
use crate::kernels::cpu::common::policy::{
    argmax_first, argmax_tie, curve_slot_of, epsilon_after_episode, epsilon_after_step, max4, mulb,
};
use crate::kernels::layout::{
    DqnAgentParams, DqnAgentState, DRAW_EXPLORE, DRAW_SAMPLE, ENC_ONEHOT, ENTRY_BUMP, ENTRY_CELL, ENTRY_GOAL,
    ENTRY_LAST, EPS_NONE, FLAG_DOUBLE_Q, FLAG_STOP_CONVERGED, LOSS_HUBER, MAX_BATCH, NEVER, OPT_ADAM,
};
use crate::rng;

const B: usize = MAX_BATCH as usize;

/// The kernel's workgroup memory: the activations of the last forward pass, the backward pass's
/// `dz2`, and the minibatch in flight (replay indices and their cells).
#[derive(Clone, Debug)]
pub struct Workgroup {
    z1: [f32; HMAX],
    a1: [f32; HMAX],
    z2: [f32; HMAX],
    a2: [f32; HMAX],
    dz2: [f32; HMAX],
    qv: [f32; 4],
    samp: [u32; B],
    samp_cell: [u32; B],
}

impl Default for Workgroup {
    fn default() -> Self {
        let z = [0.0; HMAX];
        Self { z1: z, a1: z, z2: z, a2: z, dz2: z, qv: [0.0; 4], samp: [0; B], samp_cell: [0; B] }
    }
}

impl Workgroup {
    /// Workgroup memory holding the minibatch `samples` (replay indices) of `replay`, as the
    /// kernel's `train_step` leaves it for `minibatch_grad`.
    pub fn with_samples(replay: &[u32], samples: &[u32]) -> Self {
        let mut wg = Self::default();
        for (i, &idx) in samples.iter().enumerate() {
            wg.samp[i] = idx;
            wg.samp_cell[i] = replay[REPLAY_WORDS * idx as usize] & ENTRY_CELL;
        }
        wg
    }
}

impl NetOps for Workgroup {
    fn start(&mut self) {}

    fn q(&mut self, net: &[f32], cx: &DqnCtx<'_>, maze: u32, cell: u32) -> [f32; 4] {
        forward(self, net, 0, cx, maze, cell);
        q_out(self)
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

/// One forward pass of the network starting at `net[th]` on cell `cell` of maze `m`: fills z1,
/// a1, z2, a2 and qv.
fn forward(wg: &mut Workgroup, net: &[f32], th: usize, cx: &DqnCtx<'_>, m: u32, cell: u32) {
    let (p, l) = (cx.p, &cx.l);
    let h = l.h;
    let cell = cell as usize;
    for lid in 0..h {
        let mut z = net[th + l.b1 + lid];
        if p.encoding == ENC_ONEHOT {
            z += net[th + l.w1 + cell * h + lid];
        } else {
            let at = (m as usize * p.cells as usize + cell) * p.in_dim as usize;
            for d in 0..p.in_dim as usize {
                z += mulb(net[th + l.w1 + d * h + lid], cx.feat[at + d]);
            }
        }
        wg.z1[lid] = z;
        wg.a1[lid] = relu(z);
    }
    for lid in 0..h {
        let mut z = net[th + l.b2 + lid];
        for k in 0..h {
            z += mulb(net[th + l.w2 + k * h + lid], wg.a1[k]);
        }
        wg.z2[lid] = z;
        wg.a2[lid] = relu(z);
    }
    for lid in 0..4 {
        let mut q = net[th + l.b3 + lid];
        for k in 0..h {
            q += mulb(net[th + l.w3 + k * 4 + lid], wg.a2[k]);
        }
        wg.qv[lid] = q;
    }
}

fn q_out(wg: &Workgroup) -> [f32; 4] {
    wg.qv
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

/// The n-step TD target of stored transition `idx` (see the module docs of `crate::dqn`). Ends
/// with the target network's forward pass unless a goal ended the chain.
// SYNC: shaders/dqn_train.wgsl (td_target)
fn td_target(wg: &mut Workgroup, net: &[f32], cx: &DqnCtx<'_>, replay: &[u32], idx: usize) -> f32 {
    let (p, ap) = (cx.p, cx.ap);
    let pn = cx.l.len;
    let mut cur = idx;
    let mut y = 0.0f32;
    let mut disc = 1.0f32;
    for k in 1..=ap.n_step {
        let entry = replay[REPLAY_WORDS * cur + 1];
        let r = reward_of(entry, p.reward_goal, p.reward_step, p.reward_wall);
        y += mulb(disc, r);
        if entry & ENTRY_GOAL != 0 {
            return y;
        }
        disc *= ap.gamma;
        let nxt = if cur + 1 == ap.capacity as usize { 0 } else { cur + 1 };
        let chained = k < ap.n_step
            && entry & ENTRY_LAST == 0
            && replay[REPLAY_WORDS * nxt + 2] == replay[REPLAY_WORDS * cur + 2].wrapping_add(1);
        if !chained {
            let maze = ap.maze + (replay[REPLAY_WORDS * cur] >> 26);
            let next = entry & ENTRY_CELL;
            let qn = if ap.flags & FLAG_DOUBLE_Q != 0 {
                forward(wg, net, 0, cx, maze, next);
                let best = argmax_first(q_out(wg));
                forward(wg, net, pn, cx, maze, next);
                wg.qv[best as usize]
            } else {
                forward(wg, net, pn, cx, maze, next);
                max4(q_out(wg))
            };
            return y + mulb(disc, qn);
        }
        cur = nxt;
    }
    y
}

/// The gradient of the minibatch in `wg` into the gradient region of `net`; returns the summed
/// loss (`inv_batch` times it is the mean).
// SYNC: shaders/dqn_train.wgsl (minibatch_grad)
pub fn minibatch_grad(wg: &mut Workgroup, net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>) -> f32 {
    let (p, ap, l) = (cx.p, cx.ap, cx.l);
    let (h, pn) = (l.h, l.len);
    let gr = 2 * pn;
    let onehot = p.encoding == ENC_ONEHOT;
    let b = ap.batch as usize;
    let dense_from = if onehot { l.b1 } else { 0 };
    for i in dense_from..pn {
        net[gr + i] = 0.0;
    }
    if onehot {
        for lid in 0..h {
            for i in 0..b {
                net[gr + l.w1 + wg.samp_cell[i] as usize * h + lid] = 0.0;
            }
        }
    }
    let mut batch_loss = 0.0f32;
    for i in 0..b {
        let idx = wg.samp[i] as usize;
        let rec = replay[REPLAY_WORDS * idx];
        let cell = rec & ENTRY_CELL;
        let a = ((rec >> 24) & 3) as usize;
        let maze = ap.maze + (rec >> 26);
        let y = td_target(wg, net, cx, replay, idx);
        forward(wg, net, 0, cx, maze, cell);
        let e = wg.qv[a] - y;
        let g = if ap.loss == LOSS_HUBER {
            let ae = e.abs();
            if ae <= ap.huber_delta {
                batch_loss += mulb(0.5 * e, e);
            } else {
                batch_loss += mulb(ap.huber_delta, ae - 0.5 * ap.huber_delta);
            }
            e.max(-ap.huber_delta).min(ap.huber_delta) * ap.inv_batch
        } else {
            batch_loss += mulb(e, e);
            (e + e) * ap.inv_batch
        };
        // Backward: thread k owns row k of W3 and W1's column k, thread j column j of W2.
        net[gr + l.b3 + a] += g;
        for lid in 0..h {
            net[gr + l.w3 + lid * 4 + a] += mulb(wg.a2[lid], g);
            wg.dz2[lid] = if wg.z2[lid] > 0.0 { net[l.w3 + lid * 4 + a] * g } else { 0.0 };
        }
        for lid in 0..h {
            let j = lid;
            let d = wg.dz2[j];
            net[gr + l.b2 + j] += d;
            for k in 0..h {
                net[gr + l.w2 + k * h + j] += mulb(wg.a1[k], d);
            }
            let k = lid;
            let mut da1 = 0.0f32;
            for jj in 0..h {
                da1 += mulb(net[l.w2 + k * h + jj], wg.dz2[jj]);
            }
            let dz1 = if wg.z1[k] > 0.0 { da1 } else { 0.0 };
            net[gr + l.b1 + k] += dz1;
            if onehot {
                net[gr + l.w1 + cell as usize * h + k] += dz1;
            } else {
                let at = (maze as usize * p.cells as usize + cell as usize) * p.in_dim as usize;
                for dd in 0..p.in_dim as usize {
                    net[gr + l.w1 + dd * h + k] += mulb(cx.feat[at + dd], dz1);
                }
            }
        }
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
    for lid in 0..b {
        let idx = rng::below(rng::hash(ap.seed, ap.stream, s.updates, DRAW_SAMPLE + lid as u32), n);
        wg.samp[lid] = idx;
        wg.samp_cell[lid] = replay[REPLAY_WORDS * idx as usize] & ENTRY_CELL;
    }
    let batch_loss = minibatch_grad(wg, net, replay, cx);
    let dense_from = if onehot { l.b1 } else { 0 };
    let lr_t = step_size(s, ap);
    for i in dense_from..pn {
        opt_update(net, i, pn, ap, lr_t);
    }
    if onehot {
        for lid in 0..h {
            for i in 0..b {
                let c = wg.samp_cell[i];
                let first = !wg.samp_cell[..i].contains(&c);
                if first {
                    opt_update(net, l.w1 + c as usize * h + lid, pn, ap, lr_t);
                }
            }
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
    s.maze_cur = ap.maze + s.episodes % ap.maze_count;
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
    let rec = cell | a << 24 | (s.maze_cur - ap.maze) << 26;
    let slot = if ap.holdout > 0 && s.clock % p.holdout_every == p.holdout_every - 1 {
        s.held += 1;
        ap.capacity + (s.held - 1) % ap.holdout
    } else {
        s.stored += 1;
        (s.stored - 1) % ap.capacity
    };
    let at = REPLAY_WORDS * slot as usize;
    replay[at] = rec;
    replay[at + 1] = entry | if truncated { ENTRY_LAST } else { 0 };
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
