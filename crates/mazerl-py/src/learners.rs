//! `train_q` and `train_dqn` from Python: the settings are `QSettings`/`DqnSettings` built from the
//! keywords (the spec keys), trained by the same path as `mazerl train q|dqn` (settings -> batch
//! data -> `QBatch`/`DqnBatch::train`), so the same settings give the same results bit for bit.
//! Ctrl-C stops after the dispatch in flight and raises `KeyboardInterrupt` with the partial result
//! as its `result` attribute (see [`crate::interrupt`]).

use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{setting, IntoPy};
use crate::interrupt::interruptible;
use crate::maze::{json_to_py, PyMaze};
use mazerl::dqn::DqnBatch;
use mazerl::env::MazeSet;
use mazerl::kernels::{select, DeviceRequest};
use mazerl::learn::CurveLayout;
use mazerl::maze::Maze;
use mazerl::qlearn::QBatch;
use mazerl::settings::dqn::DqnRun;
use mazerl::settings::q::QRun;
use mazerl::settings::{DqnSettings, QSettings};

/// The settings of `keywords` (a JSON object of spec keys) over the defaults; errors name the key.
fn settings<S: serde::Serialize + serde::de::DeserializeOwned + Default>(
    keywords: &str,
    what: &str,
) -> PyResult<S> {
    let map: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(keywords).map_err(|e| setting("settings", e))?;
    mazerl::settings::overlay::<S>(map.iter().map(|(k, v)| (k.as_str(), v.clone(), None)), what).py_err()
}

fn check_agents(agents: usize) -> PyResult<()> {
    if agents == 0 || agents > u32::MAX as usize {
        return Err(setting("agents", format!("{agents} must be between 1 and {}", u32::MAX)));
    }
    Ok(())
}

/// One learning-curve point: episode, steps, return, loss (NaN when the learner has none).
type Point = (u32, u32, f32, f32);

/// Learning curves as `[agents, points]` arrays (`curve_episode`, `curve_steps`: int64, -1 pad;
/// `curve_return`, `curve_loss`: float32, NaN pad), set on `d`.
fn set_curves(d: &Bound<'_, PyDict>, curves: &[Vec<Point>], with_loss: bool) -> PyResult<()> {
    let py = d.py();
    let agents = curves.len();
    let points = curves.iter().map(Vec::len).max().unwrap_or(0);
    let mut ep = vec![-1i64; agents * points];
    let mut st = vec![-1i64; agents * points];
    let mut rt = vec![f32::NAN; agents * points];
    let mut lo = vec![f32::NAN; agents * points];
    for (a, curve) in curves.iter().enumerate() {
        for (k, &(e, s, r, l)) in curve.iter().enumerate() {
            ep[a * points + k] = e as i64;
            st[a * points + k] = s as i64;
            rt[a * points + k] = r;
            lo[a * points + k] = l;
        }
    }
    d.set_item("curve_episode", ep.into_pyarray(py).reshape([agents, points])?)?;
    d.set_item("curve_steps", st.into_pyarray(py).reshape([agents, points])?)?;
    d.set_item("curve_return", rt.into_pyarray(py).reshape([agents, points])?)?;
    if with_loss {
        d.set_item("curve_loss", lo.into_pyarray(py).reshape([agents, points])?)?;
    }
    Ok(())
}

/// Q-values `[agents, H, W, 4]` as a float32 array.
fn q_array<'py>(
    py: Python<'py>,
    q: Vec<[f32; 4]>,
    agents: usize,
    maze: &Maze,
) -> PyResult<Bound<'py, PyAny>> {
    // Moved, not copied: numpy takes the tables' own buffer.
    let q: Vec<f32> = mazerl::kernels::exec::from_words(mazerl::kernels::exec::words(q));
    Ok(q.into_pyarray(py).reshape([agents, maze.height(), maze.width(), 4])?.into_any())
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
    check_agents(agents)?;
    let request = backend.parse::<DeviceRequest>().py_err()?;
    let maze = maze.maze.clone();
    let per_agent = mazerl::qlearn::bytes_per_agent(maze.len(), CurveLayout::DEFAULT_LEN) + 256;
    mazerl::kernels::mem::check_host_memory(per_agent * agents as u64, per_agent, "agents of this maze")
        .py_err()?;
    let runs: Vec<QRun<'_>> = (0..agents).map(|i| QRun { settings: &s, seed, stream: i as u32 }).collect();
    let data = mazerl::settings::q::batch_data(MazeSet::single(&maze).py_err()?, &runs).py_err()?;
    let (out, signal) = interruptible(py, |stop| -> mazerl::Result<_> {
        let device = select(request)?.device;
        let mut batch = QBatch::new(&device, data)?;
        let result = batch.train(steps_per_dispatch, stop, |_| {})?;
        // The batch ends here: its tables are handed on without a second copy.
        let q = batch.into_q_tables()?;
        Ok((result, q))
    })?;
    let (result, q) = out.py_err()?;
    let d = PyDict::new(py);
    d.set_item("summary", json_to_py(py, &result)?)?;
    d.set_item("q", q_array(py, q, agents, &maze)?)?;
    let curves: Vec<Vec<Point>> = result
        .rows
        .iter()
        .map(|r| r.curve.iter().map(|p| (p.episode, p.steps, p.ret, f32::NAN)).collect())
        .collect();
    set_curves(&d, &curves, false)?;
    crate::interrupt::raise_with(py, signal, d.as_any())?;
    Ok(d)
}

/// Trains `agents` DQNs on `mazes` (one per iteration in turn), the widths of `hidden` taken in
/// turn; `keywords` is a JSON object of `DqnSettings` keys. Returns a dict: `summary`, `q` (float32
/// `[agents, H, W, 4]` on the first maze), the curves (with `curve_loss`), and `weights`: one dict
/// per network of float32 arrays `w1 [in, h]`, `b1`, `w2 [h, h]`, `b2`, `w3 [h, 4]`, `b3`.
#[pyfunction]
#[pyo3(signature = (mazes, agents, hidden, seed, backend, steps_per_dispatch, keywords, eval_mazes))]
pub fn train_dqn<'py>(
    py: Python<'py>,
    mazes: Vec<PyRef<'py, PyMaze>>,
    agents: usize,
    hidden: Vec<u32>,
    seed: u32,
    backend: &str,
    steps_per_dispatch: u32,
    keywords: &str,
    eval_mazes: Vec<PyRef<'py, PyMaze>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s: DqnSettings = settings(keywords, "DQN")?;
    check_agents(agents)?;
    if hidden.is_empty() {
        return Err(setting("hidden", "give at least one width"));
    }
    if mazes.is_empty() {
        return Err(setting("maze", "give at least one maze"));
    }
    let request = backend.parse::<DeviceRequest>().py_err()?;
    let mazes: Vec<Maze> = mazes.iter().map(|m| m.maze.clone()).collect();
    let eval: Vec<Maze> = eval_mazes.iter().map(|m| m.maze.clone()).collect();
    // One settings value per width: the networks take the widths in turn (as `train dqn --hidden`).
    let widths: Vec<DqnSettings> = hidden.iter().map(|&hidden| DqnSettings { hidden, ..s.clone() }).collect();
    for w in &widths {
        w.validate(mazes.len() as u32).py_err()?;
    }
    let cells = mazes.iter().map(|m| m.len()).max().unwrap_or(1) as u32;
    let Some(widest) = widths.iter().max_by_key(|w| w.hidden) else {
        return Err(setting("hidden", "give at least one width"));
    };
    let in_dim = widest.encoding().py_err()?.in_dim(cells);
    let per_agent =
        mazerl::dqn::bytes_per_agent(in_dim, &widest.agent_params(0, 0, 0, 1), CurveLayout::DEFAULT_LEN)
            + 512;
    mazerl::kernels::mem::check_host_memory(per_agent * agents as u64, per_agent, "networks of this size")
        .py_err()?;
    let runs: Vec<DqnRun<'_>> =
        (0..agents).map(|i| DqnRun { settings: &widths[i % widths.len()], seed, stream: i as u32 }).collect();
    let data = mazerl::settings::dqn::batch_data(&mazes, &runs).py_err()?;
    let (out, signal) = interruptible(py, |stop| -> mazerl::Result<_> {
        let device = select(request)?.device;
        let mut batch = DqnBatch::new(&device, data)?;
        let result = batch.train(&mazes, &eval, steps_per_dispatch, stop, |_| {})?;
        let q = batch.q_values(0)?;
        let nets = batch.nets()?;
        Ok((result, q, nets, batch.layout().clone()))
    })?;
    let (result, q, nets, shape) = out.py_err()?;
    let d = PyDict::new(py);
    d.set_item("summary", json_to_py(py, &result)?)?;
    d.set_item("q", q_array(py, q, agents, &mazes[0])?)?;
    let curves: Vec<Vec<Point>> = result
        .rows
        .iter()
        .map(|r| r.curve.iter().map(|p| (p.episode, p.steps, p.ret, p.loss.unwrap_or(f32::NAN))).collect())
        .collect();
    set_curves(&d, &curves, true)?;
    let weights = PyList::empty(py);
    for parts in mazerl::dqn::weights::tensors(&nets, &shape).py_err()? {
        let net = PyDict::new(py);
        for t in parts {
            net.set_item(t.name, t.data.to_vec().into_pyarray(py).reshape(t.dims())?)?;
        }
        weights.append(net)?;
    }
    d.set_item("weights", weights)?;
    crate::interrupt::raise_with(py, signal, d.as_any())?;
    Ok(d)
}
