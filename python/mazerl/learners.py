"""mazerl's learners from Python: keywords are the spec keys (`mazerl train q --foo-bar` is
`foo_bar=`), checked by the same settings struct the CLI and sweeps use."""

from __future__ import annotations

import json
import math
from typing import Any, Optional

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


class QResult:
    """What train_q returns.

    Attributes:
        summary: the `mazerl train q --json` summary (dict), per-agent rows under "rows".
        q: float32 Q-tables [agents, H, W, 4] (actions up, down, left, right).
        converged_episode: int64 [agents], -1 where the agent never converged.
        final_path_len: int64 [agents], -1 where the greedy path reaches no goal.
        curve_episode, curve_steps, curve_return: [agents, points] learning curves (-1 / NaN pad).
        interrupted: True when Ctrl-C stopped training early.
    """

    def __init__(self, d: dict):
        self.summary = d["summary"]
        self.q = d["q"]
        self.curve_episode = d["curve_episode"]
        self.curve_steps = d["curve_steps"]
        self.curve_return = d["curve_return"]
        rows = self.summary["rows"]
        opt = lambda k: np.array([-1 if r[k] is None else r[k] for r in rows], dtype=np.int64)  # noqa: E731
        self.converged_episode = opt("converged_episode")
        self.final_path_len = opt("final_path_len")
        self.interrupted = bool(self.summary["interrupted"])

    def __repr__(self) -> str:
        s = self.summary
        return (f"QResult(agents={s['agents']}, converged_fraction={s['converged_fraction']:.3f}, "
                f"mean_final_path_len={s['mean_final_path_len']}, interrupted={self.interrupted})")


def train_q(maze: Any = None, agents: int = 50, *, seed: int = 0, backend: str = "auto",
            steps_per_dispatch: int = 0, **settings: Any) -> QResult:
    """Trains `agents` tabular Q-learners side by side, as `mazerl train q` (agent i on RNG stream i).

    `settings` are QSettings keys: alpha, gamma, epsilon, no_epsilon, epsilon_decay, episodes,
    max_steps, reward_goal, random_start, ... (see docs/python.md). Ctrl-C stops after the dispatch
    in flight and raises KeyboardInterrupt whose `result` attribute holds the partial QResult.
    """
    m = c.as_maze(maze)
    n = c.check_count("agents", agents)
    try:
        d = _core.train_q(m, n, c.seed_word(seed) & 0xFFFFFFFF, backend, c.check_count("steps_per_dispatch", steps_per_dispatch, 0), _keywords(dict(settings)))
    except KeyboardInterrupt as e:
        if isinstance(getattr(e, "result", None), dict):
            e.result = QResult(e.result)
        raise
    return QResult(d)
