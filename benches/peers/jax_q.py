#!/usr/bin/env python3
"""Same-machine JAX peer of mazerl's tabular Q-learning benchmark (`mazerl bench`, row q_learn).

The workload is `q_learn_workload` in src/bench.rs (the paper's case 8) over the QSettings and
reward defaults (src/settings/q.rs, src/maze/rewards.rs): N independent agents on
mazes/paper-61x21.txt, each with its own Q-table [1281 cells, 4] starting at 1.0 (optimistic),
alpha 0.7, gamma 0.7, constant epsilon 0.3, rewards goal 1 / step 0 / wall 0, episodes from the
start cell S, at most 10,000 steps. One agent-step (src/kernels/cpu/common/qlearn.rs q_step):
  1. explore when unit(w) < epsilon (unit(w) = (w >> 8) / 2^24), taking action w & 3; otherwise
     the greedy action, ties broken uniformly by a second word (the k-th tied action,
     k = below(w2, ties), looked up in a 64-entry table as mazerl's argmax_pick does);
  2. move by the transition table (a move into a wall or off the grid bumps: the agent stays);
     target = r on entering the goal (terminal), else r + gamma * max_a Q(s', a) (a truncated
     episode still bootstraps);
  3. Q(s, a) += alpha * (target - Q(s, a)); |alpha * (target - Q)| adds to the episode's dQ sum;
  4. at an episode's end (goal or step 10,000): alpha <- clamp(alpha * exp(-0.1 * mean|dQ|),
     0.05, 1); gamma += 0.001 if the return rose over the previous episode's (the first counts as a
     rise), else -= 0.001, kept in [0.5, 0.99]; back to the start cell in the same step.
Unit: agent-steps/s (one step = one Q update), summed over the agents.

Written the way a careful JAX user would: the agents are a leading axis (jax.vmap of one agent's
step); one jit call runs K steps as a lax.scan with the state donated (the Q-tables are updated in
place); float32 throughout; the episode-end arithmetic is computed every step and selected (vmap
turns branches into selects). Random words (--rng):
  hash      mazerl's own words: hash(seed 0, stream = agent index, counter = the step clock,
            DRAW_EXPLORE / DRAW_TIE) of src/rng.rs, hashed in the step: mazerl's hash and the
            same words (mazerl hoists the per-agent part of the hash; XLA may or may not).
                                                                               -> jax_q_learn
  threefry  jax.random.bits, two uint32 per agent-step, drawn for the whole call at its start
            (what stock JAX gives).                                   -> jax_q_learn_threefry

Not modelled: mazerl's greedy-path convergence check at episode ends (check_every = 1, until the
agent has converged) and its learning-curve slots. XLA's CPU backend fuses a * b + c into one
multiply-add (mazerl rounds the product on its own), exp is XLA's and mean|dQ| a division
(mazerl: a polynomial exp_neg and a reciprocal table), so values differ from mazerl's in the last
bits and runs drift apart in detail.
"""
import argparse
import os
import sys
import time

import shared  # benches/peers/shared.py: --per-core's pinned processes, the output rows

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MAZE = os.path.join(ROOT, "mazes", "paper-61x21.txt")

# The benchmark's settings (src/bench.rs q_learn_workload over src/settings/q.rs defaults).
ALPHA, GAMMA, EPSILON, Q_INIT, MAX_STEPS = 0.7, 0.7, 0.3, 1.0, 10_000
BETA, ALPHA_MIN = 0.1, 0.05  # adaptive alpha
ETA, GAMMA_MIN, GAMMA_MAX = 0.001, 0.5, 0.99  # adaptive gamma
R_GOAL, R_STEP, R_WALL = 1.0, 0.0, 0.0  # src/maze/rewards.rs defaults
CELL_MASK, GOAL_BIT, BUMP_BIT = (1 << 24) - 1, 1 << 30, 1 << 29  # one int32 transition entry
# TIE_PICK[mask * 4 + k]: the k-th set bit of the 4-bit mask (as policy.rs TIE_PICK).
TIE_PICK = [[a for a in range(4) if m >> a & 1][k] if k < bin(m).count("1") else 0
            for m in range(16) for k in range(4)]
NEVER = -1
DRAW_EXPLORE, DRAW_TIE = 3, 5  # src/rng.rs draw slots


def load_maze(path=None, text=None):
    """(entries, start, shortest) of a maze file read as src/maze/format.rs reads it: digits
    (0 wall, 1 open, 2 start, 3 goal; spaces, tabs, commas between cells, `;` or a newline ends a
    row, `%` a comment) or ASCII (# wall, . or space open, S start, G goal). `entries[cell, a]` is
    the landing cell | GOAL_BIT | BUMP_BIT, as src/kernels/maze_set.rs transition_table makes it;
    `shortest` the BFS length of the shortest path from the start to a goal."""
    import numpy as np

    text = open(path).read() if text is None else text
    text = text.lstrip("\ufeff")
    first = text.lstrip()[:1]
    rows = []
    if first.isdigit() or first in "[%" or "=" in text.split("\n", 1)[0]:
        for line in text.split("\n"):
            line = line.split("%")[0].split("=")[-1]
            for part in line.split(";"):
                row = [int(c) for c in part if c in "0123"]
                if row:
                    rows.append(row)
    else:
        lines = [ln.rstrip(" \t\r") for ln in text.split("\n")]
        ascii_cells = {"#": 0, ".": 1, " ": 1, "S": 2, "G": 3}
        rows = [[ascii_cells[c] for c in ln] for ln in lines if ln]
    height, width = len(rows), len(rows[0])
    assert all(len(r) == width for r in rows), "ragged maze"
    flat = [v for r in rows for v in r]
    assert flat.count(2) == 1, "one start cell S"
    entries = np.zeros((height * width, 4), np.int32)
    for cell, a, nxt in shared.moves(rows):
        if nxt is None:  # a bump: the agent stays
            entries[cell, a] = cell | BUMP_BIT
        else:
            entries[cell, a] = nxt | (GOAL_BIT if flat[nxt] == 3 else 0)
    start = flat.index(2)
    dist, frontier, shortest = {start: 0}, [start], NEVER
    while frontier and shortest == NEVER:
        nxt = []
        for cell in frontier:
            for e in entries[cell]:
                to = int(e) & CELL_MASK
                if e & BUMP_BIT or to in dist:
                    continue
                dist[to] = dist[cell] + 1
                if e & GOAL_BIT:
                    shortest = dist[to]
                nxt.append(to)
        frontier = nxt
    return entries, start, shortest


def agent_step(entries, start, tie_pick, s, w, tw, max_steps=MAX_STEPS):
    """One Q-learning step of one agent (the module docs), drawing the explore word `w` and the
    tie word `tw`. `s` is the agent's state dict; returns the new one."""
    import jax.numpy as jnp

    f32 = jnp.float32
    q, cell = s["q"], s["pos"]
    qs = q[cell]
    explore = (w >> 8).astype(f32) * f32(2.0**-24) < f32(EPSILON)
    tied = (qs == qs.max()).astype(jnp.int32)
    mask = tied[0] | tied[1] << 1 | tied[2] << 2 | tied[3] << 3
    ties = tied.sum().astype(jnp.uint32)
    # below(tw, ties) = (tw * ties) >> 32 (rng.rs), exactly, in 32-bit halves.
    k = ((tw >> 16) * ties + (((tw & 0xFFFF) * ties) >> 16)) >> 16
    greedy = tie_pick[mask * 4 + k.astype(jnp.int32)]
    a = jnp.where(explore, (w & 3).astype(jnp.int32), greedy)
    entry = entries[cell, a]
    goal, nxt = (entry & GOAL_BIT) != 0, entry & CELL_MASK
    r = jnp.where(goal, f32(R_GOAL), jnp.where((entry & BUMP_BIT) != 0, f32(R_WALL), f32(R_STEP)))
    t1 = s["t"] + 1
    end = goal | (t1 >= max_steps)  # the goal, or truncation (which still bootstraps)
    max_next = jnp.where(goal, f32(0), q[nxt].max())
    change = s["alpha"] * (s["gamma"] * max_next + r - qs[a])
    q = q.at[cell, a].set(qs[a] + change)
    dq, ret = s["dq_sum"] + jnp.abs(change), s["ret"] + r
    # The episode's end, computed every step and selected.
    alpha_end = jnp.clip(s["alpha"] * jnp.exp(-BETA * (dq / t1.astype(f32))), ALPHA_MIN, 1.0)
    rose = ret > s["prev_ret"]
    gamma_end = jnp.clip(s["gamma"] + jnp.where(rose, f32(ETA), f32(-ETA)), GAMMA_MIN, GAMMA_MAX)
    zero = f32(0)
    return {"q": q, "pos": jnp.where(end, start, nxt), "t": jnp.where(end, 0, t1),
            "alpha": jnp.where(end, alpha_end, s["alpha"]),
            "gamma": jnp.where(end, gamma_end, s["gamma"]),
            "dq_sum": jnp.where(end, zero, dq), "ret": jnp.where(end, zero, ret),
            "prev_ret": jnp.where(end, ret, s["prev_ret"]),
            "episodes": s["episodes"] + end, "goals": s["goals"] + goal}


def init_state(n, cells, start):
    import jax.numpy as jnp

    f = lambda v: jnp.full(n, v, jnp.float32)  # noqa: E731
    return {"q": jnp.full((n, cells, 4), Q_INIT, jnp.float32), "pos": jnp.full(n, start, jnp.int32),
            "t": jnp.zeros(n, jnp.int32), "alpha": f(ALPHA), "gamma": f(GAMMA), "dq_sum": f(0),
            "ret": f(0), "prev_ret": f(-3.4028235e38),  # -f32::MAX: the first episode rises
            "episodes": jnp.zeros(n, jnp.int32), "goals": jnp.zeros(n, jnp.int32)}


def lcg(v):
    import numpy as np

    return v * np.uint32(1664525) + np.uint32(1013904223)


def mazerl_hash(seed, stream, counter, draw):
    """mazerl's random word `hash(seed, stream, counter, draw)` (src/rng.rs: lowbias32 of pcg4d's
    first word) on uint32 arrays (jax.numpy or numpy, wrapping arithmetic)."""
    import numpy as np

    x, y, z, w = lcg(seed), lcg(stream), lcg(counter), lcg(draw)
    x = x + y * w
    y = y + z * x
    z = z + x * y
    w = w + y * z
    x, y, w = x ^ x >> 16, y ^ y >> 16, w ^ w >> 16
    x = x + y * w  # pcg4d's first output word (the rest is not read)
    x ^= x >> 16
    x *= np.uint32(0x7FEB352D)
    x ^= x >> 15
    x *= np.uint32(0x846CA68B)
    return x ^ x >> 16


def build(maze, n, k_steps, rng, stream0=0, max_steps=MAX_STEPS):
    """`run((agents, clock))`: `k_steps` steps of each of the `n` agents in one jit call. The
    agents step in lockstep, so the clock (steps taken) is one scalar. Random words: `hash`, the
    ones mazerl draws (seed 0, stream = agent index from `stream0`, counter = the clock, draws
    DRAW_EXPLORE and DRAW_TIE), hashed in the step; `threefry`, jax.random.bits for the whole call
    at its start."""
    import jax
    import jax.numpy as jnp
    from jax import lax

    entries, start, _ = maze
    entries, tie_pick = jnp.asarray(entries), jnp.asarray(TIE_PICK, jnp.int32)
    step = jax.vmap(lambda s, w, tw: agent_step(entries, start, tie_pick, s, w, tw, max_steps))
    u32 = jnp.uint32
    streams = stream0 + jnp.arange(n, dtype=u32)

    def run_hash(carry):
        def body(carry, _):
            s, clock = carry
            c = clock.astype(u32)
            words = (mazerl_hash(u32(0), streams, c, u32(DRAW_EXPLORE)),
                     mazerl_hash(u32(0), streams, c, u32(DRAW_TIE)))
            return (step(s, *words), clock + 1), None
        return lax.scan(body, carry, length=k_steps)[0]

    root = jax.random.fold_in(jax.random.PRNGKey(0), stream0)

    def run_threefry(carry):
        s, clock = carry
        words = jax.random.bits(jax.random.fold_in(root, clock), (k_steps, 2, n), u32)
        s = lax.scan(lambda s, ww: (step(s, ww[0], ww[1]), None), s, words)[0]
        return s, clock + k_steps

    return jax.jit(run_hash if rng == "hash" else run_threefry, donate_argnums=0)


def greedy_lengths(q, maze):
    """Length of every agent's greedy path (first-max actions) from the start to the goal, or
    NEVER when it bumps or runs past the maze's cell count (policy.rs walk_len)."""
    import numpy as np

    entries, start, _ = maze
    n, cells = q.shape[0], q.shape[1]
    cell = np.full(n, start)
    out = np.full(n, NEVER)
    alive = np.ones(n, bool)
    rows = np.arange(n)
    for i in range(cells):
        e = entries[cell, np.argmax(q[rows, cell], axis=1)]
        hit = alive & (e & GOAL_BIT != 0)
        out[hit] = i + 1
        alive &= (e & (GOAL_BIT | BUMP_BIT)) == 0
        if not alive.any():
            break
        cell = e & CELL_MASK
    return out


def reference_hash(seed, stream, counter, draw):
    """mazerl's hash in Python integers, written apart from `mazerl_hash` (as
    tests/data/pcg4d_reference.py)."""
    m = 0xFFFFFFFF
    x, y, z, w = [(t * 1664525 + 1013904223) & m for t in (seed, stream, counter, draw)]
    x = (x + y * w) & m
    y = (y + z * x) & m
    z = (z + x * y) & m
    w = (w + y * z) & m
    x, y, z, w = x ^ x >> 16, y ^ y >> 16, z ^ z >> 16, w ^ w >> 16
    x = (x + y * w) & m
    x ^= x >> 16
    x = (x * 0x7FEB352D) & m
    x ^= x >> 15
    x = (x * 0x846CA68B) & m
    return x ^ x >> 16


def reference_steps(maze, state, steps, max_steps, clock=0):
    """The plain reference: the rules of q_step / end_episode (qlearn.rs), agent by agent, step by
    step, in numpy float32 scalars, drawing mazerl's words (seed 0, stream = agent index)."""
    import numpy as np

    entries, start, _ = maze
    f = np.float32
    s = {k: np.array(v).copy() for k, v in state.items()}
    for c in range(clock, clock + steps):
        for i in range(s["pos"].shape[0]):
            w, tw = reference_hash(0, i, c, DRAW_EXPLORE), reference_hash(0, i, c, DRAW_TIE)
            cell = int(s["pos"][i])
            qs = s["q"][i, cell].copy()
            if f((w >> 8) * 2.0**-24) < f(EPSILON):
                a = w & 3
            else:
                tied = [b for b in range(4) if qs[b] == qs.max()]
                a = tied[(tw * len(tied)) >> 32]
            e = int(entries[cell, a])
            goal = e & GOAL_BIT != 0
            r = f(R_GOAL if goal else R_WALL if e & BUMP_BIT else R_STEP)
            t1 = int(s["t"][i]) + 1
            max_next = f(0) if goal else s["q"][i, e & CELL_MASK].max()
            change = f(s["alpha"][i] * f(f(s["gamma"][i] * max_next) + r - qs[a]))
            s["q"][i, cell, a] = qs[a] + change
            dq, ret = f(s["dq_sum"][i] + abs(change)), f(s["ret"][i] + r)
            if goal or t1 >= max_steps:
                mean = f(dq / f(t1))
                alpha = f(s["alpha"][i] * np.exp(f(-BETA) * mean))
                s["alpha"][i] = min(max(alpha, f(ALPHA_MIN)), f(1))
                g = s["gamma"][i] + (f(ETA) if ret > s["prev_ret"][i] else -f(ETA))
                s["gamma"][i] = min(max(g, f(GAMMA_MIN)), f(GAMMA_MAX))
                s["prev_ret"][i] = ret
                s["episodes"][i] += 1
                s["goals"][i] += goal
                s["pos"][i], s["t"][i], s["ret"][i], s["dq_sum"][i] = start, 0, 0, 0
            else:
                s["pos"][i], s["t"][i], s["ret"][i], s["dq_sum"][i] = e & CELL_MASK, t1, ret, dq
    return s


def self_check():
    """Checks against plain references, cheap (a few seconds, mostly compiling): the hash against
    mazerl's known answers (tests/it/rng.rs); one update on a 3x3 maze printed in full; then 300
    steps of 8 agents there with a step cap of 7 (goals, truncations, bumps, ties and both adaptive
    rules all happen), the JAX run (`build`, the benchmark's own jit function) against
    `reference_steps`. Returns a line for the report; raises on a mismatch."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    u32 = np.uint32
    known = {(0, 0, 0, 0): 0x464C21A5, (42, 7, 1000, 3): 0x7D89CBFF, (2**32 - 1,) * 4: 0xF6E87787}
    for key, want in known.items():
        got = int(jax.jit(mazerl_hash)(*map(u32, key)))
        assert got == want == reference_hash(*key), (key, hex(got), hex(want))
    maze = load_maze(text="2 1 1\n0 0 1\n3 1 1\n")
    entries, start, _ = maze
    n, steps, cap = 8, 300, 7
    state = init_state(n, 9, start)
    # One update: the first step of the first agent that acts greedily there.
    one_ref = reference_steps(maze, state, 1, cap)
    one = build(maze, n, 1, "hash", max_steps=cap)((init_state(n, 9, start), jnp.int32(0)))[0]
    greedy = lambda i: (reference_hash(0, i, 0, DRAW_EXPLORE) >> 8) * 2.0**-24 >= EPSILON  # noqa
    i = next(i for i in range(n) if greedy(i))
    qr, qj = one_ref["q"][i, start], np.asarray(one["q"][i, start])
    # XLA's CPU backend contracts a * b + c into a fused multiply-add (mazerl forbids that, for
    # bit parity with its GPU path), so Q-values may differ from the reference by an ulp.
    assert np.allclose(qr, qj, rtol=1e-6) and one_ref["pos"][i] == int(one["pos"][i]), (qr, qj)
    print(f"# self-check, agent {i}'s first (greedy) step from the start of a 3x3 maze, Q row "
          f"1,1,1,1 (a 4-way tie): numpy Q row {[float(x) for x in qr]} -> cell "
          f"{int(one_ref['pos'][i])}; jax {[float(x) for x in qj]} -> cell {int(one['pos'][i])}",
          file=sys.stderr)
    ref = reference_steps(maze, state, steps, cap)
    got, clock = jax.block_until_ready(
        build(maze, n, steps, "hash", max_steps=cap)((init_state(n, 9, start), jnp.int32(0))))
    assert int(clock) == steps
    worst = 0.0
    for key, v in ref.items():
        g = np.asarray(got[key])
        if v.dtype.kind == "f":
            worst = max(worst, float(np.max(np.abs(g - v))))
            assert np.allclose(g, v, rtol=1e-5, atol=1e-6), (key, g, v)
        else:
            assert np.array_equal(g, v), (key, g, v)
    line = (f"hash = mazerl's known answers; 3x3 maze, {n} agents x {steps} steps (cap {cap}): "
            f"{int(ref['episodes'].sum())} episodes, {int(ref['goals'].sum())} goals, "
            f"jax = numpy reference (max |diff| {worst:.1e})")
    print(f"# self-check: {line}", file=sys.stderr)
    return line


def steps_per_call(args, n):
    return args.steps or max(16, min(2048, (1 << 22) // n))


def measure(args, n, rng, stream0=0, sync=None):
    """(agent-steps/s, what the agents learnt) of `n` agents; `sync()` runs before the timing."""
    import jax
    import jax.numpy as jnp

    maze = load_maze(args.maze)
    k = steps_per_call(args, n)
    run = build(maze, n, k, rng, stream0)
    carry = (init_state(n, maze[0].shape[0], maze[1]), jnp.int32(0))
    carry = jax.block_until_ready(run(run(carry)))  # compile and warm up
    if sync:
        sync()
    calls, t0 = 0, time.perf_counter()
    while calls == 0 or time.perf_counter() - t0 < args.seconds:
        carry = jax.block_until_ready(run(carry))
        calls += 1
    rate = n * k * calls / (time.perf_counter() - t0)
    return rate, summary(carry, maze)


def summary(carry, maze):
    """What the agents learnt: episodes, goals, rates, and their greedy paths from the start."""
    import numpy as np

    s, clock = carry
    g = greedy_lengths(np.asarray(s["q"]), maze)
    return {"steps_per_agent": int(clock), "episodes": float(np.asarray(s["episodes"]).mean()),
            "goal_episodes": float(np.asarray(s["goals"]).mean()),
            "greedy_reaches_goal": float((g != NEVER).mean()),
            "greedy_shortest": float((g == maze[2]).mean()), "shortest": maze[2],
            "alpha": float(np.asarray(s["alpha"]).mean()),
            "gamma": float(np.asarray(s["gamma"]).mean())}


def learn_check(args):
    """Trains `--learn-agents` agents for `--learn-steps` steps each (the benchmark's function,
    not timed) and reports what they learnt: a run that is fast but learns nothing is wrong."""
    import jax
    import jax.numpy as jnp

    maze = load_maze(args.maze)
    n, k = args.learn_agents, 4096
    run = build(maze, n, k, args.rng.split(",")[0])
    carry = (init_state(n, maze[0].shape[0], maze[1]), jnp.int32(0))
    t0 = time.perf_counter()
    for _ in range(-(-args.learn_steps // k)):
        carry = run(carry)
    learnt = summary(jax.block_until_ready(carry), maze)
    print(f"# learning check ({n} agents, {time.perf_counter() - t0:.1f} s): " + describe(learnt),
          file=sys.stderr)
    return learnt


def describe(learnt):
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                     for k, v in learnt.items())


def per_core(args, n, rng):
    """--per-core: one pinned process per allowed core, the agents (and their streams) split
    among them, timed together (a barrier after compiling), rates added."""
    cpus = shared.cores()
    assert n % len(cpus) == 0, "--agents must split evenly over the cores"
    m = n // len(cpus)
    parts = shared.per_core(measure, lambda j, cpu: (args, m, rng, j * m))
    return sum(r for r, _ in parts), parts[0][1], f"{len(cpus)} pinned processes x {m} agents"


NAMES = {"hash": "jax_q_learn", "threefry": "jax_q_learn_threefry"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--agents", default="4096", help="agent counts, comma-separated")
    ap.add_argument("--seconds", type=float, default=5.0, help="timed seconds per row")
    ap.add_argument("--steps", type=int, default=0,
                    help="steps per jit call (0: 2^22 / agents, in [16, 2048])")
    ap.add_argument("--rng", default="hash",
                    help="hash (mazerl's words, hashed in the step), threefry (jax.random.bits "
                         "drawn per call); comma-separated")
    ap.add_argument("--threads", type=int, default=0, help="XLA CPU threads (0: XLA's default)")
    ap.add_argument("--per-core", action="store_true",
                    help="one process pinned to each allowed core, the agents split among them, "
                         "timed together, rates added")
    ap.add_argument("--no-check", action="store_true", help="skip the 3x3 reference self-check")
    ap.add_argument("--learn-steps", type=int, default=0,
                    help="also train --learn-agents agents this many steps each and report what "
                         "they learnt (untimed; 0: skip)")
    ap.add_argument("--learn-agents", type=int, default=64)
    ap.add_argument("--maze", default=MAZE)
    ap.add_argument("--json", action="store_true", help="a JSON list of rows on stdout")
    args = ap.parse_args()
    if not args.per_core:
        shared.xla_flags(args.threads)
    import jax
    import jaxlib

    check = None if args.no_check else self_check()
    learnt_long = learn_check(args) if args.learn_steps else None
    out = []
    for rng in args.rng.split(","):
        for n in map(int, args.agents.split(",")):
            if args.per_core:
                rate, learnt, how = per_core(args, n, rng)
            else:
                how = f"1 process, XLA threads: {args.threads or 'default'}"
                rate, learnt = measure(args, n, rng)
            print(f"# {NAMES[rng]} n={n} ({how}); after the timing, the first process's agents: "
                  + describe(learnt), file=sys.stderr)
            procs = len(os.sched_getaffinity(0)) if args.per_core else 1
            out.append({"workload": NAMES[rng], "n": n, "per_second": rate, "unit": "agent-steps/s",
                        "how": how, "steps_per_call": steps_per_call(args, n // procs),
                        "learnt_after_timing": learnt, "learning_check": learnt_long,
                        "self_check": check})
    print(f"# jax {jax.__version__}, jaxlib {jaxlib.__version__}, cpu", file=sys.stderr)
    shared.print_rows(out, args.json)


if __name__ == "__main__":
    main()
