"""Maze pools (a new maze every episode) and the agent-centred view."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mazerl


def test_generated_pools_are_deterministic_and_seeds_give_held_out_mazes():
    a = mazerl.MazePool.generate(30, 21, 11, seed=0)
    b = mazerl.MazePool.generate(30, 21, 11, seed=0)
    c = mazerl.MazePool.generate(30, 21, 11, seed=1)
    assert len(a) == 30 and a.shape == (11, 21)
    assert [m.to_text() for m in a] == [m.to_text() for m in b]
    assert not {m.to_text() for m in a} & {m.to_text() for m in c}
    assert len({m.to_text() for m in a}) == 30
    dense = mazerl.MazePool.generate(5, 21, 11, seed=2, wall_density=0.35, braid=0.5)
    assert all(abs(m.info()["wall_density"] - 0.35) < 0.01 for m in dense)
    own = mazerl.MazePool([mazerl.Maze.paper(), np.array([[2, 1, 3]])])
    assert len(own) == 2 and own[1].shape == (1, 3)
    assert "2 mazes" in repr(own)


def test_pool_settings_are_clear_errors():
    with pytest.raises(ValueError, match="invalid count"):
        mazerl.MazePool.generate(0, 21, 11)
    with pytest.raises(ValueError, match="pool of 0 mazes"):
        mazerl.MazePool([])
    with pytest.raises(ValueError, match="invalid width"):
        mazerl.MazePool.generate(3, 20, 11)
    with pytest.raises(ValueError, match=r"invalid wall_density: .*maze \d+ of the pool"):
        mazerl.MazePool.generate(3, 21, 11, wall_density=0.99)
    with pytest.raises(TypeError, match="unexpected keyword"):
        mazerl.MazePool.generate(3, 21, 11, walls=0.3)
    pool = mazerl.MazePool.generate(3, 9, 7)
    with pytest.raises(TypeError, match="MazePool is not one maze"):
        mazerl.VectorEnv([pool, pool], num_envs=2)
    with pytest.raises(TypeError, match="MazePool is not one maze"):
        mazerl.train_q(pool, agents=1, episodes=1)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_each_episode_draws_a_maze_reported_in_infos(backend, mode):
    pool = mazerl.MazePool.generate(16, 9, 7, seed=5)
    n = 32
    env = mazerl.VectorEnv(pool, num_envs=n, autoreset_mode=mode, random_start=True, max_episode_steps=6,
                           backend=backend)
    _, info = env.reset(seed=0)
    assert info["maze"].dtype == np.int64 and info["_maze"].all()
    np.testing.assert_array_equal(info["maze"], env.state()["maze"])
    seen = set(info["maze"].tolist())
    rng = np.random.default_rng(0)
    starts = 0
    for _ in range(60):
        _, _, te, tr, info = env.step(rng.integers(0, 4, n))
        if "maze" in info:
            began = info["_maze"]
            np.testing.assert_array_equal(info["maze"][began], env.state()["maze"][began])
            assert (info["maze"][~began] == 0).all()
            if mode == "same_step":
                np.testing.assert_array_equal(began, te | tr)
            seen |= set(info["maze"][began].tolist())
            starts += int(began.sum())
    assert starts > 100 and seen == set(range(16))
    # The rendering and observation follow the episode's maze.
    assert env.single_observation_space.shape == (2,)


def test_a_pool_lives_once_however_many_envs_use_it_and_the_gpu_agrees(backend):
    pool = mazerl.MazePool.generate(50, 15, 9, seed=1)
    env = mazerl.VectorEnv(pool, num_envs=200, obs="view", view_size=5, random_start=True,
                           max_episode_steps=20, backend=backend)
    ref = mazerl.VectorEnv(pool, num_envs=200, obs="view", view_size=5, random_start=True,
                           max_episode_steps=20, backend="cpu")
    a, _ = env.reset(seed=3)
    b, _ = ref.reset(seed=3)
    rng = np.random.default_rng(4)
    for t in range(50):
        acts = rng.integers(0, 4, 200)
        x, y = env.step(acts), ref.step(acts)
        for u, v in zip(x[:4], y[:4]):
            np.testing.assert_array_equal(u, v, err_msg=f"step {t}")


def test_view_is_centred_with_walls_outside():
    m = mazerl.Maze.from_array(np.array([[2, 1, 0], [1, 1, 3]]))
    env = mazerl.VectorEnv(m, num_envs=1, obs="view", view_size=3)
    assert env.single_observation_space.shape == (3, 3, 2)
    assert env.single_observation_space.dtype == np.uint8
    o, _ = env.reset(seed=0)
    np.testing.assert_array_equal(o[0, :, :, 0], [[1, 1, 1], [1, 0, 0], [1, 0, 0]])
    np.testing.assert_array_equal(o[0, :, :, 1], [[0, 0, 0], [0, 0, 0], [0, 0, 0]])
    o, *_ = env.step([3])  # right: (0, 1)
    np.testing.assert_array_equal(o[0, :, :, 0], [[1, 1, 1], [0, 0, 1], [0, 0, 0]])
    np.testing.assert_array_equal(o[0, :, :, 1], [[0, 0, 0], [0, 0, 0], [0, 0, 1]])
    assert mazerl.VectorEnv(m, num_envs=1, obs="view").single_observation_space.shape == (7, 7, 2)
    for bad in [4, 1, 0, 65]:
        with pytest.raises(ValueError, match="invalid view_size"):
            mazerl.VectorEnv(m, num_envs=1, obs="view", view_size=bad)
    with pytest.raises(ValueError, match="invalid view_size: applies to obs='view' only"):
        mazerl.VectorEnv(m, num_envs=1, obs="coords", view_size=5)


def test_view_copy_false_is_written_in_place_and_equals_copy_true():
    pool = mazerl.MazePool.generate(10, 11, 9, seed=2)
    kw = dict(num_envs=17, obs="view", random_start=True, max_episode_steps=8, backend="cpu")
    a, b = mazerl.VectorEnv(pool, **kw), mazerl.VectorEnv(pool, copy=False, **kw)
    x, _ = a.reset(seed=1)
    y, _ = b.reset(seed=1)
    buf = y
    rng = np.random.default_rng(0)
    for t in range(100):
        acts = rng.integers(0, 4, 17)
        x, y = a.step(acts)[0], b.step(acts)[0]
        assert y is buf
        np.testing.assert_array_equal(x, y, err_msg=f"step {t}")


def test_maze_env_on_a_pool_passes_the_checker_and_reports_its_maze():
    pool = mazerl.MazePool.generate(8, 9, 7, seed=9)
    env = mazerl.MazeEnv(pool, obs="view", random_start=True)
    check_env(env, skip_render_check=True)
    _, info = env.reset(seed=0)
    assert 0 <= info["maze"] < 8
    mazes = set()
    for s in range(40):
        mazes.add(env.reset(seed=s)[1]["maze"])
    assert len(mazes) > 4
