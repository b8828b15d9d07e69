//! `mazerl.Maze`: load, parse, build from the paper's 0/1/2/3 matrix, generate, measure (Table 2)
//! and solve (V*, Q*) a maze.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::errors::{maze_err, setting, IntoPy, MazeError};
use mazerl::maze::{
    GenOptions, Maze, MazeError as RsMazeError, MazeErrorKind, ParseOptions, Rewards, SolveOptions,
};

/// V* `[H, W]` and Q* `[H, W, 4]`.
type ValuesQ<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray3<f64>>);

/// A grid maze: 0 wall, 1 open, 2 start, 3 goal (the paper's matrix).
#[pyclass(name = "Maze", module = "mazerl", frozen, eq)]
#[derive(Clone, Debug, PartialEq)]
pub struct PyMaze {
    pub maze: Maze,
}

/// A JSON-serialisable value as a Python object (through the `json` module: dicts keep their order).
pub fn json_to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text =
        serde_json::to_string(v).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

fn opts(allow_unreachable: bool) -> ParseOptions {
    ParseOptions { allow_unreachable, file: None }
}

#[pymethods]
impl PyMaze {
    /// Reads a maze file (digits or ASCII art).
    #[staticmethod]
    #[pyo3(signature = (path, allow_unreachable = false))]
    fn load(path: PathBuf, allow_unreachable: bool) -> PyResult<Self> {
        Ok(Self { maze: Maze::load(&path, &opts(allow_unreachable)).py_err()? })
    }

    /// Reads a maze from text (digits or ASCII art).
    #[staticmethod]
    #[pyo3(signature = (text, allow_unreachable = false))]
    fn parse(text: &str, allow_unreachable: bool) -> PyResult<Self> {
        Ok(Self { maze: Maze::parse(text, &opts(allow_unreachable)).py_err()? })
    }

    /// The paper's 61x21 test maze (shipped inside the package).
    #[staticmethod]
    fn paper() -> PyResult<Self> {
        let o =
            ParseOptions { file: Some(mazerl::settings::PAPER_MAZE_PATH.into()), ..ParseOptions::default() };
        Ok(Self { maze: Maze::parse(mazerl::settings::PAPER_MAZE, &o).py_err()? })
    }

    /// A maze from a 2-D integer array of 0 wall, 1 open, 2 start, 3 goal (rows x columns).
    /// Errors carry line = row + 1 and column = column + 1.
    #[staticmethod]
    #[pyo3(signature = (array, allow_unreachable = false))]
    fn from_array(py: Python<'_>, array: &Bound<'_, PyAny>, allow_unreachable: bool) -> PyResult<Self> {
        let np = py.import("numpy")?;
        let arr = np.call_method1("asarray", (array,))?;
        let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "i" | "u" | "b") {
            return Err(setting(
                "array",
                format!("expected integers 0..=3, got an array of dtype {}", arr.getattr("dtype")?),
            ));
        }
        let ndim: usize = arr.getattr("ndim")?.extract()?;
        if ndim != 2 {
            return Err(setting(
                "array",
                format!("expected a 2-D array (rows x columns), got {ndim} dimensions"),
            ));
        }
        let arr = np.call_method1("ascontiguousarray", (arr, "int64"))?;
        let a: PyReadonlyArray2<'_, i64> = arr.extract()?;
        let (h, w) = (a.shape()[0], a.shape()[1]);
        let v = a.as_slice()?;
        let mut text = String::with_capacity(h * (w + 1));
        for r in 0..h {
            for c in 0..w {
                let x = v[r * w + c];
                if !(0..=3).contains(&x) {
                    let e = RsMazeError::new(MazeErrorKind::Syntax {
                        message: format!(
                            "cell value {x} at row {} col {} is not a cell (expected 0 wall, 1 open, 2 start, 3 goal)",
                            r + 1,
                            c + 1
                        ),
                    })
                    .at(r + 1, c + 1);
                    return Err(maze_err(py, e));
                }
                text.push((b'0' + x as u8) as char);
            }
            text.push('\n');
        }
        if h == 0 || w == 0 {
            return Err(maze_err(py, RsMazeError::new(MazeErrorKind::Empty)));
        }
        // Digits without separators: line r + 1, column c + 1 of the text is cell (r, c).
        Ok(Self { maze: Maze::parse(&text, &opts(allow_unreachable)).py_err()? })
    }

    /// A generated maze (the options of `mazerl maze gen`).
    #[staticmethod]
    #[pyo3(signature = (width, height, seed = 0, wall_density = None, branching = None, path_length = None, braid = None))]
    fn generate(
        width: usize,
        height: usize,
        seed: u32,
        wall_density: Option<f64>,
        branching: Option<f64>,
        path_length: Option<u32>,
        braid: Option<f64>,
    ) -> PyResult<Self> {
        let o = gen_options(width, height, seed, wall_density, branching, path_length, braid)?;
        Ok(Self { maze: Maze::generate(&o).py_err()? })
    }

    /// The cells as a `height x width` uint8 array of 0 wall, 1 open, 2 start, 3 goal.
    fn to_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let v: Vec<u8> = self.maze.cells().iter().map(|&c| c as u8).collect();
        v.into_pyarray(py).reshape([self.maze.height(), self.maze.width()])
    }

    /// Table 2's metrics as a dict (the keys of `mazerl maze info --json`).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.maze.metrics())
    }

    /// Value iteration: `(V, Q)`, float64 arrays of shape `[H, W]` and `[H, W, 4]` (actions up,
    /// down, left, right); walls are NaN, cells no goal can be reached from are -inf.
    #[pyo3(signature = (gamma = 0.9, reward_goal = 1.0, reward_step = 0.0, reward_wall = 0.0, max_iterations = 10_000))]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        gamma: f64,
        reward_goal: f32,
        reward_step: f32,
        reward_wall: f32,
        max_iterations: usize,
    ) -> PyResult<ValuesQ<'py>> {
        if !gamma.is_finite() {
            return Err(setting("gamma", format!("{gamma} is not a finite number")));
        }
        let rewards = Rewards { goal: reward_goal, step: reward_step, wall: reward_wall };
        let s = self.maze.value_iteration(&rewards, gamma, &SolveOptions { max_iterations }).py_err()?;
        let (h, w) = (self.maze.height(), self.maze.width());
        let q: Vec<f64> = s.q.iter().flatten().copied().collect();
        Ok((s.v.into_pyarray(py).reshape([h, w])?, q.into_pyarray(py).reshape([h, w, 4])?))
    }

    /// Columns.
    #[getter]
    fn width(&self) -> usize {
        self.maze.width()
    }

    /// Rows.
    #[getter]
    fn height(&self) -> usize {
        self.maze.height()
    }

    /// `(height, width)`.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.maze.height(), self.maze.width())
    }

    /// The start cell as `(row, column)`.
    #[getter]
    fn start(&self) -> (usize, usize) {
        self.maze.coords(self.maze.start())
    }

    /// The goal cells as `(row, column)` pairs.
    #[getter]
    fn goals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.maze.goals().into_iter().map(|g| self.maze.coords(g)))
    }

    /// The shortest start-goal path as a list of `(row, column)` (None when no goal is reachable).
    fn shortest_path(&self) -> Option<Vec<(usize, usize)>> {
        self.maze.shortest_path_cells().map(|p| p.into_iter().map(|i| self.maze.coords(i)).collect())
    }

    /// The maze in the digit format (`Maze.parse` reads it back).
    fn to_text(&self) -> String {
        self.maze.to_digits()
    }

    /// ASCII art: `#` wall, `.` open, `S` start, `G` goal.
    fn __str__(&self) -> String {
        self.maze.to_ascii()
    }

    fn __repr__(&self) -> String {
        let m = self.maze.metrics();
        let path = m.shortest_path.map_or("none".into(), |p| p.to_string());
        format!("Maze({}x{}, wall_density={:.3}, shortest_path={path})", m.width, m.height, m.wall_density)
    }

    /// Pickles as its digit text.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String, bool))> {
        Ok((py.get_type::<Self>().getattr("parse")?, (self.maze.to_digits(), true)))
    }
}

/// Checks the generator's float settings (finite) and gathers them.
fn gen_options(
    width: usize,
    height: usize,
    seed: u32,
    wall_density: Option<f64>,
    branching: Option<f64>,
    path_length: Option<u32>,
    braid: Option<f64>,
) -> PyResult<GenOptions> {
    for (k, v) in [("wall_density", wall_density), ("branching", branching), ("braid", braid)] {
        if let Some(x) = v {
            if !x.is_finite() {
                return Err(setting(k, format!("{x} is not a finite number")));
            }
        }
    }
    Ok(GenOptions { wall_density, branching, path_length, braid, ..GenOptions::new(width, height, seed) })
}

/// `count` generated mazes (`mazerl.MazePool.generate`): maze `j` with the generator seed
/// `pool_seed(seed, j)`, in parallel, the GIL released.
#[pyfunction]
#[pyo3(signature = (count, width, height, seed = 0, wall_density = None, branching = None, path_length = None, braid = None))]
pub fn generate_pool(
    py: Python<'_>,
    count: usize,
    width: usize,
    height: usize,
    seed: u32,
    wall_density: Option<f64>,
    branching: Option<f64>,
    path_length: Option<u32>,
    braid: Option<f64>,
) -> PyResult<Vec<PyMaze>> {
    let o = gen_options(width, height, seed, wall_density, branching, path_length, braid)?;
    let mazes = py.detach(|| Maze::generate_pool(&o, count)).py_err()?;
    Ok(mazes.into_iter().map(|maze| PyMaze { maze }).collect())
}

/// Registers the maze types.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMaze>()?;
    m.add_function(wrap_pyfunction!(generate_pool, m)?)?;
    m.add("MazeError", m.py().get_type::<MazeError>())?;
    Ok(())
}
