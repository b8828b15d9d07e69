"""`python -m mazerl.bench`: env-steps/s through VectorEnv.step (one Python call per step of every
environment) for coords and onehot observations, with new arrays per step (copy=True, the default)
and reused ones (copy=False); coords and the 7x7 view on a pool of 1000 generated 21x21 mazes (a new
maze every episode) and the view on the paper maze; beside the Rust-native `mazerl bench` env_step
rate (multi-step dispatches, no Python) and Gymnasium's SyncVectorEnv over as many MazeEnvs.

    python -m mazerl.bench [--sizes 1,64,1024,4096] [--seconds 0.5] [--mazerl PATH] [--json]

Timings are wall-clock after one warm-up call, the best of five blocks of calls (each a fifth of
--seconds: a shared machine's pauses fall in some blocks, not all); actions are drawn before timing.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import time

import numpy as np

import mazerl


def rate(step, n: int, seconds: float) -> float:
    step()
    best = 0.0
    for _ in range(5):
        calls, t0 = 0, time.perf_counter()
        while True:
            for _ in range(8):
                step()
            calls += 8
            dt = time.perf_counter() - t0
            if dt >= seconds / 5:
                break
        best = max(best, n * calls / dt)
    return best


def env_rate(env, n: int, seconds: float) -> float:
    """env-steps/s of `env.step` (a vector env of n envs), actions drawn before timing."""
    env.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, 4, size=(64, n))
    i = [0]

    def step():
        env.step(acts[i[0] & 63])
        i[0] += 1

    return rate(step, n, seconds)


def vector_rate(n: int, obs: str, seconds: float, backend: str, copy: bool = True, maze=None) -> float:
    # Episodes of at most 200 steps on a pool, so that every environment draws many mazes.
    steps = 200 if isinstance(maze, mazerl.MazePool) else 10_000
    env = mazerl.VectorEnv(maze, num_envs=n, obs=obs, backend=backend, copy=copy, max_episode_steps=steps)
    return env_rate(env, n, seconds)


def sync_rate(n: int, seconds: float) -> float:
    import gymnasium

    return env_rate(gymnasium.vector.SyncVectorEnv([lambda: mazerl.MazeEnv() for _ in range(n)]), n, seconds)


def native_rates(binary: str | None, sizes: list[int]) -> tuple[dict[int, float], dict[int, float]]:
    """The `mazerl bench` env_step and env_step_pool rates by batch size."""
    binary = binary or os.environ.get("MAZERL_BIN") or shutil.which("mazerl")
    if not binary:
        return {}, {}
    out = subprocess.run(
        [binary, "bench", "--backend", "cpu", "--sizes", ",".join(map(str, sizes)), "--dqn-sizes", "1",
         "--dqn-hidden", "10", "--quick", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    rows = json.loads(out)
    pick = lambda w: {r["n"]: r["steps_per_second"] for r in rows if r["workload"] == w}  # noqa: E731
    return pick("env_step"), pick("env_step_pool")


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m mazerl.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="1,64,1024,4096")
    p.add_argument("--seconds", type=float, default=0.5)
    p.add_argument("--backend", default="cpu")
    p.add_argument("--mazerl", help="the mazerl binary, for the native rate (default: $MAZERL_BIN or PATH)")
    p.add_argument("--no-sync", action="store_true", help="skip SyncVectorEnv")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    sizes = [int(s) for s in a.sizes.split(",")]
    native, native_pool = native_rates(a.mazerl, sizes)
    pool = mazerl.MazePool.generate(1000, 21, 21, seed=0)
    rows = []
    for n in sizes:
        row = {"n": n, "coords": vector_rate(n, "coords", a.seconds, a.backend),
               "coords_reused": vector_rate(n, "coords", a.seconds, a.backend, copy=False),
               "onehot": vector_rate(n, "onehot", a.seconds, a.backend),
               "onehot_reused": vector_rate(n, "onehot", a.seconds, a.backend, copy=False),
               "view": vector_rate(n, "view", a.seconds, a.backend),
               "view_reused": vector_rate(n, "view", a.seconds, a.backend, copy=False),
               "pool_coords": vector_rate(n, "coords", a.seconds, a.backend, maze=pool),
               "pool_coords_reused": vector_rate(n, "coords", a.seconds, a.backend, copy=False, maze=pool),
               "pool_view_reused": vector_rate(n, "view", a.seconds, a.backend, copy=False, maze=pool),
               "native": native.get(n), "native_pool": native_pool.get(n),
               "sync": None if a.no_sync else sync_rate(n, a.seconds)}
        rows.append(row)
    if a.json:
        print(json.dumps(rows))
        return
    dev = mazerl.VectorEnv(None, num_envs=1, backend=a.backend).device
    print(f"env-steps/s, VectorEnv on {dev}; paper maze 61x21 unless 'pool' (1000 generated 21x21 mazes, "
          "a new one every episode); 'reused' columns are copy=False; view is 7x7")
    cols = ["coords", "coords_reused", "onehot", "onehot_reused", "view", "view_reused", "pool_coords",
            "pool_coords_reused", "pool_view_reused", "native", "native_pool", "sync"]
    print(f"{'envs':>6} " + " ".join(f"{k:>{max(10, len(k))}}" for k in cols) + f" {'coords/sync':>12}")
    for r in rows:
        f = lambda v: "-" if v is None else f"{v:.3g}"  # noqa: E731
        cs = "-" if not r["sync"] else f"{r['coords'] / r['sync']:.0f}x"
        print(f"{r['n']:>6} " + " ".join(f"{f(r[k]):>{max(10, len(k))}}" for k in cols) + f" {cs:>12}")

if __name__ == "__main__":
    main()
