// dqn_train: one workgroup per DQN agent, thread j owning hidden neuron j (64 threads = the widest
// layer); up to k_steps environment steps per dispatch: act on the online network, store the
// transition, and a minibatch gradient step every train_every steps. Networks, optimiser state,
// replay memory and learning curves stay in device memory; the host reads back 96 bytes per agent.
// Mirror: src/kernels/cpu/dqn_train/mirror.rs, line by line (src/kernels/cpu/dqn_train.rs says how the
// CPU's fast path keeps its bits; src/dqn/mod.rs gives the rules).
//
// Every thread keeps its own copy of the agent's state and computes every control decision from
// the same values, so control flow is uniform across the workgroup (barriers stay legal) without a
// broadcast; thread 0 alone writes the state, replay and curve. Every sum runs serially in one
// thread, in the CPU mirror's order: no float atomics, no tree reductions, so results do not depend
// on scheduling.
// Prepended by the kernel table (src/kernels/table.rs): common/layout.wgsl, common/rng.wgsl,
// common/env.wgsl, common/policy.wgsl.

@group(0) @binding(0) var<uniform> params: DqnParams;
@group(0) @binding(1) var<storage, read> descs: array<MazeDesc>;
@group(0) @binding(2) var<storage, read> trans: array<u32>;
@group(0) @binding(3) var<storage, read> open_cells: array<u32>;
@group(0) @binding(4) var<storage, read> feat: array<f32>;
@group(0) @binding(5) var<storage, read> agents: array<DqnAgentParams>;
@group(0) @binding(6) var<storage, read_write> state: array<DqnAgentState>;
@group(0) @binding(7) var<storage, read_write> net: array<f32>;
@group(0) @binding(8) var<storage, read_write> replay: array<u32>;
@group(0) @binding(9) var<storage, read_write> curve: array<vec4<u32>>;

// SYNC: src/kernels/cpu/dqn_train.rs, src/kernels/cpu/dqn_train/mirror.rs

// Activations of the last forward pass, and the backward pass's dz2.
var<workgroup> z1: array<f32, 64>;
var<workgroup> a1: array<f32, 64>;
var<workgroup> z2: array<f32, 64>;
var<workgroup> a2: array<f32, 64>;
var<workgroup> dz2: array<f32, 64>;
var<workgroup> qv: array<f32, 4>;
// The minibatch in flight: replay indices and their cells.
var<workgroup> samp: array<u32, 64>;
var<workgroup> samp_cell: array<u32, 64>;

// Offsets of a network's parameters (relative to its first), as NetLayout in src/dqn/mod.rs.
struct Layout {
    h: u32,
    w1: u32,
    b1: u32,
    w2: u32,
    b2: u32,
    w3: u32,
    b3: u32,
    len: u32,
}

fn net_layout(d: u32, h: u32) -> Layout {
    let b1 = d * h;
    let w2 = b1 + h;
    let b2 = w2 + h * h;
    let w3 = b2 + h;
    let b3 = w3 + 4u * h;
    return Layout(h, 0u, b1, w2, b2, w3, b3, b3 + 4u);
}

fn random_start(mode: u32, episode: u32, fixed_from: u32) -> bool {
    return episode < fixed_from
        && ((mode & PARAM_RANDOM_START) != 0u || ((mode & PARAM_ALTERNATE_START) != 0u && episode % 2u == 1u));
}

fn relu(z: f32) -> f32 {
    return select(0.0, z, z > 0.0);
}

// Both kinds of barrier: storage writes (network, gradients, replay) and workgroup arrays are
// read by other threads after every phase.
fn sync() {
    storageBarrier();
    workgroupBarrier();
}

// One forward pass of the network starting at net[th] on cell `cell` of maze `m`: fills z1, a1,
// z2, a2 and qv. Every thread must call it.
fn forward(th: u32, l: Layout, m: u32, cell: u32, lid: u32) {
    let h = l.h;
    if (lid < h) {
        var z = net[th + l.b1 + lid];
        if (params.encoding == ENC_ONEHOT) {
            z = z + net[th + l.w1 + cell * h + lid];
        } else {
            let at = (m * params.cells + cell) * params.in_dim;
            for (var d = 0u; d < params.in_dim; d = d + 1u) {
                z = z + mulb(net[th + l.w1 + d * h + lid], feat[at + d]);
            }
        }
        z1[lid] = z;
        a1[lid] = relu(z);
    }
    workgroupBarrier();
    if (lid < h) {
        var z = net[th + l.b2 + lid];
        for (var k = 0u; k < h; k = k + 1u) {
            z = z + mulb(net[th + l.w2 + k * h + lid], a1[k]);
        }
        z2[lid] = z;
        a2[lid] = relu(z);
    }
    workgroupBarrier();
    if (lid < 4u) {
        var q = net[th + l.b3 + lid];
        for (var k = 0u; k < h; k = k + 1u) {
            q = q + mulb(net[th + l.w3 + k * 4u + lid], a2[k]);
        }
        qv[lid] = q;
    }
    workgroupBarrier();
}

fn q_out() -> vec4<f32> {
    return vec4<f32>(qv[0], qv[1], qv[2], qv[3]);
}

// Greedy (first-max) path length from the start of maze m, or NEVER (see the CPU mirror).
fn greedy_walk(th: u32, l: Layout, m: u32, limit: u32, lid: u32) -> u32 {
    let desc = descs[m];
    var cell = desc.start;
    var len = NEVER;
    let steps = min(limit, desc.cells);
    for (var i = 0u; i < steps; i = i + 1u) {
        forward(th, l, m, cell, lid);
        let entry = trans[desc.trans_offset + cell * 4u + argmax_first(q_out())];
        if ((entry & ENTRY_BUMP) != 0u) {
            break;
        }
        if ((entry & ENTRY_GOAL) != 0u) {
            len = i + 1u;
            break;
        }
        cell = entry & ENTRY_CELL;
    }
    return len;
}

// Subnormals to zero (Adam's moments; see the CPU mirror): the rule written out, so it does not
// depend on whether the driver flushes. 0x1p-126f is f32's smallest normal.
fn flush(x: f32) -> f32 {
    return select(x, 0.0, abs(x) < 0x1p-126f);
}

fn opt_update(on: u32, i: u32, pn: u32, ap: DqnAgentParams, lr_t: f32) {
    let th = net[on + i];
    var g = net[on + 2u * pn + i];
    if (ap.grad_clip > 0.0) {
        g = min(max(g, -ap.grad_clip), ap.grad_clip);
    }
    if (ap.weight_decay > 0.0) {
        g = g + mulb(ap.weight_decay, th);
    }
    if (ap.optimizer == OPT_ADAM) {
        let m = flush(mulb(ap.beta1, net[on + 3u * pn + i]) + mulb(1.0 - ap.beta1, g));
        let v = flush(mulb(ap.beta2, net[on + 4u * pn + i]) + mulb(1.0 - ap.beta2, g * g));
        net[on + 3u * pn + i] = m;
        net[on + 4u * pn + i] = v;
        net[on + i] = th - lr_t * m / (sqrt(v) + ap.adam_eps);
    } else {
        net[on + i] = th - mulb(lr_t, g);
    }
}

// The n-step TD target of stored transition idx (see the CPU mirror). Ends with the target network's
// forward pass unless a goal ended the chain.
fn td_target(on: u32, l: Layout, ap: DqnAgentParams, ro: u32, idx: u32, lid: u32) -> f32 {
    let pn = l.len;
    var cur = idx;
    var y = 0.0;
    var disc = 1.0;
    for (var k = 1u; k <= ap.n_step; k = k + 1u) {
        let entry = replay[REPLAY_WORDS * (ro + cur) + 1u];
        let r = select(select(params.reward_step, params.reward_wall, (entry & ENTRY_BUMP) != 0u),
                       params.reward_goal, (entry & ENTRY_GOAL) != 0u);
        y = y + mulb(disc, r);
        if ((entry & ENTRY_GOAL) != 0u) {
            return y;
        }
        disc = disc * ap.gamma;
        let nxt = select(cur + 1u, 0u, cur + 1u == ap.capacity);
        let chained = k < ap.n_step && (entry & ENTRY_LAST) == 0u
            && replay[REPLAY_WORDS * (ro + nxt) + 2u] == replay[REPLAY_WORDS * (ro + cur) + 2u] + 1u;
        if (!chained) {
            let maze = ap.maze + (replay[REPLAY_WORDS * (ro + cur)] >> 26u);
            let next = entry & ENTRY_CELL;
            var qn: f32;
            if ((ap.flags & FLAG_DOUBLE_Q) != 0u) {
                forward(on, l, maze, next, lid);
                let best = argmax_first(q_out());
                forward(on + pn, l, maze, next, lid);
                qn = qv[best];
            } else {
                forward(on + pn, l, maze, next, lid);
                qn = max4(q_out());
            }
            return y + mulb(disc, qn);
        }
        cur = nxt;
    }
    return y;
}

// The gradient of the minibatch in samp into the gradient region; returns the summed loss.
fn minibatch_grad(on: u32, l: Layout, ap: DqnAgentParams, ro: u32, lid: u32) -> f32 {
    let h = l.h;
    let pn = l.len;
    let gr = on + 2u * pn;
    let onehot = params.encoding == ENC_ONEHOT;
    let b = ap.batch;
    let dense_from = select(0u, l.b1, onehot);
    for (var i = dense_from + lid; i < pn; i = i + HMAX) {
        net[gr + i] = 0.0;
    }
    if (onehot && lid < h) {
        for (var i = 0u; i < b; i = i + 1u) {
            net[gr + l.w1 + samp_cell[i] * h + lid] = 0.0;
        }
    }
    sync();
    var batch_loss = 0.0;
    for (var i = 0u; i < b; i = i + 1u) {
        let idx = samp[i];
        let rec = replay[REPLAY_WORDS * (ro + idx)];
        let cell = rec & ENTRY_CELL;
        let a = (rec >> 24u) & 3u;
        let maze = ap.maze + (rec >> 26u);
        let y = td_target(on, l, ap, ro, idx, lid);
        forward(on, l, maze, cell, lid);
        let e = qv[a] - y;
        var g: f32;
        if (ap.loss == LOSS_HUBER) {
            let ae = abs(e);
            if (ae <= ap.huber_delta) {
                batch_loss = batch_loss + mulb(0.5 * e, e);
            } else {
                batch_loss = batch_loss + mulb(ap.huber_delta, ae - 0.5 * ap.huber_delta);
            }
            g = min(max(e, -ap.huber_delta), ap.huber_delta) * ap.inv_batch;
        } else {
            batch_loss = batch_loss + mulb(e, e);
            g = (e + e) * ap.inv_batch;
        }
        // Backward: thread k owns row k of W3 and W1's column k, thread j column j of W2.
        if (lid == 0u) {
            net[gr + l.b3 + a] = net[gr + l.b3 + a] + g;
        }
        if (lid < h) {
            net[gr + l.w3 + lid * 4u + a] = net[gr + l.w3 + lid * 4u + a] + mulb(a2[lid], g);
            dz2[lid] = select(0.0, net[on + l.w3 + lid * 4u + a] * g, z2[lid] > 0.0);
        }
        workgroupBarrier();
        if (lid < h) {
            let j = lid;
            let d = dz2[j];
            net[gr + l.b2 + j] = net[gr + l.b2 + j] + d;
            for (var k = 0u; k < h; k = k + 1u) {
                net[gr + l.w2 + k * h + j] = net[gr + l.w2 + k * h + j] + mulb(a1[k], d);
            }
            let k = lid;
            var da1 = 0.0;
            for (var jj = 0u; jj < h; jj = jj + 1u) {
                da1 = da1 + mulb(net[on + l.w2 + k * h + jj], dz2[jj]);
            }
            let dz1 = select(0.0, da1, z1[k] > 0.0);
            net[gr + l.b1 + k] = net[gr + l.b1 + k] + dz1;
            if (onehot) {
                net[gr + l.w1 + cell * h + k] = net[gr + l.w1 + cell * h + k] + dz1;
            } else {
                let at = (maze * params.cells + cell) * params.in_dim;
                for (var dd = 0u; dd < params.in_dim; dd = dd + 1u) {
                    net[gr + l.w1 + dd * h + k] = net[gr + l.w1 + dd * h + k] + mulb(feat[at + dd], dz1);
                }
            }
        }
        // The next sample's forward passes overwrite the activations and dz2.
        workgroupBarrier();
    }
    return batch_loss;
}

// One minibatch gradient step (see the CPU mirror).
fn train_step(s: ptr<function, DqnAgentState>, on: u32, l: Layout, ap: DqnAgentParams, ro: u32, lid: u32) {
    let h = l.h;
    let pn = l.len;
    let n = min((*s).stored, ap.capacity);
    let b = ap.batch;
    let onehot = params.encoding == ENC_ONEHOT;
    if (lid < b) {
        let idx = rng_below(rng_hash(ap.seed, ap.stream, (*s).updates, DRAW_SAMPLE + lid), n);
        samp[lid] = idx;
        samp_cell[lid] = replay[REPLAY_WORDS * (ro + idx)] & ENTRY_CELL;
    }
    sync();
    let batch_loss = minibatch_grad(on, l, ap, ro, lid);
    sync();
    let dense_from = select(0u, l.b1, onehot);
    let lr = max(ap.lr - mulb(ap.lr_slope, f32((*s).updates)), ap.lr_min);
    var lr_t = lr;
    if (ap.optimizer == OPT_ADAM) {
        (*s).beta1_t = (*s).beta1_t * ap.beta1;
        (*s).beta2_t = (*s).beta2_t * ap.beta2;
        lr_t = lr * sqrt(1.0 - (*s).beta2_t) / (1.0 - (*s).beta1_t);
    }
    for (var i = dense_from + lid; i < pn; i = i + HMAX) {
        opt_update(on, i, pn, ap, lr_t);
    }
    if (onehot && lid < h) {
        for (var i = 0u; i < b; i = i + 1u) {
            let c = samp_cell[i];
            var first = true;
            for (var i2 = 0u; i2 < i; i2 = i2 + 1u) {
                if (samp_cell[i2] == c) {
                    first = false;
                }
            }
            if (first) {
                opt_update(on, l.w1 + c * h + lid, pn, ap, lr_t);
            }
        }
    }
    (*s).updates = (*s).updates + 1u;
    (*s).loss_sum = (*s).loss_sum + mulb(batch_loss, ap.inv_batch);
    (*s).ep_updates = (*s).ep_updates + 1u;
    sync();
    if (ap.target_every > 0u) {
        if ((*s).updates % ap.target_every == 0u) {
            for (var i = lid; i < pn; i = i + HMAX) {
                net[on + pn + i] = net[on + i];
            }
        }
    } else {
        for (var i = lid; i < pn; i = i + HMAX) {
            let t = net[on + pn + i];
            net[on + pn + i] = t + mulb(ap.tau, net[on + i] - t);
        }
    }
    sync();
}

fn end_episode(s: ptr<function, DqnAgentState>, agent: u32, on: u32, l: Layout, ap: DqnAgentParams, goal: bool,
               lid: u32) {
    let slot = curve_slot_of((*s).episodes, params.curve_full, params.curve_stride, params.curve_len);
    if (slot != NEVER && lid == 0u) {
        curve[agent * params.curve_len + slot] =
            vec4<u32>((*s).t, bitcast<u32>((*s).ret), bitcast<u32>((*s).loss_sum), (*s).ep_updates);
    }
    let rose = (*s).ret > (*s).prev_ret;
    (*s).epsilon = epsilon_after_episode((*s).epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, rose);
    (*s).prev_ret = (*s).ret;
    (*s).episodes = (*s).episodes + 1u;
    (*s).goals = (*s).goals + select(0u, 1u, goal);
    (*s).t = 0u;
    (*s).ret = 0.0;
    (*s).loss_sum = 0.0;
    (*s).ep_updates = 0u;
    (*s).maze_cur = ap.maze + (*s).episodes % ap.maze_count;
    let random = random_start(params.mode, (*s).episodes, ap.fixed_from);
    (*s).pos = episode_start(descs[(*s).maze_cur], random, ap.seed, ap.stream, (*s).episodes);
    let home = descs[ap.maze];
    if (params.check_every > 0u && ap.maze_count == 1u && home.shortest != NEVER && (*s).conv_episode == NEVER
        && ((*s).episodes % params.check_every == 0u || (*s).episodes >= ap.episodes)) {
        (*s).greedy_len = greedy_walk(on, l, ap.maze, home.shortest, lid);
        if ((*s).greedy_len == home.shortest) {
            (*s).conv_episode = (*s).episodes;
            (*s).conv_step = (*s).clock;
            if ((ap.flags & FLAG_STOP_CONVERGED) != 0u) {
                (*s).done = 1u;
            }
        }
    }
    if ((*s).episodes >= ap.episodes) {
        (*s).done = 1u;
    }
}

fn dqn_step(s: ptr<function, DqnAgentState>, agent: u32, on: u32, l: Layout, ap: DqnAgentParams, ro: u32,
            lid: u32) {
    let desc = descs[(*s).maze_cur];
    let cell = (*s).pos;
    forward(on, l, (*s).maze_cur, cell, lid);
    let word = rng_hash(ap.seed, ap.stream, (*s).clock, DRAW_EXPLORE);
    let explore = ap.eps_mode != EPS_NONE && rng_unit_f32(word) < (*s).epsilon;
    let greedy = argmax_tie(q_out(), ap.seed, ap.stream, (*s).clock);
    let a = select(greedy, word & 3u, explore);
    let entry = trans[desc.trans_offset + cell * 4u + a];
    let goal = (entry & ENTRY_GOAL) != 0u;
    let r = select(select(params.reward_step, params.reward_wall, (entry & ENTRY_BUMP) != 0u),
                   params.reward_goal, goal);
    let t1 = (*s).t + 1u;
    let truncated = !goal && t1 >= ap.max_steps;
    let rec = cell | (a << 24u) | (((*s).maze_cur - ap.maze) << 26u);
    var slot: u32;
    if (ap.holdout > 0u && (*s).clock % params.holdout_every == params.holdout_every - 1u) {
        (*s).held = (*s).held + 1u;
        slot = ap.capacity + ((*s).held - 1u) % ap.holdout;
    } else {
        (*s).stored = (*s).stored + 1u;
        slot = ((*s).stored - 1u) % ap.capacity;
    }
    if (lid == 0u) {
        replay[REPLAY_WORDS * (ro + slot)] = rec;
        replay[REPLAY_WORDS * (ro + slot) + 1u] = entry | select(0u, ENTRY_LAST, truncated);
        replay[REPLAY_WORDS * (ro + slot) + 2u] = (*s).clock;
    }
    (*s).ret = (*s).ret + r;
    (*s).t = t1;
    (*s).clock = (*s).clock + 1u;
    (*s).epsilon = epsilon_after_step((*s).epsilon, ap.epsilon, ap.eps_mode, ap.eps_param, ap.eps_min, (*s).clock);
    // The transition just stored may be sampled at once.
    sync();
    if ((*s).stored >= ap.learn_start && (*s).clock % ap.train_every == 0u) {
        for (var u = 0u; u < ap.updates_per_step; u = u + 1u) {
            train_step(s, on, l, ap, ro, lid);
        }
    }
    if (goal && (*s).first_goal_step == NEVER) {
        (*s).first_goal_step = (*s).clock;
    }
    if (goal || truncated) {
        end_episode(s, agent, on, l, ap, goal, lid);
    } else {
        (*s).pos = entry & ENTRY_CELL;
    }
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let agent = wid.y * params.row_groups + wid.x;
    if (agent >= params.n_agents) {
        return;
    }
    let ap = agents[agent];
    let l = net_layout(params.in_dim, ap.hidden);
    var s = state[agent];
    for (var k = 0u; k < params.k_steps; k = k + 1u) {
        if (s.done != 0u) {
            break;
        }
        dqn_step(&s, agent, ap.net_offset, l, ap, ap.replay_offset, lid);
    }
    if (lid == 0u) {
        state[agent] = s;
    }
}
