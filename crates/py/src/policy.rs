//! `rpsa.Policy`: a trained deterministic policy from a run directory or an
//! exported safetensors file, acting from NumPy with the same code as `rpsa
//! eval` (`rpsa_agents::FlatPolicy`), and giving its tensors in PyTorch's
//! layout (`state_dict`) or writing them as safetensors or ONNX.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::errors::value_err;
use crate::train::load_trainer;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rpsa_agents::{FlatPolicy, RlError, export};

fn rl_err(e: RlError) -> PyErr {
    value_err(e.to_string())
}

#[pyclass(module = "rpsa._core", name = "Policy", frozen)]
pub struct Policy {
    policy: FlatPolicy,
    /// The policy's description (run, algorithm, policy name, steps...).
    meta: BTreeMap<String, String>,
}

#[pymethods]
impl Policy {
    /// The policy `name` ("es_mean", "sac", "td3"; None: the one the run's
    /// last evaluation chose) of the run in `dir`. A run on a Python
    /// environment needs `make_env_spec`, as `resume` does.
    #[staticmethod]
    #[pyo3(signature = (dir, name=None, make_env_spec=None))]
    fn from_run(
        py: Python<'_>,
        dir: PathBuf,
        name: Option<String>,
        make_env_spec: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        let (trainer, _) = load_trainer(py, &dir, make_env_spec)?;
        // Asking for a policy the run does not hold is a bad argument.
        let (name, policy) = trainer
            .policy(name.as_deref())
            .map_err(|e| value_err(e.to_string()))?;
        let meta = trainer.policy_description(&name);
        Ok(Self { policy, meta })
    }

    /// A policy file written by `rpsa export` or `Policy.save` (safetensors).
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let bytes = std::fs::read(&path).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", path.display()))
        })?;
        let (policy, mut meta) = export::from_safetensors(&bytes)
            .map_err(|e| value_err(format!("{}: {e}", path.display())))?;
        // Keep the caller's description only; the layout is the policy's own.
        meta.retain(|k, _| !export::RESERVED_KEYS.contains(&k.as_str()));
        Ok(Self { policy, meta })
    }

    /// Actions for a batch of observations, `[batch, obs_dim]` float64 ->
    /// `[batch, act_dim]` float64 (environment scale).
    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let l = self.policy.layout();
        let shape = obs.shape();
        if shape[1] != l.obs_dim {
            return Err(value_err(format!(
                "observations of width {}; this policy takes {}",
                shape[1], l.obs_dim
            )));
        }
        let obs = obs.as_array();
        let mut out = vec![0.0f64; shape[0] * l.act_dim];
        let mut row = vec![0.0f64; l.obs_dim];
        for (i, a) in out.chunks_exact_mut(l.act_dim).enumerate() {
            for (r, v) in row.iter_mut().zip(obs.row(i)) {
                *r = *v;
            }
            if let Some(j) = row.iter().position(|x| !x.is_finite()) {
                return Err(value_err(format!(
                    "observation {i} has a non-finite value {} at index {j}",
                    row[j]
                )));
            }
            self.policy.act(&row, a).map_err(rl_err)?;
        }
        let arr = PyArray1::from_vec(py, out);
        arr.reshape([shape[0], l.act_dim])
    }

    /// The tensors in PyTorch's layout (`torch.nn.Linear` weights `[out,
    /// in]`), float32: `trunk.{k}.weight`, `trunk.{k}.bias`, `mean.weight`,
    /// `mean.bias`.
    fn state_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for t in export::torch_tensors(&self.policy) {
            let a = PyArray1::from_vec(py, t.data).reshape(t.shape)?;
            d.set_item(t.name, a)?;
        }
        Ok(d)
    }

    /// Writes the policy to `path` as `format` ("safetensors" or "onnx"),
    /// atomically.
    #[pyo3(signature = (path, format="safetensors"))]
    fn save(&self, path: PathBuf, format: &str) -> PyResult<()> {
        let bytes = export::encode(&self.policy, format, &self.meta).map_err(rl_err)?;
        rpsa_core::fsio::atomic_write(&path, &bytes)
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.layout().obs_dim
    }
    #[getter]
    fn act_dim(&self) -> usize {
        self.policy.layout().act_dim
    }
    #[getter]
    fn hidden(&self) -> Vec<usize> {
        self.policy.layout().hidden.clone()
    }
    #[getter]
    fn act_low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.policy.layout().act_low)
    }
    #[getter]
    fn act_high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.policy.layout().act_high)
    }
    /// What the policy is: its name ("es_mean", "sac", "td3"), the run's
    /// algorithm, environment, seed and steps (strings).
    #[getter]
    fn metadata(&self) -> BTreeMap<String, String> {
        self.meta.clone()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Policy>()?;
    Ok(())
}
