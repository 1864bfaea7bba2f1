//! `HalfCheetah-v5` (Gymnasium's `half_cheetah_v5.py`).

use rpsa_core::Rng;

use super::{Sim, Task, add_normal, add_uniform, ctrl_cost};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Run forward on a planar two-legged cheetah; never terminates.
pub struct HalfCheetah {
    forward_reward_weight: f64,
    ctrl_cost_weight: f64,
    reset_noise_scale: f64,
    exclude_current_positions_from_observation: bool,
}

impl Task for HalfCheetah {
    const ID: &'static str = "HalfCheetah-v5";
    const XML: &'static str = "half_cheetah.xml";
    const FRAME_SKIP: usize = 5;
    const MAX_EPISODE_STEPS: usize = 1000;
    const KWARGS: &'static [&'static str] = &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
    ];

    fn new(k: &Kwargs, _sim: &Sim) -> Result<Self, EnvError> {
        let id = Self::ID;
        Ok(Self {
            forward_reward_weight: k.f64_or(id, "forward_reward_weight", 1.0)?,
            ctrl_cost_weight: k.f64_or(id, "ctrl_cost_weight", 0.1)?,
            reset_noise_scale: k.f64_or(id, "reset_noise_scale", 0.1)?,
            exclude_current_positions_from_observation: k.bool_or(
                id,
                "exclude_current_positions_from_observation",
                true,
            )?,
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        sim.nq() + sim.nv() - usize::from(self.exclude_current_positions_from_observation)
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        let skip = usize::from(self.exclude_current_positions_from_observation);
        out.extend_from_slice(&sim.qpos()[skip..]);
        out.extend_from_slice(sim.qvel());
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        // qpos: uniform(-s, s); qvel: s · standard_normal.
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_normal(rng, qvel, self.reset_noise_scale);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info) {
        let x_before = sim.qpos()[0];
        sim.do_simulation(action);
        let x_after = sim.qpos()[0];
        let x_velocity = (x_after - x_before) / sim.dt;
        let forward_reward = self.forward_reward_weight * x_velocity;
        let ctrl_cost = ctrl_cost(self.ctrl_cost_weight, action, dtype);
        let reward = forward_reward - ctrl_cost;
        let mut info = Info::with_capacity(12);
        info.push("x_position", x_after);
        info.push("x_velocity", x_velocity);
        info.push("reward_forward", forward_reward);
        info.push("reward_ctrl", -ctrl_cost);
        (reward, false, info)
    }

    fn reset_info(&self, sim: &Sim) -> Info {
        let mut info = Info::with_capacity(12);
        info.push("x_position", sim.qpos()[0]);
        info
    }
}
