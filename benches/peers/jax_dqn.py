#!/usr/bin/env python3
"""Same-machine JAX peer of mazerl's DQN benchmark (`mazerl bench`, rows dqn_h10 / dqn_h30).

The workload is `dqn_workload` in src/bench.rs on the `train dqn` defaults (src/settings/dqn.rs):
N independent networks on mazes/paper-61x21.txt, one-hot input over all 1281 cells,
input -> h ReLU -> h ReLU -> 4 linear; every environment step acts epsilon-greedily on the online
net, stores the transition in a 4096-slot replay and takes one gradient step on 64 transitions drawn
uniformly with replacement: double DQN with 2-step returns (gamma 0.98), Huber loss (delta 1),
Adam (3e-4 decaying linearly to 3e-5 over 250000 steps, betas 0.9/0.999, eps 1e-8 outside the
square root, bias-corrected step size as mazerl), a hard target copy every 125 gradient steps.
Episodes start on a random open cell and end at the goal (reward 1, otherwise 0) or after 1000
steps. Unit: sample-gradients/s = 64 x gradient steps per second, summed over the networks.

Written the way a careful JAX user would: the networks are a leading axis (jax.vmap); one jit call
runs --rounds x 125 steps as a lax.scan of rounds of 125 (the target copy ends each round); the
replay lives on the device and is updated in place (.at[].set on a donated carry); the random words
of a call are drawn at its start; float32 throughout. Forms of the one-hot first layer (--variant):
  gather  x @ W1 as W1[cell]; autodiff makes the scatter-add gradient; Adam on every parameter
          (what plain Adam / optax does).                            -> jax_dqn_h{h}
  sparse  the gather, and Adam only on the sampled rows of W1 (lazy Adam, as mazerl's CPU path
          does); the rest of the network dense.                      -> jax_dqn_sparse_adam_h{h}
  dense   the naive form: a one-hot vector times W1, dense Adam.     -> jax_dqn_dense_h{h}

Not modelled (small next to the gradient step): mazerl's greedy-path check at each episode end.
Random numbers come from jax.random (threefry), not mazerl's counter hash.
"""
import argparse
import math
import os
import sys
import time

import shared  # benches/peers/shared.py: --per-core's pinned processes, the output rows

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MAZE = os.path.join(ROOT, "mazes", "paper-61x21.txt")

# The benchmark's settings (src/bench.rs dqn_workload over src/settings/dqn.rs defaults).
BATCH, CAPACITY, LEARN_START, MAX_STEPS = 64, 4096, 64, 1000
GAMMA, N_STEP, HUBER = 0.98, 2, 1.0
LR, LR_MIN, LR_DECAY_STEPS = 3e-4, 3e-5, 250_000
BETA1, BETA2, ADAM_EPS = 0.9, 0.999, 1e-8
TARGET_EVERY, Q_INIT = 125, 0.3
EPS0, EPS_DECAY, EPS_MIN = 1.0, 1e-5, 0.02  # epsilon <- max(0.02, epsilon * (1 - 1e-5)) per step
R_GOAL, R_STEP, R_WALL = 1.0, 0.0, 0.0  # src/maze/rewards.rs defaults
CELL, ACT, NEXT, FLAGS, CLOCK, REW = range(6)  # the int32 words of a stored transition
GOAL, LAST = 1, 2  # FLAGS: the move entered the goal / the episode was truncated after it
NAMES = {"gather": "jax_dqn_h{}", "sparse": "jax_dqn_sparse_adam_h{}", "dense": "jax_dqn_dense_h{}"}


def load_maze(path):
    """Transition tables of a maze file, one row per line (digits 0 wall/1 open/2 start/3 goal, as
    mazes/ ships them, or ASCII #.SG): next cell, reward and goal flag per (cell, action), and the
    start candidates (open, not goal) as src/kernels/maze_set.rs makes them."""
    import numpy as np

    text = open(path).read()
    digits = text.lstrip()[:1].isdigit()
    ascii_cells = {"#": 0, ".": 1, " ": 1, "S": 2, "G": 3}
    rows = []
    for line in text.splitlines():
        if digits:
            row = [int(c) for c in line.split("%")[0] if c.isdigit()]
        else:
            row = [ascii_cells[c] for c in line.rstrip()]
        if row:
            rows.append(row)
    height, width = len(rows), len(rows[0])
    nxt = np.zeros((height * width, 4), np.int32)
    rew = np.zeros((height * width, 4), np.float32)
    goal = np.zeros((height * width, 4), bool)
    flat = [v for row in rows for v in row]
    for cell, a, to in shared.moves(rows):
        if to is None:  # a bump: the agent stays
            nxt[cell, a], rew[cell, a] = cell, R_WALL
        else:
            nxt[cell, a], goal[cell, a] = to, flat[to] == 3
            rew[cell, a] = R_GOAL if goal[cell, a] else R_STEP
    starts = np.array([i for i, v in enumerate(flat) if v in (1, 2)], np.int32)
    return nxt, rew, goal, starts


def build(h, n_nets, variant, rounds, maze):
    """(init, run): `init(seed)` makes the carry of `n_nets` networks of width `h`; `run(carry)`
    advances every network `rounds` x 125 environment steps (gradient steps) in one jit call."""
    import jax
    import jax.numpy as jnp
    from jax import lax

    nxt_t, rew_t, goal_t, starts = (jnp.asarray(x) for x in maze)
    cells_n = nxt_t.shape[0]
    tmap = jax.tree_util.tree_map

    def layer1(p, cells):  # [B] cell indices -> [B, h] first-layer pre-activations
        if variant == "dense":
            return jax.nn.one_hot(cells, cells_n, dtype=jnp.float32) @ p["w1"] + p["b1"]
        return p["w1"][cells] + p["b1"]  # the one-hot trick: a row gather

    def head(p, z1):  # the rest of the network: ReLU -> h ReLU -> 4 Q-values
        a2 = jax.nn.relu(jax.nn.relu(z1) @ p["w2"] + p["b2"])
        return a2 @ p["w3"] + p["b3"]

    def td_loss(p, z1, acts, y):  # mean Huber loss of Q(s, a) against the fixed targets y
        e = head(p, z1)[jnp.arange(BATCH), acts] - y
        ae = jnp.abs(e)
        return jnp.mean(jnp.where(ae <= HUBER, 0.5 * e * e, HUBER * (ae - 0.5 * HUBER)))

    def adam(p, m, v, g, lr_t):  # mazerl's Adam (bias correction in lr_t), on pytrees or arrays
        m = tmap(lambda m, g: BETA1 * m + (1 - BETA1) * g, m, g)
        v = tmap(lambda v, g: BETA2 * v + (1 - BETA2) * g * g, v, g)
        return tmap(lambda p, m, v: p - lr_t * m / (jnp.sqrt(v) + ADAM_EPS), p, m, v), m, v

    def init_net(key):
        k1, k2, k3 = jax.random.split(key, 3)
        # As mazerl's init_params: Glorot-uniform hidden weights (one-hot fan-in is 1), zero
        # hidden biases, a zero output layer with q_init biases (every Q starts at q_init).
        lim1, lim2 = math.sqrt(6 / (1 + h)), math.sqrt(6 / (2 * h))
        p = {"w1": jax.random.uniform(k1, (cells_n, h), jnp.float32, -lim1, lim1),
             "b1": jnp.zeros(h), "w2": jax.random.uniform(k2, (h, h), jnp.float32, -lim2, lim2),
             "b2": jnp.zeros(h), "w3": jnp.zeros((h, 4)), "b3": jnp.full(4, Q_INIT, jnp.float32)}
        zeros = tmap(jnp.zeros_like, p)
        # One int32 row per transition (one in-place row write per step, one gather per read);
        # clock -2 marks an empty slot, which no transition chains into.
        replay = jnp.zeros((CAPACITY, 6), jnp.int32).at[:, CLOCK].set(-2)
        pos = starts[jax.random.randint(k3, (), 0, starts.shape[0])]
        return {"params": p, "target": p, "m": zeros, "v": zeros, "replay": replay,
                "pos": pos, "t": jnp.int32(0)}

    def act(net, bits, clock, eps):
        """One environment step of one network, drawing from the 3 random words `bits`."""
        q = head(net["params"], layer1(net["params"], net["pos"][None]))[0]
        tie = (bits[0] >> jnp.arange(0, 32, 8, dtype=jnp.uint32)) & 0xFF  # random tie-breaking
        greedy = jnp.argmax(jnp.where(q == q.max(), tie + 1, 0)).astype(jnp.int32)
        explore = (bits[1] >> 8).astype(jnp.float32) * 2.0**-24 < eps
        a = jnp.where(explore, (bits[1] & 3).astype(jnp.int32), greedy)
        cell = net["pos"]
        goal, nxt, t1 = goal_t[cell, a], nxt_t[cell, a], net["t"] + 1
        last = ~goal & (t1 >= MAX_STEPS)  # truncated: still bootstraps, but ends the n-step chain
        flags = jnp.where(goal, GOAL, 0) | jnp.where(last, LAST, 0)
        rew = lax.bitcast_convert_type(rew_t[cell, a], jnp.int32)  # the f32 reward's bits
        row = jnp.stack([cell, a, nxt, flags, clock, rew])
        replay = net["replay"].at[clock % CAPACITY].set(row)
        start = starts[bits[2] % starts.shape[0]]  # exploring starts
        done = goal | last
        return dict(net, replay=replay, pos=jnp.where(done, start, nxt), t=jnp.where(done, 0, t1))

    def targets(net, idx):
        """Double-DQN n-step targets of replay slots `idx` (as td_chain in dqn_train.rs)."""
        rp = net["replay"]
        ret, disc = jnp.zeros(BATCH), jnp.ones(BATCH)
        alive, cur = jnp.ones(BATCH, bool), idx
        boot, has_boot = jnp.zeros(BATCH, jnp.int32), jnp.ones(BATCH, bool)
        for k in range(N_STEP):  # unrolled: N_STEP is static
            row = rp[cur]
            goal = (row[:, FLAGS] & GOAL) != 0
            rew = lax.bitcast_convert_type(row[:, REW], jnp.float32)
            ret = jnp.where(alive, ret + disc * rew, ret)
            boot = jnp.where(alive, row[:, NEXT], boot)
            has_boot = jnp.where(alive, ~goal, has_boot)
            disc = jnp.where(alive, disc * GAMMA, disc)
            if k + 1 < N_STEP:  # follow into the next transition if it continues this episode
                nx = (cur + 1) % CAPACITY
                alive &= ~goal & ((row[:, FLAGS] & LAST) == 0) & (rp[nx, CLOCK] == row[:, CLOCK] + 1)
                cur = jnp.where(alive, nx, cur)
        p, tp = net["params"], net["target"]
        a_star = jnp.argmax(head(p, layer1(p, boot)), axis=1)  # online net picks the action
        q_boot = head(tp, layer1(tp, boot))[jnp.arange(BATCH), a_star]  # target net values it
        return ret + jnp.where(has_boot, disc * q_boot, 0.0)

    def train(net, draws, n_stored, lr_t):
        """One gradient step of one network on a minibatch drawn from its replay."""
        idx = (draws % n_stored).astype(jnp.int32)  # uniform, with replacement
        y = targets(net, idx)
        cells, acts = net["replay"][idx, CELL], net["replay"][idx, ACT]
        p, m, v = net["params"], net["m"], net["v"]
        if variant != "sparse":  # gradient of every parameter, Adam on every parameter
            g = jax.grad(lambda p: td_loss(p, layer1(p, cells), acts, y))(p)
            p, m, v = adam(p, m, v, g, lr_t)
            return dict(net, params=p, m=m, v=v)
        # Lazy Adam: the gradient w.r.t. the gathered rows, each row then summed over the samples
        # of its cell (a 64 x 64 match matrix), Adam on those rows only; the rest dense as above.
        dense = lambda t: {k: x for k, x in t.items() if k != "w1"}  # noqa: E731
        rows = p["w1"][cells]
        g, g_rows = jax.grad(lambda q, r: td_loss(q, r + q["b1"], acts, y), (0, 1))(dense(p), rows)
        g_rows = (cells[:, None] == cells[None, :]).astype(jnp.float32) @ g_rows
        w1, m1, v1 = adam(rows, m["w1"][cells], v["w1"][cells], g_rows, lr_t)
        pd, md, vd = adam(dense(p), dense(m), dense(v), g, lr_t)
        put = lambda a, x: a.at[cells].set(x)  # noqa: E731  (duplicate rows write equal values)
        return dict(net, params=dict(pd, w1=put(p["w1"], w1)), m=dict(md, w1=put(m["w1"], m1)),
                    v=dict(vd, w1=put(v["w1"], v1)))

    def env_step(carry, bits):  # every network acts once; bits: [n_nets, 3 + BATCH] words
        nets, clock, updates, eps = carry
        nets = jax.vmap(act, in_axes=(0, 0, None, None))(nets, bits[:, :3], clock, eps)
        return nets, clock + 1, updates, jnp.maximum(eps * (1 - EPS_DECAY), EPS_MIN)

    def train_step(carry, bits):
        """An environment step and a gradient step of every network. The networks step in
        lockstep, so the counters, the rate schedule and the bias correction are shared scalars."""
        nets, clock, updates, eps = env_step(carry, bits)
        lr = jnp.maximum(LR - (LR - LR_MIN) / LR_DECAY_STEPS * updates, LR_MIN)
        t = (updates + 1).astype(jnp.float32)
        lr_t = lr * jnp.sqrt(1 - BETA2**t) / (1 - BETA1**t)
        n_stored = jnp.minimum(clock, CAPACITY).astype(jnp.uint32)
        nets = jax.vmap(train, in_axes=(0, 0, None, None))(nets, bits[:, 3:], n_stored, lr_t)
        return (nets, clock, updates + 1, eps), None

    def round_(carry, bits):  # TARGET_EVERY gradient steps, then the hard target copy
        (nets, *rest), _ = lax.scan(train_step, carry, bits)
        return (dict(nets, target=nets["params"]), *rest), None

    # Random words for a whole call at once (one threefry call, not one per step).
    root = jax.random.PRNGKey(1)
    draws = lambda clock, shape: jax.random.bits(  # noqa: E731
        jax.random.fold_in(root, clock), shape + (n_nets, 3 + BATCH), jnp.uint32)

    def init(seed):
        """The networks after LEARN_START - 1 steps of acting only: the next step stores the
        LEARN_START-th transition and trains, as in mazerl; gradient steps then line up with
        the target copies."""
        keys = jax.random.split(jax.random.PRNGKey(seed), n_nets)
        carry = (jax.vmap(init_net)(keys), jnp.int32(0), jnp.int32(0), jnp.float32(EPS0))
        carry, _ = lax.scan(lambda c, b: (env_step(c, b), None), carry, draws(0, (LEARN_START - 1,)))
        return carry

    def run(carry):
        """rounds x TARGET_EVERY steps of every network, each a gradient step."""
        return lax.scan(round_, carry, draws(carry[1], (rounds, TARGET_EVERY)))[0]

    return jax.jit(init, static_argnums=0), jax.jit(run, donate_argnums=0)


def measure(args, n_nets, sync=None):
    """[(variant, h, sample-gradients/s)] of `n_nets` networks; `sync()` runs before each timing."""
    import jax

    maze, out = load_maze(args.maze), []
    for variant in args.variant.split(","):
        for h in map(int, args.hidden.split(",")):
            init, run = build(h, n_nets, variant, args.rounds, maze)
            carry = jax.block_until_ready(run(init(0)))  # compile and warm up
            if sync:
                sync()
            steps, t0 = 0, time.perf_counter()
            while steps == 0 or time.perf_counter() - t0 < args.seconds:
                carry = jax.block_until_ready(run(carry))
                steps += args.rounds * TARGET_EVERY
            out.append((variant, h, n_nets * BATCH * steps / (time.perf_counter() - t0)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hidden", default="10,30", help="widths, comma-separated")
    ap.add_argument("--networks", type=int, default=64, help="networks in all")
    ap.add_argument("--seconds", type=float, default=5.0, help="timed seconds per row")
    ap.add_argument("--threads", type=int, default=0, help="XLA CPU threads (0: XLA's default)")
    ap.add_argument("--per-core", action="store_true",
                    help="one process pinned to each allowed core, the networks split among them, "
                         "timed together, rates added")
    ap.add_argument("--variant", default="gather", help="gather, sparse, dense (comma-separated)")
    ap.add_argument("--rounds", type=int, default=2, help="jit calls run rounds x 125 steps")
    ap.add_argument("--maze", default=MAZE)
    ap.add_argument("--json", action="store_true", help="a JSON list of rows on stdout")
    args = ap.parse_args()
    if args.per_core:
        cpus = shared.cores()
        assert args.networks % len(cpus) == 0, "--networks must split evenly over the cores"
        parts = shared.per_core(measure, lambda j, cpu: (args, args.networks // len(cpus)))
        rows = [(v, h, sum(part[i][2] for part in parts)) for i, (v, h, _) in enumerate(parts[0])]
        how = f"{len(cpus)} pinned processes x {args.networks // len(cpus)} networks"
    else:
        shared.xla_flags(args.threads)
        rows = measure(args, args.networks)
        how = f"1 process, XLA threads: {args.threads or 'default'}"
    import jax
    import jaxlib

    print(f"# jax {jax.__version__}, jaxlib {jaxlib.__version__}, cpu; {how}", file=sys.stderr)
    out = [{"workload": NAMES[v].format(h), "n": args.networks, "per_second": rate,
            "unit": "sample-gradients/s"} for v, h, rate in rows]
    shared.print_rows(out, args.json)


if __name__ == "__main__":
    main()
