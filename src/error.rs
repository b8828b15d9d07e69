//! The crate's error type. Every failure a user can cause is a value here with a message that
//! names the problem and the fix; library code never panics on user input.

use crate::maze::MazeError;

/// Everything that can go wrong in mazerl.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A maze that could not be read or is not valid.
    #[error(transparent)]
    Maze(#[from] MazeError),
    /// A setting outside its meaningful range; `name` is the option as the user typed it.
    #[error("invalid {name}: {message}")]
    InvalidSetting { name: String, message: String },
    /// No usable GPU adapter; the message lists what was tried and how to proceed.
    #[error("{0}")]
    NoGpu(String),
    /// A failure reported by the GPU driver or wgpu (validation, out of memory, lost device).
    #[error("GPU error: {0}")]
    Gpu(String),
    /// A batch that cannot fit the device or the host; the message gives the largest that would.
    #[error("{0}")]
    TooLarge(String),
    /// A chart that could not be drawn although its data was fine: a failure inside the plotting
    /// library, or the embedded font. `chart` names the chart (its kind and title).
    #[error("cannot draw {chart}: {message}")]
    Chart { chart: String, message: String },
    /// Reading or writing a file.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidSetting`].
    pub fn setting(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::InvalidSetting { name: name.into(), message: message.into() }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().display().to_string(), source }
    }
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
