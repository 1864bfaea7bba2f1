//! Environments by Gymnasium ID, wrapped in the time limit Gymnasium registers.

use crate::EnvError;
use crate::classic::{MountainCarContinuous, Pendulum};
use crate::env::{Env, TimeLimit};
use crate::kwargs::Kwargs;

/// A registered environment: its ID and time limit.
#[derive(Debug, Clone, Copy)]
pub struct Registration {
    pub id: &'static str,
    pub max_episode_steps: usize,
    make: fn(&Kwargs) -> Result<Box<dyn Env>, EnvError>,
}

fn boxed<E: Env + 'static>(r: Result<E, EnvError>) -> Result<Box<dyn Env>, EnvError> {
    r.map(|e| Box::new(e) as Box<dyn Env>)
}

/// Every environment this build provides.
pub fn registry() -> Vec<Registration> {
    #[cfg_attr(not(feature = "mujoco"), allow(unused_mut))]
    let mut r = vec![
        Registration {
            id: Pendulum::ID,
            max_episode_steps: 200,
            make: |k| boxed(Pendulum::new(k)),
        },
        Registration {
            id: MountainCarContinuous::ID,
            max_episode_steps: 999,
            make: |k| boxed(MountainCarContinuous::new(k)),
        },
    ];
    #[cfg(feature = "mujoco")]
    r.extend(crate::mujoco::registrations());
    r
}

/// Gymnasium's `gym.make(id, max_episode_steps=..., **kwargs)`: the
/// environment wrapped in `TimeLimit` (the registered limit unless overridden).
pub fn make(
    id: &str,
    kwargs: &Kwargs,
    max_episode_steps: Option<usize>,
) -> Result<Box<dyn Env>, EnvError> {
    let regs = registry();
    let Some(reg) = regs.iter().find(|r| r.id == id) else {
        let available: Vec<&str> = regs.iter().map(|r| r.id).collect();
        return Err(EnvError::UnknownEnv {
            id: id.to_string(),
            available: available.join(", "),
        });
    };
    let inner = (reg.make)(kwargs)?;
    Ok(Box::new(TimeLimit::new(
        inner,
        max_episode_steps.unwrap_or(reg.max_episode_steps),
    )))
}

impl Registration {
    /// For registrations made outside this module (the MuJoCo tasks).
    pub const fn new(
        id: &'static str,
        max_episode_steps: usize,
        make: fn(&Kwargs) -> Result<Box<dyn Env>, EnvError>,
    ) -> Self {
        Self {
            id,
            max_episode_steps,
            make,
        }
    }
}

impl Env for Box<dyn Env> {
    fn id(&self) -> &str {
        (**self).id()
    }
    fn observation_space(&self) -> &crate::env::BoxSpace {
        (**self).observation_space()
    }
    fn action_space(&self) -> &crate::env::BoxSpace {
        (**self).action_space()
    }
    fn reset_with(&mut self, rng: &mut rpsa_core::Rng) -> Vec<f64> {
        (**self).reset_with(rng)
    }
    fn reset_to_state(&mut self, state: &crate::env::EnvState) -> Result<Vec<f64>, EnvError> {
        (**self).reset_to_state(state)
    }
    fn step(&mut self, action: &[f64]) -> Result<crate::env::Step, EnvError> {
        (**self).step(action)
    }
    fn step_as(
        &mut self,
        action: &[f64],
        dtype: crate::ActionDtype,
    ) -> Result<crate::env::Step, EnvError> {
        (**self).step_as(action, dtype)
    }
    fn max_episode_steps(&self) -> Option<usize> {
        (**self).max_episode_steps()
    }
    fn reset_info(&self) -> crate::env::Info {
        (**self).reset_info()
    }
    fn state(&self) -> Option<crate::env::EnvState> {
        (**self).state()
    }
    fn dt(&self) -> Option<f64> {
        (**self).dt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_id_lists_available() {
        let e = make("Nope-v0", &Kwargs::default(), None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("Pendulum-v1"), "{e}");
    }

    #[test]
    fn pendulum_truncates_at_200() {
        let mut env = make("Pendulum-v1", &Kwargs::default(), None).unwrap();
        env.reset(1);
        for t in 1..=200 {
            let s = env.step(&[0.0]).unwrap();
            assert_eq!(s.truncated, t == 200, "t={t}");
        }
        let mut env = make("Pendulum-v1", &Kwargs::default(), Some(5)).unwrap();
        env.reset(1);
        let flags: Vec<bool> = (0..5)
            .map(|_| env.step(&[0.0]).unwrap().truncated)
            .collect();
        assert_eq!(flags, vec![false, false, false, false, true]);
    }

    #[test]
    fn unknown_kwarg_is_an_error() {
        let e = make("Pendulum-v1", &Kwargs::default().with("gravity", 9.8), None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("gravity") && e.contains("accepted: g"), "{e}");
    }

    #[test]
    fn same_seed_same_reset() {
        let mut a = make("Pendulum-v1", &Kwargs::default(), None).unwrap();
        let mut b = make("Pendulum-v1", &Kwargs::default(), None).unwrap();
        assert_eq!(a.reset(42), b.reset(42));
        assert_ne!(a.reset(42), a.reset(43));
    }
}
