//! Rust errors as Python exceptions: bad input (a config key, a shape, a NaN
//! fitness, an unknown environment) is a `ValueError` whose message names it;
//! files are `OSError`; anything else a `RuntimeError`. Never a panic.

use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use rpsa_envs::EnvError;
use rpsa_erl::ErlError;
use rpsa_es::EsError;

pub fn es_err(e: EsError) -> PyErr {
    match e {
        EsError::Fs(_) => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub fn env_err(e: EnvError) -> PyErr {
    match e {
        EnvError::Io { .. } | EnvError::AssetMissing { .. } | EnvError::AssetHash { .. } => {
            PyOSError::new_err(e.to_string())
        }
        EnvError::MujocoVersion { .. } | EnvError::ModelLoad { .. } | EnvError::Foreign { .. } => {
            PyRuntimeError::new_err(e.to_string())
        }
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub fn erl_err(e: ErlError) -> PyErr {
    match e {
        ErlError::Config(_) => PyValueError::new_err(e.to_string()),
        ErlError::Env(e) => env_err(e),
        ErlError::Es(e) => es_err(e),
        ErlError::Fs(_) => PyOSError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

pub fn value_err(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}
