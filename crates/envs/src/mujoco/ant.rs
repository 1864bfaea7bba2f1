//! `Ant-v5` (Gymnasium's `ant_v5.py`).

use rpsa_core::Rng;
use serde_json::Value;

use super::{Sim, Task, add_normal, add_uniform, ctrl_cost, sum_sq_as};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Walk forward on four legs; the observation includes the clipped external
/// contact forces `cfrc_ext[1:]` by default.
pub struct Ant {
    forward_reward_weight: f64,
    ctrl_cost_weight: f64,
    contact_cost_weight: f64,
    healthy_reward: f64,
    main_body: usize,
    terminate_when_unhealthy: bool,
    healthy_z_range: (f64, f64),
    contact_force_range: (f64, f64),
    reset_noise_scale: f64,
    exclude_current_positions_from_observation: bool,
    include_cfrc_ext_in_observation: bool,
}

impl Ant {
    /// Gymnasium's `is_healthy`: a finite state and `min_z <= z <= max_z`.
    pub fn is_healthy(&self, sim: &Sim) -> bool {
        let finite = sim.qpos().iter().chain(sim.qvel()).all(|x| x.is_finite());
        let z = sim.qpos()[2];
        finite && self.healthy_z_range.0 <= z && z <= self.healthy_z_range.1
    }

    /// `contact_cost_weight * np.sum(np.square(np.clip(cfrc_ext, lo, hi)))`,
    /// summed as [`sum_sq_as`] does for `dtype`.
    fn contact_cost(&self, sim: &Sim, dtype: ActionDtype) -> f64 {
        let (lo, hi) = self.contact_force_range;
        let clipped = sim
            .data
            .cfrc_ext()
            .iter()
            .flatten()
            .map(|f| f.clamp(lo, hi));
        self.contact_cost_weight * sum_sq_as(clipped, dtype)
    }
}

/// `main_body`: a body id (Gymnasium's default `1`) or a body name.
fn main_body(k: &Kwargs, sim: &Sim) -> Result<usize, EnvError> {
    let nbody = sim.model().ffi().nbody as usize;
    match k.get("main_body") {
        None => Ok(1),
        Some(Value::String(name)) => sim.body_id(Ant::ID, "main_body", name),
        Some(v) => v
            .as_u64()
            .map(|n| n as usize)
            .filter(|&n| n < nbody)
            .ok_or_else(|| EnvError::BadKwarg {
                env: Ant::ID.into(),
                key: "main_body".into(),
                message: format!("expected a body name or an id below {nbody}, got {v}"),
            }),
    }
}

impl Task for Ant {
    const ID: &'static str = "Ant-v5";
    const XML: &'static str = "ant.xml";
    const FRAME_SKIP: usize = 5;
    const MAX_EPISODE_STEPS: usize = 1000;
    const NEEDS_CFRC_EXT: bool = true;
    const KWARGS: &'static [&'static str] = &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "contact_cost_weight",
        "healthy_reward",
        "main_body",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "contact_force_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
        "include_cfrc_ext_in_observation",
    ];

    fn new(k: &Kwargs, sim: &Sim) -> Result<Self, EnvError> {
        let id = Self::ID;
        Ok(Self {
            forward_reward_weight: k.f64_or(id, "forward_reward_weight", 1.0)?,
            ctrl_cost_weight: k.f64_or(id, "ctrl_cost_weight", 0.5)?,
            contact_cost_weight: k.f64_or(id, "contact_cost_weight", 5e-4)?,
            healthy_reward: k.f64_or(id, "healthy_reward", 1.0)?,
            main_body: main_body(k, sim)?,
            terminate_when_unhealthy: k.bool_or(id, "terminate_when_unhealthy", true)?,
            healthy_z_range: k.range_or(id, "healthy_z_range", (0.2, 1.0))?,
            contact_force_range: k.range_or(id, "contact_force_range", (-1.0, 1.0))?,
            reset_noise_scale: k.f64_or(id, "reset_noise_scale", 0.1)?,
            exclude_current_positions_from_observation: k.bool_or(
                id,
                "exclude_current_positions_from_observation",
                true,
            )?,
            include_cfrc_ext_in_observation: k.bool_or(
                id,
                "include_cfrc_ext_in_observation",
                true,
            )?,
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        let nbody = sim.model().ffi().nbody as usize;
        sim.nq() + sim.nv() - 2 * usize::from(self.exclude_current_positions_from_observation)
            + usize::from(self.include_cfrc_ext_in_observation) * 6 * (nbody - 1)
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        let skip = 2 * usize::from(self.exclude_current_positions_from_observation);
        out.extend_from_slice(&sim.qpos()[skip..]);
        out.extend_from_slice(sim.qvel());
        if self.include_cfrc_ext_in_observation {
            let (lo, hi) = self.contact_force_range;
            out.extend(
                sim.data.cfrc_ext()[1..]
                    .iter()
                    .flatten()
                    .map(|f| f.clamp(lo, hi)),
            );
        }
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_normal(rng, qvel, self.reset_noise_scale);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info) {
        let before = sim.xpos(self.main_body);
        sim.do_simulation(action);
        let after = sim.xpos(self.main_body);
        let x_velocity = (after[0] - before[0]) / sim.dt;
        let y_velocity = (after[1] - before[1]) / sim.dt;
        let healthy = self.is_healthy(sim);
        let forward_reward = x_velocity * self.forward_reward_weight;
        let healthy_reward = if healthy { self.healthy_reward } else { 0.0 };
        let ctrl_cost = ctrl_cost(self.ctrl_cost_weight, action, dtype);
        let contact_cost = self.contact_cost(sim, dtype);
        let reward = (forward_reward + healthy_reward) - (ctrl_cost + contact_cost);
        let terminated = !healthy && self.terminate_when_unhealthy;
        let (x, y) = (sim.qpos()[0], sim.qpos()[1]);
        let mut info = Info::with_capacity(12);
        info.push("x_position", x);
        info.push("y_position", y);
        info.push("distance_from_origin", (x * x + y * y).sqrt());
        info.push("x_velocity", x_velocity);
        info.push("y_velocity", y_velocity);
        info.push("reward_forward", forward_reward);
        info.push("reward_ctrl", -ctrl_cost);
        info.push("reward_contact", -contact_cost);
        info.push("reward_survive", healthy_reward);
        (reward, terminated, info)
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
