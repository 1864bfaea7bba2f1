//! `Hopper-v5` (Gymnasium's `hopper_v5.py`).

use rpsa_core::Rng;

use super::planar::PlanarWalker;
use super::{Sim, Task};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Hop forward on one leg.
pub struct Hopper {
    walker: PlanarWalker,
    healthy_state_range: (f64, f64),
    healthy_z_range: (f64, f64),
    healthy_angle_range: (f64, f64),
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
            walker: PlanarWalker::new(id, k)?,
            healthy_state_range: k.range_or(id, "healthy_state_range", (-100.0, 100.0))?,
            healthy_z_range: k.range_or(id, "healthy_z_range", (0.7, f64::INFINITY))?,
            healthy_angle_range: k.range_or(id, "healthy_angle_range", (-0.2, 0.2))?,
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        self.walker.obs_dim(sim)
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        self.walker.write_obs(sim, out)
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        self.walker.reset_noise(rng, qpos, qvel)
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info) {
        self.walker.step(sim, action, dtype, |s| self.is_healthy(s))
    }

    fn reset_info(&self, sim: &Sim) -> Info {
        self.walker.reset_info(sim)
    }
}
