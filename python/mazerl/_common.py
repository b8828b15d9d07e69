"""What MazeEnv and VectorEnv share: maze and pool arguments, spaces, seeds, pickling."""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence, Union

import numpy as np
from gymnasium import spaces

from mazerl._core import Maze, VecCore

MazeLike = Union[Maze, str, "os.PathLike[str]", np.ndarray, None]

OBS_KINDS = ("coords", "onehot", "sensors", "grid", "view")

MAX_SEED = 2**32 - 1


def as_maze(m: MazeLike) -> Maze:
    """A Maze from a Maze, a file path, a 0/1/2/3 array, or None (the paper's 61x21 maze)."""
    if m is None:
        return Maze.paper()
    if isinstance(m, Maze):
        return m
    from mazerl.pool import MazePool

    if isinstance(m, MazePool):
        raise TypeError(
            "invalid maze: a MazePool is not one maze; pass it as the maze of VectorEnv or MazeEnv "
            "(a new maze every episode), or pick one with pool[i]"
        )
    if isinstance(m, (str, os.PathLike)):
        return Maze.load(os.fspath(m))
    if isinstance(m, np.ndarray):
        return Maze.from_array(m)
    raise TypeError(f"invalid maze: expected a mazerl.Maze, a file path or a 0/1/2/3 array, got {type(m).__name__}")


def maze_list(maze: Any, num_envs: int) -> tuple[list[Maze], list[int], bool]:
    """The mazes, each environment's maze index and whether they are a pool: one maze for all, one
    per environment, or a MazePool (each episode draws its maze)."""
    from mazerl.pool import MazePool

    if isinstance(maze, MazePool):
        return list(maze.mazes), [0] * num_envs, True
    if isinstance(maze, (list, tuple)):
        mazes = [as_maze(m) for m in maze]
        if len(mazes) != num_envs:
            raise ValueError(
                f"invalid maze: a list of mazes needs one per environment ({num_envs}), got {len(mazes)}"
            )
        return mazes, list(range(num_envs)), False
    return [as_maze(maze)], [0] * num_envs, False


def check_count(key: str, v: Any, low: int = 1) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"invalid {key}: expected a whole number, got {type(v).__name__}")
    if not low <= int(v) <= 2**32 - 1:
        raise ValueError(f"invalid {key}: {v} must be between {low} and {2**32 - 1}")
    return int(v)


def check_reward(key: str, v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise TypeError(f"invalid {key}: expected a number, got {type(v).__name__}") from None
    if not np.isfinite(x):
        raise ValueError(f"invalid {key}: {v} is not a finite number")
    return x


def check_obs(obs: Any) -> str:
    if obs not in OBS_KINDS:
        raise ValueError(f"invalid obs: {obs!r} is not one of {', '.join(OBS_KINDS)}")
    return obs


def obs_space(core: Any) -> spaces.Box:
    low, high = core.obs_bounds
    dtype = np.uint8 if core.obs_is_u8 else np.float32
    return spaces.Box(low=dtype(low), high=dtype(high), shape=tuple(core.obs_shape), dtype=dtype)


def seed_word(seed: Any) -> int:
    """A seed as the 32-bit word every draw starts from; seeds that do not fit are refused (never
    truncated)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"invalid seed: expected a whole number or None, got {type(seed).__name__}")
    if seed < 0:
        raise ValueError(f"invalid seed: {seed} must be >= 0")
    if seed > MAX_SEED:
        raise ValueError(f"invalid seed: {seed} does not fit in 32 bits (use 0 to {MAX_SEED})")
    return int(seed)


def env_seeds(seed: int, n: int) -> list[int]:
    """Gymnasium's rule: environment i of a vector env reset with `seed` gets `seed + i`; every one
    must fit in 32 bits."""
    if seed + n - 1 > MAX_SEED:
        raise ValueError(
            f"invalid seed: environment i gets seed + i, and {seed} + {n - 1} does not fit in 32 bits "
            f"(use a seed of at most {MAX_SEED - n + 1} for {n} environments)"
        )
    return [seed + i for i in range(n)]


def fresh_seed() -> int:
    return int.from_bytes(os.urandom(4), "little")


def check_view_size(obs: str, view_size: Any) -> Optional[int]:
    """The view side for obs="view" (default 7); None for the other kinds."""
    if obs != "view":
        if view_size is not None:
            raise ValueError(f"invalid view_size: applies to obs='view' only, not to {obs!r}")
        return None
    if view_size is None:
        return 7
    k = check_count("view_size", view_size)
    if k < 3 or k % 2 == 0 or k > 63:
        raise ValueError(f"invalid view_size: {k} must be odd and between 3 and 63 (the agent sits in the middle cell)")
    return k


def make_core(mazes: list, env_maze: list, obs: Any, autoreset_mode: str, random_start: Any,
              max_episode_steps: Any, reward_goal: Any, reward_step: Any, reward_wall: Any,
              backend: str, copy: Any = True, pool: bool = False, view_size: Any = None) -> VecCore:
    """The Rust batch behind MazeEnv and VectorEnv, every argument checked and named on error."""
    if not isinstance(copy, (bool, np.bool_)):
        raise ValueError(f"invalid copy: {copy!r} is not True or False")
    obs = check_obs(obs)
    return VecCore(
        mazes,
        env_maze,
        obs=obs,
        autoreset_mode=autoreset_mode,
        random_start=bool(random_start),
        max_episode_steps=check_count("max_episode_steps", max_episode_steps),
        reward_goal=check_reward("reward_goal", reward_goal),
        reward_step=check_reward("reward_step", reward_step),
        reward_wall=check_reward("reward_wall", reward_wall),
        backend=backend,
        copy=bool(copy),
        pool=bool(pool),
        view_size=check_view_size(obs, view_size),
    )


def core_snapshot(core: Optional[VecCore]) -> Optional[tuple]:
    """What a pickle keeps of a core: its state as lists, and its seeds."""
    if core is None:
        return None
    return {k: v.tolist() for k, v in core.state().items()}, core.seeds()


def core_restore(core: VecCore, snap: tuple) -> VecCore:
    core.restore(*snap)
    return core


def closed_error(what: str) -> Exception:
    from gymnasium.error import ClosedEnvironmentError

    return ClosedEnvironmentError(f"{what} after close(): this environment is closed; make a new one")


def check_actions(actions: Any, n: int) -> np.ndarray:
    a = np.asarray(actions)
    if a.shape != (n,):
        if a.shape == () and n == 1:
            a = a.reshape(1)
        else:
            raise ValueError(f"invalid actions: expected shape ({n},) (one action per environment), got {a.shape}")
    if a.dtype != np.int64:
        if a.dtype.kind not in "iu":
            raise ValueError(f"invalid actions: expected integers 0..=3, got dtype {a.dtype}")
        a = a.astype(np.int64)
    return a


def check_names(kwargs: dict, allowed: Sequence[str], what: str) -> None:
    for k in kwargs:
        if k not in allowed:
            raise TypeError(f"{what} got an unexpected keyword argument {k!r}; it takes: {', '.join(allowed)}")
