//! `Reacher-v5` (Gymnasium's `reacher_v5.py`).

use rpsa_core::Rng;

use super::{Sim, Task, ctrl_cost, sum_sq, uniform};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::ActionDtype;

/// Move a two-joint arm's fingertip to a target. The target's position is
/// the last two entries of qpos (its velocity the last two of qvel, zeroed
/// at reset), as in Gymnasium.
pub struct Reacher {
    reward_dist_weight: f64,
    reward_control_weight: f64,
    fingertip: usize,
    target: usize,
}

impl Reacher {
    fn fingertip_minus_target(&self, sim: &Sim) -> [f64; 3] {
        let (f, t) = (sim.xpos(self.fingertip), sim.xpos(self.target));
        [f[0] - t[0], f[1] - t[1], f[2] - t[2]]
    }
}

impl Task for Reacher {
    const ID: &'static str = "Reacher-v5";
    const XML: &'static str = "reacher.xml";
    const FRAME_SKIP: usize = 2;
    const MAX_EPISODE_STEPS: usize = 50;
    const KWARGS: &'static [&'static str] = &["reward_dist_weight", "reward_control_weight"];

    fn new(k: &Kwargs, sim: &Sim) -> Result<Self, EnvError> {
        let id = Self::ID;
        Ok(Self {
            reward_dist_weight: k.f64_or(id, "reward_dist_weight", 1.0)?,
            reward_control_weight: k.f64_or(id, "reward_control_weight", 1.0)?,
            fingertip: sim.body_id(id, "xml_file", "fingertip")?,
            target: sim.body_id(id, "xml_file", "target")?,
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        // cos θ, sin θ (2 + 2), qpos[2:], qvel[:2], (fingertip − target)[:2]
        4 + (sim.nq() - 2) + 2 + 2
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        let q = sim.qpos();
        out.extend(q[..2].iter().map(|t| t.cos()));
        out.extend(q[..2].iter().map(|t| t.sin()));
        out.extend_from_slice(&q[2..]);
        out.extend_from_slice(&sim.qvel()[..2]);
        out.extend_from_slice(&self.fingertip_minus_target(sim)[..2]);
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        for q in qpos.iter_mut() {
            *q += uniform(rng, -0.1, 0.1);
        }
        // Rejection-sample the goal inside the disc of radius 0.2.
        let goal = loop {
            let g = [uniform(rng, -0.2, 0.2), uniform(rng, -0.2, 0.2)];
            if (g[0] * g[0] + g[1] * g[1]).sqrt() < 0.2 {
                break g;
            }
        };
        let n = qpos.len();
        qpos[n - 2..].copy_from_slice(&goal);
        for v in qvel.iter_mut() {
            *v += uniform(rng, -0.005, 0.005);
        }
        let n = qvel.len();
        qvel[n - 2..].fill(0.0);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info) {
        sim.do_simulation(action);
        let v = self.fingertip_minus_target(sim);
        let reward_dist = -sum_sq(&v).sqrt() * self.reward_dist_weight;
        // -np.square(action).sum() * w = -(w * sum): negation is exact.
        let reward_ctrl = -ctrl_cost(self.reward_control_weight, action, dtype);
        let reward = reward_dist + reward_ctrl;
        let mut info = Info::with_capacity(12);
        info.push("reward_dist", reward_dist);
        info.push("reward_ctrl", reward_ctrl);
        (reward, false, info)
    }
}
