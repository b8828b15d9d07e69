#!/usr/bin/env python3
"""Per gradient step of shaders/dqn_train.wgsl: barriers, the dependent chain and the work of the
busiest warp, counted from the kernel's loops (one-hot input, minibatch b, double DQN, Adam with
the sparse one-hot rows), for three kernels: before issue 27 (c957a7d: one sample after another,
thread j owning neuron j), its first parallel version (4556a34 .. ac64f1a: phases of items shared
out among the 64 threads, 4 x 4 gradient tiles, chunks of as many passes as fit) and today's
(gradients of W3 and W2 in tiles of one row x four columns, chunks of equal size).

  python3 tools/dqn_chain.py [h ...]           (default 5 10 15 18 20 25 30 64)
  python3 tools/dqn_chain.py --phases [h ...]  (today's kernel phase by phase)

Columns, per gradient step of one network:
- barriers: workgroupBarrier / sync() points the workgroup passes.
- chain: the longest run of dependent multiply-adds one thread executes (an item's independent
  accumulators count once per inner iteration; the items a thread runs in one phase add up; the
  phases add up). On a GPU each costs at least an FP add's latency (about 4 cycles).
- warp ops: lane operations (mul, xor and add of each unfused multiply-add; one per plain add) of
  the busiest 32-wide warp, summed over phases of the slowest warp of each: the issue-bound time of
  one workgroup alone is about this many cycles, whatever the latency.
- 8-wide mem: memory instructions (loads and stores of workgroup or storage memory; a vec4 load
  or store counts one) summed over the eight 8-wide groups of threads and over rounds, a group
  counting in every round where one of its threads has an item. 8-wide scalars: the same with the
  scalars they move (a vec4 counts four). This is what lavapipe (llvmpipe, 8 lanes of 256 bits)
  spends most of its time on: it runs a workgroup on one core, group after group, and turns each
  such instruction into a loop over the 8 lanes with a branch and a scalar load or store per lane
  and scalar, while the arithmetic runs on all 8 lanes at once. Measured (docs/performance.md),
  lavapipe's time follows the scalars more closely than the instructions.
- MACs: multiply-adds the whole workgroup does (the arithmetic; independent of the kernel).
- serial loads (old kernel): loads that depend on the previous one, in the n-step target of each
  sample (every thread walks every sample's chain) and the duplicate-row check.

It counts loops, not instructions of a compiled binary: address arithmetic and the select()s of
the tiles' edges come on top of "warp ops"; "8-wide mem" counts the loads the source names (no
common loads merged by the compiler).
"""
import sys

THREADS = 64
WARP = 32
LANES = 8  # lavapipe's 256-bit groups of 32-bit lanes
ROWS = 2048  # DQN_ROWS
B = 64
N_STEP = 2
MUL_ADD = 3  # mulb: mul, xor with params.zero (no fusion), add


def ceil(a, b):
    return -(-a // b)


def rounds(items, thread):
    """Items thread `thread` runs of `items` shared out as for (t = lid; t < items; t += 64)."""
    return 0 if thread >= items else ceil(items - thread, THREADS)


def phase(loops):
    """loops: [(items, chain per item, lane ops per item, memory instructions per item[, scalars
    they move per item, if some are vec4])] run one after another in one phase. Returns (chain of
    the busiest thread, ops of the busiest warp, memory instructions and scalars of the 8-wide
    groups)."""
    loops = [lp if len(lp) == 5 else lp + (lp[3],) for lp in loops]
    chain = max(sum(rounds(n, t) * c for n, c, _, _, _ in loops) for t in range(THREADS))
    warp = max(
        sum(max(rounds(n, t) for t in range(w, w + WARP)) * o for n, _, o, _, _ in loops)
        for w in range(0, THREADS, WARP)
    )
    groups = [
        (max(rounds(n, t) for t in range(g, g + LANES)), m, e)
        for n, _, _, m, e in loops
        for g in range(0, THREADS, LANES)
    ]
    return chain, warp, sum(r * m for r, m, _ in groups), sum(r * e for r, _, e in groups)


def backward_macs(h):
    """One sample's backward pass: dz2, W3 and b3, dz1, W2 and b2, b1 and its one-hot W1 row."""
    return h + (h + 1) * 4 + h * h + (h + 1) * h + 2 * h


def chunk_size(np_, h, balanced):
    """Passes per chunk: the most that fit (4556a34), or as many chunks as that needs, of equal
    size rounded up to a multiple of 4 (chunk_passes in the kernel)."""
    most = min(ROWS // h // 4 * 4, np_)
    if not balanced:
        return most
    return ceil(ceil(np_, ceil(np_, most)), 4) * 4


def new_kernel(h, b=B, today=True):
    """today: the kernel after the second round of issue 27 (False: 4556a34 .. ac64f1a, 4 x 4
    gradient tiles, chunks of the most passes that fit, one row a pass in workgroup memory)."""
    nj = ceil(h, 4)
    bp = ceil(b, 4) * 4
    sp = 2 * bp
    npass = sp + bp
    per = chunk_size(npass, h, today)
    out = dict(barriers=0, chain=0, warp_ops=0, mem=0, elems=0, macs=0, chunks=ceil(npass, per), per=per)
    phases = []

    def add(name, loops, bars=1):
        c, w, m, e = phase(loops)
        out["chain"] += c
        out["warp_ops"] += w
        out["mem"] += m
        out["elems"] += e
        out["barriers"] += bars
        phases.append((name, c, w, m, e))

    add("draws", [(b, 0, 20, 1)])
    add("td_chain, pass inputs", [(bp, N_STEP, 10 * N_STEP, 3 + 5 * N_STEP + 6)])
    # duplicate lists (one-hot) run before the first chunk's first barrier
    # (today: each sample's own input loaded once, not in every comparison)
    add("one-hot duplicate lists", [(b, 0, 3 * b, (b + 3) if today else (2 * b + 2))], bars=0)
    for p0 in range(0, npass, per):
        p1 = min(p0 + per, npass)
        cn = p1 - p0
        nr = ceil(cn, 4)
        # Memory instructions per item. 4556a34: the bias loaded for each of the 4 passes, one
        # scalar load per activation, 16 scalar stores; today: the bias once, a vec4 load gives
        # four passes' activation, four vec4 stores.
        if today:
            l1, l2, l3 = (29, 41), (9 + 5 * h, 21 + 8 * h), (21 + 5 * h, 21 + 8 * h)
        else:
            l1, l2, l3 = (53, 53), (33 + 8 * h, 33 + 8 * h), (33 + 8 * h, 33 + 8 * h)
        add("forward layer 1", [(nr * nj, 1, 16) + l1])
        add("forward layer 2", [(nr * nj, h, 16 * MUL_ADD * h) + l2])
        add("forward layer 3", [(nr, h, 16 * MUL_ADD * h) + l3])
        out["macs"] += cn * (h * h + 4 * h + h)
        if p1 > sp:
            s0 = max(p0, sp) - sp
            cs = min(p1 - sp, b) - min(s0, b)
            ns = ceil(cs, 4)
            q4 = ceil(cs, 4)  # blocks of four samples
            add("errors", [(cs, 2, 12, 16)])
            if today:
                # W3 and b3: one row x four actions an item; W2 and b2: four rows or one, the
                # choice that takes no more rounds of the threads
                w3 = (h + 1, cs, 4 * MUL_ADD * cs, 8 + 9 * q4, 8 + 12 * q4)
                n4, n1 = ceil(h + 1, 4) * nj, (h + 1) * nj
                if ceil(n4, THREADS) * 4 <= ceil(n1, THREADS):
                    w2 = (n4, cs, 16 * MUL_ADD * cs, 32 + 8 * q4, 32 + 32 * q4)
                else:
                    w2 = (n1, cs, 4 * MUL_ADD * cs, 8 + 5 * q4, 8 + 20 * q4)
                dz1 = (ns * nj, h, 16 * MUL_ADD * h, 5 * h + 8, 8 * h + 32)
                b1 = (nj, cs, 4 * cs, 8 + 4 * q4, 8 + 16 * q4)
                rows = (cs * nj, 1, 4, 4 + 4 + 4 + 2 * 5)
            else:
                w3 = (ceil(h + 1, 4), cs, 16 * MUL_ADD * cs, 32 + 6 * cs)
                w2 = (ceil(h + 1, 4) * nj, cs, 16 * MUL_ADD * cs, 32 + 8 * cs)
                dz1 = (ns * nj, h, 16 * MUL_ADD * h, 8 * h + 32)
                b1 = (nj, cs, 4 * cs, 8 + 4 * cs)
                rows = (cs * nj, 1, 4, 4 + 4 + 4 + 2 * 5)
            add("dz2; W3, b3 gradient", [(cs * h, 1, 2, 5), w3])
            add("dz1; W2, b2 gradient", [dz1, w2])
            add("b1, W1 rows gradient", [b1, rows])
            out["macs"] += cs * backward_macs(h)
    # Adam: dense parameters and the sampled one-hot rows, then the target copy (amortised)
    dense = h + h * h + h + 4 * h + 4
    add("Adam", [(dense, 1, 25, 7), (b * h, 1, 25, 9)])
    # the loss summed by every thread (4556a34) or by thread 0 alone (today)
    add("loss sum, target copy", [(1 if today else THREADS, 0, b, b)])
    out["phases"] = phases
    return out


def old_kernel(h, b=B):
    """Thread j owns neuron j; every sample: double DQN's two bootstrap passes, the sample's pass,
    its backward pass."""
    fwd_chain = 1 + h + h  # layer 1, 2, 3 of one pass, threads < h (< 4 for layer 3)
    fwd_ops = 1 + MUL_ADD * h + MUL_ADD * h
    bwd_chain = 1 + (1 + h + h + 1 + 1)  # W3/dz2 | b2, W2 column, da1, b1, W1 row
    bwd_ops = 4 + 1 + MUL_ADD * h + MUL_ADD * h + 2
    per_sample_bars = 3 * 3 + 2
    bars = 2 + b * per_sample_bars + 3  # samp, zero | per sample | after, opt, target
    chain = b * (3 * fwd_chain + bwd_chain)
    ops = b * (3 * fwd_ops + bwd_ops + 12)
    dense = h + h * h + h + 4 * h + 4
    chain += ceil(dense, THREADS) + b  # Adam: dense, then every sampled row's entry j
    ops += (ceil(dense, THREADS) + b) * 25
    serial_loads = b * (2 * N_STEP + 1) + b * (b - 1) // 2  # td chains; duplicate check
    macs = b * (3 * (h * h + 5 * h) + backward_macs(h))
    # 8-wide groups: threads < h make ceil(h / 8) groups; layer 3 one; every thread walks the
    # n-step chain and the duplicate check.
    gh = ceil(h, LANES)
    fwd_mem = gh * (4 + 3 + 2 * h + 2) + (2 + 2 * h)
    bwd_mem = 2 + gh * (4 + 2 + 2 + 5 * h + 6)
    mem = b * (3 * fwd_mem + bwd_mem + 8 * (3 + 5 * N_STEP))
    mem += ceil(dense, LANES) * 7 + gh * b * (7 + b // 2)
    return dict(barriers=bars, chain=chain, warp_ops=ops, mem=mem, elems=mem, macs=macs, serial_loads=serial_loads)


def main():
    args = sys.argv[1:]
    show_phases = "--phases" in args
    hs = [int(a) for a in args if a != "--phases"] or [5, 10, 15, 18, 20, 25, 30, 64]
    if show_phases:
        for h in hs:
            n = new_kernel(h)
            print(f"\nh = {h}: {n['chunks']} chunk(s) of {n['per']} passes")
            print("| phase | chain | warp ops | 8-wide mem | 8-wide scalars |")
            print("|---|---:|---:|---:|---:|")
            merged = {}
            for name, *v in n["phases"]:
                t = merged.setdefault(name, [0, 0, 0, 0])
                for i, x in enumerate(v):
                    t[i] += x
            for name, (c, w, m, e) in merged.items():
                print(f"| {name} | {c:,} | {w:,} | {m:,} | {e:,} |")
        return
    print("| h | kernel | barriers | chain | warp ops | 8-wide mem | 8-wide scalars | chunks x passes | MACs |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for h in hs:
        o = old_kernel(h)
        a = new_kernel(h, today=False)
        n = new_kernel(h)
        for name, k in (("c957a7d", o), ("ac64f1a", a), ("today", n)):
            cp = f"{k['chunks']} x {k['per']}" if "chunks" in k else "-"
            print(
                f"| {h} | {name} | {k['barriers']} | {k['chain']:,} | {k['warp_ops']:,} | "
                f"{k['mem']:,} | {k['elems']:,} | {cp} | {k['macs']:,} |"
            )


if __name__ == "__main__":
    main()
