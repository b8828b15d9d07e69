"""mazerl.optimize: Optuna's ask-and-tell loop over mazerl batches (needs the `optuna` extra)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import mazerl
from mazerl import _core

try:
    import optuna
except ImportError:
    if os.environ.get("MAZERL_REQUIRE_OPTUNA") == "1":  # set by .ci/python.sh: CI runs these, never skips them
        raise
    pytest.skip("Optuna is not installed: pip install '.[optuna]'", allow_module_level=True)
optuna.logging.set_verbosity(optuna.logging.WARNING)
State = optuna.trial.TrialState

# 9x7, shortest path 20: a study of 48 trials trains in well under a second.
MAZE = mazerl.Maze.generate(9, 7, seed=1)


def suggest(t):
    # `episodes` is part of the batch key: each batch trains two mazerl batches, so a trial that
    # got another trial's outcome (a grouping or ordering slip) shows in the quality check.
    return {
        "alpha": t.suggest_float("alpha", 0.01, 1.0, log=True),
        "epsilon": t.suggest_float("epsilon", 0.0, 0.5),
        "episodes": t.suggest_categorical("episodes", [30, 60]),
    }


def tpe_study(seed=0, direction="minimize"):
    return optuna.create_study(direction=direction, sampler=optuna.samplers.TPESampler(seed=seed))


def ranks(x):
    return np.argsort(np.argsort(x))


def quality(study):
    """Every complete trial's settings trained again by train_q (8 agents, other seeds): the fresh
    mean_steps of the best trial and of the median trial (as told), and the rank correlation of
    told and fresh values."""
    trials = [t for t in study.trials if t.state == State.COMPLETE]
    told = np.array([t.value for t in trials])
    fresh = np.array([
        np.mean([r["mean_steps"] for r in mazerl.train_q(MAZE, agents=8, seed=99, backend="cpu", **t.params).summary["rows"]])
        for t in trials
    ])
    order = np.argsort(told)
    rho = float(np.corrcoef(ranks(told), ranks(fresh))[0, 1])
    return fresh[order[0]], fresh[order[len(order) // 2]], rho


def test_a_small_tpe_study_finds_settings_better_than_its_median_trial():
    study = mazerl.optimize(tpe_study(), suggest, 48, batch=16, maze=MAZE, seed=0, backend="cpu")
    assert len(study.trials) == 48 and all(t.state == State.COMPLETE for t in study.trials)
    best, median, rho = quality(study)
    # The values told are the trials' own: the best trial's settings beat the median trial's when
    # trained again, and told and fresh values rank the trials alike.
    assert best < median and rho > 0.5, (best, median, rho)


def test_the_quality_check_fails_when_the_values_told_are_shuffled(monkeypatch):
    # Each trial told another trial's outcome (a permutation within every batch): TPE still has a
    # best trial, but the check above sees that told and fresh values disagree.
    real = _core.train_batch

    def shuffled(*args):
        out = real(*args)
        return [out[i] for i in np.random.default_rng(len(out)).permutation(len(out))]

    monkeypatch.setattr(_core, "train_batch", shuffled)
    study = mazerl.optimize(tpe_study(), suggest, 48, batch=16, maze=MAZE, seed=0, backend="cpu")
    monkeypatch.setattr(_core, "train_batch", real)
    best, median, rho = quality(study)
    assert not (best < median and rho > 0.5), (best, median, rho)


def values(study):
    return [(t.state, t.value, t.params) for t in study.trials]


def test_a_rerun_gives_the_same_values_and_a_trial_does_not_depend_on_its_batch():
    a = mazerl.optimize(tpe_study(3), suggest, 20, batch=8, maze=MAZE, seed=5, backend="cpu")
    b = mazerl.optimize(tpe_study(3), suggest, 20, batch=8, maze=MAZE, seed=5, backend="cpu")
    assert values(a) == values(b)
    # A random sampler asks the same settings whatever the batch size: batches of 16 or of 3 give
    # the same values, and so does each trial trained alone with its id.
    runs = [mazerl.optimize(optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1)), suggest, 16,
                            batch=b, maze=MAZE, seed=5, backend="cpu") for b in (16, 3)]
    assert values(runs[0]) == values(runs[1])
    for t in runs[0].trials[:4]:
        alone = _core.train_batch("q", [MAZE], [], [json.dumps(t.params)], [t.number], 5, "cpu")
        assert alone[0]["mean_steps"] == t.value and alone[0] == t.user_attrs["mazerl_outcomes"][0]
    # Another seed gives other agents.
    c = mazerl.optimize(tpe_study(3), suggest, 8, batch=8, maze=MAZE, seed=6, backend="cpu")
    assert [t.value for t in c.trials] != [t.value for t in a.trials[:8]]


def test_cpu_and_gpu_tell_the_same_values(backend):
    random = optuna.samplers.RandomSampler
    cpu = mazerl.optimize(optuna.create_study(sampler=random(seed=2)), suggest, 12, batch=12, maze=MAZE, backend="cpu")
    other = mazerl.optimize(optuna.create_study(sampler=random(seed=2)), suggest, 12, batch=12, maze=MAZE,
                            backend=backend)
    assert values(cpu) == values(other)


def test_repeats_average_the_metric_over_their_agents():
    study = mazerl.optimize(tpe_study(direction="maximize"), suggest, 4, batch=4, maze=MAZE, repeats=3,
                            metric="mean_return", backend="cpu", reward_step=-0.01)
    for t in study.trials:
        outcomes = t.user_attrs["mazerl_outcomes"]
        assert len(outcomes) == 3 and len({o["mean_return"] for o in outcomes}) == 3
        assert t.value == pytest.approx(np.mean([o["mean_return"] for o in outcomes]), rel=1e-12)
        assert t.user_attrs["mazerl_settings"] == t.params


def test_invalid_settings_fail_their_trial_and_a_missing_value_prunes_it():
    def s(t):
        return {"episodes": t.suggest_categorical("episodes", [1, 100]), "alpha": t.suggest_float("alpha", 0.5, 1.5)}

    study = mazerl.optimize(optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0)), s, 16, batch=8,
                            metric="final_path_len", maze=MAZE, backend="cpu")
    states = {}
    for t in study.trials:
        states.setdefault(t.state, []).append(t)
        if t.params["alpha"] > 1:
            assert t.state == State.FAIL and t.user_attrs["mazerl_error"].startswith("invalid alpha:")
        elif t.params["episodes"] == 1:
            # One episode leaves the greedy path short of the goal: no final_path_len.
            assert t.state == State.PRUNED and "no final_path_len" in t.user_attrs["mazerl_error"]
        else:
            assert t.state == State.COMPLETE and t.value == MAZE.info()["shortest_path"] == 20
    assert set(states) == {State.FAIL, State.PRUNED, State.COMPLETE}


def test_a_nonsense_range_is_optunas_error_or_fails_the_trials_outside_the_setting():
    # A range Optuna refuses (low above high): its ValueError, raised; the trial asked is told FAIL.
    study = tpe_study()
    with pytest.raises(ValueError, match="low"):
        mazerl.optimize(study, lambda t: {"alpha": t.suggest_float("alpha", 1.0, 0.1)}, 4, batch=4, maze=MAZE,
                        backend="cpu")
    assert [t.state for t in study.trials] == [State.FAIL]
    # A range wholly outside the setting's (epsilon is a probability): every trial fails with the
    # setting's own message and nothing is invented, so the study has no best trial.
    study = mazerl.optimize(tpe_study(), lambda t: {"epsilon": t.suggest_float("epsilon", 1.5, 2.0)}, 6, batch=3,
                            maze=MAZE, backend="cpu", episodes=10)
    assert [t.state for t in study.trials] == [State.FAIL] * 6
    assert all(t.user_attrs["mazerl_error"].startswith("invalid epsilon:") for t in study.trials)
    with pytest.raises(ValueError):
        study.best_trial


def test_suggest_may_prune_a_trial_and_its_errors_are_raised():
    def s(t):
        if t.number == 1:
            raise optuna.TrialPruned("not this one")
        if t.number == 3:
            raise KeyError("boom")
        return {"alpha": 0.5, "episodes": 10}

    study = tpe_study()
    with pytest.raises(KeyError, match="boom"):
        mazerl.optimize(study, s, 16, batch=8, maze=MAZE, backend="cpu")
    # Nothing trained: the trials asked before the error are told FAIL, not left running.
    assert [t.state for t in study.trials] == [State.FAIL, State.PRUNED, State.FAIL, State.FAIL]
    assert study.trials[1].user_attrs["mazerl_error"] == "suggest pruned it: not this one"
    assert study.trials[0].user_attrs["mazerl_error"].startswith("not trained")


def test_an_error_while_training_keeps_the_trials_trained_before_it(monkeypatch):
    # What train_batch raises when its second mazerl batch fails: the error, with the entries
    # of the first batch as `result`.
    real = _core.train_batch

    def failing(*args):
        out = real(*args)
        out[4:] = [None] * (len(out) - 4)
        e = RuntimeError("the GPU was lost")
        e.result = out
        raise e

    monkeypatch.setattr(_core, "train_batch", failing)
    study = tpe_study()
    with pytest.raises(RuntimeError, match="the GPU was lost"):
        mazerl.optimize(study, suggest, 16, batch=8, maze=MAZE, backend="cpu")
    assert [t.state for t in study.trials] == [State.COMPLETE] * 4 + [State.FAIL] * 4
    assert study.trials[7].user_attrs["mazerl_error"] == "not trained: the GPU was lost"


def test_a_small_dqn_study():
    def s(t):
        return {"hidden": t.suggest_int("hidden", 4, 16), "lr": t.suggest_float("lr", 1e-3, 1e-2, log=True)}

    study = mazerl.optimize(optuna.create_study(), s, 3, batch=3, algorithm="dqn", maze=MAZE, backend="cpu",
                            iterations=10)
    assert [t.state for t in study.trials] == [State.COMPLETE] * 3
    assert all(t.user_attrs["mazerl_outcomes"][0]["updates"] > 0 for t in study.trials)


def test_without_optuna_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)  # `import optuna` raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'mazerl\[optuna\]'"):
        mazerl.optimize(None, suggest, 4)


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match='metric "mean_steps" is better lower but the study maximizes'):
        mazerl.optimize(tpe_study(direction="maximize"), suggest, 4, maze=MAZE)
    with pytest.raises(ValueError, match='metric "mean_return" is better higher but the study minimizes'):
        mazerl.optimize(tpe_study(), suggest, 4, metric="mean_return", maze=MAZE)
    with pytest.raises(ValueError, match="invalid metric: 'episodes' does not rank"):
        mazerl.optimize(tpe_study(), suggest, 4, metric="episodes", maze=MAZE)
    with pytest.raises(ValueError, match="invalid metric: 'r2_vstar'"):
        mazerl.optimize(tpe_study(), suggest, 4, metric="r2_vstar", maze=MAZE)
    with pytest.raises(ValueError, match="2 objectives"):
        mazerl.optimize(optuna.create_study(directions=["minimize", "minimize"]), suggest, 4, maze=MAZE)
    with pytest.raises(ValueError, match="invalid algorithm"):
        mazerl.optimize(tpe_study(), suggest, 4, algorithm="ppo", maze=MAZE)
    with pytest.raises(ValueError, match="invalid batch"):
        mazerl.optimize(tpe_study(), suggest, 4, batch=0, maze=MAZE)
    with pytest.raises(ValueError, match="invalid bogus: is not a Q-learning setting"):
        study = tpe_study()
        mazerl.optimize(study, suggest, 2, maze=MAZE, backend="cpu", bogus=1)
    # Nothing asked when the arguments are wrong.
    assert len(study.trials) == 0
    for bad, match in [(lambda t: {"alpha": 0.5, "maze": "x.txt"}, "invalid maze: give the maze as optimize's maze="),
                       (lambda t: {"episodes": 10}, "invalid episodes: suggest gives it and it is also fixed"),
                       (lambda t: {"alhpa": 0.5}, "invalid alhpa: suggest gives it and it is not a Q-learning setting"),
                       (lambda t: [0.5], "invalid suggest: it must return a dict")]:
        study = tpe_study()
        with pytest.raises((ValueError, TypeError), match=match):
            mazerl.optimize(study, bad, 4, batch=4, maze=MAZE, backend="cpu", episodes=10)
        # The trial asked is told, not left running.
        assert [t.state for t in study.trials] == [State.FAIL]


INTERRUPT = r"""
import json, os, signal, threading
import optuna, mazerl
optuna.logging.set_verbosity(optuna.logging.WARNING)
signal.signal(signal.SIGINT, signal.default_int_handler)
maze = mazerl.Maze.generate(9, 7, seed=1)
# Three mazerl batches, by episode budget: trials 0-1 (5 episodes) first; then trials 2-5 (400,000
# episodes), of which 2-3 take one step an episode (done in the first dispatch) and 4-5 walk at
# random (epsilon 1: hours); then trials 6-7 (300,000 episodes), never started.
SETTINGS = [{"episodes": 5}] * 2 + [{"episodes": 400_000, "max_steps": 1}] * 2 \
    + [{"episodes": 400_000, "epsilon": 1.0}] * 2 + [{"episodes": 300_000}] * 2
suggest = lambda t: SETTINGS[t.number]
study = optuna.create_study()
threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
try:
    mazerl.optimize(study, suggest, 16, batch=8, maze=maze, backend="cpu")
    raised = False
except KeyboardInterrupt:
    raised = True
print(json.dumps({"raised": raised, "trials": [[t.state.name, t.value, t.user_attrs.get("mazerl_error")]
                                               for t in study.trials]}))
"""


def test_ctrl_c_tells_the_finished_trials_and_raises_keyboard_interrupt(tmp_path):
    p = subprocess.run([sys.executable, "-c", INTERRUPT], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["raised"]
    trials = out["trials"]
    # The second batch of 8 trials is never asked; the finished trials keep their values.
    assert len(trials) == 8
    assert [s for s, _, _ in trials] == ["COMPLETE"] * 4 + ["FAIL"] * 4, trials
    assert trials[0][1] > 1 and trials[2][1] == trials[3][1] == 1, trials
    assert all("Ctrl-C" in e for _, _, e in trials[4:]), trials
