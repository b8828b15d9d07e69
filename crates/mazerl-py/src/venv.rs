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
//! ended on is recomputed here from the transition table, for `final_obs`). Disabled auto-reset
//! runs the kernel in `NextStep` mode and refuses a step while an environment waits for its reset
//! (`reset(options={"reset_mask": mask})`).
//!
//! Episode numbers: a reset without a seed starts the environment's next episode, numbered by the
//! count of episodes ended (`episodes`) after an episode's end, or `episodes + 1` mid-episode (the
//! abandoned episode counts as ended). A batch of one reset after each end (`MazeEnv`) thus starts
//! the same episodes, on the same mazes and cells, as env `i` of a batch that auto-resets.

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::{setting, IntoPy};
use crate::maze::PyMaze;
use mazerl::env::obs::ObsBuf;
use mazerl::env::{
    Actions, AutoReset, EnvBatch, EnvConfig, EnvState, MazeSet, ObsKind, Observer, Rewards, StartMode,
    ENTRY_CELL, FLAG_NEEDS_RESET, FLAG_TERMINATED, FLAG_TRUNCATED,
};
use mazerl::kernels::{select, Device, DeviceRequest};
use mazerl::maze::Maze;

/// A pair of numpy arrays (indices or values, and observations or a mask).
type Pair<'py> = Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>;

/// What one step returns: observations, rewards, terminations, truncations, for same-step
/// auto-reset the environments that ended with the observations of their final cells, and on a
/// pool the maze of every environment that started an episode (int64, with its bool mask).
type StepOut<'py> =
    (Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Pair<'py>, Pair<'py>);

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
    /// The cells and mazes `obs` shows (`None` until a reset fills it, or after a failed step).
    shown: Option<Shown>,
    /// True for `onehot` and `grid`, whose steps update `obs` in place (two cells an environment):
    /// the array is read-only to Python, so that what it shows stays what the next update expects.
    guarded: bool,
}

/// Every environment's cell and maze, as an observation buffer shows them.
#[derive(Debug)]
struct Shown {
    pos: Vec<u32>,
    maze: Vec<u32>,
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
        let guarded = observer.incremental();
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
    /// Auto-reset disabled: a step while an environment waits for its reset is an error.
    disabled: bool,
    /// Each episode's maze is drawn from `mazes`.
    pool: bool,
    device: String,
    /// `copy=False`: the arrays every call returns.
    reused: Option<Reused>,
}

impl VecCore {
    fn n(&self) -> usize {
        self.batch.len()
    }
}

/// The environments that started an episode in the step just taken (`t == 0` after a next-step
/// reset, an end under same-step auto-reset) with their mazes: Gymnasium's info layout, values
/// (int64, 0 where not set) and mask. `None` when none did.
fn started(flags: &[u32], t: &[u32], maze: &[u32], same: bool) -> Option<(Vec<i64>, Vec<bool>)> {
    let mask: Vec<bool> = if same {
        flags.iter().map(|&f| f & (FLAG_TERMINATED | FLAG_TRUNCATED) != 0).collect()
    } else {
        t.iter().map(|&t| t == 0).collect()
    };
    if !mask.contains(&true) {
        return None;
    }
    Some((maze.iter().zip(&mask).map(|(&m, &k)| if k { m as i64 } else { 0 }).collect(), mask))
}

/// `started`'s arrays in numpy.
fn started_py<'py>(py: Python<'py>, s: Option<(Vec<i64>, Vec<bool>)>) -> Pair<'py> {
    s.map(|(v, m)| (v.into_pyarray(py).into_any(), Array1::from(m).into_pyarray(py).into_any()))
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

/// What [`step_into`] found besides the observations: the cells and mazes shown (when tracked),
/// the ended environments' final observations (same-step), the episodes started (on a pool).
type StepInfo = (Option<Shown>, Option<Ended>, Option<(Vec<i64>, Vec<bool>)>);

/// One step of `batch` with `acts`, its results written to `dst`. `shown`: the cells and mazes
/// `dst.obs` already shows (its observations are then updated, not rewritten). Returns the cells
/// and mazes after the step when `track`, for same-step auto-reset the environments that ended with
/// the observations of the cells they ended on, and when `pool` the episodes started.
fn step_into(
    batch: &mut EnvBatch,
    observer: &Observer,
    same: bool,
    pool: bool,
    acts: &[u32],
    shown: Option<&Shown>,
    track: bool,
    dst: Dst<'_>,
) -> mazerl::Result<StepInfo> {
    let prev = if same { Some(batch.with_state(|v| (v.pos.to_vec(), v.maze.to_vec()))?) } else { None };
    batch.run(Actions::Supplied(acts), 1)?;
    let (now, begun) = batch.with_state(|v| -> mazerl::Result<_> {
        match shown {
            Some(sh) => observer.update(v.maze, &sh.maze, &sh.pos, v.pos, dst.obs)?,
            None => observer.write(v.maze, v.pos, dst.obs)?,
        }
        dst.reward.copy_from_slice(v.reward);
        for ((te, tr), &f) in dst.term.iter_mut().zip(dst.trunc.iter_mut()).zip(v.flags) {
            (*te, *tr) = (f & FLAG_TERMINATED != 0, f & FLAG_TRUNCATED != 0);
        }
        let now = track.then(|| Shown { pos: v.pos.to_vec(), maze: v.maze.to_vec() });
        Ok((now, if pool { started(v.flags, v.t, v.maze, same) } else { None }))
    })??;
    let Some((prev, prev_maze)) = prev else { return Ok((now, None, begun)) };
    let ended: Vec<i64> =
        (0..acts.len()).filter(|&i| dst.term[i] || dst.trunc[i]).map(|i| i as i64).collect();
    if ended.is_empty() {
        return Ok((now, None, begun));
    }
    let set = batch.maze_set();
    let cells: Vec<u32> = ended
        .iter()
        .map(|&i| {
            let i = i as usize;
            let d = &set.descs[prev_maze[i] as usize];
            set.trans[(d.trans_offset + prev[i] * 4 + acts[i]) as usize] & ENTRY_CELL
        })
        .collect();
    let em: Vec<u32> = ended.iter().map(|&i| prev_maze[i as usize]).collect();
    let fin = observe(observer, &cells, &em)?;
    Ok((now, Some((ended, fin)), begun))
}

/// The seed and first episode of every environment a reset restarts (`mask`), from the seeds it
/// was given (`None`: the environment's next episode under the seed it has; see the module docs).
fn reset_plan(
    batch: &EnvBatch,
    seeds: Option<Vec<Option<u32>>>,
    mask: &[bool],
) -> PyResult<(Vec<u32>, Vec<u32>)> {
    let n = batch.len();
    let seeds = seeds.unwrap_or_else(|| vec![None; n]);
    if seeds.len() != n {
        return Err(setting(
            "seed",
            format!("expected {n} seeds (one per environment), got {}", seeds.len()),
        ));
    }
    let old = batch.seeds();
    let (episodes, flags) = batch.with_state(|v| (v.episodes.to_vec(), v.flags.to_vec())).py_err()?;
    let mut out = (vec![0u32; n], vec![0u32; n]);
    for i in (0..n).filter(|&i| mask[i]) {
        match (seeds[i], old) {
            (Some(s), _) => (out.0[i], out.1[i]) = (s, 0),
            (None, Some(old)) => {
                let next =
                    if flags[i] & FLAG_NEEDS_RESET != 0 { episodes[i] } else { episodes[i].wrapping_add(1) };
                (out.0[i], out.1[i]) = (old[i], next);
            }
            (None, None) => return Err(setting("seed", "the first reset needs seeds")),
        }
    }
    Ok(out)
}

#[pymethods]
impl VecCore {
    #[new]
    #[pyo3(signature = (mazes, env_maze, obs = "coords", autoreset_mode = "next_step", random_start = false,
        max_episode_steps = 10_000, reward_goal = 1.0, reward_step = 0.0, reward_wall = 0.0, backend = "auto",
        copy = true, pool = false, view_size = None))]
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
        pool: bool,
        view_size: Option<u32>,
    ) -> PyResult<Self> {
        let mazes: Vec<Maze> = mazes.iter().map(|m| m.maze.clone()).collect();
        let kind = ObsKind::from_name(obs).and_then(|k| k.with_view_size(view_size)).py_err()?;
        let (autoreset, disabled) = match autoreset_mode {
            "next_step" | "next-step" => (AutoReset::NextStep, false),
            "same_step" | "same-step" => (AutoReset::SameStep, false),
            "disabled" => (AutoReset::NextStep, true),
            other => {
                return Err(setting(
                    "autoreset_mode",
                    format!(
                    "'{other}' is not one of next_step, same_step, disabled (gymnasium.vector.AutoresetMode)"
                ),
                ))
            }
        };
        if pool && mazes.is_empty() {
            return Err(setting("pool", "a pool of 0 mazes: give at least one maze"));
        }
        let request: DeviceRequest = backend.parse::<DeviceRequest>().py_err()?;
        let config = EnvConfig {
            rewards: Rewards { goal: reward_goal, step: reward_step, wall: reward_wall },
            start: if random_start { StartMode::RandomOpen } else { StartMode::Fixed },
            autoreset,
            max_steps: max_episode_steps,
            seed: 0,
            pool: if pool { mazes.len() as u32 } else { 0 },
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
        let same_step = autoreset == AutoReset::SameStep;
        Ok(Self { batch, observer, mazes, same_step, disabled, pool, device, reused })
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

    /// True for uint8 observations (`grid`, `view`), false for float32.
    #[getter]
    fn obs_is_u8(&self) -> bool {
        self.observer.is_u8()
    }

    /// The device that steps the batch (`cpu (2 threads)`, the adapter's name).
    #[getter]
    fn device(&self) -> String {
        self.device.clone()
    }

    /// Puts the environments where `mask` is true (all when `None`) at the start of a new episode
    /// and returns every environment's observation, and on a pool every environment's maze (int64).
    /// `seeds` (one per environment, or `None` for all): env `i` draws with `seeds[i]` from episode 0;
    /// a `None` seed moves it on to its next episode under the seed it has (see the module docs).
    #[pyo3(signature = (seeds = None, mask = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<Option<u32>>>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<(Bound<'py, PyAny>, Option<Bound<'py, PyAny>>)> {
        let n = self.n();
        if let Some(m) = &mask {
            if m.len() != n {
                return Err(setting(
                    "reset_mask",
                    format!("expected {n} values (one per environment), got {}", m.len()),
                ));
            }
        }
        let all = mask.is_none();
        let mask = mask.unwrap_or_else(|| vec![true; n]);
        let (seeds, episodes) = reset_plan(&self.batch, seeds, &mask)?;
        let pool = self.pool;
        let Self { batch, observer, reused, .. } = self;
        let restart = |batch: &mut EnvBatch| {
            if all {
                batch.reset_each(&seeds, &episodes)
            } else {
                batch.reset_masked(&mask, &seeds, &episodes)
            }
        };
        let mazes = |py: Python<'py>, m: Vec<u32>| -> Option<Bound<'py, PyAny>> {
            pool.then(|| m.into_iter().map(i64::from).collect::<Vec<i64>>().into_pyarray(py).into_any())
        };
        let Some(r) = reused else {
            let (obs, m) = py
                .detach(|| -> mazerl::Result<(Obs, Vec<u32>)> {
                    restart(batch)?;
                    batch.with_state(|v| Ok((observe(observer, v.pos, v.maze)?, v.maze.to_vec())))?
                })
                .py_err()?;
            return Ok((to_numpy(py, observer, obs, n)?, mazes(py, m)));
        };
        r.shown = None;
        r.set_writeable(py, true)?;
        let filled = (|| -> PyResult<Shown> {
            let mut obs = r.obs_rw(py)?;
            let buf = obs_buf(&mut obs)?;
            py.detach(|| -> mazerl::Result<Shown> {
                restart(batch)?;
                batch.with_state(|v| -> mazerl::Result<Shown> {
                    observer.write(v.maze, v.pos, buf)?;
                    Ok(Shown { pos: v.pos.to_vec(), maze: v.maze.to_vec() })
                })?
            })
            .py_err()
        })();
        r.set_writeable(py, false)?;
        let shown = filled?;
        let m = shown.maze.clone();
        r.shown = Some(shown);
        Ok((r.obs.bind(py).clone(), mazes(py, m)))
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
        if self.disabled {
            let waiting: Vec<usize> = self
                .batch
                .with_state(|v| (0..n).filter(|&i| v.flags[i] & FLAG_NEEDS_RESET != 0).take(6).collect())
                .py_err()?;
            if !waiting.is_empty() {
                let list: Vec<String> = waiting.iter().take(5).map(usize::to_string).collect();
                let more = if waiting.len() > 5 { ", ..." } else { "" };
                return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "step() on environments whose episode ended ({}{more}) with autoreset_mode=DISABLED: \
                     reset them first with reset(options={{'reset_mask': mask}})",
                    list.join(", ")
                )));
            }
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
        let Self { batch, observer, reused, same_step: same, pool, .. } = self;
        let (same, pool) = (*same, *pool);
        let Some(r) = reused else {
            let mut obs = Obs::zeros(observer, n);
            let (mut reward, mut term, mut trunc) = (vec![0f32; n], vec![false; n], vec![false; n]);
            let dst = Dst { obs: obs.buf(), reward: &mut reward, term: &mut term, trunc: &mut trunc };
            let (_, fin, begun) = py
                .detach(|| {
                    on_pool(parallel, || step_into(batch, observer, same, pool, &acts, None, false, dst))
                })
                .py_err()?;
            return Ok((
                to_numpy(py, observer, obs, n)?,
                reward.into_pyarray(py).into_any(),
                Array1::from(term).into_pyarray(py).into_any(),
                Array1::from(trunc).into_pyarray(py).into_any(),
                final_obs(py, observer, fin)?,
                started_py(py, begun),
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
                on_pool(parallel, || step_into(batch, observer, same, pool, &acts, shown.as_ref(), true, dst))
            })
            .py_err()
        })();
        r.set_writeable(py, false)?;
        let (now, fin, begun) = stepped?;
        r.shown = now;
        Ok((
            r.obs.bind(py).clone(),
            r.reward.bind(py).clone().into_any(),
            r.term.bind(py).clone().into_any(),
            r.trunc.bind(py).clone().into_any(),
            final_obs(py, observer, fin)?,
            started_py(py, begun),
        ))
    }

    /// The current cell of every environment (row-major index in its maze).
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        Ok(self.batch.with_state(|v| v.pos.to_vec()).py_err()?.into_pyarray(py))
    }

    /// The whole env state as a dict of arrays (`pos`, `t`, `clock`, `episodes`, `goals`,
    /// `flags`, `maze`, `ret`, `last_ret`, `reward`): what the Rust batch holds, for tests,
    /// debugging and [`Self::restore`].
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
            ("maze", s.maze),
        ] {
            d.set_item(k, v.into_pyarray(py))?;
        }
        for (k, v) in [("ret", s.ret), ("last_ret", s.last_ret), ("reward", s.reward)] {
            d.set_item(k, v.into_pyarray(py))?;
        }
        Ok(d)
    }

    /// The per-environment seeds (`None` before the first reset).
    fn seeds(&self) -> Option<Vec<u32>> {
        self.batch.seeds().map(<[u32]>::to_vec)
    }

    /// Puts the batch in the state `state` (as [`Self::state`] gave it) with `seeds`: a copy or an
    /// unpickled environment continues exactly as the original.
    #[pyo3(signature = (state, seeds))]
    fn restore(&mut self, state: &Bound<'_, pyo3::types::PyDict>, seeds: Option<Vec<u32>>) -> PyResult<()> {
        let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
            state.get_item(k)?.ok_or_else(|| setting("state", format!("the field '{k}' is missing")))
        };
        let u = |k: &str| -> PyResult<Vec<u32>> { get(k)?.extract() };
        let f = |k: &str| -> PyResult<Vec<f32>> { get(k)?.extract() };
        let s = EnvState {
            pos: u("pos")?,
            t: u("t")?,
            clock: u("clock")?,
            episodes: u("episodes")?,
            goals: u("goals")?,
            flags: u("flags")?,
            ret: f("ret")?,
            last_ret: f("last_ret")?,
            reward: f("reward")?,
            maze: u("maze")?,
        };
        let n = self.n();
        let lens = [s.t.len(), s.clock.len(), s.episodes.len(), s.goals.len(), s.flags.len(), s.ret.len()];
        if s.pos.len() != n
            || lens.iter().chain(&[s.last_ret.len(), s.reward.len(), s.maze.len()]).any(|&l| l != n)
        {
            return Err(setting("state", format!("every field needs {n} values (one per environment)")));
        }
        self.batch.restore(&s, seeds.as_deref()).py_err()?;
        if let Some(r) = &mut self.reused {
            r.shown = None;
        }
        Ok(())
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

    /// Environment `i`'s maze as an RGB image, `cell_px` pixels a cell, uint8 `[H*px, W*px, 3]` for
    /// the largest `H x W` of the batch's mazes (a smaller maze is padded with wall), so that every
    /// environment's frame has one shape, as Gymnasium's vector `RecordVideo` tiles them.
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
        let rows = self.mazes.iter().map(Maze::height).max().unwrap_or(1);
        let cols = self.mazes.iter().map(Maze::width).max().unwrap_or(1);
        let (h, w) = (rows * cell_px, cols * cell_px);
        let mut img = vec![0u8; h * w * 3];
        for y in 0..h {
            for x in 0..w {
                let (r, c) = (y / cell_px, x / cell_px);
                let cell = (r < maze.height() && c < maze.width()).then(|| r * maze.width() + c);
                let rgb = match cell.map(|k| (k == pos, maze.cells()[k])) {
                    Some((true, _)) => [0x1e, 0x63, 0xd6],
                    None | Some((false, mazerl::maze::Cell::Wall)) => [0x22, 0x22, 0x22],
                    Some((false, mazerl::maze::Cell::Open)) => [0xf4, 0xf4, 0xf4],
                    Some((false, mazerl::maze::Cell::Start)) => [0x2e, 0x7d, 0x32],
                    Some((false, mazerl::maze::Cell::Goal)) => [0xc6, 0x28, 0x28],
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
        let (m, pos) = self.batch.with_state(|v| (v.maze[i] as usize, v.pos[i] as usize)).py_err()?;
        Ok((m, pos))
    }
}
