// dqn_train: one workgroup of DQN_THREADS threads per DQN agent; up to k_steps environment steps per
// dispatch: act on the online network, store the transition, and a minibatch gradient step every
// train_every steps. Networks, optimiser state, replay memory and learning curves stay in device
// memory; the host reads back 96 bytes per agent.
// Mirror: src/kernels/cpu/dqn_train/mirror.rs, line by line (src/kernels/cpu/dqn_train.rs says how the
// CPU's fast path keeps its bits; src/dqn/mod.rs gives the rules).
//
// A gradient step runs in phases between barriers, each a set of independent items shared out
// among the threads (`for (t = lid; t < n; t += DQN_THREADS)`): the samples' draws and n-step
// returns; the forward passes, layer by layer, in tiles of 4 x 4 outputs (four passes on one
// network, four neurons), for the bootstrap states on the target network, for double DQN on the
// online one, and the samples; the samples' errors; the backward pass, dz2 per (sample, neuron),
// dz1 in 4 x 4 tiles, the gradients of W3 a row of four actions an item, of W2 tiles of one or four
// rows x four neurons (whichever takes fewer rounds of the threads), of b1 and the one-hot rows
// four neurons an item; the optimiser and the target update per parameter. Passes run in chunks
// of equal size, as few as workgroup memory allows (chunk_passes), the samples' chunks each
// followed by their backward pass; workgroup memory holds the passes in blocks of four, so one
// vec4 load gives four passes' (or samples') value of a neuron. Every sum still runs serially in
// one thread, in the CPU mirror's order: an activation over its inputs, a gradient entry over the
// samples from zero in sample order. No float atomics, no tree reductions, so results do not
// depend on scheduling or on how items fall to threads (tile shapes and chunk sizes change no
// bit). Per gradient step at h = 10, batch 64, double DQN: 11 barriers and a chain of about 275
// dependent multiply-adds per thread (the kernel before, sample after sample: 709 and about
// 5,600); the busiest warp's lane operations 4,905 (4556a34's 4 x 4 gradient tiles: 9,513);
// tools/dqn_chain.py counts them at any width, docs/performance.md has the table.
//
// Every thread keeps its own copy of the agent's state and computes every control decision from
// the same values, so control flow is uniform across the workgroup (barriers stay legal) without a
// broadcast; thread 0 alone writes the state, replay and curve (and alone sums the minibatch's
// loss, which decides nothing).
// Prepended by the kernel table (src/kernels/table.rs): the constants and structs
// of src/kernels/layout.rs, common/rng.wgsl, common/env.wgsl, common/policy.wgsl.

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

// Workgroup memory, 30 KiB whatever h. The passes in flight, h values each: layer-1 and layer-2
// activations (act2 then holds the samples' dz1 in the backward pass), and the samples' dz2, in
// blocks of four passes: element [(r / 4) * h + k][r % 4] is row r's neuron k, so one vec4 load
// gives four passes' (or samples') values of one neuron. DQN_ROWS / h passes (rounded down to a
// multiple of 4) fit at a time; a gradient step's passes go in chunks of equal size (chunk_passes):
// all 192 of a batch of 64 up to h = 10, three chunks of 64 at h = 30, six of 32 at h = 64.
var<workgroup> act1: array<vec4<f32>, DQN_ROWS / 4u>;
var<workgroup> act2: array<vec4<f32>, DQN_ROWS / 4u>;
var<workgroup> dz2: array<vec4<f32>, DQN_ROWS / 4u>;
// Every pass of a gradient step (see minibatch_grad: the samples, the bootstrap states on the
// target network, on the online network): its input (the cell for one-hot, else the feature row's
// offset, PASS_TARGET set for the target network) and its Q-values.
var<workgroup> pin: array<u32, DQN_PASSES>;
var<workgroup> pq: array<f32, 4u * DQN_PASSES>;
// Per sample: replay index; action (+ 4 when the target bootstraps); n-step return, then the
// TD target's discount; dLoss/dQ(s, a) and the loss term; the previous and next sample of the same
// one-hot row (NEVER when none). HMAX is also the largest minibatch.
var<workgroup> samp: array<u32, HMAX>;
var<workgroup> sact: array<u32, HMAX>;
var<workgroup> sret: array<f32, HMAX>;
var<workgroup> sdisc: array<f32, HMAX>;
var<workgroup> sg: array<f32, HMAX>;
var<workgroup> sloss: array<f32, HMAX>;
var<workgroup> sprev: array<u32, HMAX>;
var<workgroup> snext: array<u32, HMAX>;

// Offsets of a network's parameters (relative to its first), as NetLayout in src/kernels/cpu/dqn_train.rs.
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

fn episode_maze(ap: DqnAgentParams, episode: u32) -> u32 {
    if ((params.mode & PARAM_POOL) != 0u) {
        return ap.maze + pool_maze(ap.maze_count, ap.seed, ap.stream, episode);
    }
    return ap.maze + episode % ap.maze_count;
}

fn random_start(mode: u32, episode: u32, fixed_from: u32) -> bool {
    return episode < fixed_from
        && ((mode & PARAM_RANDOM_START) != 0u || ((mode & PARAM_ALTERNATE_START) != 0u && episode % 2u == 1u));
}

fn relu(z: f32) -> f32 {
    return select(0.0, z, z > 0.0);
}

fn relu4(z: vec4<f32>) -> vec4<f32> {
    return select(vec4<f32>(0.0), z, z > vec4<f32>(0.0));
}

// Both kinds of barrier: storage writes (network, gradients, replay) and workgroup arrays are
// read by other threads after every phase.
fn sync() {
    storageBarrier();
    workgroupBarrier();
}

// The input of cell `cell` of maze `m` as a pass input (see pin).
fn input_of(m: u32, cell: u32) -> u32 {
    if (params.encoding == ENC_ONEHOT) {
        return cell;
    }
    return (m * params.cells + cell) * params.in_dim;
}

// The cell a stored transition's move led to (its record's first word: cell | action << 24) on
// maze m: the record keeps the maze slot where the next cell would be, so it is read back from the
// transition table.
fn next_cell(m: u32, rec: u32) -> u32 {
    return trans[descs[m].trans_offset + (rec & ENTRY_CELL) * 4u + ((rec >> 24u) & 3u)] & ENTRY_CELL;
}

// A product of four lanes and a scalar, each lane rounded on its own (mulb).
fn mulb4(a: vec4<f32>, b: f32) -> vec4<f32> {
    return bitcast<vec4<f32>>(bitcast<vec4<u32>>(a * b) ^ vec4<u32>(params.zero));
}

// Indices i0 .. i0 + 3, the ones from n on replaced by n - 1 (a tile's last block reads lanes it
// does not store).
fn lanes4(i0: u32, n: u32) -> vec4<u32> {
    return min(vec4<u32>(i0, i0 + 1u, i0 + 2u, i0 + 3u), vec4<u32>(n - 1u));
}

fn net4(at: u32, c: vec4<u32>) -> vec4<f32> {
    return vec4<f32>(net[at + c.x], net[at + c.y], net[at + c.z], net[at + c.w]);
}

// The network of the passes of a block of four (aligned blocks never mix networks: see pin).
fn pass_net(on: u32, l: Layout, p: u32) -> u32 {
    return on + select(0u, l.len, (pin[p] & PASS_TARGET) != 0u);
}

// Forward passes p0 .. p0 + cn (p0 a multiple of 4) of the network region at net[on] (online, or
// target for inputs with PASS_TARGET): for each layer, items of 4 x 4 outputs (four passes, four
// neurons or the four actions), each output summed over its inputs in order; every weight loaded
// serves four passes, every vec4 of activations (four passes' input k) four outputs. Block r / 4
// of act1/act2 holds passes p0 + r; the Q-values go to pq. Every thread must call it.
fn forward_passes(on: u32, l: Layout, p0: u32, cn: u32, lid: u32) {
    let h = l.h;
    let nj = (h + 3u) / 4u;
    let nr = (cn + 3u) / 4u;
    for (var t = lid; t < nr * nj; t = t + DQN_THREADS) {
        let r0 = (t / nj) * 4u;
        let j0 = (t % nj) * 4u;
        let rc = lanes4(r0, cn);
        let jc = lanes4(j0, h);
        let th = pass_net(on, l, p0 + r0);
        let bias = net4(th + l.b1, jc);
        var z = array<vec4<f32>, 4>(bias, bias, bias, bias);
        for (var q = 0u; q < 4u; q = q + 1u) {
            let x = pin[p0 + rc[q]] & ~PASS_TARGET;
            if (params.encoding == ENC_ONEHOT) {
                z[q] = z[q] + net4(th + l.w1 + x * h, jc);
            } else {
                for (var d = 0u; d < params.in_dim; d = d + 1u) {
                    z[q] = z[q] + mulb4(net4(th + l.w1 + d * h, jc), feat[x + d]);
                }
            }
        }
        for (var c = 0u; c < 4u; c = c + 1u) {
            if (j0 + c < h) {
                act1[(r0 / 4u) * h + j0 + c] = relu4(vec4<f32>(z[0][c], z[1][c], z[2][c], z[3][c]));
            }
        }
    }
    workgroupBarrier();
    for (var t = lid; t < nr * nj; t = t + DQN_THREADS) {
        let r0 = (t / nj) * 4u;
        let j0 = (t % nj) * 4u;
        let jc = lanes4(j0, h);
        let th = pass_net(on, l, p0 + r0);
        let bias = net4(th + l.b2, jc);
        var z = array<vec4<f32>, 4>(bias, bias, bias, bias);
        for (var k = 0u; k < h; k = k + 1u) {
            let w = net4(th + l.w2 + k * h, jc);
            let a = act1[(r0 / 4u) * h + k];
            for (var q = 0u; q < 4u; q = q + 1u) {
                z[q] = z[q] + mulb4(w, a[q]);
            }
        }
        for (var c = 0u; c < 4u; c = c + 1u) {
            if (j0 + c < h) {
                act2[(r0 / 4u) * h + j0 + c] = relu4(vec4<f32>(z[0][c], z[1][c], z[2][c], z[3][c]));
            }
        }
    }
    workgroupBarrier();
    for (var t = lid; t < nr; t = t + DQN_THREADS) {
        let r0 = t * 4u;
        let ac = vec4<u32>(0u, 1u, 2u, 3u);
        let th = pass_net(on, l, p0 + r0);
        let bias = net4(th + l.b3, ac);
        var z = array<vec4<f32>, 4>(bias, bias, bias, bias);
        for (var k = 0u; k < h; k = k + 1u) {
            let w = net4(th + l.w3 + k * 4u, ac);
            let a = act2[t * h + k];
            for (var q = 0u; q < 4u; q = q + 1u) {
                z[q] = z[q] + mulb4(w, a[q]);
            }
        }
        for (var q = 0u; q < 4u; q = q + 1u) {
            if (r0 + q < cn) {
                for (var c = 0u; c < 4u; c = c + 1u) {
                    pq[(p0 + r0 + q) * 4u + c] = z[q][c];
                }
            }
        }
    }
    workgroupBarrier();
}

// One forward pass of the online network on cell `cell` of maze `m`: its Q-values, to every thread.
fn forward_one(on: u32, l: Layout, m: u32, cell: u32, lid: u32) -> vec4<f32> {
    if (lid == 0u) {
        pin[0] = input_of(m, cell);
    }
    workgroupBarrier();
    forward_passes(on, l, 0u, 1u, lid);
    return vec4<f32>(pq[0], pq[1], pq[2], pq[3]);
}

// Greedy (first-max) path length from the start of maze m, or NEVER (see the CPU mirror).
fn greedy_walk(on: u32, l: Layout, m: u32, limit: u32, lid: u32) -> u32 {
    let desc = descs[m];
    var cell = desc.start;
    var len = NEVER;
    let steps = min(limit, desc.cells);
    for (var i = 0u; i < steps; i = i + 1u) {
        let q = forward_one(on, l, m, cell, lid);
        let entry = trans[desc.trans_offset + cell * 4u + argmax_first(q)];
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

// Sample i's n-step return along the agent's own later transitions (see the CPU mirror), its
// passes' inputs (slots: see minibatch_grad), and whether and with what discount its target
// bootstraps.
fn td_chain(i: u32, ap: DqnAgentParams, ro: u32, bp: u32, sp: u32) {
    let idx = samp[i];
    let rec = replay[REPLAY_WORDS * (ro + idx)];
    let a = (rec >> 24u) & 3u;
    pin[sp + i] = input_of(ap.maze + (replay[REPLAY_WORDS * (ro + idx) + 1u] & ENTRY_CELL), rec & ENTRY_CELL);
    var cur = idx;
    var y = 0.0;
    var disc = 1.0;
    var boot = false;
    var next = pin[sp + i];
    for (var k = 1u; k <= ap.n_step; k = k + 1u) {
        let entry = replay[REPLAY_WORDS * (ro + cur) + 1u];
        let r = select(select(params.reward_step, params.reward_wall, (entry & ENTRY_BUMP) != 0u),
                       params.reward_goal, (entry & ENTRY_GOAL) != 0u);
        y = y + mulb(disc, r);
        if ((entry & ENTRY_GOAL) != 0u) {
            break;
        }
        disc = disc * ap.gamma;
        let nxt = select(cur + 1u, 0u, cur + 1u == ap.capacity);
        let chained = k < ap.n_step && (entry & ENTRY_LAST) == 0u
            && replay[REPLAY_WORDS * (ro + nxt) + 2u] == replay[REPLAY_WORDS * (ro + cur) + 2u] + 1u;
        if (!chained) {
            boot = true;
            let m = ap.maze + (entry & ENTRY_CELL);
            next = input_of(m, next_cell(m, replay[REPLAY_WORDS * (ro + cur)]));
            break;
        }
        cur = nxt;
    }
    // A sample that does not bootstrap passes its own input (the result is not read).
    pin[i] = next | PASS_TARGET;
    if ((ap.flags & FLAG_DOUBLE_Q) != 0u) {
        pin[bp + i] = next;
    }
    sact[i] = a | select(0u, 4u, boot);
    sret[i] = y;
    sdisc[i] = disc;
}

// Samples s0 .. s0 + cn: the TD target (the bootstrap's Q-values are in pq), the error, the loss
// term and dLoss/dQ(s, a).
fn q_of(p: u32) -> vec4<f32> {
    return vec4<f32>(pq[p * 4u], pq[p * 4u + 1u], pq[p * 4u + 2u], pq[p * 4u + 3u]);
}

fn sample_errors(ap: DqnAgentParams, s0: u32, cn: u32, bp: u32, sp: u32, lid: u32) {
    for (var i = s0 + lid; i < s0 + cn; i = i + DQN_THREADS) {
        var y = sret[i];
        if ((sact[i] & 4u) != 0u) {
            let tq = q_of(i);
            var qn: f32;
            if ((ap.flags & FLAG_DOUBLE_Q) != 0u) {
                qn = tq[argmax_first(q_of(bp + i))];
            } else {
                qn = max4(tq);
            }
            y = y + mulb(sdisc[i], qn);
        }
        let e = pq[(sp + i) * 4u + (sact[i] & 3u)] - y;
        if (ap.loss == LOSS_HUBER) {
            let ae = abs(e);
            sloss[i] = select(mulb(ap.huber_delta, ae - 0.5 * ap.huber_delta), mulb(0.5 * e, e), ae <= ap.huber_delta);
            sg[i] = min(max(e, -ap.huber_delta), ap.huber_delta) * ap.inv_batch;
        } else {
            sloss[i] = mulb(e, e);
            sg[i] = (e + e) * ap.inv_batch;
        }
    }
    workgroupBarrier();
}

// Row r's neurons kc of act2 (four scalar loads).
fn act2_4(r: u32, h: u32, kc: vec4<u32>) -> vec4<f32> {
    let o = (r / 4u) * h;
    let c = r % 4u;
    return vec4<f32>(act2[o + kc.x][c], act2[o + kc.y][c], act2[o + kc.z][c], act2[o + kc.w][c]);
}

// The backward pass of samples s0 .. s0 + cn, whose passes are rows a0 .. a0 + cn of act1/act2
// (a0 a multiple of 4), added to the gradient region (which the first chunk of samples starts
// from zero). Items: dz2 per (sample, neuron); 4 x 4 tiles of dz1 (samples x neurons); the
// weight gradients in tiles of one or four rows x four columns, each entry summed over the
// chunk's samples in order, four samples' values a vec4 load. A sample whose action is not a's
// adds +0 to W3[.][a]'s entries, which changes no sum: one started from +0 never reaches -0. Each
// kind of item has a loop of its own (a software rasteriser runs a branch's code even where no
// thread takes it).
fn backward(on: u32, l: Layout, ap: DqnAgentParams, s0: u32, cn: u32, a0: u32, sp: u32, lid: u32) {
    let h = l.h;
    let gr = on + 2u * l.len;
    let first = s0 == 0u;
    let nk = (h + 3u) / 4u;
    let nr = (cn + 3u) / 4u;
    let ab = a0 / 4u;
    let ac = vec4<u32>(0u, 1u, 2u, 3u);
    // dz2[k] = W3[k][a] g where z2[k] > 0.
    for (var t = lid; t < cn * h; t = t + DQN_THREADS) {
        let r = t / h;
        let k = t - r * h;
        let z2 = act2[(ab + r / 4u) * h + k][r % 4u];
        dz2[(r / 4u) * h + k][r % 4u] =
            select(0.0, net[on + l.w3 + k * 4u + (sact[s0 + r] & 3u)] * sg[s0 + r], z2 > 0.0);
    }
    // The gradients of W3, a row of four actions an item, and of b3 (row h).
    for (var k = lid; k <= h; k = k + DQN_THREADS) {
        var acc = select(net4(gr + l.w3 + k * 4u, ac), vec4<f32>(0.0), first);
        let kk = min(k, h - 1u);
        for (var r = 0u; r < cn; r = r + 4u) {
            let a2 = act2[(ab + r / 4u) * h + kk];
            for (var q = 0u; q < 4u; q = q + 1u) {
                if (r + q < cn) {
                    let g = sg[s0 + r + q];
                    let hit = ac == vec4<u32>(sact[s0 + r + q] & 3u);
                    // Row h is b3 (the gradient g itself).
                    let v = select(mulb(a2[q], g), g, k == h);
                    acc = acc + select(vec4<f32>(0.0), vec4<f32>(v), hit);
                }
            }
        }
        for (var a = 0u; a < 4u; a = a + 1u) {
            net[gr + l.w3 + k * 4u + a] = acc[a];
        }
    }
    sync();
    // da1[k] = sum_j W2[k][j] dz2[j], dz1 = da1 where z1 > 0 (into act2).
    for (var t = lid; t < nr * nk; t = t + DQN_THREADS) {
        let rb = t / nk;
        let k0 = (t % nk) * 4u;
        let kc = lanes4(k0, h);
        var da = array<vec4<f32>, 4>();
        for (var j = 0u; j < h; j = j + 1u) {
            let w = vec4<f32>(net[on + l.w2 + kc.x * h + j], net[on + l.w2 + kc.y * h + j],
                              net[on + l.w2 + kc.z * h + j], net[on + l.w2 + kc.w * h + j]);
            let d = dz2[rb * h + j];
            for (var q = 0u; q < 4u; q = q + 1u) {
                da[q] = da[q] + mulb4(w, d[q]);
            }
        }
        for (var c = 0u; c < 4u; c = c + 1u) {
            if (k0 + c < h) {
                let at = (ab + rb) * h + k0 + c;
                let dz = vec4<f32>(da[0][c], da[1][c], da[2][c], da[3][c]);
                act2[at] = select(vec4<f32>(0.0), dz, act1[at] > vec4<f32>(0.0));
            }
        }
    }
    // The gradients of W2 and b2 (row h): tiles of four rows x four neurons where that takes no
    // more rounds of the threads (per row of the tiles) than tiles of one row.
    let n4 = (h + 4u) / 4u * nk;
    let n1 = (h + 1u) * nk;
    let rows4 = (n4 + DQN_THREADS - 1u) / DQN_THREADS * 4u <= (n1 + DQN_THREADS - 1u) / DQN_THREADS;
    for (var t = lid; t < select(n1, 0u, rows4); t = t + DQN_THREADS) {
        let k = t / nk;
        let j0 = (t - k * nk) * 4u;
        let jc = lanes4(j0, h);
        let kk = min(k, h - 1u);
        var acc = select(net4(gr + l.w2 + k * h, jc), vec4<f32>(0.0), first);
        for (var r = 0u; r < cn; r = r + 4u) {
            let o = (r / 4u) * h;
            let d0 = dz2[o + jc.x];
            let d1 = dz2[o + jc.y];
            let d2 = dz2[o + jc.z];
            let d3 = dz2[o + jc.w];
            let a1 = act1[(ab + r / 4u) * h + kk];
            for (var q = 0u; q < 4u; q = q + 1u) {
                if (r + q < cn) {
                    let d = vec4<f32>(d0[q], d1[q], d2[q], d3[q]);
                    acc = acc + select(mulb4(d, a1[q]), d, k == h);
                }
            }
        }
        for (var e = 0u; e < 4u; e = e + 1u) {
            if (j0 + e < h) {
                net[gr + l.w2 + k * h + j0 + e] = acc[e];
            }
        }
    }
    for (var t = lid; t < select(0u, n4, rows4); t = t + DQN_THREADS) {
        let k0 = (t / nk) * 4u;
        let j0 = (t % nk) * 4u;
        let kc = lanes4(k0, h + 1u);
        let jc = lanes4(j0, h);
        var acc = array<vec4<f32>, 4>();
        for (var c = 0u; c < 4u; c = c + 1u) {
            acc[c] = select(net4(gr + l.w2 + kc[c] * h, jc), vec4<f32>(0.0), first);
        }
        for (var r = 0u; r < cn; r = r + 4u) {
            let o = (r / 4u) * h;
            let d0 = dz2[o + jc.x];
            let d1 = dz2[o + jc.y];
            let d2 = dz2[o + jc.z];
            let d3 = dz2[o + jc.w];
            let oa = (ab + r / 4u) * h;
            var a1 = array<vec4<f32>, 4>(act1[oa + min(kc.x, h - 1u)], act1[oa + min(kc.y, h - 1u)],
                                         act1[oa + min(kc.z, h - 1u)], act1[oa + min(kc.w, h - 1u)]);
            for (var q = 0u; q < 4u; q = q + 1u) {
                if (r + q < cn) {
                    let d = vec4<f32>(d0[q], d1[q], d2[q], d3[q]);
                    for (var c = 0u; c < 4u; c = c + 1u) {
                        acc[c] = acc[c] + select(mulb4(d, a1[c][q]), d, kc[c] == h);
                    }
                }
            }
        }
        for (var c = 0u; c < 4u; c = c + 1u) {
            for (var e = 0u; e < 4u; e = e + 1u) {
                if (k0 + c <= h && j0 + e < h) {
                    net[gr + l.w2 + (k0 + c) * h + j0 + e] = acc[c][e];
                }
            }
        }
    }
    sync();
    // The gradient of b1.
    for (var t = lid; t < nk; t = t + DQN_THREADS) {
        let k0 = t * 4u;
        let kc = lanes4(k0, h);
        var acc = select(net4(gr + l.b1, kc), vec4<f32>(0.0), first);
        for (var r = 0u; r < cn; r = r + 4u) {
            let o = (ab + r / 4u) * h;
            let v0 = act2[o + kc.x];
            let v1 = act2[o + kc.y];
            let v2 = act2[o + kc.z];
            let v3 = act2[o + kc.w];
            for (var q = 0u; q < 4u; q = q + 1u) {
                if (r + q < cn) {
                    acc = acc + vec4<f32>(v0[q], v1[q], v2[q], v3[q]);
                }
            }
        }
        for (var c = 0u; c < 4u; c = c + 1u) {
            if (k0 + c < h) {
                net[gr + l.b1 + k0 + c] = acc[c];
            }
        }
    }
    // One-hot: each sampled row of W1 once, through its samples' list, four neurons an item.
    for (var t = lid; t < select(0u, cn * nk, params.encoding == ENC_ONEHOT); t = t + DQN_THREADS) {
        let r = t / nk;
        let k0 = (t - r * nk) * 4u;
        let kc = lanes4(k0, h);
        let i = s0 + r;
        if (sprev[i] == NEVER || sprev[i] < s0) {
            let at = gr + l.w1 + pin[sp + i] * h;
            var acc = select(net4(at, kc), vec4<f32>(0.0), sprev[i] == NEVER);
            for (var j = i; j != NEVER && j < s0 + cn; j = snext[j]) {
                acc = acc + act2_4(a0 + j - s0, h, kc);
            }
            for (var c = 0u; c < 4u; c = c + 1u) {
                if (k0 + c < h) {
                    net[at + k0 + c] = acc[c];
                }
            }
        }
    }
    // Dense inputs: W1 in tiles of four inputs x four neurons.
    let nd = select((params.in_dim + 3u) / 4u, 0u, params.encoding == ENC_ONEHOT);
    for (var t = lid; t < nd * nk; t = t + DQN_THREADS) {
        let d0 = (t / nk) * 4u;
        let k0 = (t % nk) * 4u;
        let dc = lanes4(d0, params.in_dim);
        let kc = lanes4(k0, h);
        var acc = array<vec4<f32>, 4>();
        for (var e = 0u; e < 4u; e = e + 1u) {
            acc[e] = select(net4(gr + l.w1 + dc[e] * h, kc), vec4<f32>(0.0), first);
        }
        for (var r = 0u; r < cn; r = r + 1u) {
            let x = pin[sp + s0 + r];
            let dz = act2_4(a0 + r, h, kc);
            for (var e = 0u; e < 4u; e = e + 1u) {
                acc[e] = acc[e] + mulb4(dz, feat[x + dc[e]]);
            }
        }
        for (var e = 0u; e < 4u; e = e + 1u) {
            for (var c = 0u; c < 4u; c = c + 1u) {
                if (d0 + e < params.in_dim && k0 + c < h) {
                    net[gr + l.w1 + (d0 + e) * h + k0 + c] = acc[e][c];
                }
            }
        }
    }
    sync();
}

// Passes per chunk of a gradient step's np passes: as few chunks as workgroup memory allows
// (DQN_ROWS / h passes, a multiple of 4, each), of equal size (rounded up to a multiple of 4).
fn chunk_passes(np: u32, h: u32) -> u32 {
    let most = DQN_ROWS / h / 4u * 4u;
    let chunks = (np + most - 1u) / most;
    return ((np + chunks - 1u) / chunks + 3u) / 4u * 4u;
}

// The gradient of the minibatch in samp into the gradient region; returns the summed loss (in
// thread 0; 0 in the others).
fn minibatch_grad(on: u32, l: Layout, ap: DqnAgentParams, ro: u32, lid: u32) -> f32 {
    let h = l.h;
    let b = ap.batch;
    // The passes' slots, each segment padded to a multiple of four with passes on input 0
    // (computed, never read) so that no block of four passes mixes networks: the bootstrap states
    // on the target network from 0, for double DQN on the online network from bp, then the
    // samples from sp.
    let bp = (b + 3u) / 4u * 4u;
    let sp = select(1u, 2u, (ap.flags & FLAG_DOUBLE_Q) != 0u) * bp;
    for (var i = lid; i < bp; i = i + DQN_THREADS) {
        pin[i] = PASS_TARGET;
        pin[bp + i] = 0u;
        pin[sp + i] = 0u;
        if (i < b) {
            td_chain(i, ap, ro, bp, sp);
        }
    }
    workgroupBarrier();
    // One-hot: the samples of each W1 row, as a list in sample order.
    for (var i = lid; i < select(0u, b, params.encoding == ENC_ONEHOT); i = i + DQN_THREADS) {
        let x = pin[sp + i];
        var prev = NEVER;
        var next = NEVER;
        for (var j = 0u; j < b; j = j + 1u) {
            if (pin[sp + j] == x) {
                if (j < i) {
                    prev = j;
                } else if (j > i && next == NEVER) {
                    next = j;
                }
            }
        }
        sprev[i] = prev;
        snext[i] = next;
    }
    // The passes in chunks of as many as workgroup memory holds, each chunk's samples (the last
    // chunks') followed by their errors and backward pass.
    let np = sp + bp;
    let per = chunk_passes(np, h);
    for (var p0 = 0u; p0 < np; p0 = p0 + per) {
        let p1 = min(p0 + per, np);
        forward_passes(on, l, p0, p1 - p0, lid);
        let s0 = max(p0, sp) - sp;
        let cn = min(p1 - sp, b) - min(s0, b);
        if (p1 > sp && cn > 0u) {
            sample_errors(ap, s0, cn, bp, sp, lid);
            backward(on, l, ap, s0, cn, sp + s0 - p0, sp, lid);
        }
    }
    // Thread 0's alone: only it writes the state and the curve that hold the loss.
    var batch_loss = 0.0;
    if (lid == 0u) {
        for (var i = 0u; i < b; i = i + 1u) {
            batch_loss = batch_loss + sloss[i];
        }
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
    for (var i = lid; i < b; i = i + DQN_THREADS) {
        samp[i] = rng_below(rng_hash(ap.seed, ap.stream, (*s).updates, DRAW_SAMPLE + i), n);
    }
    workgroupBarrier();
    let batch_loss = minibatch_grad(on, l, ap, ro, lid);
    let dense_from = select(0u, l.b1, onehot);
    let lr = max(ap.lr - mulb(ap.lr_slope, f32((*s).updates)), ap.lr_min);
    var lr_t = lr;
    if (ap.optimizer == OPT_ADAM) {
        (*s).beta1_t = (*s).beta1_t * ap.beta1;
        (*s).beta2_t = (*s).beta2_t * ap.beta2;
        lr_t = lr * sqrt(1.0 - (*s).beta2_t) / (1.0 - (*s).beta1_t);
    }
    // Every parameter with a gradient: the dense ones, then (one-hot) each sampled W1 row once.
    for (var i = dense_from + lid; i < pn; i = i + DQN_THREADS) {
        opt_update(on, i, pn, ap, lr_t);
    }
    let sp = select(1u, 2u, (ap.flags & FLAG_DOUBLE_Q) != 0u) * ((b + 3u) / 4u * 4u);
    for (var t = lid; t < select(0u, b * h, onehot); t = t + DQN_THREADS) {
        let i = t / h;
        if (sprev[i] == NEVER) {
            opt_update(on, l.w1 + pin[sp + i] * h + (t - i * h), pn, ap, lr_t);
        }
    }
    (*s).updates = (*s).updates + 1u;
    (*s).loss_sum = (*s).loss_sum + mulb(batch_loss, ap.inv_batch);
    (*s).ep_updates = (*s).ep_updates + 1u;
    sync();
    if (ap.target_every > 0u) {
        if ((*s).updates % ap.target_every == 0u) {
            for (var i = lid; i < pn; i = i + DQN_THREADS) {
                net[on + pn + i] = net[on + i];
            }
        }
    } else {
        for (var i = lid; i < pn; i = i + DQN_THREADS) {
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
    (*s).maze_cur = episode_maze(ap, (*s).episodes);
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
    let q = forward_one(on, l, (*s).maze_cur, cell, lid);
    let word = rng_hash(ap.seed, ap.stream, (*s).clock, DRAW_EXPLORE);
    let explore = ap.eps_mode != EPS_NONE && rng_unit_f32(word) < (*s).epsilon;
    let greedy = argmax_tie(q, ap.seed, ap.stream, (*s).clock);
    let a = select(greedy, word & 3u, explore);
    let entry = trans[desc.trans_offset + cell * 4u + a];
    let goal = (entry & ENTRY_GOAL) != 0u;
    let r = select(select(params.reward_step, params.reward_wall, (entry & ENTRY_BUMP) != 0u),
                   params.reward_goal, goal);
    let t1 = (*s).t + 1u;
    let truncated = !goal && t1 >= ap.max_steps;
    let rec = cell | (a << 24u);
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
        replay[REPLAY_WORDS * (ro + slot) + 1u] =
            ((*s).maze_cur - ap.maze) | (entry & ~ENTRY_CELL) | select(0u, ENTRY_LAST, truncated);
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
