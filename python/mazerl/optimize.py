"""Optuna from mazerl: `optimize` asks an Optuna study for a batch of trials at a time, trains every
trial's agents side by side as mazerl batches (each trial with its own settings), and tells the
study each trial's value. Optuna is an optional extra: `pip install 'mazerl[optuna]'`.

See the "Optuna" section of docs/python.md.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

from mazerl import _common as c
from mazerl import _core
from mazerl.learners import _keywords

ALGORITHMS = {"q": "Q-learning", "dqn": "DQN"}


def _optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise ImportError("mazerl.optimize needs Optuna: pip install 'mazerl[optuna]' (or pip install optuna)") from None
    return optuna


def _check_metric(study: Any, algorithm: str, metric: str) -> None:
    """The metric must rank agents of `algorithm`, and its direction must be the study's."""
    optuna = _optuna()
    if not isinstance(study, optuna.study.Study):
        raise TypeError(f"invalid study: expected an optuna.Study (optuna.create_study(...)), got {type(study).__name__}")
    if len(study.directions) != 1:
        raise ValueError(f"invalid study: optimize tells one value per trial, and this study has "
                         f"{len(study.directions)} objectives; create it with one direction")
    if algorithm not in ALGORITHMS:
        raise ValueError(f"invalid algorithm: {algorithm!r} is not one of {', '.join(ALGORITHMS)}")
    directions = _core.metric_directions(algorithm)
    if metric not in directions:
        listed = ", ".join(f"{k} ({d})" for k, d in directions.items())
        raise ValueError(f"invalid metric: {metric!r} does not rank {ALGORITHMS[algorithm]} agents; "
                         f"the metrics that do (better lower or higher): {listed}")
    lower = directions[metric] == "lower"
    if lower != (study.direction == optuna.study.StudyDirection.MINIMIZE):
        want, has = ("minimize", "maximizes") if lower else ("maximize", "minimizes")
        raise ValueError(f'invalid metric: metric "{metric}" is better {directions[metric]} but the study {has}; '
                         f'create the study with direction="{want}", or pick a metric that is better '
                         f'{"higher" if lower else "lower"}')


def _mazes(algorithm: str, maze: Any, eval_mazes: Sequence[Any]) -> tuple[list, list]:
    if algorithm == "dqn" and isinstance(maze, (list, tuple)):
        train = [c.as_maze(m) for m in maze]
    else:
        train = [c.as_maze(maze)]
    evals = [c.as_maze(m) for m in eval_mazes]
    if algorithm == "q" and evals:
        raise ValueError("invalid eval_mazes: only DQN evaluates on held-out mazes")
    return train, evals


def _check_keys(suggested: Any, fixed: dict, algorithm: str, keys: Sequence[str]) -> None:
    """What no trial can fix: suggest's result is not a dict, names the maze, a key that is no
    setting of `algorithm`, or a fixed key."""
    if not isinstance(suggested, Mapping):
        raise TypeError(f"invalid suggest: it must return a dict of settings, got {type(suggested).__name__}")
    if "maze" in suggested:
        raise ValueError("invalid maze: give the maze as optimize's maze= argument (a Maze, a path or an "
                         "array), not as a setting")
    unknown = [k for k in suggested if k not in keys]
    if unknown:
        raise ValueError(f"invalid {unknown[0]}: suggest gives it and it is not a {ALGORITHMS[algorithm]} setting; "
                         f"the settings are: {', '.join(keys)}")
    both = sorted(set(suggested) & set(fixed))
    if both:
        raise ValueError(f"invalid {both[0]}: suggest gives it and it is also fixed (optimize's "
                         f"{both[0]}=); give it in one place")


def optimize(study: Any, suggest: Callable[[Any], Mapping[str, Any]], n_trials: int, batch: int = 256,
             algorithm: str = "q", metric: str = "mean_steps", maze: Any = None, *, repeats: int = 1,
             seed: int = 0, backend: str = "auto", eval_mazes: Sequence[Any] = (), **fixed: Any) -> Any:
    """Runs `n_trials` trials of the Optuna `study`, `batch` at a time, and returns the study.

    Each batch: `batch` trials are asked (`study.ask()`); `suggest(trial)` turns each into settings
    (a dict of spec keys: alpha, gamma, epsilon, episodes, ... for "q"; lr, hidden, batch_size, ...
    for "dqn"), over the `fixed` settings every trial shares; every trial trains `repeats` agents
    on `maze` (DQN: a maze or a list of them, `eval_mazes` held out), all trials of the batch side
    by side (those whose batch key differs, such as another episode budget, in separate mazerl
    batches one after the other); each trial is told the mean of `metric` over its agents.

    Agent r of trial n is agent id n * repeats + r: seed `run_seed(seed, id)` and RNG stream id, as
    run id of a sweep with that seed, so a rerun of the same study gives the same values.

    A trial whose settings are not valid is told FAIL, the message in its user attr "mazerl_error".
    A trial whose agents have no value for the metric (a `final_path_len` when the greedy path
    reaches no goal, a `converged_episode` when it never converged) is told PRUNED, the reason in
    "mazerl_error". A trained trial keeps its agents' outcomes (every metric) in "mazerl_outcomes"
    and its settings (suggest's dict) in "mazerl_settings". Ctrl-C stops after the dispatch in
    flight: trials trained to their budget are told their value, the others FAIL, and
    KeyboardInterrupt is raised. An error while training (a GPU that fails) does the same with
    that error; so does an exception `suggest` raises (other than optuna.TrialPruned, which
    prunes its trial), after telling the batch's trials FAIL, and so does a dict from `suggest`
    that no trial could train with (a key that is no setting, a fixed key, `maze`: ValueError).
    """
    _check_metric(study, algorithm, metric)
    n_trials = c.check_count("n_trials", n_trials)
    batch = c.check_count("batch", batch)
    repeats = c.check_count("repeats", repeats)
    word = c.seed_word(seed)
    if not callable(suggest):
        raise TypeError(f"invalid suggest: expected a function of a trial that returns a dict of settings, "
                        f"got {type(suggest).__name__}")
    if "maze" in fixed:
        raise ValueError("invalid maze: give it as optimize's maze= argument")
    train, evals = _mazes(algorithm, maze, eval_mazes)
    keys = _core.setting_keys(algorithm)
    for k in fixed:
        if k not in keys:
            raise ValueError(f"invalid {k}: is not a {ALGORITHMS[algorithm]} setting; the settings are: "
                             f"{', '.join(keys)}")
    _keywords(dict(fixed))  # a fixed value that no setting takes fails before any trial is asked

    done = 0
    while done < n_trials:
        b = _Batch(study)
        try:
            settings = b.ask(suggest, fixed, min(batch, n_trials - done), algorithm, keys)
            ids = []
            for trial, _, _ in settings:
                first = trial.number * repeats
                if first + repeats - 1 > c.MAX_SEED:
                    raise ValueError(f"invalid repeats: trial {trial.number} x {repeats} repeats passes agent id "
                                     f"{c.MAX_SEED}")
                ids.extend(range(first, first + repeats))
            jsons = [j for _, _, j in settings for _ in range(repeats)]
            stopped = None  # Ctrl-C, or a mazerl batch that failed: the trials trained before are kept
            try:
                entries = _core.train_batch(algorithm, train, evals, jsons, ids, word, backend) if jsons else []
            except BaseException as e:
                entries, stopped = getattr(e, "result", None), e
                if not isinstance(entries, list):
                    raise
            b.tell_outcomes(settings, entries, repeats, metric, stopped)
            if stopped is not None:
                raise stopped
        except BaseException:
            b.fail_the_rest("not trained: optimize stopped on an error or Ctrl-C")
            raise
        done += len(b.asked)
    return study


class _Batch:
    """The trials of one batch, asked and each told once."""

    def __init__(self, study: Any):
        self.optuna = _optuna()
        self.study = study
        self.asked: list = []
        self.told: set = set()

    def tell(self, trial: Any, value: Any = None, state: Any = None, error: Any = None) -> None:
        if error is not None:
            trial.set_user_attr("mazerl_error", error)
        self.study.tell(trial, value, state=state)
        self.told.add(trial.number)

    def fail_the_rest(self, error: str) -> None:
        for trial in self.asked:
            if trial.number not in self.told:
                self.tell(trial, state=self.optuna.trial.TrialState.FAIL, error=error)

    def ask(self, suggest: Callable, fixed: dict, count: int, algorithm: str, keys: Sequence[str]) -> list:
        """Asks `count` trials: (trial, suggest's settings, settings JSON) of each one to train; the
        others (pruned by suggest, or with a value no setting takes) are told already. A key that
        no trial can train with (see `_check_keys`) raises."""
        State = self.optuna.trial.TrialState
        out = []
        for _ in range(count):
            trial = self.study.ask()
            self.asked.append(trial)
            try:
                suggested = suggest(trial)
            except self.optuna.TrialPruned as e:
                self.tell(trial, state=State.PRUNED, error=f"suggest pruned it: {e}" if str(e) else None)
                continue
            _check_keys(suggested, fixed, algorithm, keys)
            merged = {**fixed, **suggested}
            try:
                json = _keywords(merged)  # numpy scalars become Python ones in `merged`
            except (ValueError, TypeError) as e:  # a value no setting takes: NaN, a list
                self.tell(trial, state=State.FAIL, error=str(e))
                continue
            out.append((trial, {k: merged[k] for k in suggested}, json))
        return out

    def tell_outcomes(self, settings: list, entries: list, repeats: int, metric: str, stopped: Any) -> None:
        """Tells each trial of `settings` what its `repeats` entries of train_batch say."""
        State = self.optuna.trial.TrialState
        unfinished = ("interrupted (Ctrl-C) before its budget was spent" if isinstance(stopped, KeyboardInterrupt)
                      else f"not trained: {stopped}")
        for k, (trial, suggested, _) in enumerate(settings):
            mine = entries[k * repeats:(k + 1) * repeats]
            bad = next((e for e in mine if isinstance(e, str)), None)
            if bad is not None:
                self.tell(trial, state=State.FAIL, error=bad)
            elif any(e is None for e in mine):
                self.tell(trial, state=State.FAIL, error=unfinished)
            else:
                trial.set_user_attr("mazerl_settings", suggested)
                trial.set_user_attr("mazerl_outcomes", mine)
                values = [e[metric] for e in mine]
                missing = sum(v is None for v in values)
                if missing:
                    self.tell(trial, state=State.PRUNED, error=f"no {metric}: {missing} of its {repeats} agent(s) have none")
                else:
                    self.tell(trial, sum(values) / len(values))
