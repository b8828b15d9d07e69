"""train_q from Python equals `mazerl train q --save-q` bit for bit; bad settings name the keyword."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import mazerl

ROOT = pathlib.Path(__file__).resolve().parents[2]


def mazerl_bin():
    b = os.environ.get("MAZERL_BIN")
    if b:
        return b
    for p in (ROOT / "target/debug/mazerl", ROOT / "target/release/mazerl"):
        if p.exists():
            return str(p)
    raise AssertionError("no mazerl binary: build it (cargo build) or set MAZERL_BIN")


def test_train_q_equals_the_cli_bit_for_bit(tmp_path):
    out = tmp_path / "q.npy"
    subprocess.run(
        [mazerl_bin(), "train", "q", "--agents", "6", "--episodes", "40", "--seed", "7", "--alpha", "0.5",
         "--epsilon", "0.2", "--epsilon-decay", "0.001", "--backend", "cpu", "--save-q", str(out)],
        check=True, capture_output=True,
    )
    r = mazerl.train_q(None, agents=6, seed=7, backend="cpu", episodes=40, alpha=0.5, epsilon=0.2,
                       epsilon_decay=0.001)
    cli = np.load(out)
    assert r.q.shape == cli.shape == (6, 21, 61, 4) and r.q.dtype == cli.dtype
    assert r.q.tobytes() == cli.tobytes()
    assert r.converged_episode.shape == (6,) and r.final_path_len.shape == (6,)
    assert r.curve_steps.shape[0] == 6 and not r.interrupted


def test_bad_settings_raise_value_error_naming_the_keyword():
    with pytest.raises(ValueError, match="invalid alpha: nan is not a finite number"):
        mazerl.train_q(None, agents=2, alpha=float("nan"))
    with pytest.raises(ValueError, match="invalid alpha: 1.5 must be in"):
        mazerl.train_q(None, agents=2, alpha=1.5)
    with pytest.raises(ValueError, match="invalid alhpa: is not a Q-learning setting"):
        mazerl.train_q(None, agents=2, alhpa=0.5)
    with pytest.raises(ValueError, match="invalid episodes: expected a whole number"):
        mazerl.train_q(None, agents=2, episodes="ten")
    with pytest.raises(ValueError, match="invalid agents"):
        mazerl.train_q(None, agents=0)
    with pytest.raises(FileNotFoundError):
        mazerl.train_q("missing-maze.txt", agents=2)
