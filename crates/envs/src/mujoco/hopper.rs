//! `Hopper-v5` (Gymnasium's `hopper_v5.py`).

use rpsa_core::Rng;

use super::{Sim, Task, add_uniform, sum_sq};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;

/// Hop forward on one leg.
pub struct Hopper {
    forward_reward_weight: f64,
    ctrl_cost_weight: f64,
    healthy_reward: f64,
    terminate_when_unhealthy: bool,
    healthy_state_range: (f64, f64),
    healthy_z_range: (f64, f64),
    healthy_angle_range: (f64, f64),
    reset_noise_scale: f64,
    exclude_current_positions_from_observation: bool,
}

impl Hopper {
    /// Gymnasium's `is_healthy`.
    pub fn is_healthy(&self, sim: &Sim) -> bool {
        let (q, v) = (sim.qpos(), sim.qvel());
        let (z, angle) = (q[1], q[2]);
        let (lo, hi) = self.healthy_state_range;
        let healthy_state = q[2..].iter().chain(v).all(|&s| lo < s && s < hi);
        let healthy_z = self.healthy_z_range.0 < z && z < self.healthy_z_range.1;
        let healthy_angle =
            self.healthy_angle_range.0 < angle && angle < self.healthy_angle_range.1;
        healthy_state && healthy_z && healthy_angle
    }
}

impl Task for Hopper {
    const ID: &'static str = "Hopper-v5";
    const XML: &'static str = "hopper.xml";
    const FRAME_SKIP: usize = 4;
    const MAX_EPISODE_STEPS: usize = 1000;
    const KWARGS: &'static [&'static str] = &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_state_range",
        "healthy_z_range",
        "healthy_angle_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
    ];

    fn new(k: &Kwargs, _sim: &Sim) -> Result<Self, EnvError> {
        let id = Self::ID;
        Ok(Self {
            forward_reward_weight: k.f64_or(id, "forward_reward_weight", 1.0)?,
            ctrl_cost_weight: k.f64_or(id, "ctrl_cost_weight", 1e-3)?,
            healthy_reward: k.f64_or(id, "healthy_reward", 1.0)?,
            terminate_when_unhealthy: k.bool_or(id, "terminate_when_unhealthy", true)?,
            healthy_state_range: k.range_or(id, "healthy_state_range", (-100.0, 100.0))?,
            healthy_z_range: k.range_or(id, "healthy_z_range", (0.7, f64::INFINITY))?,
            healthy_angle_range: k.range_or(id, "healthy_angle_range", (-0.2, 0.2))?,
            reset_noise_scale: k.f64_or(id, "reset_noise_scale", 5e-3)?,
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
        out.extend(sim.qvel().iter().map(|v| v.clamp(-10.0, 10.0)));
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_uniform(rng, qvel, self.reset_noise_scale);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64]) -> (f64, bool, Info) {
        let x_before = sim.qpos()[0];
        sim.do_simulation(action);
        let x_after = sim.qpos()[0];
        let x_velocity = (x_after - x_before) / sim.dt;
        let healthy = self.is_healthy(sim);
        let forward_reward = self.forward_reward_weight * x_velocity;
        let healthy_reward = if healthy { self.healthy_reward } else { 0.0 };
        let ctrl_cost = self.ctrl_cost_weight * sum_sq(action);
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

    fn reset_info(&self, sim: &Sim) -> Info {
        let mut info = Info::with_capacity(12);
        info.push("x_position", sim.qpos()[0]);
        info.push("z_distance_from_origin", sim.qpos()[1] - sim.init_qpos[1]);
        info
    }
}
