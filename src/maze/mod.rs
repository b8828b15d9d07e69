//! The maze model: a grid of cells (0 wall, 1 open, 2 start, 3 goal, as in the paper's matrix),
//! its text formats, a seeded generator, the paper's Table 2 metrics and the value-iteration oracle.
//!
//! Cells are stored row-major: index = row * width + col. Everything outside the grid counts as
//! wall. Exactly one start; one or more goals.

mod error;
mod format;
mod gen;
mod metrics;
pub mod render;
mod rewards;
mod solve;

pub use error::{MazeError, MazeErrorKind};
pub use format::{detect_format, Format, ParseOptions};
pub use gen::{pool_seed, GenOptions, MAX_POOL};
pub use metrics::Metrics;
pub use render::Overlay;
pub use rewards::{Rewards, MAX_REWARD, MIN_REWARD};
pub use solve::{Solution, SolveOptions};

/// Largest accepted width or height.
pub const MAX_SIDE: usize = 8192;
/// Largest accepted number of cells (2^24: cell indices then fit the 24 bits the GPU tables use).
pub const MAX_CELLS: usize = 1 << 24;
/// Largest maze file [`Maze::load`] reads: 64 MiB, twice the largest maze written as digits and
/// spaces (2^24 cells, 32 MiB), so an endless input (`/dev/zero`) or a wrong file ends there.
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// One grid cell. The discriminants are the paper's matrix digits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Cell {
    /// A wall: never entered; a move into it bumps and the agent stays (`0`, `#`).
    Wall = 0,
    /// An open cell (`1`, `.` or space).
    Open = 1,
    /// The start cell, exactly one per maze (`2`, `S`); passable.
    Start = 2,
    /// A goal cell, at least one per maze (`3`, `G`); entering it ends the episode.
    Goal = 3,
}

impl Cell {
    /// Anything an agent may stand on (open, start or goal).
    pub fn is_passable(self) -> bool {
        self != Cell::Wall
    }
}

/// The four moves, numbered as everywhere in mazerl: 0 up, 1 down, 2 left, 3 right.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Action {
    /// One row up (row - 1).
    Up = 0,
    /// One row down (row + 1).
    Down = 1,
    /// One column left (column - 1).
    Left = 2,
    /// One column right (column + 1).
    Right = 3,
}

impl Action {
    /// The four actions in index order (`ALL[i] as usize == i`).
    pub const ALL: [Action; 4] = [Action::Up, Action::Down, Action::Left, Action::Right];

    /// (row delta, column delta).
    pub fn delta(self) -> (isize, isize) {
        match self {
            Action::Up => (-1, 0),
            Action::Down => (1, 0),
            Action::Left => (0, -1),
            Action::Right => (0, 1),
        }
    }
}

/// A validated maze: exactly one start, at least one goal, size within [`MAX_SIDE`]/[`MAX_CELLS`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Maze {
    width: usize,
    height: usize,
    cells: Vec<Cell>,
    start: usize,
}

impl Maze {
    /// Builds a maze from row-major cells, checking the invariants above (not reachability).
    pub fn new(width: usize, height: usize, cells: Vec<Cell>) -> Result<Self, MazeError> {
        if width == 0 || height == 0 {
            return Err(MazeError::new(MazeErrorKind::Empty));
        }
        if width > MAX_SIDE || height > MAX_SIDE || width * height > MAX_CELLS {
            return Err(MazeError::new(MazeErrorKind::TooLarge { width, height }));
        }
        if cells.len() != width * height {
            return Err(MazeError::new(MazeErrorKind::CellCount {
                expected: width * height,
                found: cells.len(),
            }));
        }
        let mut starts = cells.iter().enumerate().filter(|(_, c)| **c == Cell::Start).map(|(i, _)| i);
        let start = starts.next().ok_or_else(|| MazeError::new(MazeErrorKind::NoStart))?;
        if let Some(second) = starts.next() {
            return Err(MazeError::new(MazeErrorKind::SeveralStarts {
                first: (start / width, start % width),
                second: (second / width, second % width),
            }));
        }
        if !cells.contains(&Cell::Goal) {
            return Err(MazeError::new(MazeErrorKind::NoGoal));
        }
        Ok(Self { width, height, cells, start })
    }

    /// Columns of the grid.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows of the grid (a cell's row-major index is `row * width + col`).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of cells, `width * height`.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Never true for a validated maze; present for API symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// All cells, row-major.
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// The cell at `(row, col)`; outside the grid is [`Cell::Wall`].
    pub fn get(&self, row: isize, col: isize) -> Cell {
        if row < 0 || col < 0 || row as usize >= self.height || col as usize >= self.width {
            Cell::Wall
        } else {
            self.cells[row as usize * self.width + col as usize]
        }
    }

    /// Row-major index of the start cell.
    pub fn start(&self) -> usize {
        self.start
    }

    /// Row-major indices of the goal cells, ascending.
    pub fn goals(&self) -> Vec<usize> {
        (0..self.cells.len()).filter(|&i| self.cells[i] == Cell::Goal).collect()
    }

    /// `(row, col)` of a row-major index.
    pub fn coords(&self, index: usize) -> (usize, usize) {
        (index / self.width, index % self.width)
    }

    /// Where `action` from cell `index` leads: the neighbour, or `None` if it is a wall or off
    /// the grid (the agent then stays in place).
    pub fn neighbor(&self, index: usize, action: Action) -> Option<usize> {
        let (r, c) = self.coords(index);
        let (dr, dc) = action.delta();
        let (nr, nc) = (r as isize + dr, c as isize + dc);
        self.get(nr, nc).is_passable().then(|| nr as usize * self.width + nc as usize)
    }
}
