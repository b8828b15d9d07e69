//! What `mazerl.optimize` (python/mazerl/optimize.py, the Optuna loop) needs from Rust:
//! `train_batch`, which trains agents that each have their own settings; `metric_directions`,
//! which says which way each rank metric is better; and `setting_keys`.
//!
//! `train_batch` checks every agent's settings on its own (one that is not valid is reported, not
//! raised, and trains nothing), groups the valid ones by their batch key (`Settings::batch_key`:
//! rewards, start mode, check interval and budget, for DQN also the encoding) and trains each
//! group as one batch through the learner abstraction (`Learner::build`, `advance`, `outcomes`),
//! as a sweep trains its batches. Agent `id` gets the seed `run_seed(seed, id)` and RNG stream `id`:
//! the seed and stream of run `id` of a sweep with seed `seed`, so its result does not depend on
//! which agents share its batch. Ctrl-C stops after the dispatch in flight (see
//! [`crate::interrupt`]), and a group that fails to train stops the rest: agents whose budget was
//! spent by then keep their outcome, the others and the groups not started get none, and the
//! `KeyboardInterrupt` (or the error) carries that list as `result`.

use std::sync::atomic::{AtomicBool, Ordering};

use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

use crate::errors::{setting, to_py, IntoPy};
use crate::interrupt::{interruptible, raise_with};
use crate::maze::{json_to_py, PyMaze};
use mazerl::dqn::DqnBatch;
use mazerl::env::MazeSet;
use mazerl::kernels::{select, Device, DeviceRequest};
use mazerl::learn::{Algorithm, Metric, Outcome, METRICS};
use mazerl::maze::Maze;
use mazerl::qlearn::QBatch;
use mazerl::settings::{overlay, DqnSettings, Learner, Mazes, QSettings, Run, Settings};
use mazerl::sweep::run_seed;

/// The learner `name` names.
fn algorithm(name: &str) -> PyResult<Algorithm> {
    Algorithm::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Algorithm::ALL.iter().map(|a| a.name()).collect();
        setting("algorithm", format!("{name:?} is not one of {}", names.join(", ")))
    })
}

/// The metrics that can rank agents of `algorithm` (a direction each), as `{key: "lower" |
/// "higher"}` in table order.
#[pyfunction]
pub fn metric_directions<'py>(py: Python<'py>, algorithm: &str) -> PyResult<Bound<'py, PyDict>> {
    let a = self::algorithm(algorithm)?;
    let d = PyDict::new(py);
    for m in METRICS.iter().filter(|m| m.learners.has(a)) {
        if let Some(dir) = m.direction {
            d.set_item(m.key, dir.name())?;
        }
    }
    Ok(d)
}

/// The settings `algorithm` takes (its spec keys), in record order.
#[pyfunction]
pub fn setting_keys(algorithm: &str) -> PyResult<Vec<&'static str>> {
    Ok(self::algorithm(algorithm)?.keys().to_vec())
}

/// One agent's settings from `json` (a JSON object of spec keys over the defaults), checked as
/// training on `maze_count` mazes would check them.
fn parse(a: Algorithm, json: &str, maze_count: u32) -> mazerl::Result<Settings> {
    let map: serde_json::Map<String, Value> = serde_json::from_str(json)
        .map_err(|e| mazerl::Error::setting("settings", format!("not a JSON object of settings: {e}")))?;
    let pairs = map.iter().map(|(k, v)| (k.as_str(), v.clone(), None));
    let s = match a {
        Algorithm::Q => {
            let s: QSettings = overlay(pairs, a.title())?;
            s.validate()?;
            Settings::Q(s)
        }
        Algorithm::Dqn => {
            let s: DqnSettings = overlay(pairs, a.title())?;
            s.validate(maze_count)?;
            Settings::Dqn(s)
        }
    };
    Ok(s)
}

/// True when the agent's training is over: its budget is spent (or, for a DQN that stops at
/// convergence, it converged).
fn finished(s: &Settings, o: &Outcome) -> bool {
    let stopped_early = s.as_dqn().is_some_and(|d| d.stop_at_converged) && o.converged_episode.is_some();
    o.episodes >= s.budget() || stopped_early
}

/// What became of each agent.
enum Entry {
    /// Its settings are not valid: the message.
    Invalid(String),
    /// Trained to the end of its budget.
    Done(Box<Outcome>),
    /// Not trained to the end (Ctrl-C).
    Unfinished,
}

/// Trains agents `idx` (of `all`) as one batch of learner `L`; `None` for each one `stop` cut short.
fn train_group<L: Learner>(
    device: &Device,
    mazes: &Mazes<'_>,
    all: &[(Settings, u32)],
    idx: &[usize],
    seed: u32,
    stop: &AtomicBool,
) -> mazerl::Result<Vec<Option<Outcome>>> {
    let settings = mazerl::settings::learner::typed::<L>(idx.iter().map(|&i| &all[i].0))?;
    let runs: Vec<Run<'_, L::Settings>> = idx
        .iter()
        .zip(&settings)
        .map(|(&i, s)| Run { settings: *s, seed: run_seed(seed, all[i].1), stream: all[i].1 })
        .collect();
    let mut batch = L::build(device, mazes, &runs, &[])?;
    let advanced = batch.advance(u32::MAX, stop, &mut |_| {})?;
    let outcomes = batch.outcomes(mazes)?;
    Ok(idx
        .iter()
        .zip(outcomes)
        .map(|(&i, o)| (!advanced.interrupted || finished(&all[i].0, &o)).then_some(o))
        .collect())
}

/// Trains `groups` (indices into `valid`, one batch each) one after the other into `outcomes`,
/// until `stop` is set or a batch fails (the error; the outcomes of the batches before it stay).
fn train_groups(
    a: Algorithm,
    request: DeviceRequest,
    mazes: &Mazes<'_>,
    valid: &[(Settings, u32)],
    groups: &[(String, Vec<usize>)],
    seed: u32,
    stop: &AtomicBool,
    outcomes: &mut [Option<Outcome>],
) -> mazerl::Result<()> {
    if groups.is_empty() {
        return Ok(());
    }
    let device = select(request)?.device;
    for (_, group) in groups {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let trained = match a {
            Algorithm::Q => train_group::<QBatch>(&device, mazes, valid, group, seed, stop)?,
            Algorithm::Dqn => train_group::<DqnBatch>(&device, mazes, valid, group, seed, stop)?,
        };
        for (&v, o) in group.iter().zip(trained) {
            outcomes[v] = o;
        }
    }
    Ok(())
}

/// Trains one agent per entry of `settings` (JSON objects of spec keys; the maze comes from
/// `mazes`, not from a `maze` key) with ids `ids` on `mazes` (Q-learning: the first; DQN: all of
/// them, one per iteration in turn; `eval_mazes`: DQN's held-out mazes). Returns one entry per
/// agent: a dict of its outcome (every metric of the learner, `None` where it has no value), a
/// string (why its settings are not valid; it did not train), or `None` (not trained to the end).
/// Ctrl-C raises `KeyboardInterrupt`, and a batch that fails to train raises its error, after
/// the batches before it: either exception carries the list as its `result` attribute.
#[pyfunction]
#[pyo3(signature = (algorithm, mazes, eval_mazes, settings, ids, seed, backend))]
pub fn train_batch<'py>(
    py: Python<'py>,
    algorithm: &str,
    mazes: Vec<PyRef<'py, PyMaze>>,
    eval_mazes: Vec<PyRef<'py, PyMaze>>,
    settings: Vec<String>,
    ids: Vec<u32>,
    seed: u32,
    backend: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let a = self::algorithm(algorithm)?;
    if settings.len() != ids.len() {
        return Err(setting(
            "ids",
            format!("{} ids for {} settings; give one each", ids.len(), settings.len()),
        ));
    }
    if mazes.is_empty() {
        return Err(setting("maze", "give at least one maze"));
    }
    if a == Algorithm::Q && (mazes.len() > 1 || !eval_mazes.is_empty()) {
        return Err(setting("maze", "Q-learning trains on one maze; give one, and no eval_mazes"));
    }
    let request = backend.parse::<DeviceRequest>().py_err()?;
    let train: Vec<Maze> = mazes.iter().map(|m| m.maze.clone()).collect();
    let eval: Vec<Maze> = eval_mazes.iter().map(|m| m.maze.clone()).collect();
    let set = MazeSet::new(&train).py_err()?;

    let mut entries: Vec<Entry> = Vec::with_capacity(settings.len());
    let mut valid: Vec<(Settings, u32)> = Vec::new();
    let mut slot: Vec<usize> = Vec::new(); // entry index of each valid agent
    for (i, (json, &id)) in settings.iter().zip(&ids).enumerate() {
        match parse(a, json, train.len() as u32) {
            Ok(s) => {
                valid.push((s, id));
                slot.push(i);
                entries.push(Entry::Unfinished);
            }
            Err(e) => entries.push(Entry::Invalid(e.to_string())),
        }
    }
    // Groups of valid agents that can share a batch, in order of first appearance.
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (v, (s, _)) in valid.iter().enumerate() {
        let key = s.batch_key();
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(v),
            None => groups.push((key, vec![v])),
        }
    }
    let cells = train.iter().map(|m| m.len()).max().unwrap_or(1) as u32;
    for (_, group) in &groups {
        let per: Vec<u64> = group.iter().map(|&v| valid[v].0.bytes_per_agent(cells)).collect();
        let widest = per.iter().copied().max().unwrap_or(1);
        mazerl::kernels::mem::check_host_memory(per.iter().sum(), widest, "agents of these settings")
            .py_err()?;
    }

    let (out, signal) = interruptible(py, |stop| {
        let mut outcomes: Vec<Option<Outcome>> = vec![None; valid.len()];
        let m = Mazes { train: &train, set: &set, eval: &eval };
        let failed = train_groups(a, request, &m, &valid, &groups, seed, stop, &mut outcomes).err();
        (outcomes, failed)
    })?;
    let (outcomes, failed) = out;
    for (v, o) in outcomes.into_iter().enumerate() {
        if let Some(o) = o {
            entries[slot[v]] = Entry::Done(Box::new(o));
        }
    }
    let keep = |m: &Metric| m.learners.has(a);
    let json: Vec<Value> = entries
        .iter()
        .map(|e| match e {
            Entry::Invalid(msg) => Ok(Value::String(msg.clone())),
            Entry::Done(o) => serde_json::to_value(o.fields(&keep)),
            Entry::Unfinished => Ok(Value::Null),
        })
        .collect::<Result<_, _>>()
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let list = json_to_py(py, &json)?;
    if let Some(e) = failed {
        let e = to_py(e);
        // Setting an attribute on a fresh exception fails only for lack of memory; raise anyway.
        let _ = e.value(py).setattr("result", &list);
        return Err(e);
    }
    raise_with(py, signal, &list)?;
    Ok(list)
}
