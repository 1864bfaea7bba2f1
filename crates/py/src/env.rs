//! `rpsa._core.Env`: one environment of `rpsa-envs` (`make(id, kwargs,
//! max_episode_steps)`), stepped from Python. `rpsa/envs.py` wraps it as a
//! `gymnasium.Env` (spaces, seeding, dtypes).

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rpsa_envs::{ActionDtype, Env, EnvState, Info, InfoValue, Kwargs, make};

use crate::convert::{to_array, to_json, to_vec};
use crate::errors::{env_err, value_err};

#[pyclass(module = "rpsa._core", name = "Env")]
pub struct PyEnv {
    /// Behind a mutex only to make the class `Sync`, as pyo3 wants: every
    /// method takes `&mut self` (pyo3's borrow check), so `get_mut` never locks.
    env: std::sync::Mutex<Box<dyn Env>>,
}

impl PyEnv {
    fn env(&self) -> std::sync::MutexGuard<'_, Box<dyn Env>> {
        self.env.lock().unwrap_or_else(|p| p.into_inner())
    }
    fn env_mut(&mut self) -> &mut Box<dyn Env> {
        self.env.get_mut().unwrap_or_else(|p| p.into_inner())
    }
}

fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in &info.items {
        match v {
            InfoValue::Scalar(x) => d.set_item(*k, *x)?,
            InfoValue::Vector(x) => d.set_item(*k, to_array(py, x))?,
        }
    }
    Ok(d)
}

/// Gymnasium's class names of the tasks whose observations are float32.
const FLOAT32_OBS: &[&str] = &["Pendulum-v1", "MountainCarContinuous-v0"];

#[pymethods]
impl PyEnv {
    #[new]
    #[pyo3(signature = (id, kwargs=None, max_episode_steps=None))]
    fn new(
        id: &str,
        kwargs: Option<&Bound<'_, PyDict>>,
        max_episode_steps: Option<usize>,
    ) -> PyResult<Self> {
        let kw = match kwargs {
            None => Kwargs::default(),
            Some(d) => match to_json(d.as_any(), "kwargs")? {
                serde_json::Value::Object(m) => Kwargs(m),
                _ => unreachable!("a dict converts to a JSON object"),
            },
        };
        if max_episode_steps == Some(0) {
            return Err(value_err("max_episode_steps = 0; allowed: >= 1 or None"));
        }
        let env = make(id, &kw, max_episode_steps).map_err(env_err)?;
        Ok(Self {
            env: std::sync::Mutex::new(env),
        })
    }

    #[getter]
    fn id(&self) -> String {
        self.env().id().to_string()
    }

    #[getter]
    fn obs_low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array(py, &self.env().observation_space().low)
    }

    #[getter]
    fn obs_high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array(py, &self.env().observation_space().high)
    }

    #[getter]
    fn act_low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array(py, &self.env().action_space().low)
    }

    #[getter]
    fn act_high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array(py, &self.env().action_space().high)
    }

    /// Gymnasium's observation dtype for this task: "float32" or "float64".
    #[getter]
    fn obs_dtype(&self) -> &'static str {
        if FLOAT32_OBS.contains(&self.env().id()) {
            "float32"
        } else {
            "float64"
        }
    }

    /// Simulated seconds per step (MuJoCo tasks: `timestep * frame_skip`);
    /// `None` for classic control.
    #[getter]
    fn dt(&self) -> Option<f64> {
        self.env().dt()
    }

    /// The current state: `(qpos, qvel)` for the MuJoCo tasks, `(state, None)`
    /// for classic control (the vector `set_state` takes).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let (a, b) = match self.env().state() {
            Some(EnvState::Mujoco { qpos, qvel }) => (
                to_array(py, &qpos).into_any(),
                to_array(py, &qvel).into_any(),
            ),
            Some(EnvState::Classic(s)) => (to_array(py, &s).into_any(), py.None().into_bound(py)),
            None => return Err(value_err("this environment does not expose its state")),
        };
        PyTuple::new(py, [a, b])
    }

    #[getter]
    fn max_episode_steps(&self) -> Option<usize> {
        self.env().max_episode_steps()
    }

    /// Starts an episode from `seed` (the reset noise of `rpsa-envs`'s stream
    /// of that seed); returns (obs, info).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyTuple>> {
        let obs = self.env_mut().reset(seed);
        let info = info_dict(py, &self.env_mut().reset_info())?;
        PyTuple::new(py, [to_array(py, &obs).into_any(), info.into_any()])
    }

    /// Applies `action`; returns (obs, reward, terminated, truncated, info).
    /// `float32=True`: the action is a float32 array, and the terms
    /// Gymnasium computes in the action's dtype (control costs, Pendulum's
    /// torque) are computed in float32, with NumPy's summation order.
    #[pyo3(signature = (action, float32=false))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        float32: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let a = to_vec(action, "action")?;
        let dtype = if float32 {
            ActionDtype::F32
        } else {
            ActionDtype::F64
        };
        let s = self.env_mut().step_as(&a, dtype).map_err(env_err)?;
        PyTuple::new(
            py,
            [
                to_array(py, &s.obs).into_any(),
                s.reward.into_pyobject(py)?.into_any(),
                pyo3::types::PyBool::new(py, s.terminated)
                    .to_owned()
                    .into_any(),
                pyo3::types::PyBool::new(py, s.truncated)
                    .to_owned()
                    .into_any(),
                info_dict(py, &s.info)?.into_any(),
            ],
        )
    }

    /// MuJoCo tasks: Gymnasium's `set_state(qpos, qvel)` (then `mj_forward`);
    /// returns the observation. Classic control: `set_state(state)` with the
    /// state vector Gymnasium stores (Pendulum [θ, θ̇], MountainCar [x, v]).
    /// Restarts the time limit's count.
    #[pyo3(signature = (qpos, qvel=None))]
    fn set_state<'py>(
        &mut self,
        py: Python<'py>,
        qpos: &Bound<'py, PyAny>,
        qvel: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let state = match qvel {
            Some(v) => EnvState::Mujoco {
                qpos: to_vec(qpos, "qpos")?,
                qvel: to_vec(v, "qvel")?,
            },
            None => EnvState::Classic(to_vec(qpos, "state")?),
        };
        let obs = self.env_mut().reset_to_state(&state).map_err(env_err)?;
        Ok(to_array(py, &obs))
    }

    fn __repr__(&self) -> String {
        format!("rpsa._core.Env({:?})", self.env().id())
    }
}

/// The IDs of the built-in tasks with their spaces' sizes and time limits:
/// a list of (id, obs_dim, act_dim, max_episode_steps).
#[pyfunction]
fn env_ids() -> Vec<(String, usize)> {
    rpsa_envs::registry()
        .iter()
        .map(|r| (r.id.to_string(), r.max_episode_steps))
        .collect()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    m.add_function(wrap_pyfunction!(env_ids, m)?)?;
    Ok(())
}
