//! The [`Env`] trait: Gymnasium's `reset`/`step` semantics.

use rpsa_core::Rng;
use serde::{Deserialize, Serialize};

use crate::EnvError;
use crate::numpy::ActionDtype;

/// A box `[low, high]` of `f64` vectors (Gymnasium's `spaces.Box`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpace {
    pub low: Vec<f64>,
    pub high: Vec<f64>,
}

impl BoxSpace {
    pub fn new(low: Vec<f64>, high: Vec<f64>) -> Self {
        assert_eq!(low.len(), high.len(), "BoxSpace bounds of unequal length");
        Self { low, high }
    }

    /// The same bounds in every coordinate.
    pub fn uniform(dim: usize, low: f64, high: f64) -> Self {
        Self {
            low: vec![low; dim],
            high: vec![high; dim],
        }
    }

    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Clips `x` into the box, coordinate by coordinate.
    pub fn clip(&self, x: &mut [f64]) {
        for ((v, lo), hi) in x.iter_mut().zip(&self.low).zip(&self.high) {
            *v = v.clamp(*lo, *hi);
        }
    }
}

/// A value in an [`Info`] record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InfoValue {
    Scalar(f64),
    Vector(Vec<f64>),
}

/// The `info` dict of a step: named reward components and positions, in the
/// order Gymnasium reports them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Info {
    pub items: Vec<(&'static str, InfoValue)>,
}

impl Info {
    /// An empty record with room for `n` entries (one allocation per step).
    pub fn with_capacity(n: usize) -> Self {
        Self {
            items: Vec::with_capacity(n),
        }
    }

    pub fn push(&mut self, key: &'static str, value: f64) {
        self.items.push((key, InfoValue::Scalar(value)));
    }

    pub fn push_vec(&mut self, key: &'static str, value: Vec<f64>) {
        self.items.push((key, InfoValue::Vector(value)));
    }

    /// The scalar `key`, if present.
    pub fn get(&self, key: &str) -> Option<f64> {
        self.items.iter().find_map(|(k, v)| match v {
            InfoValue::Scalar(x) if *k == key => Some(*x),
            _ => None,
        })
    }

    pub fn get_value(&self, key: &str) -> Option<&InfoValue> {
        self.items.iter().find(|(k, _)| *k == key).map(|(_, v)| v)
    }
}

impl Serialize for Info {
    /// A JSON object, keys in Gymnasium's order.
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.items.len()))?;
        for (k, v) in &self.items {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

/// The outcome of one `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub obs: Vec<f64>,
    pub reward: f64,
    /// The episode reached a terminal state of the MDP: do not bootstrap.
    pub terminated: bool,
    /// The episode was cut (time limit): bootstrap from `obs`.
    pub truncated: bool,
    pub info: Info,
}

/// A state to restore an environment to (for replaying reference trajectories).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EnvState {
    /// MuJoCo tasks: generalised positions and velocities.
    Mujoco { qpos: Vec<f64>, qvel: Vec<f64> },
    /// Classic control: the environment's state vector as Gymnasium stores it.
    Classic(Vec<f64>),
}

/// An environment with Gymnasium's semantics.
///
/// `reset` must be called before the first `step` and after every step that
/// returned `terminated` or `truncated`.
pub trait Env: Send {
    /// The Gymnasium ID, e.g. `"Hopper-v5"`.
    fn id(&self) -> &str;
    fn observation_space(&self) -> &BoxSpace;
    fn action_space(&self) -> &BoxSpace;
    /// Starts an episode with reset noise drawn from `rng`; returns the first observation.
    fn reset_with(&mut self, rng: &mut Rng) -> Vec<f64>;
    /// Starts an episode from `seed` (Gymnasium's `reset(seed=...)`): the reset
    /// noise comes from the stream `(seed, ENV_RESET)`.
    fn reset(&mut self, seed: u64) -> Vec<f64> {
        let mut rng = rpsa_core::derive_rng(seed, &[rpsa_core::rng::streams::ENV_RESET]);
        self.reset_with(&mut rng)
    }
    /// Starts an episode from an explicit state; returns its observation.
    fn reset_to_state(&mut self, state: &EnvState) -> Result<Vec<f64>, EnvError>;
    /// Applies `action`. Wrong length or non-finite entries are errors.
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError>;
    /// [`Env::step`] for an action the caller holds as `dtype` (its values
    /// converted to f64 exactly): the terms Gymnasium computes in the
    /// action's dtype are computed in it ([`ActionDtype`]). `step(a)` is
    /// `step_as(a, ActionDtype::F64)`. The default ignores `dtype`, which is
    /// right for an environment with no such terms.
    fn step_as(&mut self, action: &[f64], dtype: ActionDtype) -> Result<Step, EnvError> {
        let _ = dtype;
        self.step(action)
    }
    /// The time limit the environment was made with (`None`: unlimited).
    fn max_episode_steps(&self) -> Option<usize> {
        None
    }
    /// The current state, as [`Env::reset_to_state`] takes it (`None` for
    /// an environment that does not expose one).
    fn state(&self) -> Option<EnvState> {
        None
    }
    /// Simulated seconds per step (Gymnasium's `dt` of the MuJoCo tasks,
    /// `timestep * frame_skip`); `None` where Gymnasium has none.
    fn dt(&self) -> Option<f64> {
        None
    }
    /// The `info` Gymnasium's `reset` returns with the observation (e.g.
    /// `x_position` for the locomotion tasks), for the state after the last
    /// `reset*` call. Empty where Gymnasium returns `{}`.
    fn reset_info(&self) -> Info {
        Info::default()
    }
}

/// Checks an action's length and finiteness (shared by every environment).
pub fn check_action(id: &str, space: &BoxSpace, action: &[f64]) -> Result<(), EnvError> {
    if action.len() != space.dim() {
        return Err(EnvError::ActionDim {
            env: id.to_string(),
            expected: space.dim(),
            got: action.len(),
        });
    }
    if let Some(i) = action.iter().position(|a| !a.is_finite()) {
        return Err(EnvError::ActionNotFinite {
            env: id.to_string(),
            index: i,
            value: action[i],
        });
    }
    Ok(())
}

/// Gymnasium's `TimeLimit`: sets `truncated` once `max_episode_steps` steps
/// have been taken since the last reset.
pub struct TimeLimit<E> {
    inner: E,
    max_episode_steps: usize,
    elapsed: usize,
}

impl<E: Env> TimeLimit<E> {
    pub fn new(inner: E, max_episode_steps: usize) -> Self {
        Self {
            inner,
            max_episode_steps,
            elapsed: 0,
        }
    }

    pub fn inner(&self) -> &E {
        &self.inner
    }

    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Steps taken since the last reset.
    pub fn elapsed_steps(&self) -> usize {
        self.elapsed
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &BoxSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }
    fn reset_with(&mut self, rng: &mut Rng) -> Vec<f64> {
        self.elapsed = 0;
        self.inner.reset_with(rng)
    }
    fn reset_to_state(&mut self, state: &EnvState) -> Result<Vec<f64>, EnvError> {
        self.elapsed = 0;
        self.inner.reset_to_state(state)
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.step_as(action, ActionDtype::F64)
    }
    fn step_as(&mut self, action: &[f64], dtype: ActionDtype) -> Result<Step, EnvError> {
        let mut step = self.inner.step_as(action, dtype)?;
        self.elapsed += 1;
        if self.elapsed >= self.max_episode_steps {
            step.truncated = true;
        }
        Ok(step)
    }
    fn max_episode_steps(&self) -> Option<usize> {
        Some(self.max_episode_steps)
    }
    fn reset_info(&self) -> Info {
        self.inner.reset_info()
    }
    fn state(&self) -> Option<EnvState> {
        self.inner.state()
    }
    fn dt(&self) -> Option<f64> {
        self.inner.dt()
    }
}
