//! `Walker2d-v5` (Gymnasium's `walker2d_v5.py`).

use rpsa_core::Rng;

use super::planar::PlanarWalker;
use super::{Sim, Task};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Walk forward on two legs.
pub struct Walker2d {
    walker: PlanarWalker,
    healthy_z_range: (f64, f64),
    healthy_angle_range: (f64, f64),
}

impl Walker2d {
    /// Gymnasium's `is_healthy`.
    pub fn is_healthy(&self, sim: &Sim) -> bool {
        let q = sim.qpos();
        let (z, angle) = (q[1], q[2]);
        let healthy_z = self.healthy_z_range.0 < z && z < self.healthy_z_range.1;
        let healthy_angle =
            self.healthy_angle_range.0 < angle && angle < self.healthy_angle_range.1;
        healthy_z && healthy_angle
    }
}

impl Task for Walker2d {
    const ID: &'static str = "Walker2d-v5";
    const XML: &'static str = "walker2d_v5.xml";
    const FRAME_SKIP: usize = 4;
    const MAX_EPISODE_STEPS: usize = 1000;
    const KWARGS: &'static [&'static str] = &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "healthy_angle_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
    ];

    fn new(k: &Kwargs, _sim: &Sim) -> Result<Self, EnvError> {
        let id = Self::ID;
        Ok(Self {
            walker: PlanarWalker::new(id, k)?,
            healthy_z_range: k.range_or(id, "healthy_z_range", (0.8, 2.0))?,
            healthy_angle_range: k.range_or(id, "healthy_angle_range", (-1.0, 1.0))?,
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
