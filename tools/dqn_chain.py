#!/usr/bin/env python3
"""Per gradient step of shaders/dqn_train.wgsl: barriers, the dependent chain and the work of the
busiest warp, counted from the kernel's loops (one-hot input, minibatch b, double DQN, Adam with
the sparse one-hot rows), for the kernel before issue 27 (one sample after another, thread j
owning neuron j) and after it (phases of items shared out among the 64 threads).

  python3 tools/dqn_chain.py [h ...]        (default 5 10 15 18 20 25 30 64)

Columns, per gradient step of one network:
- barriers: workgroupBarrier / sync() points the workgroup passes.
- chain: the longest run of dependent multiply-adds one thread executes (an item's independent
  accumulators count once per inner iteration; the items a thread runs in one phase add up; the
  phases add up). On a GPU each costs at least an FP add's latency (about 4 cycles).
- warp ops: lane operations (mul, xor and add of each unfused multiply-add; one per plain add) of
  the busiest warp, summed over phases of the slowest warp of each: the issue-bound time of one
  workgroup alone is about this many cycles, whatever the latency.
- MACs: multiply-adds the whole workgroup does (the arithmetic; independent of the kernel).
- serial loads (old kernel): loads that depend on the previous one, in the n-step target of each
  sample (every thread walks every sample's chain) and the duplicate-row check.

It counts loops, not instructions of a compiled binary: address arithmetic, loads and the
select()s of the tiles' edges come on top of "warp ops".
"""
import sys

THREADS = 64
WARP = 32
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
    """loops: [(items, chain per item, lane ops per item)] run one after another in one phase.
    Returns (chain of the busiest thread, ops of the busiest warp)."""
    chain = max(sum(rounds(n, t) * c for n, c, _ in loops) for t in range(THREADS))
    warp = max(
        sum(max(rounds(n, t) for t in range(w, w + WARP)) * o for n, _, o in loops)
        for w in range(0, THREADS, WARP)
    )
    return chain, warp


def backward_macs(h):
    """One sample's backward pass: dz2, W3 and b3, dz1, W2 and b2, b1 and its one-hot W1 row."""
    return h + (h + 1) * 4 + h * h + (h + 1) * h + 2 * h


def new_kernel(h, b=B, grad_rows=4):
    nj = ceil(h, 4)
    bp = ceil(b, 4) * 4
    sp = 2 * bp
    npass = sp + bp
    per = ROWS // h // 4 * 4
    bars = 0
    chain = 0
    ops = 0
    macs = 0

    def add(p, n=1):
        nonlocal chain, ops, bars
        chain += p[0]
        ops += p[1]
        bars += n

    add(phase([(b, 0, 20)]))  # sample draws
    add(phase([(bp, N_STEP, 10 * N_STEP)]))  # td_chain
    # duplicate lists (one-hot) run before the first chunk's first barrier
    dup = phase([(b, 0, 3 * b)])
    chain += dup[0]
    ops += dup[1]
    for p0 in range(0, npass, per):
        p1 = min(p0 + per, npass)
        cn = p1 - p0
        nr = ceil(cn, 4)
        add(phase([(nr * nj, 1, 16)]))  # layer 1: bias + one-hot row
        add(phase([(nr * nj, h, 16 * MUL_ADD * h)]))  # layer 2
        add(phase([(nr, h, 16 * MUL_ADD * h)]))  # layer 3
        macs += cn * (h * h + 4 * h + h)
        if p1 > sp:
            s0 = max(p0, sp) - sp
            cs = min(p1 - sp, b) - min(s0, b)
            ns = ceil(cs, 4)
            add(phase([(cs, 2, 12)]))  # errors
            # dz2, then W3 and b3 tiles of four rows over the chunk's samples
            # (grad_rows = 1: what tiles of one row x four columns would give)
            gt = ceil(h + 1, grad_rows)
            add(phase([(cs * h, 1, 2), (gt, cs, 4 * grad_rows * MUL_ADD * cs)]))
            # dz1 tiles, then W2 and b2 tiles
            add(phase([(ns * nj, h, 16 * MUL_ADD * h), (gt * nj, cs, 4 * grad_rows * MUL_ADD * cs)]))
            # b1, then the one-hot rows (a list of about one sample each)
            add(phase([(nj, cs, 4 * cs), (cs * nj, 1, 4)]))
            macs += cs * backward_macs(h)
    # Adam: dense parameters and the sampled one-hot rows, then the target copy (amortised)
    dense = h + h * h + h + 4 * h + 4
    add(phase([(dense, 1, 25), (b * h, 1, 25)]))
    add(phase([]))
    return dict(barriers=bars, chain=chain, warp_ops=ops, macs=macs, chunks=ceil(npass, per))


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
    return dict(barriers=bars, chain=chain, warp_ops=ops, macs=macs, serial_loads=serial_loads)


def main():
    hs = [int(a) for a in sys.argv[1:]] or [5, 10, 15, 18, 20, 25, 30, 64]
    print("| h | old barriers | old chain | old warp ops | new barriers | new chain | new warp ops | chunks | MACs "
          "| 1 x 4 gradient tiles: chain, warp ops |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for h in hs:
        o, n, r = old_kernel(h), new_kernel(h), new_kernel(h, grad_rows=1)
        print(
            f"| {h} | {o['barriers']} | {o['chain']:,} | {o['warp_ops']:,} | {n['barriers']} | "
            f"{n['chain']:,} | {n['warp_ops']:,} | {n['chunks']} | {n['macs']:,} | "
            f"{r['chain']:,}, {r['warp_ops']:,} |"
        )


if __name__ == "__main__":
    main()
