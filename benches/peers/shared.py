"""What the JAX peers share: the maze's moves, `--per-core` (one spawned process pinned to each
allowed core, one XLA thread each, all timed together after a barrier, their results gathered)
and the output rows."""
import json
import multiprocessing as mp
import os
import sys
from queue import Empty


MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))  # mazerl's action order: up, down, left, right


def moves(rows):
    """`(cell, action, next)` for every cell and action of the grid `rows` (row-major cells, value
    0 a wall): `next` is the cell the move enters, or None for a bump (into a wall or off the
    grid: the agent stays)."""
    height, width = len(rows), len(rows[0])
    for r in range(height):
        for c in range(width):
            for a, (dr, dc) in enumerate(MOVES):
                nr, nc = r + dr, c + dc
                inside = 0 <= nr < height and 0 <= nc < width and rows[nr][nc] != 0
                yield r * width + c, a, (nr * width + nc if inside else None)


def xla_flags(threads):
    """Sets XLA's CPU thread pool to `threads` (0: XLA's default); 1 also turns off Eigen's own
    threads. Must run before jax is imported."""
    if threads:
        eigen = "false" if threads == 1 else "true"
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + f" --xla_cpu_multi_thread_eigen="
                                   f"{eigen} intra_op_parallelism_threads={threads}")


def cores():
    """The cores this process may run on."""
    return sorted(os.sched_getaffinity(0))


def _worker(cpu, measure, args, barrier, queue):
    os.sched_setaffinity(0, {cpu})
    xla_flags(1)
    queue.put(measure(*args, sync=barrier.wait))


def per_core(measure, args_of):
    """Runs `measure(*args_of(j, cpu), sync=wait)` in a process pinned to each allowed core (the
    j-th of them), where `measure` calls `wait()` once compiled, and returns their results in the
    order they arrive. `measure` must be a module-level function (it is pickled by name); the
    children import jax after pinning themselves."""
    cpus = cores()
    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(len(cpus)), ctx.Queue()
    procs = [ctx.Process(target=_worker, args=(cpu, measure, args_of(j, cpu), barrier, queue))
             for j, cpu in enumerate(cpus)]
    for p in procs:
        p.start()
    parts = []
    while len(parts) < len(procs):
        try:
            parts.append(queue.get(timeout=1))
        except Empty:  # a process that died would leave the others waiting at the barrier
            if any(p.exitcode not in (None, 0) for p in procs):
                for p in procs:
                    p.terminate()
                sys.exit("a pinned process failed")
    for p in procs:
        p.join()
    return parts


def print_rows(rows, as_json):
    """The result rows (`workload`, `n`, `per_second`, `unit`, ...) as JSON or one line each."""
    if as_json:
        print(json.dumps(rows, indent=1))
    else:
        for r in rows:
            print(f"{r['workload']} n={r['n']}: {r['per_second']:.3e} {r['unit']}")
