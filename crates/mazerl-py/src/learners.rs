//! `train_q` from Python: the settings are `QSettings` built from the keywords (the spec keys),
//! trained by the same path as `mazerl train q` (settings -> batch data -> `QBatch::train`), so
//! the same settings give the same Q-tables bit for bit. Ctrl-C stops after the dispatch in flight
//! and raises `KeyboardInterrupt` with the partial result as its `result` attribute.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{setting, IntoPy};
use crate::maze::{json_to_py, PyMaze};
use mazerl::env::MazeSet;
use mazerl::kernels::{select, DeviceRequest};
use mazerl::qlearn::QBatch;
use mazerl::settings::q::QRun;
use mazerl::settings::QSettings;

/// The settings of `keywords` (a JSON object of spec keys) over the defaults; errors name the key.
fn settings<S: serde::Serialize + serde::de::DeserializeOwned + Default>(
    keywords: &str,
    what: &str,
) -> PyResult<S> {
    let map: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(keywords).map_err(|e| setting("settings", e))?;
    mazerl::settings::overlay::<S>(map.iter().map(|(k, v)| (k.as_str(), v.clone(), None)), what).py_err()
}

/// Trains `agents` Q-learning agents on `maze`; `keywords` is a JSON object of `QSettings` keys.
/// Returns a dict: `summary` (the `--json` summary, per-agent rows included), `q` (float32
/// `[agents, H, W, 4]`), `curve_episode`/`curve_steps`/`curve_return` (`[agents, points]`).
#[pyfunction]
#[pyo3(signature = (maze, agents, seed, backend, steps_per_dispatch, keywords))]
pub fn train_q<'py>(
    py: Python<'py>,
    maze: PyRef<'py, PyMaze>,
    agents: usize,
    seed: u32,
    backend: &str,
    steps_per_dispatch: u32,
    keywords: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let s: QSettings = settings(keywords, "Q-learning")?;
    s.validate().py_err()?;
    if agents == 0 || agents > u32::MAX as usize {
        return Err(setting("agents", format!("{agents} must be between 1 and {}", u32::MAX)));
    }
    let request = backend.parse::<DeviceRequest>().py_err()?;
    let maze = maze.maze.clone();
    let per_agent =
        mazerl::qlearn::bytes_per_agent(maze.len(), mazerl::learn::CurveLayout::DEFAULT_LEN) + 256;
    mazerl::kernels::mem::check_host_memory(per_agent * agents as u64, per_agent, "agents of this maze")
        .py_err()?;
    let runs: Vec<QRun<'_>> = (0..agents).map(|i| QRun { settings: &s, seed, stream: i as u32 }).collect();
    let data = mazerl::settings::q::batch_data(MazeSet::single(&maze).py_err()?, &runs).py_err()?;
    let stop = AtomicBool::new(false);
    let signal: Mutex<Option<PyErr>> = Mutex::new(None);
    let out = py
        .detach(|| -> mazerl::Result<_> {
            let device = select(request)?.device;
            let mut batch = QBatch::new(&device, data)?;
            let result = batch.train(steps_per_dispatch, &stop, |_| {
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    stop.store(true, Ordering::Relaxed);
                    if let Ok(mut slot) = signal.lock() {
                        slot.get_or_insert(e);
                    }
                }
            })?;
            let q = batch.q_tables()?;
            Ok((result, q))
        })
        .py_err()?;
    let (result, q) = out;
    let d = PyDict::new(py);
    d.set_item("summary", json_to_py(py, &result)?)?;
    let q: Vec<f32> = q.into_iter().flatten().collect();
    d.set_item("q", q.into_pyarray(py).reshape([agents, maze.height(), maze.width(), 4])?)?;
    let points = result.rows.iter().map(|r| r.curve.len()).max().unwrap_or(0);
    let mut ep = vec![-1i64; agents * points];
    let mut st = vec![-1i64; agents * points];
    let mut rt = vec![f32::NAN; agents * points];
    for (a, r) in result.rows.iter().enumerate() {
        for (k, p) in r.curve.iter().enumerate() {
            ep[a * points + k] = p.episode as i64;
            st[a * points + k] = p.steps as i64;
            rt[a * points + k] = p.ret;
        }
    }
    d.set_item("curve_episode", ep.into_pyarray(py).reshape([agents, points])?)?;
    d.set_item("curve_steps", st.into_pyarray(py).reshape([agents, points])?)?;
    d.set_item("curve_return", rt.into_pyarray(py).reshape([agents, points])?)?;
    let taken = signal.lock().ok().and_then(|mut s| s.take());
    if let Some(e) = taken {
        if e.is_instance_of::<PyKeyboardInterrupt>(py) {
            let _ = e.value(py).setattr("result", &d);
        }
        return Err(e);
    }
    Ok(d)
}
