//! Errors of the results crate: each names the file or the key it is about.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file that exists but does not hold what it should (bad JSON, missing key, ...).
    #[error("{path}: {msg}")]
    Data { path: PathBuf, msg: String },
    /// A command-line choice that cannot be carried out.
    #[error("{0}")]
    Config(String),
    /// Nothing to aggregate, or data that cannot be put on a common grid.
    #[error("{0}")]
    Empty(String),
    /// An atomic write that failed (the message names the file).
    #[error(transparent)]
    Write(#[from] rpsa_core::fsio::FsError),
    /// A table that could not be put into CSV form.
    #[error("writing CSV: {0}")]
    Csv(String),
    #[error("drawing {path}: {msg}")]
    Plot { path: PathBuf, msg: String },
}

impl ResultsError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
    /// `path` does not hold what it should.
    pub fn data(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        Self::Data {
            path: path.into(),
            msg: msg.into(),
        }
    }
}

pub type Result<T, E = ResultsError> = std::result::Result<T, E>;
