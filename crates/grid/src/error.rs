//! Errors of the grid runner: each names the file, the run or the key it is about.

use rpsa_results::ResultsError;

#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// An experiment spec that cannot be carried out.
    #[error("{0}")]
    Spec(String),
    /// A file that cannot be read or written, or does not hold what it
    /// should (the results crate's error, which names the file).
    #[error(transparent)]
    File(#[from] ResultsError),
    #[error(transparent)]
    Lock(#[from] rpsa_core::LockError),
}

impl GridError {
    pub(crate) fn io(path: impl Into<std::path::PathBuf>, source: std::io::Error) -> Self {
        ResultsError::io(path, source).into()
    }
    pub(crate) fn data(path: impl Into<std::path::PathBuf>, msg: impl Into<String>) -> Self {
        ResultsError::data(path, msg).into()
    }
}

pub type Result<T, E = GridError> = std::result::Result<T, E>;
