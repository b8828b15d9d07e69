"""mazerl.VectorEnv: N maze environments stepped in Rust, as a gymnasium.vector.VectorEnv."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from mazerl import _common as c

_MODES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}


def _mode(m: Any) -> AutoresetMode:
    if isinstance(m, AutoresetMode):
        return m
    names = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
             "disabled": AutoresetMode.DISABLED}
    key = str(m).replace("-", "_").lower()
    key = {"nextstep": "next_step", "samestep": "same_step"}.get(key, key)
    if key not in names:
        raise ValueError(f"invalid autoreset_mode: {m!r} is not one of next_step, same_step, disabled")
    return names[key]


def check_reset_mask(mask: Any, n: int) -> np.ndarray:
    """Gymnasium's rules for `options["reset_mask"]` (as SyncVectorEnv checks them)."""
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"invalid reset_mask: `options['reset_mask']` must be a numpy array, got {type(mask)}")
    if mask.shape != (n,):
        raise ValueError(f"invalid reset_mask: `options['reset_mask']` must have shape `({n},)`, got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"invalid reset_mask: `options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
    if not mask.any():
        raise ValueError("invalid reset_mask: it must contain at least one True value")
    return mask


class VectorEnv(gymnasium.vector.VectorEnv):
    """`num_envs` maze environments stepped together in Rust (CPU threads or a GPU).

    Args:
        maze: a Maze, a file path, a 0/1/2/3 array, None (the paper's maze), a list of them, one
            per environment, or a MazePool (each episode's maze drawn from the pool).
        num_envs: environments.
        obs: "coords" (row, column) / (H-1, W-1); "onehot" (one float per cell); "sensors" (walls
            around, position, offset to the goal: what mazerl's DQN sees); "grid" (H x W x 3 uint8:
            walls, agent, goal); "view" (view_size x view_size x 2 uint8 around the agent: walls,
            goal; outside the maze reads as walls).
        view_size: the side of obs="view" (odd, 3 to 63; default 7).
        autoreset_mode: AutoresetMode.NEXT_STEP (Gymnasium's default), SAME_STEP or DISABLED
            (reset ended environments with reset(options={"reset_mask": mask})).
        random_start: start episodes on random open cells instead of the start cell.
        max_episode_steps: steps after which an episode is truncated.
        reward_goal, reward_step, reward_wall: what a move pays.
        backend: "auto" (a hardware GPU, else the CPU), "cpu" or "gpu".
        seed: the seed of the first reset when it is given none (default: from the OS).
        render_mode: "ansi" or "rgb_array".
        copy: True (default): every reset and step returns new arrays. False: every call returns
            the same four arrays (observations, rewards, terminations, truncations), overwritten
            by the next call, as Gymnasium's SyncVectorEnv(copy=False) returns its buffers; copy
            what you keep. Nothing is allocated per step, and onehot and grid observations are
            updated in place (the two cells an environment left and entered), so that array is
            read-only.

    On a pool, `reset` infos and the infos of a step where an environment starts an episode carry
    `maze` (its index in the pool) with the mask `_maze`, as Gymnasium's vector infos do.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        maze: Any = None,
        num_envs: int = 1,
        obs: str = "coords",
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
        random_start: bool = False,
        max_episode_steps: int = 10_000,
        reward_goal: float = 1.0,
        reward_step: float = 0.0,
        reward_wall: float = 0.0,
        backend: str = "auto",
        seed: Optional[int] = None,
        render_mode: Optional[str] = None,
        copy: bool = True,
        view_size: Optional[int] = None,
    ):
        n = c.check_count("num_envs", num_envs)
        mode = _mode(autoreset_mode)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"invalid render_mode: {render_mode!r} is not one of ansi, rgb_array (or None)")
        mazes, env_maze, pool = c.maze_list(maze, n)
        self._args = (mazes, env_maze, obs, _MODES[mode], random_start, max_episode_steps, reward_goal,
                      reward_step, reward_wall, backend, copy, pool, view_size)
        self._core = c.make_core(*self._args)
        self.mazes = mazes
        self.pool = pool
        self.copy = bool(copy)
        self.num_envs = n
        self.obs_kind = obs
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.single_observation_space = c.obs_space(self._core)
        self.single_action_space = spaces.Discrete(4)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._seed = None if seed is None else c.seed_word(seed)
        self._seeded = False
        self._same_step = mode == AutoresetMode.SAME_STEP

    @property
    def device(self) -> str:
        """The device that steps the environments."""
        return self._live().device

    def _live(self):
        if self.closed or self._core is None:
            raise c.closed_error("VectorEnv")
        return self._core

    def reset(self, *, seed: Any = None, options: Optional[dict] = None):
        """Starts a new episode in every environment (or, with `options={"reset_mask": mask}`, in
        those where the mask is True). `seed`: an int (environment i gets seed + i), or one int (or
        None) per environment; None moves every environment on to its next episode."""
        core = self._live()
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(f"invalid options: {sorted(options)} are not supported (only reset_mask)")
        if mask is not None:
            mask = check_reset_mask(mask, self.num_envs)
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [None if s is None else c.seed_word(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"invalid seed: expected {self.num_envs} seeds, got {len(seeds)}")
            super().reset(seed=seeds[0])
        else:
            if seed is None and not self._seeded:
                seed = self._seed if self._seed is not None else c.fresh_seed()
            super().reset(seed=None if seed is None else c.seed_word(seed))
            seeds = None if seed is None else c.env_seeds(c.seed_word(seed), self.num_envs)
        if not self._seeded and (seeds is None or any(s is None for s in seeds)):
            first = c.fresh_seed() if self._seed is None else self._seed
            fill = c.env_seeds(min(first, c.MAX_SEED - self.num_envs + 1), self.num_envs)
            seeds = [f if seeds is None or seeds[i] is None else seeds[i] for i, f in enumerate(fill)]
        obs, mazes = core.reset(seeds, None if mask is None else mask.tolist())
        self._seeded = True
        infos: dict = {}
        if mazes is not None:
            m = np.ones(self.num_envs, dtype=np.bool_) if mask is None else mask.copy()
            infos = {"maze": np.where(m, mazes, 0).astype(int), "_maze": m}
        return obs, infos

    def step(self, actions: Any):
        """One step of every environment: `(obs, rewards, terminations, truncations, infos)`."""
        core = self._live()
        obs, rew, term, trunc, fin, started = core.step(c.check_actions(actions, self.num_envs))
        infos: dict = {}
        if fin is not None:
            idx, final_obs = fin
            for k, i in enumerate(idx.tolist()):
                infos = self._add_info(infos, {"final_obs": final_obs[k], "final_info": {}}, i)
        if started is not None:
            infos["maze"], infos["_maze"] = started
        return obs, rew, term, trunc, infos

    def render(self):
        """Every environment's frame: ASCII text ("ansi") or an RGB array ("rgb_array")."""
        core = self._live()
        if self.render_mode == "ansi":
            return tuple(core.render_ansi(i) for i in range(self.num_envs))
        if self.render_mode == "rgb_array":
            return tuple(core.render_rgb(i) for i in range(self.num_envs))
        return None

    def state(self) -> dict:
        """The Rust batch's state arrays (pos, t, episodes, flags, maze, ret, reward, ...)."""
        return self._live().state()

    def close_extras(self, **kwargs: Any) -> None:
        """Frees the Rust batch; a later reset or step raises ClosedEnvironmentError."""
        self._core = None

    def __getstate__(self) -> dict:
        d = self.__dict__.copy()
        d["_core"] = c.core_snapshot(d["_core"])
        return d

    def __setstate__(self, d: dict) -> None:
        snap = d.pop("_core")
        self.__dict__.update(d)
        self._core = None if snap is None else c.core_restore(c.make_core(*self._args), snap)
