"""mazerl.MazeEnv: one maze environment as a gymnasium.Env (`gymnasium.make("mazerl/Maze-v0")`)."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium import spaces

from mazerl import _common as c


class MazeEnv(gymnasium.Env):
    """One maze environment, stepped by the same Rust code as VectorEnv (a batch of one).

    Arguments as VectorEnv's (no num_envs or autoreset_mode); backend defaults to "cpu". `maze` may
    be a MazePool: each episode's maze is drawn from it, and `reset` info gives its index as
    `info["maze"]`. Reaching a goal terminates; max_episode_steps steps without one truncate. Call
    reset() after either. Env i of a VectorEnv reset with seed s replays a MazeEnv reset with seed
    s + i, episode after episode.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        maze: Any = None,
        obs: str = "coords",
        random_start: bool = False,
        max_episode_steps: int = 10_000,
        reward_goal: float = 1.0,
        reward_step: float = 0.0,
        reward_wall: float = 0.0,
        backend: str = "cpu",
        render_mode: Optional[str] = None,
        view_size: Optional[int] = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"invalid render_mode: {render_mode!r} is not one of ansi, rgb_array (or None)")
        mazes, _, pool = c.maze_list(maze, 1)
        self.pool = pool
        self.maze = None if pool else mazes[0]
        self.mazes = mazes
        self._args = (mazes, [0], obs, "next_step", random_start, max_episode_steps, reward_goal,
                      reward_step, reward_wall, backend, True, pool, view_size)
        self._core = c.make_core(*self._args)
        self.obs_kind = obs
        self.render_mode = render_mode
        self.observation_space = c.obs_space(self._core)
        self.action_space = spaces.Discrete(4)
        self._seeded = False
        self._done = True
        self._closed = False

    def _live(self, what: str):
        if self._closed:
            raise c.closed_error(f"MazeEnv.{what}()")
        return self._core

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        core = self._live("reset")
        if options:
            raise ValueError(f"invalid options: {sorted(options)} are not supported")
        word = None if seed is None else c.seed_word(seed)
        super().reset(seed=word)
        if word is not None:
            obs, mazes = core.reset([word])
        elif not self._seeded:
            obs, mazes = core.reset([int(self.np_random.integers(0, 2**32))])
        else:
            obs, mazes = core.reset(None)
        self._seeded = True
        self._done = False
        return obs[0], ({} if mazes is None else {"maze": int(mazes[0])})

    def step(self, action: Any):
        core = self._live("step")
        if self._done:
            raise RuntimeError("step() after the episode ended (or before reset()): call reset() first")
        a = np.asarray(action)
        if a.shape not in ((), (1,)) or a.dtype.kind not in "iu":
            raise ValueError(f"invalid action: expected one integer 0..=3, got {action!r}")
        obs, rew, term, trunc, _, _ = core.step(a.reshape(1).astype(np.int64))
        te, tr = bool(term[0]), bool(trunc[0])
        self._done = te or tr
        return obs[0], float(rew[0]), te, tr, {}

    def render(self):
        core = self._live("render")
        if self.render_mode == "ansi":
            return core.render_ansi(0)
        if self.render_mode == "rgb_array":
            return core.render_rgb(0)
        return None

    def close(self) -> None:
        """Frees the Rust batch; a later reset or step raises ClosedEnvironmentError."""
        self._closed = True
        self._core = None

    def __getstate__(self) -> dict:
        d = self.__dict__.copy()
        d["_core"] = c.core_snapshot(d["_core"])
        return d

    def __setstate__(self, d: dict) -> None:
        snap = d.pop("_core")
        self.__dict__.update(d)
        self._core = None if snap is None else c.core_restore(c.make_core(*self._args), snap)
