//! `Swimmer-v5` (Gymnasium's `swimmer_v5.py`).

use rpsa_core::Rng;

use super::{Sim, Task, add_uniform, ctrl_cost};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Swim forward in a viscous fluid; never terminates.
pub struct Swimmer {
    forward_reward_weight: f64,
    ctrl_cost_weight: f64,
    reset_noise_scale: f64,
    exclude_current_positions_from_observation: bool,
}

impl Task for Swimmer {
    const ID: &'static str = "Swimmer-v5";
    const XML: &'static str = "swimmer.xml";
    const FRAME_SKIP: usize = 4;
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
            ctrl_cost_weight: k.f64_or(id, "ctrl_cost_weight", 1e-4)?,
            reset_noise_scale: k.f64_or(id, "reset_noise_scale", 0.1)?,
            exclude_current_positions_from_observation: k.bool_or(
                id,
                "exclude_current_positions_from_observation",
                true,
            )?,
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        sim.nq() + sim.nv() - 2 * usize::from(self.exclude_current_positions_from_observation)
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        let skip = 2 * usize::from(self.exclude_current_positions_from_observation);
        out.extend_from_slice(&sim.qpos()[skip..]);
        out.extend_from_slice(sim.qvel());
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_uniform(rng, qvel, self.reset_noise_scale);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info) {
        let (x0, y0) = (sim.qpos()[0], sim.qpos()[1]);
        sim.do_simulation(action);
        let (x1, y1) = (sim.qpos()[0], sim.qpos()[1]);
        let x_velocity = (x1 - x0) / sim.dt;
        let y_velocity = (y1 - y0) / sim.dt;
        let forward_reward = self.forward_reward_weight * x_velocity;
        let ctrl_cost = ctrl_cost(self.ctrl_cost_weight, action, dtype);
        let reward = forward_reward - ctrl_cost;
        let mut info = Info::with_capacity(12);
        info.push("x_position", x1);
        info.push("y_position", y1);
        info.push("distance_from_origin", (x1 * x1 + y1 * y1).sqrt());
        info.push("x_velocity", x_velocity);
        info.push("y_velocity", y_velocity);
        info.push("reward_forward", forward_reward);
        info.push("reward_ctrl", -ctrl_cost);
        (reward, false, info)
    }

    fn reset_info(&self, sim: &Sim) -> Info {
        let (x, y) = (sim.qpos()[0], sim.qpos()[1]);
        let mut info = Info::with_capacity(12);
        info.push("x_position", x);
        info.push("y_position", y);
        info.push("distance_from_origin", (x * x + y * y).sqrt());
        info
    }
}
