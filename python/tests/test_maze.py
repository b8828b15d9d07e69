"""mazerl.Maze: loading, arrays, generation, metrics, value iteration, errors."""

import numpy as np
import pytest

import mazerl


def test_paper_maze_metrics_match_table_2():
    info = mazerl.Maze.paper().info()
    assert list(info)[:6] == ["width", "height", "wall_density", "open_ratio", "branching_factor", "shortest_path"]
    assert (info["width"], info["height"], info["shortest_path"]) == (61, 21, 93)
    assert abs(info["wall_density"] - 0.42) < 0.005


def test_array_round_trip_and_load(tmp_path):
    a = np.array([[2, 1, 0], [0, 1, 3]])
    m = mazerl.Maze.from_array(a)
    np.testing.assert_array_equal(m.to_array(), a)
    assert m.to_array().dtype == np.uint8 and m.shape == (2, 3) and m.start == (0, 0) and m.goals == [(1, 2)]
    p = tmp_path / "m.txt"
    p.write_text(m.to_text())
    assert mazerl.Maze.load(p) == m
    assert mazerl.Maze.parse("S.#\n#.G\n") == m


def test_generate_and_solve():
    m = mazerl.Maze.generate(21, 11, seed=3, wall_density=0.4)
    assert m.shape == (11, 21) and abs(m.info()["wall_density"] - 0.4) < 0.01
    assert m == mazerl.Maze.generate(21, 11, seed=3, wall_density=0.4)
    v, q = mazerl.Maze.from_array(np.array([[2, 1, 3]])).solve(gamma=0.5)
    assert v.shape == (1, 3) and q.shape == (1, 3, 4)
    assert v[0, 0] == 0.5 and v[0, 1] == 1.0  # two moves: gamma * 1; one move: 1
    assert q[0, 1, 3] == 1.0  # right from the middle enters the goal


def test_bad_mazes_raise_maze_error_with_line_and_column(tmp_path):
    with pytest.raises(mazerl.MazeError) as e:
        mazerl.Maze.from_array(np.array([[2, 1, 0], [0, 7, 3]]))
    assert (e.value.line, e.value.column) == (2, 2)
    with pytest.raises(mazerl.MazeError) as e:
        mazerl.Maze.from_array(np.array([[2, 0, 1], [0, 1, 3]]))  # goal walled off
    assert (e.value.line, e.value.column) == (2, 3) and "cannot be reached" in str(e.value)
    p = tmp_path / "bad.txt"
    p.write_text("S.#\n#xG\n")
    with pytest.raises(mazerl.MazeError) as e:
        mazerl.Maze.load(p)
    assert (e.value.file, e.value.line, e.value.column) == (str(p), 2, 2)
    assert isinstance(e.value, ValueError)
    with pytest.raises(mazerl.MazeError, match="no start"):
        mazerl.Maze.parse("..G\n")
    with pytest.raises(FileNotFoundError):
        mazerl.Maze.load(tmp_path / "missing.txt")
    with pytest.raises(ValueError, match="invalid array"):
        mazerl.Maze.from_array(np.zeros((2, 2, 2), dtype=int))
    with pytest.raises(ValueError, match="invalid width"):
        mazerl.Maze.generate(20, 11)
    with pytest.raises(ValueError, match="invalid wall_density: NaN is not a finite number"):
        mazerl.Maze.generate(21, 11, wall_density=float("nan"))
    with pytest.raises(ValueError, match="invalid gamma"):
        mazerl.Maze.paper().solve(gamma=1.5)


def test_render_modes():
    env = mazerl.MazeEnv(mazerl.Maze.from_array(np.array([[2, 1, 3]])), render_mode="ansi")
    env.reset(seed=0)
    assert env.render() == "A.G\n"
    env = mazerl.VectorEnv(mazerl.Maze.from_array(np.array([[2, 1, 3]])), num_envs=2, render_mode="rgb_array")
    env.reset(seed=0)
    frames = env.render()
    assert len(frames) == 2 and frames[0].shape == (8, 24, 3) and frames[0].dtype == np.uint8


def test_the_installed_package_ships_type_stubs_that_match_the_compiled_module():
    import ast
    import pathlib

    from mazerl import _core

    pkg = pathlib.Path(mazerl.__file__).parent
    assert (pkg / "py.typed").exists()
    tree = ast.parse((pkg / "_core.pyi").read_text())
    stubbed = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    compiled = {k for k in dir(_core) if not k.startswith("_")}
    assert stubbed == compiled
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef) and n.name in ("Maze", "VecCore")):
        stub_methods = {m.name for m in cls.body if isinstance(m, ast.FunctionDef) and not m.name.startswith("__")}
        real = {k for k in dir(getattr(_core, cls.name)) if not k.startswith("_")}
        assert stub_methods == real, cls.name
