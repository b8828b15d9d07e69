"""mazerl's sweeps from Python: the functions behind `mazerl sweep run` and `mazerl sweep summary`,
so a folder written here is one the CLI resumes, merges and summarises, and the other way round.
See docs/sweeps.md for the spec format."""

from __future__ import annotations

import os
from typing import Any, Optional

from mazerl import _common as c
from mazerl import _core


def sweep_run(spec: "str | os.PathLike[str]", out: "str | os.PathLike[str]", *, resume: bool = False,
              shard: Optional[str] = None, shards: Optional[int] = None, batch: Optional[int] = None,
              backend: str = "auto", verbose: bool = False) -> dict:
    """Trains every run of the TOML sweep `spec` (or one shard of it) into the folder `out`, as
    `mazerl sweep run SPEC --out OUT`.

    Args:
        resume: continue the sweep already in `out`, skipping finished runs.
        shard: "k/n" (the runs whose id % n == k) or "auto" (from Slurm / Kubernetes variables).
        shards: the shard count for shard="auto" under a Kubernetes Indexed Job.
        batch: most runs trained side by side in one batch (default: by learner and device).
        backend: "auto", "cpu" or "gpu".
        verbose: print the sweep's one-line notes (device choice, batches) to stderr.

    Returns a dict: out, expected, done_before, trained, batches, interrupted, seconds, backend,
    log (the notes). Ctrl-C stops after the dispatch in flight and raises KeyboardInterrupt whose
    `result` attribute is that dict; finished batches are in out/runs.jsonl and resume=True goes on.
    """
    if shard is not None and not isinstance(shard, str):
        raise TypeError(f"invalid shard: expected a string such as \"0/4\" or \"auto\", got {type(shard).__name__}")
    if shards is not None:
        shards = c.check_count("shards", shards)
    if batch is not None:
        batch = c.check_count("batch", batch)
    return _core.sweep_run(os.fspath(spec), os.fspath(out), backend, bool(resume), shard, shards, batch,
                           bool(verbose))


def sweep_summary(out: "str | os.PathLike[str]") -> dict:
    """Statistics over seeds per configuration of the sweep folder `out`, as `mazerl sweep summary`:
    writes out/summary.csv, out/summary.md and the plots, and returns the summary as a dict: name,
    algorithm, expected, found, varying (the settings that differ between configurations) and rows,
    one per configuration: config, case, settings, runs, converged_rate, success_rate, curve_every,
    curve, and metrics (per metric: n, mean, std, median, ci95 = [low, high], or None)."""
    return _core.sweep_summary(os.fspath(out))
