"""mazerl.sb3.VecEnv: a VectorEnv as a Stable-Baselines3 VecEnv (needs `pip install stable-baselines3`).

    from stable_baselines3 import PPO
    from mazerl.sb3 import VecEnv
    env = VecEnv(mazerl.Maze.generate(9, 7), num_envs=16, obs="coords", max_episode_steps=100)
    PPO("MlpPolicy", env).learn(20_000)

Stable-Baselines3 resets an environment in the step that ends its episode, so the VectorEnv
underneath runs with same-step auto-reset (as envpool's SB3 adapter does): the step returns the new
episode's first observation, and the info of an environment that ended carries its final observation
as `terminal_observation` and `TimeLimit.truncated` (truncated without reaching the goal). On a
MazePool the info of an environment that started an episode also carries `maze`.

The environments are one Rust batch, so `get_attr`, `set_attr` and `env_method` act on the batch and
return one value per index asked for (the batch's); `env_is_wrapped` is False for every environment.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode

from mazerl.vector import VectorEnv, _mode

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _Sb3VecEnv
except ImportError as e:  # pragma: no cover - depends on what is installed
    raise ImportError(
        "mazerl.sb3 needs Stable-Baselines3: pip install stable-baselines3 (it installs torch)"
    ) from e


class VecEnv(_Sb3VecEnv):
    """A mazerl VectorEnv as an SB3 VecEnv.

    Args:
        maze: a mazerl.VectorEnv made with autoreset_mode=SAME_STEP, or the maze (or MazePool) of a
            new one made here with VectorEnv's keywords (`num_envs`, `obs`, `max_episode_steps`, ...).
    """

    def __init__(self, maze: Any = None, num_envs: int = 1, **kwargs: Any):
        if isinstance(maze, VectorEnv):
            if kwargs:
                raise TypeError(f"VecEnv(vector_env) takes no other keywords, got {sorted(kwargs)}")
            if maze.metadata["autoreset_mode"] != AutoresetMode.SAME_STEP:
                raise ValueError(
                    "invalid autoreset_mode: Stable-Baselines3 resets in the ending step; make the "
                    "VectorEnv with autoreset_mode=AutoresetMode.SAME_STEP"
                )
            env = maze
        else:
            mode = kwargs.pop("autoreset_mode", AutoresetMode.SAME_STEP)
            if _mode(mode) != AutoresetMode.SAME_STEP:
                raise ValueError("invalid autoreset_mode: mazerl.sb3.VecEnv runs same-step auto-reset only")
            env = VectorEnv(maze, num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        self.env = env
        self._actions: Optional[np.ndarray] = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, info = self.env.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        if "maze" in info:
            for i in np.flatnonzero(info["_maze"]):
                self.reset_infos[i]["maze"] = int(info["maze"][i])
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, term, trunc, info = self.env.step(self._actions)
        dones = term | trunc
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        if "maze" in info:
            for i in np.flatnonzero(info["_maze"]):
                infos[i]["maze"] = int(info["maze"][i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def _indices(self, indices: Any) -> Sequence[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        value = getattr(self.env, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        if len(self._indices(indices)) != self.num_envs:
            raise ValueError(f"set_attr({attr_name!r}): the environments are one batch; set it for all of them")
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        if self.env.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return list(self.env.render())
