//! The crate's error type. Every failure a user can cause is a value here with a message that
//! names the problem and the fix; library code never panics on user input.
//!
//! A bad setting names it by its key (`reward_goal`), the one name a setting has in the library
//! and in sweep specs; each front end spells keys its own way when it shows the error
//! ([`Error::for_cli`] turns `reward_goal` into `--reward-goal`; the Python package names the
//! keyword).

use crate::maze::{MazeError, MazeErrorKind};

/// Everything that can go wrong in mazerl.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A maze that could not be read or is not valid.
    #[error(transparent)]
    Maze(MazeError),
    /// A setting outside its meaningful range. `key` is the setting's key (`batch_size`), or
    /// several joined by `/` when they conflict; front ends spell it their way.
    #[error("invalid {key}: {message}")]
    InvalidSetting {
        /// The setting's key.
        key: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// Input that is not a setting (a spec file, a folder, supplied actions) that makes no sense;
    /// `what` is shown as is.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// What was given, as the user knows it (a file path, `--out`, `actions`).
        what: String,
        /// What is wrong and how to fix it.
        message: String,
    },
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
    Chart {
        /// The chart: its kind and title.
        chart: String,
        /// What the plotting library (or the font) reported.
        message: String,
    },
    /// Reading or writing a file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
}

impl From<MazeError> for Error {
    /// A maze error; an invalid maze option (gamma, width, ...) becomes [`Error::InvalidSetting`],
    /// so every front end spells its key.
    fn from(e: MazeError) -> Self {
        match e.kind {
            MazeErrorKind::InvalidOption { name, message } => Error::InvalidSetting { key: name, message },
            _ => Error::Maze(e),
        }
    }
}

impl Error {
    /// Shorthand for [`Error::InvalidSetting`]: `key` is the setting's key.
    pub fn setting(key: impl Into<String>, message: impl Into<String>) -> Self {
        Error::InvalidSetting { key: key.into(), message: message.into() }
    }

    /// Shorthand for [`Error::Invalid`]: `what` is shown as is.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid { what: what.into(), message: message.into() }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().display().to_string(), source }
    }

    /// The key of an [`Error::InvalidSetting`].
    pub fn setting_key(&self) -> Option<&str> {
        match self {
            Error::InvalidSetting { key, .. } => Some(key),
            _ => None,
        }
    }

    /// The same error with a setting's key spelled by `spell` (keys joined by `/` each spelled)
    /// and turned into [`Error::Invalid`]: for a front end that names settings its own way.
    pub fn spelled(self, spell: impl Fn(&str) -> String) -> Self {
        match self {
            Error::InvalidSetting { key, message } => {
                let what = key.split('/').map(&spell).collect::<Vec<_>>().join("/");
                Error::Invalid { what, message }
            }
            other => other,
        }
    }

    /// The error as the command line shows it: a setting's key as its flag (`--reward-goal`).
    pub fn for_cli(self) -> Self {
        self.spelled(flag)
    }

    /// The error as a sweep spec names things: a setting's key as is, with `context` (the
    /// configuration it came from) added to the message.
    pub fn in_spec(self, context: &str) -> Self {
        match self {
            Error::InvalidSetting { key, message } if !context.is_empty() => {
                Error::Invalid { what: key, message: format!("{message} ({context})") }
            }
            other => other.spelled(str::to_string),
        }
    }
}

/// `text` with every control character (ESC, NUL, CR, newline, DEL, ...) written as an escape
/// (`\u{1b}`, `\r`), so a string from a file cannot move the cursor or rewrite a terminal line;
/// `keep_newlines` leaves `\n` as it is (a message whose source quote spans lines).
pub fn printable(text: &str, keep_newlines: bool) -> std::borrow::Cow<'_, str> {
    let escaped = |c: char| c.is_control() && !(keep_newlines && c == '\n');
    if !text.chars().any(escaped) {
        return text.into();
    }
    text.chars().map(|c| if escaped(c) { c.escape_debug().to_string() } else { c.to_string() }).collect()
}

/// The command-line flag of setting `key`: `batch_size` -> `--batch-size`.
pub fn flag(key: &str) -> String {
    format!("--{}", key.replace('_', "-"))
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_spelled_by_the_front_end() {
        let e = Error::setting("reward_goal/q_init", "conflict");
        assert_eq!(e.to_string(), "invalid reward_goal/q_init: conflict");
        let cli = Error::setting("reward_goal/q_init", "conflict").for_cli();
        assert_eq!(cli.to_string(), "invalid --reward-goal/--q-init: conflict");
        let spec = Error::setting("alpha", "bad").in_spec("configuration 3");
        assert_eq!(spec.to_string(), "invalid alpha: bad (configuration 3)");
        // Anything else passes through.
        assert_eq!(Error::invalid("DIR", "x").for_cli().to_string(), "invalid DIR: x");
    }

    #[test]
    fn control_characters_are_escaped() {
        assert_eq!(printable("plain text", false), "plain text");
        assert_eq!(printable("a\u{1b}[2Jb\r\0\u{7f}", false), "a\\u{1b}[2Jb\\r\\0\\u{7f}");
        assert_eq!(printable("one\ntwo", false), "one\\ntwo");
        assert_eq!(printable("one\ntwo\t", true), "one\ntwo\\t");
    }
}
