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


def read_safetensors(path):
    """{name: float32 array} of a .safetensors file, read by hand (8-byte header length, JSON, data)."""
    import json
    import struct

    raw = pathlib.Path(path).read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    body = raw[8 + n:]
    out = {}
    for name, t in header.items():
        if name == "__metadata__":
            continue
        a, b = t["data_offsets"]
        out[name] = np.frombuffer(body[a:b], dtype="<f4").reshape(t["shape"])
    return out


def test_train_dqn_equals_the_cli_bit_for_bit(tmp_path):
    q_file, w_file = tmp_path / "q.npy", tmp_path / "w.safetensors"
    subprocess.run(
        [mazerl_bin(), "train", "dqn", "--agents", "3", "--hidden", "10,5", "--iterations", "6",
         "--max-steps", "300", "--seed", "3", "--lr", "0.002", "--backend", "cpu",
         "--save-q", str(q_file), "--save-weights", str(w_file)],
        check=True, capture_output=True,
    )
    r = mazerl.train_dqn(None, agents=3, hidden=[10, 5], seed=3, backend="cpu", iterations=6, max_steps=300,
                         lr=0.002)
    cli = np.load(q_file)
    assert r.q.shape == cli.shape == (3, 21, 61, 4) and r.q.tobytes() == cli.tobytes()
    w = read_safetensors(w_file)
    assert list(r.hidden) == [10, 5, 10]
    for i, net in enumerate(r.weights):
        assert sorted(net) == ["b1", "b2", "b3", "w1", "w2", "w3"]
        assert net["w2"].shape == (r.hidden[i], r.hidden[i]) and net["b3"].shape == (4,)
        for name, a in net.items():
            assert a.dtype == np.float32 and a.tobytes() == w[f"agent{i}.{name}"].tobytes(), (i, name)
    assert r.curve_loss.shape == r.curve_steps.shape and r.curve_steps.shape[0] == 3
    assert r.r2_targets.shape == (3,) and not r.interrupted
    # The weights are the network: layer by layer in numpy they give the Q-values of the result
    # (network 0 has 10 neurons, a width whose last register block is wider than 8 lanes).
    cell = int(np.flatnonzero(r.q[0].reshape(-1, 4).any(axis=1))[0])
    if r.summary["encoding"] == "onehot":
        x = np.zeros(r.weights[0]["w1"].shape[0], dtype=np.float32)
        x[cell] = 1.0
        n0 = r.weights[0]
        h = np.maximum(x @ n0["w1"] + n0["b1"], 0)
        h = np.maximum(h @ n0["w2"] + n0["b2"], 0)
        np.testing.assert_allclose(h @ n0["w3"] + n0["b3"], r.q[0].reshape(-1, 4)[cell], rtol=1e-4, atol=1e-5)


def test_train_dqn_bad_settings_name_the_keyword():
    with pytest.raises(ValueError, match="invalid lr: nan is not a finite number"):
        mazerl.train_dqn(None, agents=1, lr=float("nan"))
    with pytest.raises(ValueError, match="invalid hidden"):
        mazerl.train_dqn(None, agents=1, hidden=[65])
    with pytest.raises(ValueError, match="invalid hidden"):
        mazerl.train_dqn(None, agents=1, hidden=[])
    with pytest.raises(ValueError, match="invalid hidden"):
        mazerl.train_dqn(None, agents=1, hidden=0)
    with pytest.raises(ValueError, match="invalid itrations: is not a DQN setting"):
        mazerl.train_dqn(None, agents=1, itrations=5)
    with pytest.raises(ValueError, match="invalid encoding"):
        mazerl.train_dqn(None, agents=1, encoding="pixels")
    with pytest.raises(ValueError, match="invalid backend"):
        mazerl.train_dqn(None, agents=1, backend="tpu")


SWEEP = """
algorithm = "q"
name = "py"
seed = 5
repeats = 2

[fixed]
maze = "{maze}"
max_steps = 300

[cases]
alpha = [0.5, 0.9]
episodes = [20, 30]
"""


def without_timing(path):
    import json

    rows = [json.loads(line) for line in pathlib.Path(path).read_text().splitlines()]
    for r in rows:
        r.pop("timing")
    return sorted(rows, key=lambda r: r["id"])


def test_sweep_run_and_summary_equal_the_cli(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SWEEP.format(maze=ROOT / "mazes/paper-61x21.txt"))
    r = mazerl.sweep_run(spec, tmp_path / "py", backend="cpu")
    assert (r["expected"], r["trained"], r["done_before"], r["interrupted"]) == (4, 4, 0, False)
    assert r["backend"] == "cpu" and r["log"]
    subprocess.run([mazerl_bin(), "sweep", "run", str(spec), "--out", str(tmp_path / "cli"), "--backend", "cpu"],
                   check=True, capture_output=True)
    assert without_timing(tmp_path / "py/runs.jsonl") == without_timing(tmp_path / "cli/runs.jsonl")
    again = mazerl.sweep_run(spec, tmp_path / "py", resume=True, backend="cpu")
    assert (again["trained"], again["done_before"]) == (0, 4)
    s = mazerl.sweep_summary(tmp_path / "py")
    assert (s["name"], s["algorithm"], s["expected"], s["found"]) == ("py", "q", 4, 4)
    assert [row["case"] for row in s["rows"]] == [1, 2] and all(row["runs"] == 2 for row in s["rows"])
    assert s["rows"][0]["settings"]["alpha"] == 0.5
    m = s["rows"][1]["metrics"]["final_path_len"]
    assert m is None or (m["n"] <= 2 and m["mean"] >= 93)
    py_csv = (tmp_path / "py/summary.csv").read_bytes()
    subprocess.run([mazerl_bin(), "sweep", "summary", str(tmp_path / "py")], check=True, capture_output=True)
    assert (tmp_path / "py/summary.csv").read_bytes() == py_csv


def test_sweep_bad_inputs(tmp_path):
    with pytest.raises(FileNotFoundError):
        mazerl.sweep_run(tmp_path / "missing.toml", tmp_path / "out")
    bad = tmp_path / "bad.toml"
    bad.write_text('algorithm = "q"\n[fixed]\nalpah = 0.5\n')
    with pytest.raises(ValueError, match="alpah"):
        mazerl.sweep_run(bad, tmp_path / "out")
    good = tmp_path / "s.toml"
    good.write_text(SWEEP.format(maze=ROOT / "mazes/paper-61x21.txt"))
    with pytest.raises(ValueError, match="shard"):
        mazerl.sweep_run(good, tmp_path / "out", shard="3/2")
    with pytest.raises(ValueError, match="batch"):
        mazerl.sweep_run(good, tmp_path / "out", batch=0)
    with pytest.raises(ValueError, match="no sweep|manifest"):
        mazerl.sweep_summary(tmp_path)
    assert not (tmp_path / "out").exists()


# The child installs Python's own SIGINT handler: a process started in the background by a
# non-interactive shell (as CI may start this suite) inherits SIGINT ignored, and Python then
# leaves it ignored, so Ctrl-C would never reach it.
INTERRUPT = r"""
import json, os, signal, sys, threading, time
import mazerl
signal.signal(signal.SIGINT, signal.default_int_handler)
threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
t0 = time.time()
try:
    {call}
    print(json.dumps({{"raised": False}}))
except KeyboardInterrupt as e:
    r = getattr(e, "result", None)
    print(json.dumps({{"raised": True, "seconds": time.time() - t0, "partial": {partial}}}))
"""


def interrupted(call, partial, cwd):
    import json
    import sys

    code = INTERRUPT.format(call=call, partial=partial)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=cwd)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_ctrl_c_raises_keyboard_interrupt_with_the_partial_result(tmp_path):
    # 4096 agents x 100000 episodes would take hours: SIGINT after 1 s ends it at the next dispatch.
    out = interrupted("mazerl.train_q(None, agents=4096, backend='cpu', episodes=100000)",
                      "None if r is None else [r.interrupted, r.q.shape[0], int(r.summary['total_steps'])]", tmp_path)
    assert out["raised"] and out["seconds"] < 60
    interrupted_flag, agents, steps = out["partial"]
    assert interrupted_flag and agents == 4096 and steps > 0
    out = interrupted("mazerl.train_dqn(None, agents=4, backend='cpu', iterations=100000)",
                      "None if r is None else [r.interrupted, len(r.weights)]", tmp_path)
    assert out["raised"] and out["seconds"] < 60 and out["partial"] == [True, 4]


def test_ctrl_c_in_a_sweep_keeps_finished_batches_and_resume_finishes(tmp_path):
    spec = tmp_path / "s.toml"
    # About 5 s of batches on the 2-core VM (200 repeats, about 1 s, could end before the SIGINT).
    spec.write_text('algorithm = "q"\nname = "long"\nrepeats = 1000\n[fixed]\nepisodes = 300\n')
    out = interrupted(f"mazerl.sweep_run({str(spec)!r}, {str(tmp_path / 'o')!r}, backend='cpu', batch=8)",
                      "r", tmp_path)
    assert out["raised"] and out["seconds"] < 60
    r = out["partial"]
    assert r["interrupted"] and 0 <= r["trained"] < 1000
    assert (tmp_path / "o/runs.jsonl").read_text().count("\n") == r["trained"]
    rest = mazerl.sweep_run(spec, tmp_path / "o", resume=True, backend="cpu", batch=8)
    assert rest["done_before"] == r["trained"] and rest["done_before"] + rest["trained"] == 1000
    assert (tmp_path / "o/runs.jsonl").read_text().count("\n") == 1000
