"""mazerl's learners from Python: keywords are the spec keys (`mazerl train q --foo-bar` is
`foo_bar=`), checked by the same settings struct the CLI and sweeps use. Training runs without the
GIL; Ctrl-C stops it after the dispatch in flight and raises KeyboardInterrupt whose `result`
attribute holds the partial result."""

from __future__ import annotations

import json
import math
from typing import Any, Sequence

import numpy as np

from mazerl import _common as c
from mazerl import _core


def _keywords(settings: dict) -> str:
    for k, v in settings.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"invalid {k}: {v} is not a finite number")
        if isinstance(v, np.generic):
            settings[k] = v.item()
        elif v is not None and not isinstance(v, (bool, int, float, str)):
            raise TypeError(f"invalid {k}: expected a number, a bool, a string or None, got {type(v).__name__}")
    return json.dumps(settings)


def _optional(rows: list, key: str, dtype: Any) -> np.ndarray:
    """A per-agent column of the summary rows; -1 (integers) or NaN (floats) where a row has None."""
    missing = -1 if np.issubdtype(dtype, np.integer) else np.nan
    return np.array([missing if r[key] is None else r[key] for r in rows], dtype=dtype)


class _Result:
    """What the two learners' results share: the summary, Q-values, curves, per-agent columns."""

    def __init__(self, d: dict):
        self.summary = d["summary"]
        self.q = d["q"]
        self.curve_episode = d["curve_episode"]
        self.curve_steps = d["curve_steps"]
        self.curve_return = d["curve_return"]
        rows = self.summary["rows"]
        self.converged_episode = _optional(rows, "converged_episode", np.int64)
        self.final_path_len = _optional(rows, "final_path_len", np.int64)
        self.interrupted = bool(self.summary["interrupted"])

    def __repr__(self) -> str:
        s = self.summary
        return (f"{type(self).__name__}(agents={s['agents']}, converged_fraction={s['converged_fraction']:.3f}, "
                f"mean_final_path_len={s['mean_final_path_len']}, interrupted={self.interrupted})")


class QResult(_Result):
    """What train_q returns.

    Attributes:
        summary: the `mazerl train q --json` summary (dict), per-agent rows under "rows".
        q: float32 Q-tables [agents, H, W, 4] (actions up, down, left, right).
        converged_episode: int64 [agents], -1 where the agent never converged.
        final_path_len: int64 [agents], -1 where the greedy path reaches no goal.
        curve_episode, curve_steps, curve_return: [agents, points] learning curves (-1 / NaN pad).
        interrupted: True when Ctrl-C stopped training early.
    """


class DqnResult(_Result):
    """What train_dqn returns.

    Attributes:
        summary: the `mazerl train dqn --json` summary (dict), per-network rows under "rows".
        q: float32 Q-values [agents, H, W, 4] of every network at every cell of the first maze.
        weights: one dict per network of float32 arrays w1 [in, h], b1 [h], w2 [h, h], b2 [h],
            w3 [h, 4], b3 [4] (input-major: `relu(x @ w1 + b1)` is layer 1), as --save-weights.
        hidden: int64 [agents], each network's hidden width.
        converged_episode, final_path_len: int64 [agents], -1 where there is none.
        r_targets, r2_targets, r2_vstar: float64 [agents], NaN where there is none.
        curve_episode, curve_steps, curve_return, curve_loss: [agents, points] (-1 / NaN pad).
        interrupted: True when Ctrl-C stopped training early.
    """

    def __init__(self, d: dict):
        super().__init__(d)
        rows = self.summary["rows"]
        self.weights = d["weights"]
        self.curve_loss = d["curve_loss"]
        self.hidden = np.array([r["hidden"] for r in rows], dtype=np.int64)
        self.r_targets = _optional(rows, "r_targets", np.float64)
        self.r2_targets = _optional(rows, "r2_targets", np.float64)
        self.r2_vstar = _optional(rows, "r2_vstar", np.float64)


def _call(result: type, f: Any, *args: Any) -> Any:
    """`result(f(*args))`, and the partial result of a Ctrl-C as a `result` too."""
    try:
        return result(f(*args))
    except KeyboardInterrupt as e:
        if isinstance(getattr(e, "result", None), dict):
            e.result = result(e.result)
        raise


def train_q(maze: Any = None, agents: int = 50, *, seed: int = 0, backend: str = "auto",
            steps_per_dispatch: int = 0, **settings: Any) -> QResult:
    """Trains `agents` tabular Q-learners side by side, as `mazerl train q` (agent i on RNG stream i).

    `settings` are QSettings keys: alpha, gamma, epsilon, no_epsilon, epsilon_decay, episodes,
    max_steps, reward_goal, random_start, ... (see docs/python.md). Ctrl-C stops after the dispatch
    in flight and raises KeyboardInterrupt whose `result` attribute holds the partial QResult.
    """
    m = c.as_maze(maze)
    n = c.check_count("agents", agents)
    spd = c.check_count("steps_per_dispatch", steps_per_dispatch, 0)
    return _call(QResult, _core.train_q, m, n, c.seed_word(seed) & 0xFFFFFFFF, backend, spd,
                 _keywords(dict(settings)))


TABLE5_WIDTHS = (20, 20, 15, 10, 25, 5, 30, 18, 15)


def train_dqn(maze: Any = None, agents: int = 9, *, hidden: Any = TABLE5_WIDTHS, seed: int = 0,
              backend: str = "auto", steps_per_dispatch: int = 0, eval_mazes: Sequence[Any] = (),
              **settings: Any) -> DqnResult:
    """Trains `agents` DQNs side by side, as `mazerl train dqn` (network i on RNG stream i, width
    hidden[i % len(hidden)]; the default widths are the paper's Table 5).

    `maze` is one maze or a list of them (every network trains on all, one per iteration in turn);
    `eval_mazes` are mazes the networks never see, for the greedy success rate. `settings` are
    DqnSettings keys: iterations, max_steps, encoding, gamma, epsilon, lr, batch_size, ... (see
    docs/python.md). Ctrl-C stops after the dispatch in flight and raises KeyboardInterrupt whose
    `result` attribute holds the partial DqnResult.
    """
    mazes = [c.as_maze(m) for m in maze] if isinstance(maze, (list, tuple)) else [c.as_maze(maze)]
    evals = [c.as_maze(m) for m in eval_mazes]
    widths = [hidden] if isinstance(hidden, (int, np.integer)) else list(hidden)
    widths = [c.check_count("hidden", h) for h in widths]
    n = c.check_count("agents", agents)
    spd = c.check_count("steps_per_dispatch", steps_per_dispatch, 0)
    return _call(DqnResult, _core.train_dqn, mazes, n, widths, c.seed_word(seed) & 0xFFFFFFFF, backend, spd,
                 _keywords(dict(settings)), evals)
