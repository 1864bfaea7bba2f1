//! `InvertedPendulum-v5` (Gymnasium's `inverted_pendulum_v5.py`).

use rpsa_core::Rng;

use super::{Sim, Task, add_uniform};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Balance a pole on a cart: reward 1 per step until the pole leaves ±0.2 rad.
pub struct InvertedPendulum {
    reset_noise_scale: f64,
}

impl Task for InvertedPendulum {
    const ID: &'static str = "InvertedPendulum-v5";
    const XML: &'static str = "inverted_pendulum.xml";
    const FRAME_SKIP: usize = 2;
    const MAX_EPISODE_STEPS: usize = 1000;
    const KWARGS: &'static [&'static str] = &["reset_noise_scale"];

    fn new(k: &Kwargs, _sim: &Sim) -> Result<Self, EnvError> {
        Ok(Self {
            reset_noise_scale: k.f64_or(Self::ID, "reset_noise_scale", 0.01)?,
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        sim.nq() + sim.nv()
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        out.extend_from_slice(sim.qpos());
        out.extend_from_slice(sim.qvel());
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_uniform(rng, qvel, self.reset_noise_scale);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], _dtype: ActionDtype) -> (f64, bool, Info) {
        sim.do_simulation(action);
        // The observation is (qpos, qvel); obs[1] is the pole angle.
        let finite = sim.qpos().iter().chain(sim.qvel()).all(|x| x.is_finite());
        let terminated = !finite || sim.qpos()[1].abs() > 0.2;
        let reward = if terminated { 0.0 } else { 1.0 };
        let mut info = Info::with_capacity(12);
        info.push("reward_survive", reward);
        (reward, terminated, info)
    }
}
