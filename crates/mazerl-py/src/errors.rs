//! mazerl's errors as Python exceptions: a bad maze is `mazerl.MazeError` (a `ValueError`) with
//! `file`, `line` and `column`; a bad setting or input is `ValueError` naming the keyword; a file
//! that cannot be read is `OSError`; a missing GPU is `RuntimeError`.

use pyo3::exceptions::{PyFileNotFoundError, PyMemoryError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use mazerl::maze::{MazeError as RsMazeError, MazeErrorKind};
use mazerl::Error;

pyo3::create_exception!(
    mazerl,
    MazeError,
    PyValueError,
    "A maze that cannot be read or is not valid; `file`, `line` and `column` (1-based) say where, when known."
);

/// The Python exception for a maze error.
pub fn maze_err(py: Python<'_>, e: RsMazeError) -> PyErr {
    if let MazeErrorKind::Io { path, message } = &e.kind {
        let text = format!("cannot read {path}: {message}");
        return if std::path::Path::new(path).exists() {
            PyOSError::new_err(text)
        } else {
            PyFileNotFoundError::new_err(text)
        };
    }
    if let MazeErrorKind::InvalidOption { .. } = &e.kind {
        return PyValueError::new_err(e.to_string());
    }
    let err = MazeError::new_err(e.to_string());
    let value = err.value(py);
    // Setting attributes on a fresh exception instance cannot fail but for memory; keep the error.
    let _ = value.setattr("file", e.file.clone());
    let _ = value.setattr("line", e.line);
    let _ = value.setattr("column", e.column);
    err
}

/// The Python exception for any mazerl error.
pub fn to_py(e: Error) -> PyErr {
    match e {
        Error::Maze(m) => Python::attach(|py| maze_err(py, m)),
        Error::InvalidSetting { .. } | Error::Invalid { .. } => PyValueError::new_err(e.to_string()),
        Error::TooLarge(m) => PyMemoryError::new_err(m),
        Error::Io { ref source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// `Result` into `PyResult`.
pub trait IntoPy<T> {
    /// The error as its Python exception.
    fn py_err(self) -> PyResult<T>;
}

impl<T> IntoPy<T> for Result<T, Error> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

impl<T> IntoPy<T> for Result<T, RsMazeError> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(|e| Python::attach(|py| maze_err(py, e)))
    }
}

/// A `ValueError` for keyword `key`, spelled as [`Error::InvalidSetting`] is.
pub fn setting(key: &str, message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("invalid {key}: {message}"))
}
