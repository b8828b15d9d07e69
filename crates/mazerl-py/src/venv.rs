//! The core of `mazerl.VectorEnv` and `mazerl.MazeEnv`: an [`EnvBatch`] stepped one step per call
//! with the caller's actions, the GIL released while Rust steps, and the results moved into numpy
//! (each array is a Rust `Vec` handed over, not copied).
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
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Option<(Bound<'py, PyArray1<i64>>, Bound<'py, PyAny>)>,
);

/// Runs `f` on a rayon worker when `n` environments are enough to be stepped in parallel. The
/// calling (Python) thread then sleeps instead of competing for a core with the workers that spin
/// while it does the serial part of a step (state copies, observations), and the step's parallel
/// loops start from inside the pool, without a cross-thread hand-off each.
fn on_pool<R: Send>(n: usize, f: impl FnOnce() -> R + Send) -> R {
    if n >= 2048 {
        rayon::scope(|_| f())
    } else {
        f()
    }
}

/// Observations of `n` environments, as a typed vector before it goes to numpy.
enum Obs {
    F32(Vec<f32>),
    U8(Vec<u8>),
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
}

impl VecCore {
    fn n(&self) -> usize {
        self.batch.len()
    }

    fn observe(&self, pos: &[u32], env_maze: &[u32]) -> mazerl::Result<Obs> {
        let len = env_maze.len() * self.observer.len();
        Ok(if self.observer.is_u8() {
            let mut o = vec![0u8; len];
            self.observer.write(env_maze, pos, ObsBuf::U8(&mut o))?;
            Obs::U8(o)
        } else {
            let mut o = vec![0f32; len];
            self.observer.write(env_maze, pos, ObsBuf::F32(&mut o))?;
            Obs::F32(o)
        })
    }

    fn to_numpy<'py>(&self, py: Python<'py>, obs: Obs, n: usize) -> PyResult<Bound<'py, PyAny>> {
        let mut shape = vec![n];
        shape.extend(self.observer.shape());
        Ok(match obs {
            Obs::F32(v) => v.into_pyarray(py).reshape(shape)?.into_any(),
            Obs::U8(v) => v.into_pyarray(py).reshape(shape)?.into_any(),
        })
    }
}

#[pymethods]
impl VecCore {
    #[new]
    #[pyo3(signature = (mazes, env_maze, obs = "coords", autoreset_mode = "next_step", random_start = false,
        max_episode_steps = 10_000, reward_goal = 1.0, reward_step = 0.0, reward_wall = 0.0, backend = "auto"))]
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
        Ok(Self { batch, observer, mazes, same_step: autoreset == AutoReset::SameStep, device })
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
        let obs = py
            .detach(|| -> mazerl::Result<Obs> {
                self.batch.reset_each(&seeds, &episodes)?;
                let pos = self.batch.with_state(|v| v.pos.to_vec())?;
                self.observe(&pos, self.batch.env_maze())
            })
            .py_err()?;
        self.to_numpy(py, obs, n)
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
        // One pass for the common case; the slow one finds the first bad action to name it.
        let bad = match a.as_slice() {
            Some(s) => s.iter().any(|&x| !(0..=3).contains(&x)),
            None => a.iter().any(|&x| !(0..=3).contains(&x)),
        };
        if bad {
            let (i, x) =
                a.iter().enumerate().find(|(_, x)| !(0..=3).contains(*x)).map_or((0, 0), |(i, &x)| (i, x));
            return Err(setting(
                "actions",
                format!("action {x} of environment {i} is not one of 0 up, 1 down, 2 left, 3 right"),
            ));
        }
        let acts: Vec<u32> = match a.as_slice() {
            Some(s) => s.iter().map(|&x| x as u32).collect(),
            None => a.iter().map(|&x| x as u32).collect(),
        };
        let same = self.same_step;
        type Raw = (Obs, Vec<f32>, Vec<bool>, Vec<bool>, Option<(Vec<i64>, Obs)>);
        let raw = py
            .detach(|| {
                on_pool(n, || -> mazerl::Result<Raw> {
                    let prev = if same { Some(self.batch.with_state(|v| v.pos.to_vec())?) } else { None };
                    self.batch.run(Actions::Supplied(&acts), 1)?;
                    let env_maze = self.batch.env_maze();
                    let (obs, reward, term, trunc) = self.batch.with_state(|v| -> mazerl::Result<_> {
                        Ok((
                            self.observe(v.pos, env_maze)?,
                            v.reward.to_vec(),
                            v.flags.iter().map(|f| f & FLAG_TERMINATED != 0).collect::<Vec<_>>(),
                            v.flags.iter().map(|f| f & FLAG_TRUNCATED != 0).collect::<Vec<_>>(),
                        ))
                    })??;
                    let fin = match prev {
                        Some(prev) => {
                            let set = self.batch.maze_set();
                            let ended: Vec<i64> =
                                (0..n).filter(|&i| term[i] || trunc[i]).map(|i| i as i64).collect();
                            if ended.is_empty() {
                                None
                            } else {
                                let cells: Vec<u32> = ended
                                    .iter()
                                    .map(|&i| {
                                        let i = i as usize;
                                        let d = &set.descs[env_maze[i] as usize];
                                        set.trans[(d.trans_offset + prev[i] * 4 + acts[i]) as usize]
                                            & ENTRY_CELL
                                    })
                                    .collect();
                                let em: Vec<u32> = ended.iter().map(|&i| env_maze[i as usize]).collect();
                                Some((ended, self.observe(&cells, &em)?))
                            }
                        }
                        None => None,
                    };
                    Ok((obs, reward, term, trunc, fin))
                })
            })
            .py_err()?;
        let (obs, reward, term, trunc, fin) = raw;
        let fin = match fin {
            Some((idx, o)) => {
                let k = idx.len();
                Some((idx.into_pyarray(py), self.to_numpy(py, o, k)?))
            }
            None => None,
        };
        Ok((
            self.to_numpy(py, obs, n)?,
            reward.into_pyarray(py),
            Array1::from(term).into_pyarray(py),
            Array1::from(trunc).into_pyarray(py),
            fin,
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
