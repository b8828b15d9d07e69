//! Maze errors: what went wrong, and where (file, line, column) when it came from text.

use std::fmt;

use super::Format;

/// What is wrong with a maze. Grid positions `(row, col)` are 0-based here and printed 1-based.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum MazeErrorKind {
    /// No cells: zero rows or zero columns.
    Empty,
    /// Wider or taller than [`super::MAX_SIDE`], or more cells than [`super::MAX_CELLS`].
    TooLarge {
        /// Columns asked for.
        width: usize,
        /// Rows asked for.
        height: usize,
    },
    /// A cell vector whose length is not `width * height` (from [`super::Maze::new`]).
    CellCount {
        /// `width * height`.
        expected: usize,
        /// Cells given.
        found: usize,
    },
    /// No start cell (`2` or `S`).
    NoStart,
    /// More than one start cell; the first two are named.
    SeveralStarts {
        /// `(row, col)` of the first start in row-major order.
        first: (usize, usize),
        /// `(row, col)` of the second start.
        second: (usize, usize),
    },
    /// No goal cell (`3` or `G`).
    NoGoal,
    /// A file could not be read; `message` is the operating system's reason.
    Io {
        /// The path as given.
        path: String,
        /// The operating system's reason.
        message: String,
    },
    /// The bytes are not UTF-8 text.
    NotText,
    /// A character that is not part of the detected format.
    UnknownChar {
        /// The character.
        found: char,
        /// The format detected from the text (digits or ASCII art).
        format: Format,
    },
    /// Row `row` (0-based) has `found` cells where the first row has `expected`.
    RaggedRow {
        /// 0-based row.
        row: usize,
        /// Cells in the first row.
        expected: usize,
        /// Cells in row `row`.
        found: usize,
    },
    /// A syntax problem of the matrix format (brackets, assignment), described in `message`.
    Syntax {
        /// What is wrong, as printed.
        message: String,
    },
    /// A goal that no sequence of moves from the start reaches.
    Unreachable {
        /// `(row, col)` of the goal.
        goal: (usize, usize),
    },
    /// An option outside its meaningful range (becomes [`crate::Error::InvalidSetting`], which
    /// names the setting as each front end spells it).
    InvalidOption {
        /// The setting key (`wall_density`, `reward_goal`); the CLI spells it as a flag.
        name: String,
        /// What is wrong and what range is meaningful.
        message: String,
    },
}

impl fmt::Display for MazeErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MazeErrorKind::Empty => write!(f, "the maze is empty (expected rows of cells)"),
            MazeErrorKind::TooLarge { width, height } => write!(
                f,
                "maze of {width}x{height} is too large (at most {} per side and {} cells)",
                super::MAX_SIDE,
                super::MAX_CELLS
            ),
            MazeErrorKind::CellCount { expected, found } => {
                write!(f, "expected {expected} cells, found {found}")
            }
            MazeErrorKind::NoStart => write!(f, "the maze has no start (expected one '2' or 'S')"),
            MazeErrorKind::SeveralStarts { first, second } => write!(
                f,
                "the maze has several starts, at row {} col {} and row {} col {} (expected exactly one)",
                first.0 + 1,
                first.1 + 1,
                second.0 + 1,
                second.1 + 1
            ),
            MazeErrorKind::NoGoal => write!(f, "the maze has no goal (expected at least one '3' or 'G')"),
            MazeErrorKind::Io { path, message } => write!(f, "cannot read {path}: {message}"),
            MazeErrorKind::NotText => write!(f, "the file is not UTF-8 text (expected a maze of digits or ASCII art)"),
            MazeErrorKind::UnknownChar { found, format: Format::Digits } => write!(
                f,
                "unexpected character {found:?} in a digit maze (expected 0 wall, 1 open, 2 start, 3 goal, \
                 separated by spaces, commas or semicolons)"
            ),
            MazeErrorKind::UnknownChar { found, format: Format::Ascii } => write!(
                f,
                "unexpected character {found:?} in an ASCII maze (expected '#' wall, '.' or ' ' open, 'S' start, 'G' goal)"
            ),
            MazeErrorKind::RaggedRow { row, expected, found } => write!(
                f,
                "row {} has {found} cells, expected {expected} like row 1 (rows must be equally long; \
                 trailing spaces do not count, so write an open cell at the end of an ASCII row as '.')",
                row + 1
            ),
            MazeErrorKind::Syntax { message } => write!(f, "{message}"),
            MazeErrorKind::Unreachable { goal } => write!(
                f,
                "the goal at row {} col {} cannot be reached from the start (use allow_unreachable / \
                 --allow-unreachable to accept it)",
                goal.0 + 1,
                goal.1 + 1
            ),
            MazeErrorKind::InvalidOption { name, message } => write!(f, "invalid {name}: {message}"),
        }
    }
}

/// A maze error with its location when known. Lines and columns are 1-based.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MazeError {
    /// What is wrong.
    pub kind: MazeErrorKind,
    /// The file the maze came from (`None`: text not from a file, or a maze built in code).
    pub file: Option<String>,
    /// 1-based line of the problem in the text (`None`: not tied to a place).
    pub line: Option<usize>,
    /// 1-based column (`None`: the whole line, or no place).
    pub column: Option<usize>,
}

impl MazeError {
    /// An error without a location (set `file`, or use [`MazeError::at`], to add one).
    pub fn new(kind: MazeErrorKind) -> Self {
        Self { kind, file: None, line: None, column: None }
    }

    /// The same error at 1-based `(line, column)` of the text.
    pub fn at(mut self, line: usize, column: usize) -> Self {
        self.line = Some(line);
        self.column = Some(column);
        self
    }

    /// Shorthand for an [`MazeErrorKind::InvalidOption`] error.
    pub fn option(name: impl Into<String>, message: impl Into<String>) -> Self {
        Self::new(MazeErrorKind::InvalidOption { name: name.into(), message: message.into() })
    }
}

impl fmt::Display for MazeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(file) = &self.file {
            write!(f, "{file}:")?;
        }
        if let Some(line) = self.line {
            write!(f, "{line}:")?;
            if let Some(col) = self.column {
                write!(f, "{col}:")?;
            }
        }
        if self.file.is_some() || self.line.is_some() {
            write!(f, " ")?;
        }
        write!(f, "{}", self.kind)
    }
}

impl std::error::Error for MazeError {}
