//! `rpsa.R1ES`: R1-ES (with optional RPSA) behind pycma's ask/tell.
//!
//! The strategy is `rpsa_es::R1es`, the one the trainer and `rpsa es` run;
//! this class adds what pycma's `CMAEvolutionStrategy` keeps beside it: the
//! evaluation count, the best solution seen and the stopping rules.

use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rpsa_es::{DynStrategy, EsError, R1es, R1esConfig, Rpsa, RpsaConfig, Strategy, WeightScheme};
use serde::{Deserialize, Serialize};

use crate::convert::{shape_of, to_array, to_json, to_vec};
use crate::errors::{es_err, value_err};

/// Stopping rules (pycma's option names where pycma has one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StopOptions {
    /// Stop once a fitness at or below this was told (pycma `ftarget`).
    #[serde(default, with = "rpsa_es::nonfinite::option")]
    pub(crate) ftarget: Option<f64>,
    /// Stop after this many evaluations (pycma `maxfevals`).
    pub(crate) maxfevals: Option<u64>,
    /// Stop after this many generations (pycma `maxiter`).
    pub(crate) maxiter: Option<u64>,
    /// Stop when σ falls below this (PyPop7's `sigma_threshold`, `rpsa es
    /// --min-sigma`). Default 1e-12.
    #[serde(default, with = "rpsa_es::nonfinite::option")]
    pub(crate) tolsigma: Option<f64>,
}

/// What pycma's `CMAEvolutionStrategy` keeps beside its strategy, shared by
/// `R1ES` and `ES`: the stopping rules, the evaluations told and the best
/// solution seen.
#[derive(Debug, Clone)]
pub(crate) struct Progress {
    pub(crate) stop: StopOptions,
    pub(crate) evaluations: u64,
    pub(crate) best_f: f64,
    pub(crate) best_x: Vec<f64>,
}

impl Progress {
    pub(crate) fn new(stop: StopOptions) -> Self {
        Self {
            stop,
            evaluations: 0,
            best_f: f64::INFINITY,
            best_x: Vec::new(),
        }
    }

    /// Counts an evaluation `f` of `x`, kept when it is the best so far.
    pub(crate) fn record(&mut self, f: f64, x: &[f64]) {
        self.evaluations += 1;
        if f < self.best_f || self.best_x.is_empty() && !f.is_nan() {
            self.best_f = f;
            self.best_x.clear();
            self.best_x.extend_from_slice(x);
        }
    }

    /// The stopping criteria met, as a dict name -> value (empty: go on).
    pub(crate) fn stop_dict<'py>(
        &self,
        py: Python<'py>,
        generation: u64,
        sigma: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let s = &self.stop;
        if let Some(t) = s.ftarget
            && self.best_f <= t
        {
            d.set_item("ftarget", t)?;
        }
        if let Some(m) = s.maxfevals
            && self.evaluations >= m
        {
            d.set_item("maxfevals", m)?;
        }
        if let Some(m) = s.maxiter
            && generation >= m
        {
            d.set_item("maxiter", m)?;
        }
        if !(sigma.is_finite() && sigma > 0.0) {
            d.set_item("sigma_not_finite", sigma)?;
        } else if let Some(t) = s.tolsigma
            && sigma < t
        {
            d.set_item("tolsigma", t)?;
        }
        Ok(d)
    }

    /// (xbest, fbest, evaluations, iterations, xfavorite, sigma, popsize).
    pub(crate) fn result_tuple<'py>(
        &self,
        py: Python<'py>,
        es: &dyn DynStrategy,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let (xbest, fbest) = if self.best_x.is_empty() {
            (py.None().into_bound(py), py.None().into_bound(py))
        } else {
            (
                to_array(py, &self.best_x).into_any(),
                self.best_f.into_pyobject(py)?.into_any(),
            )
        };
        pyo3::types::PyTuple::new(
            py,
            [
                xbest,
                fbest,
                self.evaluations.into_pyobject(py)?.into_any(),
                es.generation().into_pyobject(py)?.into_any(),
                to_array(py, es.mean()).into_any(),
                es.sigma().into_pyobject(py)?.into_any(),
                es.lambda().into_pyobject(py)?.into_any(),
            ],
        )
    }
}

/// The arguments of `tell(solutions, function_values)`, checked against λ
/// and n: the fitness, and the rows, read in place from a C-contiguous
/// float64 array and copied from anything else.
pub(crate) struct Told<'py> {
    pub(crate) fitness: Vec<f64>,
    rows: Rows<'py>,
}

enum Rows<'py> {
    InPlace(PyReadonlyArray2<'py, f64>),
    Copied(Vec<f64>),
}

impl<'py> Told<'py> {
    pub(crate) fn check(
        solutions: &Bound<'py, PyAny>,
        function_values: &Bound<'py, PyAny>,
        lambda: usize,
        n: usize,
    ) -> PyResult<Self> {
        let fshape = shape_of(function_values)?;
        if fshape != [lambda] {
            return Err(value_err(format!(
                "function_values has shape {fshape:?}; expected ({lambda},): one value per \
                 solution asked"
            )));
        }
        let fitness = to_vec(function_values, "function_values")?;
        if let Some(i) = fitness.iter().position(|f| f.is_nan()) {
            return Err(es_err(rpsa_es::EsError::NanFitness { index: i }));
        }
        let sshape = shape_of(solutions)?;
        if sshape != [lambda, n] {
            return Err(value_err(format!(
                "solutions has shape {sshape:?}; expected ({lambda}, {n}), the array ask() returned"
            )));
        }
        let rows = match solutions.extract::<PyReadonlyArray2<'py, f64>>() {
            Ok(a) if a.is_c_contiguous() => Rows::InPlace(a),
            _ => Rows::Copied(to_vec(solutions, "solutions")?),
        };
        Ok(Self { fitness, rows })
    }

    /// The λ rows, row-major.
    pub(crate) fn rows(&self) -> PyResult<&[f64]> {
        match &self.rows {
            Rows::InPlace(a) => Ok(a.as_slice()?),
            Rows::Copied(v) => Ok(v),
        }
    }
}

/// The options `R1ES(..., options={...})` takes besides the stopping rules.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Options {
    // Infinite floats arrive as the strings "inf" / "-inf" (`to_json`).
    #[serde(default, with = "rpsa_es::nonfinite::option")]
    ftarget: Option<f64>,
    maxfevals: Option<u64>,
    maxiter: Option<u64>,
    #[serde(default, with = "rpsa_es::nonfinite::option")]
    tolsigma: Option<f64>,
    c_cov: Option<f64>,
    c: Option<f64>,
    c_s: Option<f64>,
    q_star: Option<f64>,
    d_sigma: Option<f64>,
    weights: Option<WeightScheme>,
    /// Threads `ask` may sample on (None: automatic for large populations).
    threads: Option<usize>,
}

/// R1-ES, or RPSA's λ control over it ([`rpsa_es::Rpsa`]).
enum Es {
    Plain(R1es),
    Rpsa(Rpsa<R1es>),
}

impl Es {
    fn new(
        cfg: R1esConfig,
        rpsa: Option<RpsaConfig>,
        x0: Vec<f64>,
        sigma0: f64,
    ) -> Result<Self, EsError> {
        let es = R1es::new(cfg, x0, sigma0)?;
        Ok(match rpsa {
            None => Es::Plain(es),
            Some(r) => Es::Rpsa(Rpsa::new(es, r)?),
        })
    }

    fn r1es(&self) -> &R1es {
        match self {
            Es::Plain(e) => e,
            Es::Rpsa(e) => e.inner(),
        }
    }

    fn dyn_mut(&mut self) -> &mut dyn DynStrategy {
        match self {
            Es::Plain(e) => e,
            Es::Rpsa(e) => e,
        }
    }

    fn rpsa(&self) -> Option<&RpsaConfig> {
        match self {
            Es::Plain(_) => None,
            Es::Rpsa(e) => Some(e.config()),
        }
    }

    fn config(&self) -> &R1esConfig {
        self.r1es().config()
    }
    fn dim(&self) -> usize {
        Strategy::dim(self.r1es())
    }
    fn lambda(&self) -> usize {
        Strategy::lambda(self.r1es())
    }
    fn generation(&self) -> u64 {
        Strategy::generation(self.r1es())
    }
    fn sigma(&self) -> f64 {
        Strategy::sigma(self.r1es())
    }
    fn mean(&self) -> &[f64] {
        Strategy::mean(self.r1es())
    }
    fn path(&self) -> &[f64] {
        &self.r1es().state_ref().path
    }
    fn ask_into(&self, out: &mut [f64]) -> Result<(), EsError> {
        self.r1es().ask_into(out)
    }
    fn tell_population(&mut self, pop: &[f64], fitness: &[f64]) -> Result<(), EsError> {
        match self {
            Es::Plain(e) => e.tell_population(pop, fitness).map(|_| ()),
            Es::Rpsa(e) => e
                .tell_inner_with(|s| s.tell_population(pop, fitness))
                .map(|_| ()),
        }
    }
    fn tell_initial_fitness(&mut self, f: f64) {
        self.dyn_mut().tell_initial_fitness(f)
    }
    fn set_threads(&mut self, threads: Option<usize>) {
        self.dyn_mut().set_threads(threads)
    }
    fn dyn_ref(&self) -> &dyn DynStrategy {
        match self {
            Es::Plain(e) => e,
            Es::Rpsa(e) => e,
        }
    }
    fn state(&self) -> Result<serde_json::Value, EsError> {
        let bytes = self.dyn_ref().state_bytes()?;
        serde_json::from_slice(&bytes).map_err(|e| EsError::IncompatibleState(e.to_string()))
    }
    fn set_state(&mut self, state: &serde_json::Value) -> Result<(), EsError> {
        let bytes =
            serde_json::to_vec(state).map_err(|e| EsError::IncompatibleState(e.to_string()))?;
        self.dyn_mut().set_state_bytes(&bytes)
    }
}

/// Everything a pickle holds.
#[derive(Serialize, Deserialize)]
struct Saved {
    format: u32,
    cfg: R1esConfig,
    /// RPSA's settings when it is on.
    #[serde(default)]
    rpsa: Option<RpsaConfig>,
    x0: Vec<f64>,
    sigma0: f64,
    /// The strategy's state as its checkpoint JSON.
    state: serde_json::Value,
    stop: StopOptions,
    threads: Option<usize>,
    evaluations: u64,
    /// `inf` before the first evaluation; non-finite values are strings
    /// ([`rpsa_es::nonfinite`]).
    #[serde(with = "rpsa_es::nonfinite")]
    best_f: f64,
    best_x: Vec<f64>,
    asked: bool,
}

const SAVE_FORMAT: u32 = 2;

/// Populations of at least this many coordinates (λ n) are sampled and told
/// with the GIL released.
pub(crate) const PARALLEL_COORDS: usize = 1 << 16;

/// R1-ES (Li & Zhang 2018) with optional RPSA population-size control, ask/tell
/// in pycma's style. See `rpsa/__init__.py` for the user-facing docstring.
#[pyclass(module = "rpsa._core", name = "R1ES", subclass)]
pub struct PyR1es {
    es: Es,
    x0: Vec<f64>,
    sigma0: f64,
    threads: Option<usize>,
    progress: Progress,
    asked: bool,
}

pub(crate) fn rpsa_config(rpsa: &Bound<'_, PyAny>) -> PyResult<Option<RpsaConfig>> {
    if rpsa.is_none() {
        return Ok(None);
    }
    if let Ok(b) = rpsa.extract::<bool>() {
        return Ok(b.then(RpsaConfig::default));
    }
    let json = to_json(rpsa, "rpsa")?;
    if !json.is_object() {
        return Err(value_err(format!(
            "rpsa = {rpsa}: expected False, True or a dict of RPSA parameters \
             (c_lambda, r_star, d_lambda, lambda_min, lambda_max, sign)"
        )));
    }
    serde_json::from_value(json)
        .map(Some)
        .map_err(|e| value_err(format!("rpsa: {e}")))
}

impl PyR1es {
    fn saved(&self) -> PyResult<Saved> {
        Ok(Saved {
            format: SAVE_FORMAT,
            cfg: self.es.config().clone(),
            rpsa: self.es.rpsa().cloned(),
            x0: self.x0.clone(),
            sigma0: self.sigma0,
            state: self.es.state().map_err(es_err)?,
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
                "R1ES state of format {}, this rpsa reads format {SAVE_FORMAT}",
                s.format
            )));
        }
        let mut es = Es::new(s.cfg, s.rpsa, s.x0.clone(), s.sigma0).map_err(es_err)?;
        es.set_state(&s.state).map_err(es_err)?;
        es.set_threads(s.threads);
        Ok(Self {
            es,
            x0: s.x0,
            sigma0: s.sigma0,
            threads: s.threads,
            progress: Progress {
                stop: s.stop,
                evaluations: s.evaluations,
                best_f: s.best_f,
                best_x: s.best_x,
            },
            asked: s.asked,
        })
    }
}

#[pymethods]
impl PyR1es {
    #[new]
    #[pyo3(signature = (x0, sigma0, popsize=None, rpsa=None, seed=0, f0=None, options=None))]
    fn new(
        x0: &Bound<'_, PyAny>,
        sigma0: f64,
        popsize: Option<usize>,
        rpsa: Option<&Bound<'_, PyAny>>,
        seed: u64,
        f0: Option<f64>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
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
        let opts: Options = match options {
            None => Options::default(),
            Some(d) => serde_json::from_value(to_json(d.as_any(), "options")?)
                .map_err(|e| value_err(format!("options: {e}")))?,
        };
        let rpsa = match rpsa {
            Some(r) => rpsa_config(r)?,
            None => None,
        };
        let d = R1esConfig::default();
        let cfg = R1esConfig {
            seed,
            lambda: popsize,
            c_cov: opts.c_cov,
            c: opts.c,
            c_s: opts.c_s.unwrap_or(d.c_s),
            q_star: opts.q_star.unwrap_or(d.q_star),
            d_sigma: opts.d_sigma.unwrap_or(d.d_sigma),
            weights: opts.weights.unwrap_or(d.weights),
            ..d
        };
        let mut es = Es::new(cfg, rpsa, x0.clone(), sigma0).map_err(es_err)?;
        es.set_threads(opts.threads);
        let stop = StopOptions {
            ftarget: opts.ftarget,
            maxfevals: opts.maxfevals,
            maxiter: opts.maxiter,
            tolsigma: Some(opts.tolsigma.unwrap_or(1e-12)),
        };
        let mut me = Self {
            es,
            x0: x0.clone(),
            sigma0,
            threads: opts.threads,
            progress: Progress::new(stop),
            asked: false,
        };
        if let Some(f) = f0 {
            if f.is_nan() {
                return Err(value_err(
                    "f0 is NaN; give the fitness of x0 or leave f0 out",
                ));
            }
            me.es.tell_initial_fitness(f);
            me.progress.record(f, &x0);
        }
        Ok(me)
    }

    /// The population of the current generation, a new (λ, n) float64 array.
    #[pyo3(signature = (number=None))]
    fn ask<'py>(
        &mut self,
        py: Python<'py>,
        number: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let lambda = self.es.lambda();
        if let Some(k) = number
            && k != lambda
        {
            return Err(value_err(format!(
                "ask(number={k}): R1-ES samples exactly popsize = {lambda} solutions per \
                 generation; call ask() without number"
            )));
        }
        let n = self.es.dim();
        let out = unsafe { PyArray2::<f64>::new(py, [lambda, n], false) };
        // SAFETY: `out` was just created, is C-contiguous and not shared yet.
        let rows = unsafe { out.as_slice_mut()? };
        let es = &self.es;
        if lambda * n >= PARALLEL_COORDS {
            // Sampling straight into NumPy's buffer, with the GIL released.
            py.allow_threads(|| es.ask_into(rows)).map_err(es_err)?;
        } else {
            es.ask_into(rows).map_err(es_err)?;
        }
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
        if !self.asked {
            return Err(value_err(format!(
                "tell() without a preceding ask() for generation {}",
                self.es.generation()
            )));
        }
        let lambda = self.es.lambda();
        let n = self.es.dim();
        // The rows are used as given (pycma's tell(solutions, f)): an
        // unchanged array is the population asked, a changed row enters as it is.
        let told = Told::check(solutions, function_values, lambda, n)?;
        let (x, fitness) = (told.rows()?, &told.fitness);
        let es = &mut self.es;
        if lambda * n >= PARALLEL_COORDS {
            py.allow_threads(|| es.tell_population(x, fitness))
                .map_err(es_err)?;
        } else {
            es.tell_population(x, fitness).map_err(es_err)?;
        }
        self.asked = false;
        for (i, &f) in fitness.iter().enumerate() {
            self.progress.record(f, &x[i * n..(i + 1) * n]);
        }
        Ok(())
    }

    /// The stopping criteria met, as a dict name -> value (empty: go on).
    fn stop<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.progress
            .stop_dict(py, self.es.generation(), self.es.sigma())
    }

    /// (xbest, fbest, evaluations, iterations, xfavorite, sigma, popsize).
    #[getter]
    fn result_tuple<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        self.progress.result_tuple(py, self.es.dyn_ref())
    }

    /// The mean m of the search distribution (a copy).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        to_array(py, self.es.mean())
    }

    /// The step size σ.
    #[getter]
    fn sigma(&self) -> f64 {
        self.es.sigma()
    }

    /// λ of the next `ask()` (changes under RPSA).
    #[getter]
    fn popsize(&self) -> usize {
        self.es.lambda()
    }

    /// Dimension n.
    #[getter]
    fn dim(&self) -> usize {
        self.es.dim()
    }

    /// The seed of every random draw (the one given, or the one drawn for
    /// `seed=None`).
    #[getter]
    fn seed(&self) -> u64 {
        self.es.config().seed
    }

    /// Generations told (pycma's `countiter`).
    #[getter]
    fn countiter(&self) -> u64 {
        self.es.generation()
    }

    /// Evaluations told, f0 included (pycma's `countevals`).
    #[getter]
    fn countevals(&self) -> u64 {
        self.progress.evaluations
    }

    /// The evolution path p (the principal search direction; a copy).
    #[getter]
    fn path<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        to_array(py, self.es.path())
    }

    /// The whole state as JSON text (`R1ES._from_json` restores it).
    fn _to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.saved()?).map_err(|e| value_err(e.to_string()))
    }

    #[staticmethod]
    fn _from_json(text: &str) -> PyResult<Self> {
        let s: Saved =
            serde_json::from_str(text).map_err(|e| value_err(format!("not an R1ES state: {e}")))?;
        Self::from_saved(s)
    }

    fn __getstate__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let text = self._to_json()?;
        Ok(PyBytes::new(py, text.as_bytes()))
    }

    fn __setstate__(&mut self, state: &Bound<'_, PyBytes>) -> PyResult<()> {
        let text = std::str::from_utf8(state.as_bytes())
            .map_err(|_| value_err("R1ES pickle state is not UTF-8"))?;
        *self = Self::_from_json(text)?;
        Ok(())
    }

    /// Arguments for `__new__` when unpickling (the state follows).
    fn __getnewargs__(&self) -> (Vec<f64>, f64) {
        (self.x0.clone(), self.sigma0)
    }

    fn __repr__(&self) -> String {
        format!(
            "R1ES(n={}, popsize={}, sigma={:.6e}, countiter={}, countevals={}, rpsa={})",
            self.es.dim(),
            self.es.lambda(),
            self.es.sigma(),
            self.es.generation(),
            self.progress.evaluations,
            self.es.rpsa().is_some()
        )
    }
}

/// Values of the test function `name` (sphere, ellipsoid, rosenbrock, cigar,
/// discus: `rpsa es --fn`) at each row of `x` ((λ, n) -> (λ,), (n,) -> float).
#[pyfunction]
fn test_function<'py>(
    py: Python<'py>,
    name: &str,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let f: rpsa_es::functions::TestFunction = name.parse().map_err(es_err)?;
    let shape = shape_of(x)?;
    let v = to_vec(x, "x")?;
    match shape.as_slice() {
        [n] => {
            let p = rpsa_es::functions::Problem::new(f, *n);
            Ok(p.eval(&v).into_pyobject(py)?.into_any())
        }
        [_, n] if *n > 0 => {
            let p = rpsa_es::functions::Problem::new(f, *n);
            let out: Vec<f64> = v.chunks_exact(*n).map(|r| p.eval(r)).collect();
            Ok(to_array(py, &out).into_any())
        }
        _ => Err(value_err(format!(
            "x has shape {shape:?}; expected (n,) or (λ, n)"
        ))),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyR1es>()?;
    m.add_function(wrap_pyfunction!(test_function, m)?)?;
    Ok(())
}
