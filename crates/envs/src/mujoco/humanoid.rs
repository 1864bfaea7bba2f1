//! `Humanoid-v5` (Gymnasium's `humanoid_v5.py`).

use rpsa_core::Rng;

use super::{Sim, Task, add_uniform, sum_sq_as};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Walk forward on two legs, 3-D. The observation holds qpos, qvel and, by
/// default, `cinert[1:]`, `cvel[1:]`, `qfrc_actuator[6:]` and `cfrc_ext[1:]`.
pub struct Humanoid {
    forward_reward_weight: f64,
    ctrl_cost_weight: f64,
    contact_cost_weight: f64,
    contact_cost_range: (f64, f64),
    healthy_reward: f64,
    terminate_when_unhealthy: bool,
    healthy_z_range: (f64, f64),
    reset_noise_scale: f64,
    exclude_current_positions_from_observation: bool,
    include_cinert_in_observation: bool,
    include_cvel_in_observation: bool,
    include_qfrc_actuator_in_observation: bool,
    include_cfrc_ext_in_observation: bool,
    total_mass: f64,
}

impl Humanoid {
    /// Gymnasium's `is_healthy`: `min_z < z < max_z`.
    pub fn is_healthy(&self, sim: &Sim) -> bool {
        let z = sim.qpos()[2];
        self.healthy_z_range.0 < z && z < self.healthy_z_range.1
    }

    /// Gymnasium's `mass_center`: the mass-weighted mean of `xipos`, x and y.
    fn mass_center(&self, sim: &Sim) -> [f64; 2] {
        let mass = sim.model().body_mass();
        let (mut x, mut y) = (0.0, 0.0);
        for (m, p) in mass.iter().zip(sim.data.xipos()) {
            x += m * p[0];
            y += m * p[1];
        }
        [x / self.total_mass, y / self.total_mass]
    }
}

impl Task for Humanoid {
    const ID: &'static str = "Humanoid-v5";
    const XML: &'static str = "humanoid.xml";
    const FRAME_SKIP: usize = 5;
    const MAX_EPISODE_STEPS: usize = 1000;
    const NEEDS_CFRC_EXT: bool = true;
    const KWARGS: &'static [&'static str] = &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "contact_cost_weight",
        "contact_cost_range",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
        "include_cinert_in_observation",
        "include_cvel_in_observation",
        "include_qfrc_actuator_in_observation",
        "include_cfrc_ext_in_observation",
    ];

    fn new(k: &Kwargs, sim: &Sim) -> Result<Self, EnvError> {
        let id = Self::ID;
        Ok(Self {
            forward_reward_weight: k.f64_or(id, "forward_reward_weight", 1.25)?,
            ctrl_cost_weight: k.f64_or(id, "ctrl_cost_weight", 0.1)?,
            contact_cost_weight: k.f64_or(id, "contact_cost_weight", 5e-7)?,
            contact_cost_range: k.range_or(id, "contact_cost_range", (f64::NEG_INFINITY, 10.0))?,
            healthy_reward: k.f64_or(id, "healthy_reward", 5.0)?,
            terminate_when_unhealthy: k.bool_or(id, "terminate_when_unhealthy", true)?,
            healthy_z_range: k.range_or(id, "healthy_z_range", (1.0, 2.0))?,
            reset_noise_scale: k.f64_or(id, "reset_noise_scale", 1e-2)?,
            exclude_current_positions_from_observation: k.bool_or(
                id,
                "exclude_current_positions_from_observation",
                true,
            )?,
            include_cinert_in_observation: k.bool_or(id, "include_cinert_in_observation", true)?,
            include_cvel_in_observation: k.bool_or(id, "include_cvel_in_observation", true)?,
            include_qfrc_actuator_in_observation: k.bool_or(
                id,
                "include_qfrc_actuator_in_observation",
                true,
            )?,
            include_cfrc_ext_in_observation: k.bool_or(
                id,
                "include_cfrc_ext_in_observation",
                true,
            )?,
            total_mass: sim.model().body_mass().iter().sum(),
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        let nb = sim.model().ffi().nbody as usize - 1;
        let f = usize::from;
        sim.nq() + sim.nv() - 2 * f(self.exclude_current_positions_from_observation)
            + f(self.include_cinert_in_observation) * 10 * nb
            + f(self.include_cvel_in_observation) * 6 * nb
            + f(self.include_qfrc_actuator_in_observation) * (sim.nv() - 6)
            + f(self.include_cfrc_ext_in_observation) * 6 * nb
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        let d = &sim.data;
        let skip = 2 * usize::from(self.exclude_current_positions_from_observation);
        out.extend_from_slice(&sim.qpos()[skip..]);
        out.extend_from_slice(sim.qvel());
        if self.include_cinert_in_observation {
            out.extend(d.cinert()[1..].iter().flatten());
        }
        if self.include_cvel_in_observation {
            out.extend(d.cvel()[1..].iter().flatten());
        }
        if self.include_qfrc_actuator_in_observation {
            out.extend_from_slice(&d.qfrc_actuator()[6..]);
        }
        if self.include_cfrc_ext_in_observation {
            out.extend(d.cfrc_ext()[1..].iter().flatten());
        }
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_uniform(rng, qvel, self.reset_noise_scale);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info) {
        let before = self.mass_center(sim);
        sim.do_simulation(action);
        let after = self.mass_center(sim);
        let x_velocity = (after[0] - before[0]) / sim.dt;
        let y_velocity = (after[1] - before[1]) / sim.dt;
        let healthy = self.is_healthy(sim);
        let forward_reward = self.forward_reward_weight * x_velocity;
        let healthy_reward = if healthy { self.healthy_reward } else { 0.0 };
        // Gymnasium takes the control cost of data.ctrl: the action's values,
        // float64 whatever the action's dtype.
        let ctrl_cost = self.ctrl_cost_weight * sum_sq_as(action.iter().copied(), dtype);
        let raw_contact = sum_sq_as(sim.data.cfrc_ext().iter().flatten().copied(), dtype);
        let (lo, hi) = self.contact_cost_range;
        let contact_cost = (self.contact_cost_weight * raw_contact).clamp(lo, hi);
        let reward = (forward_reward + healthy_reward) - (ctrl_cost + contact_cost);
        let terminated = !healthy && self.terminate_when_unhealthy;
        let mut info = self.reset_info(sim);
        // reset_info holds x/y position, tendons and distance; the step adds the rest.
        info.push("x_velocity", x_velocity);
        info.push("y_velocity", y_velocity);
        info.push("reward_survive", healthy_reward);
        info.push("reward_forward", forward_reward);
        info.push("reward_ctrl", -ctrl_cost);
        info.push("reward_contact", -contact_cost);
        (reward, terminated, info)
    }

    fn reset_info(&self, sim: &Sim) -> Info {
        let (x, y) = (sim.qpos()[0], sim.qpos()[1]);
        let mut info = Info::with_capacity(12);
        info.push("x_position", x);
        info.push("y_position", y);
        info.push_vec("tendon_length", sim.data.ten_length().to_vec());
        info.push_vec("tendon_velocity", sim.data.ten_velocity().to_vec());
        info.push("distance_from_origin", (x * x + y * y).sqrt());
        info
    }
}
