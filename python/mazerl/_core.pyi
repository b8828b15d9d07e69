"""Type stubs of mazerl._core, the compiled half of the package (crates/mazerl-py)."""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

__version__: str

class MazeError(ValueError):
    """A maze that cannot be read or is not valid; `file`, `line`, `column` (1-based) say where."""

    file: Optional[str]
    line: Optional[int]
    column: Optional[int]

class Maze:
    """A grid maze: 0 wall, 1 open, 2 start, 3 goal (the paper's matrix)."""

    @staticmethod
    def load(path: str | os.PathLike[str], allow_unreachable: bool = False) -> Maze: ...
    @staticmethod
    def parse(text: str, allow_unreachable: bool = False) -> Maze: ...
    @staticmethod
    def paper() -> Maze: ...
    @staticmethod
    def from_array(array: Any, allow_unreachable: bool = False) -> Maze: ...
    @staticmethod
    def generate(
        width: int,
        height: int,
        seed: int = 0,
        wall_density: Optional[float] = None,
        branching: Optional[float] = None,
        path_length: Optional[int] = None,
        braid: Optional[float] = None,
    ) -> Maze: ...
    def to_array(self) -> NDArray[np.uint8]: ...
    def info(self) -> dict[str, Any]: ...
    def solve(
        self,
        gamma: float = 0.9,
        reward_goal: float = 1.0,
        reward_step: float = 0.0,
        reward_wall: float = 0.0,
        max_iterations: int = 10_000,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def start(self) -> tuple[int, int]: ...
    @property
    def goals(self) -> list[tuple[int, int]]: ...
    def shortest_path(self) -> Optional[list[tuple[int, int]]]: ...
    def to_text(self) -> str: ...

class VecCore:
    """The Rust batch behind MazeEnv and VectorEnv (use those)."""

    def __init__(
        self,
        mazes: Sequence[Maze],
        env_maze: Sequence[int],
        obs: str = "coords",
        autoreset_mode: str = "next_step",
        random_start: bool = False,
        max_episode_steps: int = 10_000,
        reward_goal: float = 1.0,
        reward_step: float = 0.0,
        reward_wall: float = 0.0,
        backend: str = "auto",
        copy: bool = True,
        pool: bool = False,
        view_size: Optional[int] = None,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_shape(self) -> list[int]: ...
    @property
    def obs_bounds(self) -> tuple[float, float]: ...
    @property
    def obs_is_u8(self) -> bool: ...
    @property
    def device(self) -> str: ...
    def reset(
        self, seeds: Optional[Sequence[Optional[int]]] = None, mask: Optional[Sequence[bool]] = None
    ) -> tuple[NDArray[Any], Optional[NDArray[np.int64]]]: ...
    def step(
        self, actions: NDArray[np.int64]
    ) -> tuple[
        NDArray[Any],
        NDArray[np.float32],
        NDArray[np.bool_],
        NDArray[np.bool_],
        Optional[tuple[NDArray[np.int64], NDArray[Any]]],
        Optional[tuple[NDArray[np.int64], NDArray[np.bool_]]],
    ]: ...
    def positions(self) -> NDArray[np.uint32]: ...
    def state(self) -> dict[str, NDArray[Any]]: ...
    def seeds(self) -> Optional[list[int]]: ...
    def restore(self, state: dict[str, Any], seeds: Optional[Sequence[int]]) -> None: ...
    def render_ansi(self, i: int) -> str: ...
    def render_rgb(self, i: int, cell_px: int = 8) -> NDArray[np.uint8]: ...

def generate_pool(
    count: int,
    width: int,
    height: int,
    seed: int = 0,
    wall_density: Optional[float] = None,
    branching: Optional[float] = None,
    path_length: Optional[int] = None,
    braid: Optional[float] = None,
) -> list[Maze]: ...
def train_q(
    maze: Maze, agents: int, seed: int, backend: str, steps_per_dispatch: int, keywords: str
) -> dict[str, Any]: ...
def train_dqn(
    mazes: Sequence[Maze],
    agents: int,
    hidden: Sequence[int],
    seed: int,
    backend: str,
    steps_per_dispatch: int,
    keywords: str,
    eval_mazes: Sequence[Maze],
) -> dict[str, Any]: ...
def train_batch(
    algorithm: str,
    mazes: Sequence[Maze],
    eval_mazes: Sequence[Maze],
    settings: Sequence[str],
    ids: Sequence[int],
    seed: int,
    backend: str,
) -> list[dict[str, Any] | str | None]: ...
def metric_directions(algorithm: str) -> dict[str, str]: ...
def setting_keys(algorithm: str) -> list[str]: ...
def sweep_run(
    spec: str,
    out: str,
    backend: str,
    resume: bool,
    shard: Optional[str],
    shards: Optional[int],
    batch: Optional[int],
    verbose: bool,
) -> dict[str, Any]: ...
def sweep_summary(out: str) -> dict[str, Any]: ...
