//! The library's one error type. Hot-path methods do not return `Result`; configuration
//! checks and I/O do.

use std::path::PathBuf;

/// Everything that can go wrong in the library, with enough context to name the file and
/// the place.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O error on a named file. (The underlying error is part of the message, not
    /// a `source`, so that a chain of contexts does not say it twice.)
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A file whose content is malformed (broken JSON, a bad field, a bad row).
    #[error("{path}: {msg}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong and where.
        msg: String,
    },
    /// A parameter that is missing or out of range.
    #[error("{0}")]
    Config(String),
    /// A radio that cannot be found, opened or configured.
    #[error("{0}")]
    Device(String),
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), error: source }
    }
    /// A format error in `path`.
    pub fn format(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Error::Format { path: path.into(), msg: msg.into() }
    }
    /// A configuration error.
    pub fn config(msg: impl Into<String>) -> Self {
        Error::Config(msg.into())
    }
}

/// A number for a message: plain when it is of everyday size, in scientific notation
/// when huge or tiny (`1e308`, not three hundred digits).
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") }
}

/// The library's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// Warnings gathered while reading a file: the first few are kept word for word (they name
/// the file and line), the rest are counted, so a file with a million bad rows does not
/// flood the terminal.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Warnings {
    kept: Vec<String>,
    total: usize,
}

impl Warnings {
    /// Warnings kept word for word.
    pub const KEEP: usize = 8;

    /// Records a warning.
    pub fn push(&mut self, msg: impl Into<String>) {
        if self.kept.len() < Self::KEEP {
            self.kept.push(msg.into());
        }
        self.total += 1;
    }

    /// Number of warnings recorded.
    pub fn len(&self) -> usize {
        self.total
    }

    /// No warning recorded.
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// The kept warnings, then a line counting the others.
    pub fn lines(&self) -> Vec<String> {
        let mut v = self.kept.clone();
        if self.total > self.kept.len() {
            v.push(format!("… and {} more like these", self.total - self.kept.len()));
        }
        v
    }

    /// Moves the warnings out, leaving none.
    pub fn take(&mut self) -> Warnings {
        std::mem::take(self)
    }
}
