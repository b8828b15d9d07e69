"""mazerl.MazeEnv: one maze environment as a gymnasium.Env (`gymnasium.make("mazerl/Maze-v0")`)."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium import spaces

from mazerl import _common as c


class MazeEnv(gymnasium.Env):
    """One maze environment, stepped by the same Rust code as VectorEnv (a batch of one).

    Arguments as VectorEnv's (no num_envs or autoreset_mode); backend defaults to "cpu". Reaching
    a goal terminates; max_episode_steps steps without one truncate. Call reset() after either.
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
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"invalid render_mode: {render_mode!r} is not one of ansi, rgb_array (or None)")
        self.maze = c.as_maze(maze)
        self._core = c.make_core([self.maze], [0], obs, "next_step", random_start, max_episode_steps,
                                 reward_goal, reward_step, reward_wall, backend)
        self.obs_kind = obs
        self.render_mode = render_mode
        self.observation_space = c.obs_space(self._core)
        self.action_space = spaces.Discrete(4)
        self._seeded = False
        self._done = True

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"invalid options: {sorted(options)} are not supported")
        if seed is not None:
            obs = self._core.reset([c.seed_word(seed)])
        elif not self._seeded:
            obs = self._core.reset([int(self.np_random.integers(0, 2**32))])
        else:
            obs = self._core.reset(None)
        self._seeded = True
        self._done = False
        return obs[0], {}

    def step(self, action: Any):
        if self._done:
            raise RuntimeError("step() after the episode ended (or before reset()): call reset() first")
        a = np.asarray(action)
        if a.shape not in ((), (1,)) or a.dtype.kind not in "iu":
            raise ValueError(f"invalid action: expected one integer 0..=3, got {action!r}")
        obs, rew, term, trunc, _ = self._core.step(a.reshape(1).astype(np.int64))
        te, tr = bool(term[0]), bool(trunc[0])
        self._done = te or tr
        return obs[0], float(rew[0]), te, tr, {}

    def render(self):
        if self.render_mode == "ansi":
            return self._core.render_ansi(0)
        if self.render_mode == "rgb_array":
            return self._core.render_rgb(0)
        return None
