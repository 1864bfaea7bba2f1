//! `rpsa.train` / `rpsa.resume`: the trainer of `rpsa train`, run with the
//! GIL released, writing the same run directory.
//!
//! Ctrl-C: `rpsa/train.py` installs a SIGINT handler that sets a
//! [`StopFlag`]; the trainer's `stop_flag` makes `run` write a checkpoint
//! after the current generation and return. Python runs the handler when
//! this code calls `check_signals` after each generation (or, with a Python
//! environment, inside its `step`).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rpsa_core::RunDir;
use rpsa_core::lock::RunLock;
use rpsa_erl::{
    Algo, EnvFactory, ErlError, GenerationReport, RunArgs, RunEnd, TrainConfig, Trainer,
};

use crate::convert::to_toml;
use crate::errors::{erl_err, value_err};
use crate::foreign::{ErrorSlot, ForeignEnv};

/// A flag the SIGINT handler sets; the trainer stops at its next safe point.
#[pyclass(module = "rpsa._core", name = "StopFlag")]
#[derive(Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

#[pymethods]
impl StopFlag {
    #[new]
    fn new() -> Self {
        Self::default()
    }
    /// Asks the trainer to stop after the current generation (with a checkpoint).
    fn set(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// The resolved config of a run, as the TOML text of its `config.toml`:
/// the preset of the algorithm finally chosen < `config` (a dict with the
/// keys of `config.toml`, nested or dotted) < the explicit arguments, as
/// `rpsa train`'s preset < `--config` < flags. Errors name the key.
#[pyfunction]
#[pyo3(signature = (algo=None, env=None, steps=None, seed=None, threads=None, config=None))]
fn resolve_config(
    algo: Option<&str>,
    env: Option<&str>,
    steps: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    config: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let file = match config {
        None => None,
        Some(d) => {
            let table = match to_toml(d.as_any(), "")? {
                toml::Value::Table(t) => t,
                _ => unreachable!("a dict converts to a table"),
            };
            Some(toml::to_string(&table).map_err(|e| value_err(format!("config: {e}")))?)
        }
    };
    let run = RunArgs {
        algo: algo
            .map(Algo::parse)
            .transpose()
            .map_err(|e| value_err(format!("algo: {e}")))?,
        env: env.map(str::to_string),
        steps,
        seed,
        threads,
    };
    let cfg = TrainConfig::from_layers(file.as_deref(), &[], &run).map_err(|e| {
        erl_err(match e {
            // The dict is the file layer: "config: " (the error's own prefix)
            // names it, not "config file: ".
            ErlError::Config(m) => ErlError::Config(match m.strip_prefix("config file: ") {
                Some(rest) => rest.to_string(),
                None => m,
            }),
            e => e,
        })
    })?;
    cfg.to_toml().map_err(erl_err)
}

/// The config of a run's `config.toml` text as JSON text (for `load_run`).
#[pyfunction]
fn config_to_json(text: &str) -> PyResult<String> {
    let cfg = TrainConfig::from_toml(text).map_err(erl_err)?;
    serde_json::to_string(&cfg).map_err(|e| value_err(e.to_string()))
}

/// The trainer of the run in `dir` from its checkpoint, with environments
/// from `make_env_spec` for a run on a Python environment (else the built-in
/// task), and the slot where that environment's Python errors land. An
/// exception the env callable raised is re-raised as it was.
pub(crate) fn load_trainer(
    py: Python<'_>,
    dir: &std::path::Path,
    make_env_spec: Option<Py<PyAny>>,
) -> PyResult<(Trainer, ErrorSlot)> {
    let errors = ErrorSlot::default();
    let trainer = match make_env_spec {
        None => py.allow_threads(|| Trainer::resume(dir)),
        Some(f) => {
            let fac = factory(f, errors.clone());
            py.allow_threads(|| Trainer::resume_with_envs(dir, fac))
        }
    };
    match trainer {
        Ok(t) => Ok((t, errors)),
        Err(e) => {
            if let Some(pe) = errors.lock().unwrap_or_else(|p| p.into_inner()).take() {
                return Err(pe);
            }
            Err(erl_err(e))
        }
    }
}

/// Makes the trainer's environments with the Python callable `make_spec`
/// (which returns `rpsa._foreign.inspect_env`'s tuple).
fn factory(make_spec: Py<PyAny>, errors: ErrorSlot) -> EnvFactory {
    Arc::new(move || {
        Python::with_gil(|py| {
            let made = make_spec
                .call0(py)
                .and_then(|spec| ForeignEnv::from_spec(spec.bind(py), errors.clone()));
            match made {
                Ok(env) => Ok(Box::new(env) as Box<dyn rpsa_envs::Env>),
                Err(e) => {
                    let msg = format!("the env callable raised {}", e.value(py));
                    let mut slot = errors.lock().unwrap_or_else(|p| p.into_inner());
                    if slot.is_none() {
                        *slot = Some(e);
                    }
                    Err(ErlError::Config(msg))
                }
            }
        })
    })
}

/// What `progress` sees after each generation (a dict).
fn report_dict<'py>(py: Python<'py>, r: &GenerationReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("total_steps", r.total_steps)?;
    d.set_item("target_steps", r.target_steps)?;
    d.set_item("generation", r.generation)?;
    d.set_item("steps_per_s", r.steps_per_s)?;
    let m = PyDict::new(py);
    if let serde_json::Value::Object(map) = r.metrics.to_json() {
        for (k, v) in map {
            if let Some(x) = v.as_f64() {
                m.set_item(k, x)?;
            }
        }
    }
    d.set_item("metrics", m)?;
    match &r.eval {
        Some(e) => {
            let ed = PyDict::new(py);
            if let serde_json::Value::Object(map) = e.to_json() {
                for (k, v) in map {
                    if let Some(x) = v.as_f64() {
                        ed.set_item(k, x)?;
                    }
                }
            }
            d.set_item("eval", ed)?;
        }
        None => d.set_item("eval", py.None())?,
    }
    let episodes = PyList::empty(py);
    for e in &r.episodes {
        let ed = PyDict::new(py);
        ed.set_item("return", e.ret)?;
        ed.set_item("length", e.len)?;
        ed.set_item("step", e.step)?;
        ed.set_item("generation", r.generation.saturating_sub(1))?;
        ed.set_item("source", e.source)?;
        ed.set_item("index", e.index)?;
        episodes.append(ed)?;
    }
    d.set_item("episodes", episodes)?;
    Ok(d)
}

/// Runs `trainer` to its budget (or the stop flag) with the GIL released.
/// Returns the steps taken and whether the flag stopped it.
fn drive(
    py: Python<'_>,
    mut trainer: Trainer,
    stop: StopFlag,
    progress: Option<Py<PyAny>>,
    errors: ErrorSlot,
) -> PyResult<(u64, u64, bool)> {
    trainer.stop_flag = Some(stop.0.clone());
    let callback_error: Arc<std::sync::Mutex<Option<PyErr>>> = Default::default();
    let result = py.allow_threads(|| {
        let end = trainer.run(|r| {
            Python::with_gil(|py| {
                // Runs Python's signal handlers (ours sets `stop`).
                if let Err(e) = py.check_signals() {
                    stop.set();
                    let mut slot = callback_error.lock().unwrap_or_else(|p| p.into_inner());
                    slot.get_or_insert(e);
                    return;
                }
                if let Some(cb) = &progress {
                    let res = report_dict(py, r).and_then(|d| cb.call1(py, (d,)));
                    if let Err(e) = res {
                        // A failing callback stops the run at the same safe point.
                        stop.set();
                        let mut slot = callback_error.lock().unwrap_or_else(|p| p.into_inner());
                        slot.get_or_insert(e);
                    }
                }
            })
        })?;
        Ok::<_, ErlError>((trainer.total_steps(), trainer.config().steps, end))
    });
    if let Some(e) = errors.lock().unwrap_or_else(|p| p.into_inner()).take() {
        return Err(e);
    }
    if let Some(e) = callback_error
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .take()
    {
        return Err(e);
    }
    let (done, target, end) = result.map_err(erl_err)?;
    Ok((done, target, end == RunEnd::Stopped))
}

fn lock(dir: &std::path::Path) -> PyResult<RunLock> {
    RunLock::acquire(dir).map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
}

/// A new run's directory `out` (its lock held): one that holds a run is
/// refused, or with `overwrite` has the files of that run removed (only
/// those: [`RunDir::FILES`]).
fn clear_for_new_run(out: &std::path::Path, overwrite: bool) -> PyResult<()> {
    let rd = RunDir::new(out);
    if !rd.holds_run() {
        return Ok(());
    }
    if !overwrite {
        let dir = out.display().to_string();
        return Err(pyo3::exceptions::PyFileExistsError::new_err(format!(
            "{dir} already holds a run: continue it with rpsa.resume({dir:?}), replace it \
             with rpsa.train(..., overwrite=True), or give another out="
        )));
    }
    rd.remove_run()
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("overwrite=True: {e}")))?;
    Ok(())
}

/// Starts a run in `out` with the config `config_toml` (from
/// `resolve_config`), on the built-in task, or on environments from
/// `make_env_spec` (a callable; see `rpsa/_foreign.py`). A directory that
/// holds a run is an error, or with `overwrite` has that run's files
/// removed first. Returns (total_steps, target_steps, stopped_by_flag).
#[pyfunction]
#[pyo3(signature = (config_toml, out, make_env_spec=None, stop=None, progress=None, overwrite=false))]
fn train(
    py: Python<'_>,
    config_toml: &str,
    out: PathBuf,
    make_env_spec: Option<Py<PyAny>>,
    stop: Option<StopFlag>,
    progress: Option<Py<PyAny>>,
    overwrite: bool,
) -> PyResult<(u64, u64, bool)> {
    let cfg = TrainConfig::from_toml(config_toml).map_err(erl_err)?;
    let _lock = lock(&out)?;
    clear_for_new_run(&out, overwrite)?;
    let errors = ErrorSlot::default();
    let trainer = match make_env_spec {
        None => py.allow_threads(|| Trainer::create(cfg, &out)),
        Some(f) => {
            let fac = factory(f, errors.clone());
            py.allow_threads(|| Trainer::create_with_envs(cfg, &out, fac))
        }
    };
    let trainer = match trainer {
        Ok(t) => t,
        Err(e) => {
            if let Some(pe) = errors.lock().unwrap_or_else(|p| p.into_inner()).take() {
                return Err(pe);
            }
            return Err(erl_err(e));
        }
    };
    drive(py, trainer, stop.unwrap_or_default(), progress, errors)
}

/// Continues the run in `dir` (optionally extending its budget to `steps`).
#[pyfunction]
#[pyo3(signature = (dir, steps=None, make_env_spec=None, stop=None, progress=None))]
fn resume(
    py: Python<'_>,
    dir: PathBuf,
    steps: Option<u64>,
    make_env_spec: Option<Py<PyAny>>,
    stop: Option<StopFlag>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(u64, u64, bool)> {
    let _lock = lock(&dir)?;
    let rd = RunDir::new(&dir);
    if rd.config().is_file() && !rd.checkpoint().exists() {
        let d = dir.display().to_string();
        return Err(value_err(format!(
            "{d} has no checkpoint yet ({} is missing): nothing to continue; start it again \
             with rpsa.train(..., out={d:?}, overwrite=True)",
            RunDir::CHECKPOINT
        )));
    }
    let (mut trainer, errors) = load_trainer(py, &dir, make_env_spec)?;
    if let Some(n) = steps {
        trainer.extend_steps(n).map_err(erl_err)?;
    }
    drive(py, trainer, stop.unwrap_or_default(), progress, errors)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<StopFlag>()?;
    m.add_function(wrap_pyfunction!(resolve_config, m)?)?;
    m.add_function(wrap_pyfunction!(config_to_json, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    Ok(())
}
