"""mazerl.MazePool: a set of mazes from which an environment draws a new maze every episode."""

from __future__ import annotations

from typing import Any, Iterator, Optional

from mazerl import _core
from mazerl._core import Maze


class MazePool:
    """Mazes that VectorEnv and MazeEnv draw each episode's maze from.

    Episode e of an environment with seed s runs on maze `hash(s, e) mod len(pool)` of the pool
    (mazerl's counter RNG): the same on the CPU and a GPU, whatever the batch size or the env's
    place in it. The pool is held once (on the device it steps on), however many environments use it.

        train = MazePool.generate(1000, 21, 11, seed=0)
        test = MazePool.generate(100, 21, 11, seed=1)   # another seed: mazes not seen in training
        env = VectorEnv(train, num_envs=256, obs="view")

    Args:
        mazes: Mazes (or anything `Maze` accepts: file paths, 0/1/2/3 arrays), at least one.
    """

    def __init__(self, mazes: Any):
        from mazerl._common import as_maze

        if isinstance(mazes, (Maze, str)) or not hasattr(mazes, "__iter__"):
            raise TypeError(f"invalid mazes: expected a list of mazes, got {type(mazes).__name__}")
        self.mazes: list[Maze] = [as_maze(m) for m in mazes]
        if not self.mazes:
            raise ValueError("invalid pool: a pool of 0 mazes; give at least one maze")
        self.seed: Optional[int] = None

    @classmethod
    def generate(
        cls,
        count: int,
        width: int,
        height: int,
        seed: int = 0,
        *,
        wall_density: Optional[float] = None,
        branching: Optional[float] = None,
        path_length: Optional[int] = None,
        braid: Optional[float] = None,
    ) -> "MazePool":
        """`count` generated mazes of `width x height` (odd sides), with the settings of
        `Maze.generate` / `mazerl maze gen`. Maze j is `Maze.generate(width, height,
        seed=pool_seed(seed, j), ...)`, a hash of the pool's seed and j: two pool seeds give
        different mazes. Settings that no maze can meet are a ValueError naming the setting."""
        from mazerl._common import check_count, seed_word

        count = check_count("count", count)
        mazes = _core.generate_pool(count, width, height, seed_word(seed), wall_density, branching,
                                    path_length, braid)
        pool = cls.__new__(cls)
        pool.mazes = mazes
        pool.seed = int(seed)
        return pool

    def __len__(self) -> int:
        return len(self.mazes)

    def __getitem__(self, i: int) -> Maze:
        return self.mazes[i]

    def __iter__(self) -> Iterator[Maze]:
        return iter(self.mazes)

    @property
    def shape(self) -> tuple[int, int]:
        """The largest `(height, width)` in the pool."""
        return max(m.height for m in self.mazes), max(m.width for m in self.mazes)

    def __repr__(self) -> str:
        h, w = self.shape
        seed = "" if self.seed is None else f", seed={self.seed}"
        return f"MazePool({len(self)} mazes, up to {w}x{h}{seed})"
