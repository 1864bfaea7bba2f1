//! `rpsa.ES`: any strategy of the registry (`rpsa_es::registry`: r1es,
//! sepcmaes, lmmaes, rmes, openai-es, cem, and kinds registered by others),
//! with or without RPSA's λ layer, behind pycma's ask/tell.
//!
//! The strategy is the one `rpsa es --es KIND` and the trainer build, from
//! the same [`EsConfig`], so the same seed and options give the same numbers.
//! `rpsa.R1ES` (`es.rs`) stays R1-ES's own class, with its pycma options and
//! rows changed by the caller; this class tells the rows it asked.

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{DynStrategy, LambdaControl, RpsaConfig};
use std::sync::{Mutex, MutexGuard};

use serde::{Deserialize, Serialize};

use crate::convert::{shape_of, to_array, to_json, to_vec};
use crate::errors::{es_err, value_err};
use crate::es::{PARALLEL_COORDS, Progress, StopOptions, Told, rpsa_config};

/// The keys of `options` that are this class's, not the strategy's.
const OWN_KEYS: [&str; 5] = ["ftarget", "maxfevals", "maxiter", "tolsigma", "threads"];

/// Everything the strategy is built from (and rebuilt from when unpickled).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Built {
    kind: String,
    /// The kind's own section (`[es.<kind>]`), `lambda` from `popsize`.
    options: serde_json::Value,
    rpsa: Option<RpsaConfig>,
    seed: u64,
    x0: Vec<f64>,
    sigma0: f64,
}

impl Built {
    fn build(&self) -> Result<Box<dyn DynStrategy>, rpsa_es::EsError> {
        registry::build(&EsConfig {
            kind: self.kind.clone(),
            options: self.options.clone(),
            lambda: self
                .rpsa
                .clone()
                .map_or(LambdaControl::Fixed, LambdaControl::Rpsa),
            seed: self.seed,
            m0: self.x0.clone(),
            sigma0: self.sigma0,
            maximize: false,
        })
    }
}

/// Everything a pickle holds.
#[derive(Serialize, Deserialize)]
struct Saved {
    format: u32,
    built: Built,
    /// The strategy's state as its checkpoint JSON.
    state: serde_json::Value,
    stop: StopOptions,
    threads: Option<usize>,
    evaluations: u64,
    #[serde(with = "rpsa_es::nonfinite")]
    best_f: f64,
    best_x: Vec<f64>,
    asked: bool,
}

const SAVE_FORMAT: u32 = 1;

/// Any registered ES, ask/tell in pycma's style. See `rpsa/es.py` for the
/// user-facing docstring.
#[pyclass(module = "rpsa._core", name = "ES", subclass)]
pub struct PyEs {
    /// In a mutex so that the class is `Sync` (a `DynStrategy` is only
    /// `Send`); `&mut self` methods reach it without locking.
    es: Mutex<Box<dyn DynStrategy>>,
    built: Built,
    threads: Option<usize>,
    progress: Progress,
    /// Whether `ask` returned the strategy's population and it is not told
    /// yet (the strategy keeps it: asking again lends the same one).
    asked: bool,
}

/// (stopping rules, threads, the strategy's own options) from `options`.
fn split_options(
    options: Option<&Bound<'_, PyDict>>,
    popsize: Option<usize>,
) -> PyResult<(StopOptions, Option<usize>, serde_json::Value)> {
    let mut own = match options {
        None => serde_json::Map::new(),
        Some(d) => match to_json(d.as_any(), "options")? {
            serde_json::Value::Object(m) => m,
            other => return Err(value_err(format!("options = {other}: expected a dict"))),
        },
    };
    let mut ours = serde_json::Map::new();
    for k in OWN_KEYS {
        if let Some(v) = own.remove(k) {
            ours.insert(k.to_string(), v);
        }
    }
    let threads = match ours.remove("threads") {
        None | Some(serde_json::Value::Null) => None,
        Some(v) => Some(
            serde_json::from_value::<usize>(v.clone())
                .map_err(|_| value_err(format!("options threads = {v}: expected a count")))?,
        ),
    };
    let mut stop: StopOptions = serde_json::from_value(serde_json::Value::Object(ours))
        .map_err(|e| value_err(format!("options: {e}")))?;
    stop.tolsigma = Some(stop.tolsigma.unwrap_or(1e-12));
    if own.contains_key("seed") {
        return Err(value_err(
            "options seed: the seed is the seed= argument, not an option",
        ));
    }
    if let Some(l) = popsize {
        if own.contains_key("lambda") {
            return Err(value_err(
                "λ is given both as popsize= and as options lambda",
            ));
        }
        own.insert("lambda".into(), l.into());
    }
    Ok((stop, threads, serde_json::Value::Object(own)))
}

impl PyEs {
    fn es(&self) -> MutexGuard<'_, Box<dyn DynStrategy>> {
        self.es.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn saved(&self) -> PyResult<Saved> {
        let bytes = self.es().state_bytes().map_err(es_err)?;
        let state = serde_json::from_slice(&bytes).map_err(|e| value_err(e.to_string()))?;
        Ok(Saved {
            format: SAVE_FORMAT,
            built: self.built.clone(),
            state,
            stop: self.progress.stop.clone(),
            threads: self.threads,
            evaluations: self.progress.evaluations,
            best_f: self.progress.best_f,
            best_x: self.progress.best_x.clone(),
            asked: self.asked,
        })
    }

    fn from_saved(s: Saved) -> PyResult<Self> {
        if s.format != SAVE_FORMAT {
            return Err(value_err(format!(
                "ES state of format {}, this rpsa reads format {SAVE_FORMAT}",
                s.format
            )));
        }
        let mut es = s.built.build().map_err(es_err)?;
        let bytes = serde_json::to_vec(&s.state).map_err(|e| value_err(e.to_string()))?;
        es.set_state_bytes(&bytes).map_err(es_err)?;
        es.set_threads(s.threads);
        if s.asked {
            es.ask();
        }
        let asked = s.asked;
        Ok(Self {
            es: Mutex::new(es),
            built: s.built,
            threads: s.threads,
            progress: Progress {
                stop: s.stop,
                evaluations: s.evaluations,
                best_f: s.best_f,
                best_x: s.best_x,
            },
            asked,
        })
    }
}

#[pymethods]
impl PyEs {
    #[new]
    #[pyo3(signature = (kind, x0, sigma0, popsize=None, rpsa=None, seed=0, f0=None, options=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        kind: &str,
        x0: &Bound<'_, PyAny>,
        sigma0: f64,
        popsize: Option<usize>,
        rpsa: Option<&Bound<'_, PyAny>>,
        seed: u64,
        f0: Option<f64>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if !registry::is_registered(kind) {
            return Err(value_err(format!(
                "unknown ES kind {kind:?}; registered: {}",
                registry::kinds().join(", ")
            )));
        }
        let shape = shape_of(x0)?;
        if shape.len() != 1 {
            return Err(value_err(format!(
                "x0 has shape {shape:?}; expected a 1-D vector (n,)"
            )));
        }
        let x0 = to_vec(x0, "x0")?;
        if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
            return Err(value_err(format!("x0[{i}] = {} is not finite", x0[i])));
        }
        let (stop, threads, own) = split_options(options, popsize)?;
        let built = Built {
            kind: kind.to_string(),
            options: own,
            rpsa: match rpsa {
                Some(r) => rpsa_config(r)?,
                None => None,
            },
            seed,
            x0: x0.clone(),
            sigma0,
        };
        let mut es = built.build().map_err(es_err)?;
        es.set_threads(threads);
        let mut me = Self {
            es: Mutex::new(es),
            built,
            threads,
            progress: Progress::new(stop),
            asked: false,
        };
        if let Some(f) = f0 {
            if f.is_nan() {
                return Err(value_err(
                    "f0 is NaN; give the fitness of x0 or leave f0 out",
                ));
            }
            me.es
                .get_mut()
                .unwrap_or_else(|p| p.into_inner())
                .tell_initial_fitness(f);
            me.progress.record(f, &x0);
        }
        Ok(me)
    }

    /// The population of the current generation, a new (λ, n) float64 array.
    fn ask<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let es = self.es.get_mut().unwrap_or_else(|p| p.into_inner());
        let (lambda, n) = (es.lambda(), es.dim());
        if lambda * n >= PARALLEL_COORDS {
            py.allow_threads(|| {
                es.ask();
            });
        }
        // One copy, from the strategy's buffer into NumPy's.
        let out = PyArray1::from_slice(py, es.ask().as_flat()).reshape([lambda, n])?;
        self.asked = true;
        Ok(out)
    }

    /// Tells the fitness of the solutions asked (smaller is better).
    fn tell(
        &mut self,
        py: Python<'_>,
        solutions: &Bound<'_, PyAny>,
        function_values: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let es = self.es.get_mut().unwrap_or_else(|p| p.into_inner());
        if !self.asked {
            return Err(value_err(format!(
                "tell() without a preceding ask() for generation {}",
                es.generation()
            )));
        }
        let (lambda, n) = (es.lambda(), es.dim());
        let told = Told::check(solutions, function_values, lambda, n)?;
        let (x, fitness) = (told.rows()?, &told.fitness);
        let asked = es.ask().as_flat();
        // Bit for bit, a row at a time (the OR of the XORs vectorises, where
        // a search for the first differing element does not).
        if let Some(i) = (0..lambda).find(|&i| {
            x[i * n..(i + 1) * n]
                .iter()
                .zip(&asked[i * n..(i + 1) * n])
                .fold(0u64, |acc, (a, b)| acc | (a.to_bits() ^ b.to_bits()))
                != 0
        }) {
            return Err(value_err(format!(
                "solutions row {i} is not the solution ask() returned; {} tells the \
                 population it sampled (rpsa.R1ES takes changed rows)",
                self.built.kind
            )));
        }
        if lambda * n >= PARALLEL_COORDS {
            py.allow_threads(|| es.tell(fitness)).map_err(es_err)?;
        } else {
            es.tell(fitness).map_err(es_err)?;
        }
        self.asked = false;
        for (i, &f) in fitness.iter().enumerate() {
            self.progress.record(f, &x[i * n..(i + 1) * n]);
        }
        Ok(())
    }

    /// The stopping criteria met, as a dict name -> value (empty: go on).
    fn stop<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let es = self.es();
        self.progress.stop_dict(py, es.generation(), es.sigma())
    }

    /// (xbest, fbest, evaluations, iterations, xfavorite, sigma, popsize).
    #[getter]
    fn result_tuple<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        self.progress.result_tuple(py, self.es().as_ref())
    }

    /// The registered name of the strategy.
    #[getter]
    fn kind(&self) -> &str {
        &self.built.kind
    }

    /// Whether RPSA controls λ.
    #[getter]
    fn rpsa(&self) -> bool {
        self.built.rpsa.is_some()
    }

    /// The mean m of the search distribution (a copy).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        to_array(py, self.es().mean())
    }

    /// The step size σ.
    #[getter]
    fn sigma(&self) -> f64 {
        self.es().sigma()
    }

    /// λ of the next `ask()` (changes under RPSA).
    #[getter]
    fn popsize(&self) -> usize {
        self.es().lambda()
    }

    /// Dimension n.
    #[getter]
    fn dim(&self) -> usize {
        self.es().dim()
    }

    /// The seed of every random draw.
    #[getter]
    fn seed(&self) -> u64 {
        self.built.seed
    }

    /// Generations told (pycma's `countiter`).
    #[getter]
    fn countiter(&self) -> u64 {
        self.es().generation()
    }

    /// Evaluations told, f0 included (pycma's `countevals`).
    #[getter]
    fn countevals(&self) -> u64 {
        self.progress.evaluations
    }

    /// The strategy's whole state, as its checkpoint holds it (a dict).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = String::from_utf8(self.es().state_bytes().map_err(es_err)?)
            .map_err(|e| value_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The whole object as JSON text (`ES._from_json` restores it).
    fn _to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.saved()?).map_err(|e| value_err(e.to_string()))
    }

    #[staticmethod]
    fn _from_json(text: &str) -> PyResult<Self> {
        let s: Saved =
            serde_json::from_str(text).map_err(|e| value_err(format!("not an ES state: {e}")))?;
        Self::from_saved(s)
    }

    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, self._to_json()?.as_bytes()))
    }

    fn __setstate__(&mut self, state: &Bound<'_, PyBytes>) -> PyResult<()> {
        let text = std::str::from_utf8(state.as_bytes())
            .map_err(|_| value_err("ES pickle state is not UTF-8"))?;
        *self = Self::_from_json(text)?;
        Ok(())
    }

    /// Arguments for `__new__` when unpickling (the state follows).
    fn __getnewargs__(&self) -> (String, Vec<f64>, f64) {
        (
            self.built.kind.clone(),
            self.built.x0.clone(),
            self.built.sigma0,
        )
    }

    fn __repr__(&self) -> String {
        let es = self.es();
        format!(
            "ES(kind={:?}, n={}, popsize={}, sigma={:.6e}, countiter={}, countevals={}, rpsa={})",
            self.built.kind,
            es.dim(),
            es.lambda(),
            es.sigma(),
            es.generation(),
            self.progress.evaluations,
            self.built.rpsa.is_some()
        )
    }
}

/// The registered ES kinds, sorted (what `ES(kind, ...)` takes).
#[pyfunction]
fn es_kinds() -> Vec<String> {
    registry::kinds()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEs>()?;
    m.add_function(wrap_pyfunction!(es_kinds, m)?)?;
    Ok(())
}
