//! Replaying a trajectory from a given state (`rpsa env replay`, and the
//! Gymnasium conformance tests).
//!
//! The input is JSON: `{"env": "Hopper-v5", "kwargs": {}, "qpos": [...],
//! "qvel": [...], "actions": [[...], ...]}`; classic control has `"state"`
//! instead of qpos/qvel; optional `"max_episode_steps"` (Gymnasium's
//! `gym.make(id, max_episode_steps=N)`) and `"ignore_termination"`. Other
//! fields (the reference outputs of `scripts/reference/gymnasium`) are ignored.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::env::{EnvState, Info};
use crate::kwargs::Kwargs;
use crate::{EnvError, make};

/// What a replay file holds.
#[derive(Debug, Clone, Deserialize)]
pub struct ReplayInput {
    pub env: String,
    #[serde(default)]
    pub kwargs: Map<String, Value>,
    #[serde(default)]
    pub max_episode_steps: Option<usize>,
    #[serde(default)]
    pub ignore_termination: bool,
    #[serde(default)]
    pub qpos: Option<Vec<f64>>,
    #[serde(default)]
    pub qvel: Option<Vec<f64>>,
    #[serde(default)]
    pub state: Option<Vec<f64>>,
    pub actions: Vec<Vec<f64>>,
}

impl ReplayInput {
    /// Parses a replay file's text.
    pub fn from_json(text: &str) -> Result<Self, EnvError> {
        serde_json::from_str(text).map_err(|e| EnvError::BadReplay(e.to_string()))
    }

    /// The initial state: qpos/qvel, or state.
    pub fn initial_state(&self) -> Result<EnvState, EnvError> {
        match (&self.qpos, &self.qvel, &self.state) {
            (Some(qpos), Some(qvel), None) => Ok(EnvState::Mujoco {
                qpos: qpos.clone(),
                qvel: qvel.clone(),
            }),
            (None, None, Some(s)) => Ok(EnvState::Classic(s.clone())),
            _ => Err(EnvError::BadReplay(
                "give either \"qpos\" and \"qvel\" (MuJoCo tasks) or \"state\" (classic control)"
                    .into(),
            )),
        }
    }
}

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// Keep stepping after a terminated or truncated step (the input's
    /// `ignore_termination` also turns this on).
    pub ignore_termination: bool,
    /// Replaces the input's and the registered time limit.
    pub max_episode_steps: Option<usize>,
}

/// One replayed step, as `rpsa env replay` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayStep {
    pub t: usize,
    pub obs: Vec<f64>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: Info,
}

/// A replayed trajectory.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The observation after restoring the initial state.
    pub reset_obs: Vec<f64>,
    /// Gymnasium's reset info for that state.
    pub reset_info: Info,
    pub steps: Vec<ReplayStep>,
}

/// Makes the environment (`make(env, kwargs, max_episode_steps)`), restores
/// the initial state and applies the actions; stops after the first
/// terminated or truncated step unless told to ignore termination.
pub fn replay(input: &ReplayInput, opts: &ReplayOptions) -> Result<Replay, EnvError> {
    let kwargs = Kwargs(input.kwargs.clone());
    let max_steps = opts.max_episode_steps.or(input.max_episode_steps);
    let ignore = opts.ignore_termination || input.ignore_termination;
    let mut env = make(&input.env, &kwargs, max_steps)?;
    let reset_obs = env.reset_to_state(&input.initial_state()?)?;
    let reset_info = env.reset_info();
    let mut steps = Vec::with_capacity(input.actions.len());
    for (t, action) in input.actions.iter().enumerate() {
        let s = env.step(action)?;
        let done = s.terminated || s.truncated;
        steps.push(ReplayStep {
            t,
            obs: s.obs,
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            info: s.info,
        });
        if done && !ignore {
            break;
        }
    }
    Ok(Replay {
        reset_obs,
        reset_info,
        steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replays_pendulum_and_stops_at_truncation() {
        let text = r#"{"env": "Pendulum-v1", "max_episode_steps": 3, "state": [0.5, 0.0],
                       "actions": [[0.0], [1.0], [-1.0], [2.0], [0.5]]}"#;
        let input = ReplayInput::from_json(text).unwrap();
        let r = replay(&input, &ReplayOptions::default()).unwrap();
        assert_eq!(r.steps.len(), 3);
        assert!(r.steps[2].truncated);
        let r = replay(
            &input,
            &ReplayOptions {
                ignore_termination: true,
                max_episode_steps: None,
            },
        )
        .unwrap();
        assert_eq!(r.steps.len(), 5);
        let r = replay(
            &input,
            &ReplayOptions {
                ignore_termination: false,
                max_episode_steps: Some(4),
            },
        )
        .unwrap();
        assert_eq!(r.steps.len(), 4);
        let line = serde_json::to_string(&r.steps[0]).unwrap();
        assert!(line.starts_with(r#"{"t":0,"obs":["#), "{line}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let no_state = r#"{"env": "Pendulum-v1", "actions": []}"#;
        let input = ReplayInput::from_json(no_state).unwrap();
        assert!(matches!(
            replay(&input, &ReplayOptions::default()),
            Err(EnvError::BadReplay(_))
        ));
        assert!(ReplayInput::from_json("{").is_err());
        let bad_action = r#"{"env": "Pendulum-v1", "state": [0, 0], "actions": [[1, 2]]}"#;
        let input = ReplayInput::from_json(bad_action).unwrap();
        assert!(matches!(
            replay(&input, &ReplayOptions::default()),
            Err(EnvError::ActionDim { .. })
        ));
        let unknown = r#"{"env": "Nope-v0", "state": [0, 0], "actions": []}"#;
        let input = ReplayInput::from_json(unknown).unwrap();
        assert!(matches!(
            replay(&input, &ReplayOptions::default()),
            Err(EnvError::UnknownEnv { .. })
        ));
    }
}
