//! What `Hopper-v5` and `Walker2d-v5` share: the forward + healthy − control
//! reward, the observation (qpos without x, clipped qvel), uniform reset noise
//! and the info keys. Each task adds only its own `is_healthy`.

use rpsa_core::Rng;

use super::{Sim, add_uniform, ctrl_cost};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// The shared settings, with Gymnasium's defaults (equal for both tasks).
pub struct PlanarWalker {
    forward_reward_weight: f64,
    ctrl_cost_weight: f64,
    healthy_reward: f64,
    terminate_when_unhealthy: bool,
    reset_noise_scale: f64,
    exclude_current_positions_from_observation: bool,
}

impl PlanarWalker {
    pub fn new(id: &str, k: &Kwargs) -> Result<Self, EnvError> {
        Ok(Self {
            forward_reward_weight: k.f64_or(id, "forward_reward_weight", 1.0)?,
            ctrl_cost_weight: k.f64_or(id, "ctrl_cost_weight", 1e-3)?,
            healthy_reward: k.f64_or(id, "healthy_reward", 1.0)?,
            terminate_when_unhealthy: k.bool_or(id, "terminate_when_unhealthy", true)?,
            reset_noise_scale: k.f64_or(id, "reset_noise_scale", 5e-3)?,
            exclude_current_positions_from_observation: k.bool_or(
                id,
                "exclude_current_positions_from_observation",
                true,
            )?,
        })
    }

    pub fn obs_dim(&self, sim: &Sim) -> usize {
        sim.nq() + sim.nv() - usize::from(self.exclude_current_positions_from_observation)
    }

    pub fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        let skip = usize::from(self.exclude_current_positions_from_observation);
        out.extend_from_slice(&sim.qpos()[skip..]);
        out.extend(sim.qvel().iter().map(|v| v.clamp(-10.0, 10.0)));
    }

    pub fn reset_noise(&self, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_uniform(rng, qvel, self.reset_noise_scale);
    }

    /// One step; `is_healthy` is the task's health check after the simulation.
    pub fn step(
        &self,
        sim: &mut Sim,
        action: &[f64],
        dtype: ActionDtype,
        is_healthy: impl Fn(&Sim) -> bool,
    ) -> (f64, bool, Info) {
        let x_before = sim.qpos()[0];
        sim.do_simulation(action);
        let x_after = sim.qpos()[0];
        let x_velocity = (x_after - x_before) / sim.dt;
        let healthy = is_healthy(sim);
        let forward_reward = self.forward_reward_weight * x_velocity;
        let healthy_reward = if healthy { self.healthy_reward } else { 0.0 };
        let ctrl_cost = ctrl_cost(self.ctrl_cost_weight, action, dtype);
        let reward = (forward_reward + healthy_reward) - ctrl_cost;
        let terminated = !healthy && self.terminate_when_unhealthy;
        let mut info = Info::with_capacity(12);
        info.push("x_position", x_after);
        info.push("z_distance_from_origin", sim.qpos()[1] - sim.init_qpos[1]);
        info.push("x_velocity", x_velocity);
        info.push("reward_forward", forward_reward);
        info.push("reward_ctrl", -ctrl_cost);
        info.push("reward_survive", healthy_reward);
        (reward, terminated, info)
    }

    pub fn reset_info(&self, sim: &Sim) -> Info {
        let mut info = Info::with_capacity(12);
        info.push("x_position", sim.qpos()[0]);
        info.push("z_distance_from_origin", sim.qpos()[1] - sim.init_qpos[1]);
        info
    }
}
