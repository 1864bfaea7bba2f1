//! A Python `gymnasium.Env` as an [`rpsa_envs::Env`]: the trainer's
//! environment when `rpsa.train(env=callable)`.
//!
//! Every call takes the GIL for the one Python call it makes (`reset(seed=)`
//! or `step(action)`), so the trainer, running with the GIL released, steps
//! it like a built-in task, one episode at a time (the run has one rollout
//! worker, see `Trainer::create_with_envs`). The first Python exception is
//! kept in [`ErrorSlot`] and re-raised, as it was, by `rpsa.train`.

use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rpsa_core::Rng;
use rpsa_envs::{BoxSpace, Env, EnvError, EnvState, Info, Step, check_action};

/// The first Python exception raised inside the trainer.
pub type ErrorSlot = Arc<Mutex<Option<PyErr>>>;

pub struct ForeignEnv {
    obj: Py<PyAny>,
    label: String,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    max_steps: Option<usize>,
    errors: ErrorSlot,
    /// Set when `reset` (which cannot fail in the trait) raised: the next
    /// `step` returns the error.
    broken: Option<String>,
}

impl ForeignEnv {
    /// `spec` is what `rpsa._foreign.inspect_env` returned for the env: a tuple
    /// (env, label, obs_low, obs_high, act_low, act_high, max_episode_steps).
    pub fn from_spec(spec: &Bound<'_, PyAny>, errors: ErrorSlot) -> PyResult<Self> {
        let t = spec.downcast::<PyTuple>()?;
        let vec = |i: usize| -> PyResult<Vec<f64>> {
            crate::convert::to_vec(&t.get_item(i)?, "space bound")
        };
        Ok(Self {
            obj: t.get_item(0)?.unbind(),
            label: t.get_item(1)?.extract()?,
            obs_space: BoxSpace::new(vec(2)?, vec(3)?),
            act_space: BoxSpace::new(vec(4)?, vec(5)?),
            max_steps: t.get_item(6)?.extract()?,
            errors,
            broken: None,
        })
    }

    fn fail(&self, py: Python<'_>, e: PyErr, during: &str) -> EnvError {
        let message = format!("{during} raised {}", e.value(py));
        let mut slot = self.errors.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(e);
        }
        EnvError::Foreign {
            env: self.label.clone(),
            message,
        }
    }

    fn obs_vec(&self, obs: &Bound<'_, PyAny>, during: &str) -> PyResult<Vec<f64>> {
        let v = match obs.extract::<PyReadonlyArray1<'_, f64>>() {
            Ok(a) => match a.as_slice() {
                Ok(s) => s.to_vec(),
                Err(_) => a.as_array().iter().copied().collect(),
            },
            Err(_) => crate::convert::to_vec(obs, "observation")?,
        };
        if v.len() != self.obs_space.dim() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "{}: {during} returned an observation of {} values; the observation space has {}",
                self.label,
                v.len(),
                self.obs_space.dim()
            )));
        }
        Ok(v)
    }

    fn py_reset(&self, py: Python<'_>, seed: u64) -> PyResult<Vec<f64>> {
        let kwargs = PyDict::new(py);
        kwargs.set_item("seed", seed)?;
        let out = self.obj.bind(py).call_method("reset", (), Some(&kwargs))?;
        let t = out.downcast::<PyTuple>().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "{}: reset() returned {}, not the tuple (obs, info)",
                self.label,
                out.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ))
        })?;
        self.obs_vec(&t.get_item(0)?, "reset()")
    }

    fn py_step(&self, py: Python<'_>, action: &[f64]) -> PyResult<Step> {
        let a = PyArray1::from_slice(py, action);
        let out = self.obj.bind(py).call_method1("step", (a,))?;
        let t = out.downcast::<PyTuple>().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "{}: step() returned a {}, not the tuple (obs, reward, terminated, truncated, info)",
                self.label,
                out.get_type().name().map(|n| n.to_string()).unwrap_or_default()
            ))
        })?;
        if t.len() != 5 {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "{}: step() returned {} values, not (obs, reward, terminated, truncated, info)",
                self.label,
                t.len()
            )));
        }
        let obs = self.obs_vec(&t.get_item(0)?, "step()")?;
        let reward: f64 = t.get_item(1)?.extract()?;
        let terminated = t.get_item(2)?.is_truthy()?;
        let truncated = t.get_item(3)?.is_truthy()?;
        Ok(Step {
            obs,
            reward,
            terminated,
            truncated,
            info: Info::default(),
        })
    }
}

impl Env for ForeignEnv {
    fn id(&self) -> &str {
        &self.label
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    fn reset_with(&mut self, rng: &mut Rng) -> Vec<f64> {
        use rand::RngCore;
        let seed = rng.next_u64();
        self.reset(seed)
    }
    /// Gymnasium's `env.reset(seed=seed)`.
    fn reset(&mut self, seed: u64) -> Vec<f64> {
        let r = Python::with_gil(|py| {
            self.py_reset(py, seed)
                .map_err(|e| self.fail(py, e, "reset()"))
        });
        match r {
            Ok(obs) => {
                self.broken = None;
                obs
            }
            Err(e) => {
                self.broken = Some(e.to_string());
                vec![f64::NAN; self.obs_space.dim()]
            }
        }
    }
    fn reset_to_state(&mut self, _state: &EnvState) -> Result<Vec<f64>, EnvError> {
        Err(EnvError::Foreign {
            env: self.label.clone(),
            message: "a Python environment cannot be reset to a state".into(),
        })
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        if let Some(m) = &self.broken {
            return Err(EnvError::Foreign {
                env: self.label.clone(),
                message: m.clone(),
            });
        }
        check_action(&self.label, &self.act_space, action)?;
        Python::with_gil(|py| {
            self.py_step(py, action)
                .map_err(|e| self.fail(py, e, "step()"))
        })
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.max_steps
    }
}
