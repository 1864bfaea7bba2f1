//! `rpsa._core`: the Rust side of the `rpsa` Python package.
//!
//! - [`es`]: R1-ES / RPSA with pycma's ask/tell from NumPy (`rpsa.R1ES`).
//! - [`es_any`]: any registered ES, with or without RPSA, the same way
//!   (`rpsa.ES` and a class per kind).
//! - [`env`]: the environments of `rpsa-envs` (wrapped as `gymnasium.Env` by
//!   `rpsa/envs.py`).
//! - [`train`]: the trainer (`rpsa.train`, `rpsa.resume`), with the GIL
//!   released, on a built-in task or on a Python `gymnasium.Env`
//!   ([`foreign`]).
//! - [`policy`]: a trained policy from a run or a file (`rpsa.Policy`):
//!   actions from NumPy, its tensors, safetensors and ONNX export.
//!
//! The Python layer (`python/rpsa/`) checks the installed `mujoco` and
//! `gymnasium` before importing this module, and holds the docstrings users
//! read.

mod convert;
mod env;
mod errors;
mod es;
mod es_any;
mod foreign;
mod policy;
mod train;

use pyo3::prelude::*;

/// The MuJoCo version of the linked library, e.g. "3.17.0".
#[pyfunction]
fn mujoco_version() -> String {
    // SAFETY: mj_version is a pure query of the loaded library.
    let v = unsafe { mujoco_rs::mujoco_c::mj_version() } as u32;
    format!("{}.{}.{}", v / 1_000_000, (v / 1000) % 1000, v % 1000)
}

/// Checks the linked MuJoCo library and the Gymnasium 1.4.0 MJCF assets
/// (`$RPSA_ASSETS_DIR`); raises ImportError naming the fix.
#[pyfunction]
fn check_install() -> PyResult<()> {
    rpsa_envs::assets::check_mujoco_version()
        .map_err(|e| pyo3::exceptions::PyImportError::new_err(e.to_string()))?;
    for (name, _) in rpsa_envs::assets::ASSET_SHA256 {
        rpsa_envs::assets::asset_path(name)
            .map_err(|e| pyo3::exceptions::PyImportError::new_err(e.to_string()))?;
    }
    Ok(())
}

/// Runs the `rpsa` command line with `argv` (the program name first) and
/// returns its exit status; the `rpsa` console script of the wheel
/// (`rpsa/_cli.py`) calls it, so that `pip install` gives the CLI too.
#[pyfunction]
fn cli_main(py: Python<'_>, argv: Vec<String>) -> u8 {
    py.allow_threads(|| rpsa_rl::main_with_args(argv))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(mujoco_version, m)?)?;
    m.add_function(wrap_pyfunction!(check_install, m)?)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    es::register(m)?;
    es_any::register(m)?;
    env::register(m)?;
    train::register(m)?;
    policy::register(m)?;
    Ok(())
}
