"""mazerl: grid mazes as Gymnasium environments stepped in Rust, with mazerl's learners and sweeps.

    import mazerl, numpy as np
    env = mazerl.VectorEnv(mazerl.Maze.paper(), num_envs=4096, obs="coords")
    obs, info = env.reset(seed=0)
    obs, rew, term, trunc, info = env.step(np.random.randint(0, 4, 4096))

See docs/python.md for the API and the semantics.
"""

from mazerl._core import Maze, MazeError, __version__
from mazerl.env import MazeEnv
from mazerl.pool import MazePool
from mazerl.vector import VectorEnv
from mazerl.learners import DqnResult, QResult, train_dqn, train_q
from mazerl.sweeps import sweep_run, sweep_summary
from mazerl.optimize import optimize

__all__ = [
    "Maze",
    "MazeError",
    "MazeEnv",
    "MazePool",
    "VectorEnv",
    "train_q",
    "train_dqn",
    "QResult",
    "DqnResult",
    "sweep_run",
    "sweep_summary",
    "optimize",
    "__version__",
]


def _register() -> None:
    import gymnasium

    if "mazerl/Maze-v0" not in gymnasium.registry:
        gymnasium.register(
            id="mazerl/Maze-v0",
            entry_point="mazerl.env:MazeEnv",
            vector_entry_point="mazerl.vector:VectorEnv",
        )


_register()
