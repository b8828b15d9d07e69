"""VectorEnv and MazeEnv against Gymnasium 1.x's API and semantics."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import mazerl

CORRIDOR = np.array([[2, 1, 1, 3]])  # S . . G: three moves right reach the goal
UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3


def cell(obs, maze):
    """(row, col) from a coords observation."""
    h, w = maze.shape
    return int(round(obs[0] * (h - 1))), int(round(obs[1] * (w - 1)))


@pytest.mark.parametrize("obs", ["coords", "onehot", "sensors", "grid", "view"])
def test_check_env_passes_for_every_observation(obs):
    env = mazerl.MazeEnv(obs=obs)
    check_env(env, skip_render_check=True)
    o, _ = env.reset(seed=0)
    assert env.observation_space.contains(o)


def test_make_and_make_vec_give_the_registered_envs():
    env = gymnasium.make("mazerl/Maze-v0", obs="onehot")
    assert isinstance(env.unwrapped, mazerl.MazeEnv)
    o, _ = env.reset(seed=1)
    assert o.shape == (61 * 21,) and o.sum() == 1.0
    venv = gymnasium.make_vec("mazerl/Maze-v0", num_envs=5, vectorization_mode="vector_entry_point")
    assert isinstance(venv, mazerl.VectorEnv) and venv.num_envs == 5
    assert venv.single_action_space == gymnasium.spaces.Discrete(4)
    o, _ = venv.reset(seed=2)
    assert o.shape == (5, 2) and o.dtype == np.float32
    assert venv.observation_space.contains(o)


def test_next_step_autoreset_step_by_step():
    m = mazerl.Maze.from_array(CORRIDOR)
    env = mazerl.VectorEnv(m, num_envs=2, max_episode_steps=2, reward_step=-0.5)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = env.reset(seed=0)
    assert [cell(o, m) for o in obs] == [(0, 0), (0, 0)] and info == {}
    # env 0 walks right, env 1 bumps left twice: truncated at the cap.
    obs, r, te, tr, info = env.step([RIGHT, LEFT])
    assert [cell(o, m) for o in obs] == [(0, 1), (0, 0)]
    assert r.tolist() == [-0.5, 0.0] and te.tolist() == [False, False] and tr.tolist() == [False, False]
    obs, r, te, tr, info = env.step([RIGHT, LEFT])
    assert [cell(o, m) for o in obs] == [(0, 2), (0, 0)]
    # env 0 is truncated at its cap (two steps), so is env 1; both observations are the final cells.
    assert te.tolist() == [False, False] and tr.tolist() == [True, True]
    assert "final_obs" not in info
    # The next step resets: actions ignored, reward 0, flags clear, the start observed.
    obs, r, te, tr, info = env.step([RIGHT, RIGHT])
    assert [cell(o, m) for o in obs] == [(0, 0), (0, 0)]
    assert r.tolist() == [0.0, 0.0] and not te.any() and not tr.any()
    env3 = mazerl.VectorEnv(m, num_envs=1, max_episode_steps=5)
    env3.reset(seed=0)
    for k in range(2):
        _, r, te, tr, _ = env3.step([RIGHT])
        assert not te[0] and r[0] == 0.0
    obs, r, te, tr, _ = env3.step([RIGHT])
    assert te[0] and not tr[0] and r[0] == 1.0 and cell(obs[0], m) == (0, 3)
    obs, r, te, tr, _ = env3.step([LEFT])
    assert not te[0] and r[0] == 0.0 and cell(obs[0], m) == (0, 0)


def test_same_step_autoreset_puts_final_obs_in_infos():
    m = mazerl.Maze.from_array(CORRIDOR)
    env = mazerl.VectorEnv(m, num_envs=3, max_episode_steps=3, autoreset_mode=AutoresetMode.SAME_STEP)
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    env.reset(seed=0)
    env.step([RIGHT, RIGHT, LEFT])
    env.step([RIGHT, RIGHT, LEFT])
    obs, r, te, tr, info = env.step([RIGHT, LEFT, LEFT])
    # env 0 reaches the goal (terminated), env 1 is truncated at (0, 1), env 2 truncated at (0, 0).
    assert te.tolist() == [True, False, False] and tr.tolist() == [False, True, True]
    assert r.tolist() == [1.0, 0.0, 0.0]
    assert [cell(o, m) for o in obs] == [(0, 0)] * 3  # already reset
    assert info["_final_obs"].tolist() == [True, True, True]
    assert [cell(o, m) for o in info["final_obs"]] == [(0, 3), (0, 1), (0, 0)]
    assert info["_final_info"].tolist() == [True, True, True]
    obs, r, te, tr, info = env.step([RIGHT, RIGHT, RIGHT])
    assert [cell(o, m) for o in obs] == [(0, 1)] * 3 and not te.any() and not tr.any() and info == {}


def reference_rollout(maze, actions, max_steps):
    """Plain-Python dynamics (fixed start, next-step reset): positions after every step."""
    grid = maze.to_array()
    h, w = grid.shape
    start = maze.start
    out = []
    for row in actions.T:  # one environment at a time
        pos, t, done, traj = start, 0, False, []
        for a in row:
            if done:
                pos, t, done = start, 0, False
            else:
                dr, dc = [(-1, 0), (1, 0), (0, -1), (0, 1)][a]
                r, c = pos[0] + dr, pos[1] + dc
                if 0 <= r < h and 0 <= c < w and grid[r, c] != 0:
                    pos = (r, c)
                t += 1
                done = grid[pos] == 3 or t >= max_steps
            traj.append(pos)
        out.append(traj)
    return np.array(out).transpose(1, 0, 2)


def test_trajectories_equal_a_reference_and_every_backend(backend):
    m = mazerl.Maze.generate(15, 9, seed=4, wall_density=0.4)
    n, k = 65, 300
    actions = np.random.default_rng(0).integers(0, 4, size=(k, n))
    env = mazerl.VectorEnv(m, num_envs=n, max_episode_steps=40, backend=backend)
    env.reset(seed=5)
    got = []
    for a in actions:
        got.append([divmod(int(p), m.width) for p in env._core.positions()])
        env.step(a)
    got = np.array(got[1:] + [[divmod(int(p), m.width) for p in env._core.positions()]])
    np.testing.assert_array_equal(got, reference_rollout(m, actions, 40))


def rollout(n, backend, seed=9, k=200, idx=None):
    m = mazerl.Maze.generate(15, 9, seed=4, wall_density=0.4)
    env = mazerl.VectorEnv(m, num_envs=n, random_start=True, max_episode_steps=25,
                           autoreset_mode="same_step", backend=backend, reward_step=-0.25)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(1)
    hist = [obs]
    for _ in range(k):
        obs, r, te, tr, _ = env.step(rng.integers(0, 4, size=64)[:n])
        hist.append(np.concatenate([obs.ravel(), r, te, tr]))
        if _ == k // 2:
            env.reset()  # without a seed: every env moves on to its next episode
    return hist, env.state()


def test_a_seed_gives_the_same_trajectories_whatever_the_batch_size_and_backend():
    a, sa = rollout(64, "cpu")
    for backend in mazerl_backends():
        b, sb = rollout(64, backend)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
        for key in sa:
            np.testing.assert_array_equal(sa[key], sb[key], err_msg=key)
    # Env 0 of a batch of one seeded with 9 + 5 behaves as env 5 of the batch of 64 seeded with 9,
    # given env 5's actions.
    m = mazerl.Maze.generate(15, 9, seed=4, wall_density=0.4)
    big = mazerl.VectorEnv(m, num_envs=64, random_start=True, max_episode_steps=25)
    one = mazerl.VectorEnv(m, num_envs=1, random_start=True, max_episode_steps=25)
    ob, _ = big.reset(seed=9)
    oo, _ = one.reset(seed=14)
    np.testing.assert_array_equal(ob[5], oo[0])
    rng = np.random.default_rng(2)
    for _ in range(300):
        a = rng.integers(0, 4, size=64)
        ob, rb, tb, trb, _ = big.step(a)
        oo, ro, to, tro, _ = one.step(a[5:6])
        np.testing.assert_array_equal(ob[5], oo[0])
        assert (rb[5], tb[5], trb[5]) == (ro[0], to[0], tro[0])


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("obs", ["coords", "onehot", "sensors", "grid"])
def test_copy_false_reuses_four_arrays_and_returns_what_copy_true_does(backend, obs, mode):
    m = mazerl.Maze.generate(15, 9, seed=4, wall_density=0.4)
    kw = dict(num_envs=37, obs=obs, autoreset_mode=mode, max_episode_steps=12, random_start=True,
              reward_step=-0.5, backend=backend)
    fresh, reused = mazerl.VectorEnv(m, **kw), mazerl.VectorEnv(m, copy=False, **kw)
    a, _ = fresh.reset(seed=3)
    b, _ = reused.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    arrays = None
    rng = np.random.default_rng(7)
    ends = 0
    for t in range(120):
        acts = rng.integers(0, 4, size=37)
        if t == 60:
            # A failed step changes nothing; a reset without a seed rewrites the whole buffer.
            with pytest.raises(ValueError, match="action 9"):
                reused.step(np.where(np.arange(37) == 5, 9, acts))
            np.testing.assert_array_equal(fresh.reset()[0], reused.reset()[0])
        x, y = fresh.step(acts), reused.step(acts)
        for u, v in zip(x[:4], y[:4]):
            np.testing.assert_array_equal(u, v, err_msg=f"step {t}")
        assert x[4].keys() == y[4].keys()
        for k in x[4]:
            for u, v in zip(x[4][k], y[4][k]):
                np.testing.assert_equal(u, v)
        ends += int((x[2] | x[3]).sum())
        if arrays is None:
            arrays = y[:4]
        assert all(u is v for u, v in zip(arrays, y[:4])), "copy=False returns the same arrays"
        assert t == 0 or not any(u is v for u, v in zip(x[:4], prev)), "copy=True returns new ones"
        prev = x[:4]
    assert ends > 20, "the rollout crosses episode ends"


def test_copy_false_updates_onehot_in_place_behind_a_read_only_array():
    env = mazerl.VectorEnv(CORRIDOR, num_envs=2, obs="onehot", copy=False)
    obs, _ = env.reset(seed=0)
    assert not obs.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        obs[0, 0] = 5.0
    obs2, *_ = env.step([3, 0])
    assert obs2 is obs
    np.testing.assert_array_equal(obs, [[0, 1, 0, 0], [1, 0, 0, 0]])
    coords = mazerl.VectorEnv(CORRIDOR, num_envs=2, copy=False)
    fresh = mazerl.VectorEnv(CORRIDOR, num_envs=2)
    c, _ = coords.reset(seed=0)
    fresh.reset(seed=0)
    c[:] = 9.0  # writeable, and every step rewrites it whole
    coords.step([3, 0])
    np.testing.assert_array_equal(c, fresh.step([3, 0])[0])
    with pytest.raises(ValueError, match="invalid copy"):
        mazerl.VectorEnv(None, num_envs=2, copy="no")


def mazerl_backends():
    from conftest import BACKENDS

    return BACKENDS


def test_gymnasium_vector_wrappers_work():
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    m = mazerl.Maze.from_array(CORRIDOR)
    env = RecordEpisodeStatistics(mazerl.VectorEnv(m, num_envs=2, max_episode_steps=10))
    env.reset(seed=0)
    episodes = []
    for _ in range(8):
        _, _, _, _, info = env.step([RIGHT, RIGHT])
        if "episode" in info:
            episodes.append((info["episode"]["r"][info["_episode"]].tolist(), info["episode"]["l"][info["_episode"]].tolist()))
    # Each env reaches the goal in 3 steps, then takes one reset step: episodes end at steps 3 and 7.
    assert episodes == [([1.0, 1.0], [3, 3]), ([1.0, 1.0], [3, 3])]


def test_a_numpy_q_learner_finds_the_93_step_path():
    maze = mazerl.Maze.paper()
    h, w = maze.shape
    n = 64
    env = mazerl.VectorEnv(maze, num_envs=n, obs="coords", max_episode_steps=2000)
    q = np.ones((h * w, 4))  # optimistic: untried moves look best
    alpha, gamma, eps = 0.7, 0.9, 0.1
    rng = np.random.default_rng(0)

    def idx(obs):
        return np.rint(obs[:, 0] * (h - 1)).astype(int) * w + np.rint(obs[:, 1] * (w - 1)).astype(int)

    def greedy_len():
        one = mazerl.MazeEnv(maze)
        o, _ = one.reset(seed=0)
        for t in range(1, 300):
            o, _, te, tr, _ = one.step(int(np.argmax(q[idx(o[None])[0]])))
            if te:
                return t
        return None

    obs, _ = env.reset(seed=0)
    s = idx(obs)
    resetting = np.zeros(n, bool)
    found = None
    for step in range(1, 40_001):
        a = np.where(rng.random(n) < eps, rng.integers(0, 4, n), q[s].argmax(1))
        obs, r, te, tr, _ = env.step(a)
        s2 = idx(obs)
        learn = ~resetting  # a next-step reset step carries no transition
        target = r + gamma * q[s2].max(1) * ~te
        q[s[learn], a[learn]] += alpha * (target[learn] - q[s[learn], a[learn]])
        resetting = te | tr
        s = s2
        if step % 1000 == 0:
            found = greedy_len()
            if found == 93:
                break
    assert found == 93


def test_bad_inputs_are_clear_errors():
    env = mazerl.VectorEnv(None, num_envs=4)
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0, 0, 0, 0])
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"invalid actions: expected shape \(4,\)"):
        env.step([0, 1])
    with pytest.raises(ValueError, match="invalid actions: expected integers"):
        env.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(ValueError, match="action 7 of environment 2"):
        env.step([0, 1, 7, 0])
    with pytest.raises(ValueError, match="action -1 of environment 0"):
        env.step([-1, 1, 2, 0])
    # 2**32 + 1 must not pass as action 1 after a narrowing cast.
    with pytest.raises(ValueError, match="action 4294967297 of environment 3"):
        env.step(np.array([0, 1, 2, 2**32 + 1], dtype=np.int64))
    with pytest.raises(ValueError, match="action 5 of environment 1"):
        env.step(np.array([0, 0, 5, 5, 1, 1, 1, 1], dtype=np.int64)[::2])  # not contiguous
    with pytest.raises(ValueError, match="invalid obs"):
        mazerl.VectorEnv(None, num_envs=2, obs="pixels")
    with pytest.raises(ValueError, match="invalid reward_goal: nan"):
        mazerl.VectorEnv(None, num_envs=2, reward_goal=float("nan"))
    with pytest.raises(ValueError, match="invalid max_episode_steps"):
        mazerl.VectorEnv(None, num_envs=2, max_episode_steps=0)
    with pytest.raises(ValueError, match="invalid num_envs"):
        mazerl.VectorEnv(None, num_envs=0)
    with pytest.raises(ValueError, match="invalid backend"):
        mazerl.VectorEnv(None, num_envs=2, backend="tpu")
    with pytest.raises(ValueError, match="invalid autoreset_mode"):
        mazerl.VectorEnv(None, num_envs=2, autoreset_mode="sometimes")
    with pytest.raises(FileNotFoundError, match="no-such-maze.txt"):
        mazerl.VectorEnv("no-such-maze.txt", num_envs=2)
    with pytest.raises(ValueError, match="one per environment"):
        mazerl.VectorEnv([None, None], num_envs=3)
    one = mazerl.MazeEnv()
    with pytest.raises(RuntimeError, match="reset"):
        one.step(0)
    one.reset(seed=1)
    with pytest.raises(ValueError, match="invalid action"):
        one.step(1.5)


def test_the_bench_runs_and_reports_every_column():
    import json
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "mazerl.bench", "--sizes", "1,8", "--seconds", "0.05", "--no-sync",
                        "--backend", "cpu", "--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)
    assert [r["n"] for r in rows] == [1, 8]
    for r in rows:
        for k in ["coords", "coords_reused", "onehot", "onehot_reused", "view", "view_reused", "pool_coords",
                  "pool_coords_reused", "pool_view_reused"]:
            assert r[k] > 0, (k, r)
