//! The core of `mazerl.VectorEnv` and `mazerl.MazeEnv`: an [`EnvBatch`] stepped one step per call
//! with the caller's actions, the GIL released while Rust steps, and the results moved into numpy
//! (each array is a Rust `Vec` handed over, not copied). With `copy=False` a step instead writes
//! into the same four arrays every time ([`Reused`]), as Gymnasium's `SyncVectorEnv(copy=False)`
//! returns its buffers: nothing is allocated, and `onehot` and `grid` observations change only the
//! elements of the cells an environment left and entered.
//!
//! Gymnasium's semantics are the batch's own (see `mazerl::env`): next-step auto-reset is the
//! kernel's `NextStep` mode (the step after an episode's end ignores its action, pays 0 and returns
//! the start), same-step is `SameStep` (the ending step returns the start; the cell the episode
//! ended on is recomputed here from the transition table, for `final_obs`).

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::{setting, IntoPy};
use crate::maze::PyMaze;
use mazerl::env::obs::ObsBuf;
use mazerl::env::{
    Actions, AutoReset, EnvBatch, EnvConfig, MazeSet, ObsKind, Observer, Rewards, StartMode, ENTRY_CELL,
    FLAG_TERMINATED, FLAG_TRUNCATED,
};
use mazerl::kernels::{select, Device, DeviceRequest};
use mazerl::maze::Maze;

/// What one step returns: observations, rewards, terminations, truncations, and for same-step
/// auto-reset the environments that ended with the observations of their final cells.
type StepOut<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
);

/// Runs `f` on a rayon worker when `parallel` (the step splits its environments across the pool's
/// threads, [`EnvBatch::parallel`]). The calling (Python) thread then sleeps instead of competing
/// for a core with the workers that spin while it does the serial part of a step (state copies,
/// observations), and the step's parallel loops start from inside the pool, without a cross-thread
/// hand-off each. Smaller steps stay on the calling thread, where a hand-off would cost more than
/// the step.
fn on_pool<R: Send>(parallel: bool, f: impl FnOnce() -> R + Send) -> R {
    if parallel {
        rayon::scope(|_| f())
    } else {
        f()
    }
}

/// Copies `actions` into `out` as u32 and returns every action's bits ORed (above 3: a bad one).
fn convert_actions<'a>(actions: impl Iterator<Item = &'a i64>, out: &mut [u32]) -> u64 {
    let mut high = 0u64;
    for (d, &x) in out.iter_mut().zip(actions) {
        high |= x as u64;
        *d = x as u32;
    }
    high
}

/// Observations of `n` environments, as a typed vector before it goes to numpy.
enum Obs {
    F32(Vec<f32>),
    U8(Vec<u8>),
}

impl Obs {
    /// Zeroed observations of `n` environments.
    fn zeros(observer: &Observer, n: usize) -> Self {
        if observer.is_u8() {
            Obs::U8(vec![0; n * observer.len()])
        } else {
            Obs::F32(vec![0.0; n * observer.len()])
        }
    }

    fn buf(&mut self) -> ObsBuf<'_> {
        match self {
            Obs::F32(v) => ObsBuf::F32(v),
            Obs::U8(v) => ObsBuf::U8(v),
        }
    }
}

/// Same-step auto-reset's environments that ended, with the observations of their final cells.
type Ended = (Vec<i64>, Obs);

/// Where one step's results go.
struct Dst<'a> {
    obs: ObsBuf<'a>,
    reward: &'a mut [f32],
    term: &'a mut [bool],
    trunc: &'a mut [bool],
}

/// The arrays a `copy=False` batch returns from every `reset` and `step`, overwritten in place.
#[derive(Debug)]
struct Reused {
    obs: Py<PyAny>,
    reward: Py<PyArray1<f32>>,
    term: Py<PyArray1<bool>>,
    trunc: Py<PyArray1<bool>>,
    /// The cells `obs` shows (`None` until a reset fills it, or after a failed step).
    shown: Option<Vec<u32>>,
    /// True for `onehot` and `grid`, whose steps update `obs` in place (two cells an environment):
    /// the array is read-only to Python, so that what it shows stays what the next update expects.
    guarded: bool,
}

/// The memory of a reused observation array, borrowed for writing.
enum ObsRw<'py> {
    F32(numpy::PyReadwriteArrayDyn<'py, f32>),
    U8(numpy::PyReadwriteArrayDyn<'py, u8>),
}

impl Reused {
    fn new(py: Python<'_>, observer: &Observer, n: usize) -> PyResult<Self> {
        let mut shape = vec![n];
        shape.extend(observer.shape());
        let obs = if observer.is_u8() {
            PyArrayDyn::<u8>::zeros(py, shape, false).into_any().unbind()
        } else {
            PyArrayDyn::<f32>::zeros(py, shape, false).into_any().unbind()
        };
        let guarded = matches!(observer.kind(), ObsKind::OneHot | ObsKind::Grid);
        let r = Self {
            obs,
            reward: PyArray1::zeros(py, n, false).unbind(),
            term: PyArray1::zeros(py, n, false).unbind(),
            trunc: PyArray1::zeros(py, n, false).unbind(),
            shown: None,
            guarded,
        };
        r.set_writeable(py, false)?;
        Ok(r)
    }

    /// Makes `obs` writeable (to fill it) or read-only again, where it is guarded.
    fn set_writeable(&self, py: Python<'_>, w: bool) -> PyResult<()> {
        if self.guarded {
            self.obs.bind(py).getattr("flags")?.setattr("writeable", w)?;
        }
        Ok(())
    }

    fn obs_rw<'py>(&self, py: Python<'py>) -> PyResult<ObsRw<'py>> {
        let o = self.obs.bind(py);
        Ok(match o.cast::<PyArrayDyn<f32>>() {
            Ok(a) => ObsRw::F32(a.try_readwrite()?),
            Err(_) => ObsRw::U8(o.cast::<PyArrayDyn<u8>>()?.try_readwrite()?),
        })
    }
}

/// Views of `obs` as an observation buffer.
fn obs_buf<'a>(obs: &'a mut ObsRw<'_>) -> PyResult<ObsBuf<'a>> {
    Ok(match obs {
        ObsRw::F32(a) => ObsBuf::F32(a.as_slice_mut()?),
        ObsRw::U8(a) => ObsBuf::U8(a.as_slice_mut()?),
    })
}

/// N environments stepped in Rust (see the module docs).
#[pyclass(module = "mazerl._core")]
#[derive(Debug)]
pub struct VecCore {
    batch: EnvBatch,
    observer: Observer,
    mazes: Vec<Maze>,
    same_step: bool,
    device: String,
    /// `copy=False`: the arrays every call returns.
    reused: Option<Reused>,
}

impl VecCore {
    fn n(&self) -> usize {
        self.batch.len()
    }
}

/// `n` environments' observations as a numpy array `[n, *observer.shape()]`.
fn to_numpy<'py>(py: Python<'py>, observer: &Observer, obs: Obs, n: usize) -> PyResult<Bound<'py, PyAny>> {
    let mut shape = vec![n];
    shape.extend(observer.shape());
    Ok(match obs {
        Obs::F32(v) => v.into_pyarray(py).reshape(shape)?.into_any(),
        Obs::U8(v) => v.into_pyarray(py).reshape(shape)?.into_any(),
    })
}

/// Same-step auto-reset's ended environments and their final observations, as numpy arrays.
fn final_obs<'py>(
    py: Python<'py>,
    observer: &Observer,
    fin: Option<Ended>,
) -> PyResult<Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>> {
    let Some((idx, o)) = fin else { return Ok(None) };
    let k = idx.len();
    Ok(Some((idx.into_pyarray(py).into_any(), to_numpy(py, observer, o, k)?)))
}

/// The observations of environments on mazes `env_maze` at cells `pos`, in a new vector.
fn observe(observer: &Observer, pos: &[u32], env_maze: &[u32]) -> mazerl::Result<Obs> {
    let mut o = Obs::zeros(observer, env_maze.len());
    observer.write(env_maze, pos, o.buf())?;
    Ok(o)
}

/// One step of `batch` with `acts`, its results written to `dst`. `shown`: the cells `dst.obs`
/// already shows (its observations are then updated, not rewritten). Returns the cells after the
/// step when `track`, and for same-step auto-reset the environments that ended with the
/// observations of the cells they ended on.
fn step_into(
    batch: &mut EnvBatch,
    observer: &Observer,
    same: bool,
    acts: &[u32],
    shown: Option<&[u32]>,
    track: bool,
    dst: Dst<'_>,
) -> mazerl::Result<(Option<Vec<u32>>, Option<Ended>)> {
    let prev = if same { Some(batch.with_state(|v| v.pos.to_vec())?) } else { None };
    batch.run(Actions::Supplied(acts), 1)?;
    let env_maze = batch.env_maze();
    let pos = batch.with_state(|v| -> mazerl::Result<_> {
        match shown {
            Some(cells) => observer.update(env_maze, cells, v.pos, dst.obs)?,
            None => observer.write(env_maze, v.pos, dst.obs)?,
        }
        dst.reward.copy_from_slice(v.reward);
        for ((te, tr), &f) in dst.term.iter_mut().zip(dst.trunc.iter_mut()).zip(v.flags) {
            (*te, *tr) = (f & FLAG_TERMINATED != 0, f & FLAG_TRUNCATED != 0);
        }
        Ok(track.then(|| v.pos.to_vec()))
    })??;
    let Some(prev) = prev else { return Ok((pos, None)) };
    let ended: Vec<i64> =
        (0..acts.len()).filter(|&i| dst.term[i] || dst.trunc[i]).map(|i| i as i64).collect();
    if ended.is_empty() {
        return Ok((pos, None));
    }
    let set = batch.maze_set();
    let cells: Vec<u32> = ended
        .iter()
        .map(|&i| {
            let i = i as usize;
            let d = &set.descs[env_maze[i] as usize];
            set.trans[(d.trans_offset + prev[i] * 4 + acts[i]) as usize] & ENTRY_CELL
        })
        .collect();
    let em: Vec<u32> = ended.iter().map(|&i| env_maze[i as usize]).collect();
    let fin = observe(observer, &cells, &em)?;
    Ok((pos, Some((ended, fin))))
}

#[pymethods]
impl VecCore {
    #[new]
    #[pyo3(signature = (mazes, env_maze, obs = "coords", autoreset_mode = "next_step", random_start = false,
        max_episode_steps = 10_000, reward_goal = 1.0, reward_step = 0.0, reward_wall = 0.0, backend = "auto",
        copy = true))]
    fn new(
        py: Python<'_>,
        mazes: Vec<PyRef<'_, PyMaze>>,
        env_maze: Vec<u32>,
        obs: &str,
        autoreset_mode: &str,
        random_start: bool,
        max_episode_steps: u32,
        reward_goal: f32,
        reward_step: f32,
        reward_wall: f32,
        backend: &str,
        copy: bool,
    ) -> PyResult<Self> {
        let mazes: Vec<Maze> = mazes.iter().map(|m| m.maze.clone()).collect();
        let kind = ObsKind::from_name(obs).py_err()?;
        let autoreset = match autoreset_mode {
            "next_step" | "next-step" => AutoReset::NextStep,
            "same_step" | "same-step" => AutoReset::SameStep,
            other => {
                return Err(setting(
                    "autoreset_mode",
                    format!("'{other}' is not one of next_step, same_step (gymnasium.vector.AutoresetMode)"),
                ))
            }
        };
        let request: DeviceRequest = backend.parse::<DeviceRequest>().py_err()?;
        let config = EnvConfig {
            rewards: Rewards { goal: reward_goal, step: reward_step, wall: reward_wall },
            start: if random_start { StartMode::RandomOpen } else { StartMode::Fixed },
            autoreset,
            max_steps: max_episode_steps,
            seed: 0,
        };
        let observer = Observer::new(&mazes, kind).py_err()?;
        let set = MazeSet::new(&mazes).py_err()?;
        let batch = py.detach(|| -> mazerl::Result<EnvBatch> {
            let device: Device = select(request)?.device;
            EnvBatch::new(&device, set, env_maze, config)
        });
        let batch = batch.map_err(|e| match e {
            mazerl::Error::InvalidSetting { key, message } if key == "max_steps" => {
                setting("max_episode_steps", message)
            }
            mazerl::Error::InvalidSetting { key, message } if key == "envs" => setting("num_envs", message),
            e => crate::errors::to_py(e),
        })?;
        let device = batch.device().name();
        let reused = if copy { None } else { Some(Reused::new(py, &observer, batch.len())?) };
        Ok(Self { batch, observer, mazes, same_step: autoreset == AutoReset::SameStep, device, reused })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.n()
    }

    /// Shape of one observation.
    #[getter]
    fn obs_shape(&self) -> Vec<usize> {
        self.observer.shape()
    }

    /// `(low, high)` of every observation element.
    #[getter]
    fn obs_bounds(&self) -> (f32, f32) {
        self.observer.bounds()
    }

    /// True for uint8 observations (`grid`), false for float32.
    #[getter]
    fn obs_is_u8(&self) -> bool {
        self.observer.is_u8()
    }

    /// The device that steps the batch (`cpu (2 threads)`, the adapter's name).
    #[getter]
    fn device(&self) -> String {
        self.device.clone()
    }

    /// Puts every environment at the start of a new episode and returns the observations.
    /// `seeds` (one per environment): env `i` draws its starts with `seeds[i]` from episode 0;
    /// `None`: every environment moves on to its next episode under the seed it has.
    #[pyo3(signature = (seeds = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seeds: Option<Vec<u32>>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.n();
        let (seeds, episodes) = match seeds {
            Some(s) => {
                if s.len() != n {
                    return Err(setting(
                        "seed",
                        format!("expected {n} seeds (one per environment), got {}", s.len()),
                    ));
                }
                (s, vec![0; n])
            }
            None => {
                let Some(s) = self.batch.seeds().map(<[u32]>::to_vec) else {
                    return Err(setting("seed", "the first reset needs seeds"));
                };
                let episodes = self
                    .batch
                    .with_state(|v| v.episodes.iter().map(|e| e.wrapping_add(1)).collect())
                    .py_err()?;
                (s, episodes)
            }
        };
        let Self { batch, observer, reused, .. } = self;
        let Some(r) = reused else {
            let obs = py
                .detach(|| -> mazerl::Result<Obs> {
                    batch.reset_each(&seeds, &episodes)?;
                    batch.with_state(|v| observe(observer, v.pos, batch.env_maze()))?
                })
                .py_err()?;
            return to_numpy(py, observer, obs, n);
        };
        r.shown = None;
        r.set_writeable(py, true)?;
        let filled = (|| -> PyResult<Vec<u32>> {
            let mut obs = r.obs_rw(py)?;
            let buf = obs_buf(&mut obs)?;
            py.detach(|| -> mazerl::Result<Vec<u32>> {
                batch.reset_each(&seeds, &episodes)?;
                batch.with_state(|v| -> mazerl::Result<Vec<u32>> {
                    observer.write(batch.env_maze(), v.pos, buf)?;
                    Ok(v.pos.to_vec())
                })?
            })
            .py_err()
        })();
        r.set_writeable(py, false)?;
        r.shown = Some(filled?);
        Ok(r.obs.bind(py).clone())
    }

    /// One step of every environment with `actions` (int64, one per environment, each 0..=3).
    fn step<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray1<'py, i64>) -> PyResult<StepOut<'py>> {
        let n = self.n();
        if actions.len() != n {
            return Err(setting(
                "actions",
                format!("expected {n} actions (one per environment), got {}", actions.len()),
            ));
        }
        if self.batch.seeds().is_none() {
            return Err(pyo3::exceptions::PyRuntimeError::new_err(
                "step() before reset(): call reset() first",
            ));
        }
        let a = actions.as_array();
        // The common case in one vectorised pass: convert, and collect every bit above the lowest
        // two (a negative action sets them all). The slow pass finds the first bad action to name it.
        let mut acts = vec![0u32; n];
        let high = match a.as_slice() {
            Some(s) => convert_actions(s.iter(), &mut acts),
            None => convert_actions(a.iter(), &mut acts),
        };
        if high > 3 {
            let (i, x) =
                a.iter().enumerate().find(|(_, x)| !(0..=3).contains(*x)).map_or((0, 0), |(i, &x)| (i, x));
            return Err(setting(
                "actions",
                format!("action {x} of environment {i} is not one of 0 up, 1 down, 2 left, 3 right"),
            ));
        }
        let parallel = self.batch.parallel(1);
        let Self { batch, observer, reused, same_step: same, .. } = self;
        let same = *same;
        let Some(r) = reused else {
            let mut obs = Obs::zeros(observer, n);
            let (mut reward, mut term, mut trunc) = (vec![0f32; n], vec![false; n], vec![false; n]);
            let dst = Dst { obs: obs.buf(), reward: &mut reward, term: &mut term, trunc: &mut trunc };
            let (_, fin) = py
                .detach(|| on_pool(parallel, || step_into(batch, observer, same, &acts, None, false, dst)))
                .py_err()?;
            return Ok((
                to_numpy(py, observer, obs, n)?,
                reward.into_pyarray(py).into_any(),
                Array1::from(term).into_pyarray(py).into_any(),
                Array1::from(trunc).into_pyarray(py).into_any(),
                final_obs(py, observer, fin)?,
            ));
        };
        // copy=False: into the arrays of the last call. Until a step succeeds, `obs` shows nothing
        // known (the next reset rewrites it whole).
        let shown = r.shown.take();
        r.set_writeable(py, true)?;
        let stepped = (|| -> PyResult<_> {
            let mut obs = r.obs_rw(py)?;
            let (reward, term, trunc) = (r.reward.bind(py), r.term.bind(py), r.trunc.bind(py));
            let (mut reward, mut term, mut trunc) =
                (reward.try_readwrite()?, term.try_readwrite()?, trunc.try_readwrite()?);
            let dst = Dst {
                obs: obs_buf(&mut obs)?,
                reward: reward.as_slice_mut()?,
                term: term.as_slice_mut()?,
                trunc: trunc.as_slice_mut()?,
            };
            py.detach(|| {
                on_pool(parallel, || step_into(batch, observer, same, &acts, shown.as_deref(), true, dst))
            })
            .py_err()
        })();
        r.set_writeable(py, false)?;
        let (pos, fin) = stepped?;
        r.shown = pos;
        Ok((
            r.obs.bind(py).clone(),
            r.reward.bind(py).clone().into_any(),
            r.term.bind(py).clone().into_any(),
            r.trunc.bind(py).clone().into_any(),
            final_obs(py, observer, fin)?,
        ))
    }

    /// The current cell of every environment (row-major index in its maze).
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        Ok(self.batch.with_state(|v| v.pos.to_vec()).py_err()?.into_pyarray(py))
    }

    /// The whole env state as a dict of arrays (`pos`, `t`, `clock`, `episodes`, `goals`,
    /// `flags`, `ret`, `last_ret`, `reward`): what the Rust batch holds, for tests and debugging.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let s = self.batch.state().py_err()?;
        let d = pyo3::types::PyDict::new(py);
        for (k, v) in [
            ("pos", s.pos),
            ("t", s.t),
            ("clock", s.clock),
            ("episodes", s.episodes),
            ("goals", s.goals),
            ("flags", s.flags),
        ] {
            d.set_item(k, v.into_pyarray(py))?;
        }
        for (k, v) in [("ret", s.ret), ("last_ret", s.last_ret), ("reward", s.reward)] {
            d.set_item(k, v.into_pyarray(py))?;
        }
        Ok(d)
    }

    /// Environment `i`'s maze as ASCII art with its agent drawn as `A`.
    fn render_ansi(&self, i: usize) -> PyResult<String> {
        let (m, pos) = self.cell_of(i)?;
        let maze = &self.mazes[m];
        let mut out = String::with_capacity(maze.len() + maze.height());
        for (r, row) in maze.to_ascii().lines().enumerate() {
            for (c, ch) in row.chars().enumerate() {
                out.push(if r * maze.width() + c == pos { 'A' } else { ch });
            }
            out.push('\n');
        }
        Ok(out)
    }

    /// Environment `i`'s maze as an RGB image, `cell_px` pixels a cell, uint8 `[H*px, W*px, 3]`.
    #[pyo3(signature = (i, cell_px = 8))]
    fn render_rgb<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        cell_px: usize,
    ) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
        if !(1..=64).contains(&cell_px) {
            return Err(setting("cell_px", format!("{cell_px} must be in 1..=64")));
        }
        let (m, pos) = self.cell_of(i)?;
        let maze = &self.mazes[m];
        let (h, w) = (maze.height() * cell_px, maze.width() * cell_px);
        let mut img = vec![0u8; h * w * 3];
        for y in 0..h {
            for x in 0..w {
                let cell = (y / cell_px) * maze.width() + x / cell_px;
                let rgb = if cell == pos {
                    [0x1e, 0x63, 0xd6]
                } else {
                    match maze.cells()[cell] {
                        mazerl::maze::Cell::Wall => [0x22, 0x22, 0x22],
                        mazerl::maze::Cell::Open => [0xf4, 0xf4, 0xf4],
                        mazerl::maze::Cell::Start => [0x2e, 0x7d, 0x32],
                        mazerl::maze::Cell::Goal => [0xc6, 0x28, 0x28],
                    }
                };
                img[(y * w + x) * 3..][..3].copy_from_slice(&rgb);
            }
        }
        img.into_pyarray(py).reshape(vec![h, w, 3])
    }
}

impl VecCore {
    fn cell_of(&self, i: usize) -> PyResult<(usize, usize)> {
        if i >= self.n() {
            return Err(setting("index", format!("{i} is not an environment (there are {})", self.n())));
        }
        let m = self.batch.env_maze()[i] as usize;
        let pos = self.batch.with_state(|v| v.pos[i] as usize).py_err()?;
        Ok((m, pos))
    }
}
