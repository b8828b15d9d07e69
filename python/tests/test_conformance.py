"""Gymnasium 1.x conformance: VectorEnv equals SyncVectorEnv over MazeEnv step for step in every
autoreset mode, with random starts and pools; DISABLED with reset_mask; copies and pickles that
continue exactly; no stepping after close; seeds that do not fit are refused."""

import copy
import pickle

import gymnasium
import numpy as np
import pytest
from gymnasium.error import ClosedEnvironmentError
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import mazerl

MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED]


def small_pool():
    return mazerl.MazePool.generate(12, 9, 7, seed=3, wall_density=0.45)


def assert_infos_equal(a, b, where):
    assert a.keys() == b.keys(), f"{where}: info keys {sorted(a)} vs {sorted(b)}"
    for k in a:
        if isinstance(a[k], dict):
            assert_infos_equal(a[k], b[k], f"{where}, {k}")
        elif k == "final_obs":
            for x, y in zip(a[k], b[k]):
                np.testing.assert_array_equal(x, y, err_msg=f"{where}: final_obs")
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{where}: info {k}")
            assert np.asarray(a[k]).dtype == np.asarray(b[k]).dtype, f"{where}: info {k} dtype"


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
@pytest.mark.parametrize("maze", ["one", "pool"])
@pytest.mark.parametrize("random_start", [False, True])
@pytest.mark.parametrize("obs", ["coords", "view"])
def test_vector_env_equals_sync_vector_env_over_maze_env(mode, maze, random_start, obs):
    m = small_pool() if maze == "pool" else mazerl.Maze.generate(9, 7, seed=4, wall_density=0.45)
    n, steps = 6, 400
    kw = dict(obs=obs, random_start=random_start, max_episode_steps=9, reward_step=-0.1)
    ours = mazerl.VectorEnv(m, num_envs=n, autoreset_mode=mode, backend="cpu", **kw)
    ref = SyncVectorEnv([lambda: mazerl.MazeEnv(m, **kw) for _ in range(n)], autoreset_mode=mode)
    a, ia = ours.reset(seed=11)
    b, ib = ref.reset(seed=11)
    np.testing.assert_array_equal(a, b)
    assert_infos_equal(ia, ib, "reset")
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(steps):
        acts = rng.integers(0, 4, size=n)
        x, y = ours.step(acts), ref.step(acts)
        for u, v, what in zip(x[:4], y[:4], ["obs", "rewards", "terminations", "truncations"]):
            np.testing.assert_array_equal(u, v, err_msg=f"step {t}: {what}")
        assert_infos_equal(x[4], y[4], f"step {t}")
        done = x[2] | x[3]
        ends += int(done.sum())
        if mode == AutoresetMode.DISABLED and done.any():
            # Every other time with explicit seeds for the ended envs, else continuing their own.
            seed = None if t % 2 else 1000 + t
            a, ia = ours.reset(seed=seed, options={"reset_mask": done.copy()})
            b, ib = ref.reset(seed=seed, options={"reset_mask": done.copy()})
            np.testing.assert_array_equal(a, b, err_msg=f"step {t}: masked reset")
            assert_infos_equal(ia, ib, f"step {t}: masked reset")
        if t == steps // 2:
            # A reset without a seed in the middle of episodes moves every env on to its next one.
            a, ia = ours.reset()
            b, ib = ref.reset()
            np.testing.assert_array_equal(a, b, err_msg="mid-run reset")
            assert_infos_equal(ia, ib, "mid-run reset")
    assert ends > 50, "the rollout crosses many episode ends"
    if maze == "pool":
        used = {int(v) for v in ours.state()["maze"]}
        assert len(used) > 1


def test_disabled_mode_refuses_to_step_an_ended_env_and_checks_the_mask():
    m = mazerl.Maze.from_array(np.array([[2, 3]]))
    env = mazerl.VectorEnv(m, num_envs=3, autoreset_mode="disabled")
    assert env.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    env.reset(seed=0)
    _, r, te, _, _ = env.step([3, 2, 3])
    assert te.tolist() == [True, False, True]
    with pytest.raises(RuntimeError, match=r"episode ended \(0, 2\).*reset_mask"):
        env.step([2, 2, 2])
    with pytest.raises(TypeError, match="numpy array"):
        env.reset(options={"reset_mask": [True, False, True]})
    with pytest.raises(ValueError, match="shape"):
        env.reset(options={"reset_mask": np.ones(2, bool)})
    with pytest.raises(TypeError, match="dtype"):
        env.reset(options={"reset_mask": np.ones(3, int)})
    with pytest.raises(ValueError, match="at least one True"):
        env.reset(options={"reset_mask": np.zeros(3, bool)})
    with pytest.raises(ValueError, match="invalid options"):
        env.reset(options={"colour": 1})
    obs, info = env.reset(options={"reset_mask": te})
    assert info == {}
    _, r, te, _, _ = env.step([2, 3, 2])
    assert te.tolist() == [False, True, False]


@pytest.mark.parametrize("cls", ["vector", "single"])
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("copy_arrays", [True, False])
def test_copies_and_pickles_continue_exactly(cls, how, copy_arrays):
    pool = small_pool()
    if cls == "vector":
        env = mazerl.VectorEnv(pool, num_envs=5, obs="grid", random_start=True, max_episode_steps=7,
                               autoreset_mode="same_step", backend="cpu", copy=copy_arrays)
        acts = lambda rng: rng.integers(0, 4, size=5)  # noqa: E731
    else:
        if not copy_arrays:
            pytest.skip("MazeEnv always returns new arrays")
        env = gymnasium.wrappers.TimeLimit(mazerl.MazeEnv(pool, obs="view", random_start=True), 500)
        acts = lambda rng: int(rng.integers(0, 4))  # noqa: E731
    env.reset(seed=5)
    rng = np.random.default_rng(1)

    def run(e, rng, k):
        out = []
        for _ in range(k):
            o, r, te, tr, info = e.step(acts(rng))
            out.append((np.array(o, copy=True), np.array(r), np.array(te), np.array(tr), sorted(info)))
            if cls == "single" and (te or tr):
                e.reset()
        return out

    run(env, rng, 37)
    twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    state = np.random.default_rng(2)
    a = run(env, state, 80)
    b = run(twin, np.random.default_rng(2), 80)
    for t, (x, y) in enumerate(zip(a, b)):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v, err_msg=f"step {t} after the copy")
    # The two are independent: stepping one leaves the other.
    if cls == "vector":
        s = twin.state()
        env.step(acts(rng))
        np.testing.assert_array_equal(twin.state()["pos"], s["pos"])


def test_step_and_reset_after_close_raise():
    env = mazerl.VectorEnv(None, num_envs=2)
    env.reset(seed=0)
    env.close()
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        env.step([0, 0])
    with pytest.raises(ClosedEnvironmentError):
        env.reset()
    env.close()  # twice is fine
    one = mazerl.MazeEnv()
    one.reset(seed=0)
    one.close()
    with pytest.raises(ClosedEnvironmentError):
        one.step(0)
    with pytest.raises(ClosedEnvironmentError):
        one.reset(seed=1)


def test_seeds_that_do_not_fit_are_refused():
    env = mazerl.VectorEnv(None, num_envs=4)
    for bad in [2**70, 2**32]:
        with pytest.raises(ValueError, match="does not fit in 32 bits"):
            env.reset(seed=bad)
        with pytest.raises(ValueError, match="does not fit in 32 bits"):
            mazerl.MazeEnv().reset(seed=bad)
    with pytest.raises(ValueError, match=r"seed \+ i"):
        env.reset(seed=2**32 - 2)
    env.reset(seed=2**32 - 4)  # the last env gets 2**32 - 1
    with pytest.raises(ValueError, match="does not fit"):
        env.reset(seed=[0, 1, 2, 2**33])
    with pytest.raises(ValueError, match="must be >= 0"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="does not fit"):
        mazerl.MazePool.generate(2, 9, 7, seed=2**40)


def test_vector_record_video_writes_a_video_of_the_batch(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers.vector import RecordVideo

    pool = mazerl.MazePool([mazerl.Maze.generate(9, 7, seed=1), mazerl.Maze.generate(13, 9, seed=2)])
    env = mazerl.VectorEnv(pool, num_envs=4, render_mode="rgb_array", random_start=True, max_episode_steps=15)
    env.reset(seed=0)
    frames = env.render()
    assert len({f.shape for f in frames}) == 1, "every frame has the largest maze's shape"
    env = RecordVideo(env, video_folder=str(tmp_path), episode_trigger=lambda e: e == 0, disable_logger=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(40):
        env.step(rng.integers(0, 4, 4))
    env.close()
    videos = sorted(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_sb3_vec_env_gives_terminal_observations_and_trains_ppo_to_the_goal():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: F401
    from stable_baselines3.common.vec_env import VecMonitor

    from mazerl.sb3 import VecEnv

    import torch

    torch.set_num_threads(1)
    m = mazerl.Maze.from_array(np.array([[2, 1, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 3]]))
    env = VecEnv(m, num_envs=8, obs="coords", max_episode_steps=30, reward_step=-0.02, seed=0)
    obs = env.reset()
    assert obs.shape == (8, 2)
    obs, rew, dones, infos = env.step(np.full(8, 2))
    assert rew.dtype == np.float32 and not dones.any() and infos == [{}] * 8
    # Truncation: the info says so and carries the final observation; obs is the new episode's.
    short = VecEnv(m, num_envs=2, max_episode_steps=1)
    short.reset()
    obs, _, dones, infos = short.step(np.array([3, 2]))
    assert dones.all()
    assert infos[0]["TimeLimit.truncated"] and infos[1]["TimeLimit.truncated"]
    np.testing.assert_array_equal(infos[0]["terminal_observation"], [0.0, 0.25])
    np.testing.assert_array_equal(obs[0], [0.0, 0.0])
    with pytest.raises(ValueError, match="SAME_STEP"):
        VecEnv(mazerl.VectorEnv(m, num_envs=2))
    model = PPO("MlpPolicy", VecMonitor(env), n_steps=32, batch_size=64, learning_rate=3e-3, gamma=0.95,
                seed=0, device="cpu", verbose=0)
    model.learn(5_000)
    one = mazerl.MazeEnv(m, max_episode_steps=30)
    o, _ = one.reset(seed=0)
    for t in range(1, 31):
        a, _ = model.predict(o, deterministic=True)
        o, r, te, tr, _ = one.step(int(a))
        if te or tr:
            break
    assert te and t == 6, f"greedy PPO: terminated {te} after {t} steps (the shortest path is 6)"
