//! `InvertedDoublePendulum-v5` (Gymnasium's `inverted_double_pendulum_v5.py`).

use rpsa_core::Rng;

use super::{Sim, Task, add_normal, add_uniform};
use crate::EnvError;
use crate::env::Info;
use crate::kwargs::Kwargs;
use crate::numpy::{ActionDtype, pow2};

/// Balance two poles on a cart; the episode ends when the tip (site 0) drops to y ≤ 1.
pub struct InvertedDoublePendulum {
    healthy_reward: f64,
    reset_noise_scale: f64,
}

impl Task for InvertedDoublePendulum {
    const ID: &'static str = "InvertedDoublePendulum-v5";
    const XML: &'static str = "inverted_double_pendulum.xml";
    const FRAME_SKIP: usize = 5;
    const MAX_EPISODE_STEPS: usize = 1000;
    const KWARGS: &'static [&'static str] = &["healthy_reward", "reset_noise_scale"];

    fn new(k: &Kwargs, _sim: &Sim) -> Result<Self, EnvError> {
        Ok(Self {
            healthy_reward: k.f64_or(Self::ID, "healthy_reward", 10.0)?,
            reset_noise_scale: k.f64_or(Self::ID, "reset_noise_scale", 0.1)?,
        })
    }

    fn obs_dim(&self, sim: &Sim) -> usize {
        1 + 2 * (sim.nq() - 1) + sim.nv() + 1
    }

    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>) {
        let q = sim.qpos();
        out.push(q[0]);
        out.extend(q[1..].iter().map(|a| a.sin()));
        out.extend(q[1..].iter().map(|a| a.cos()));
        out.extend(sim.qvel().iter().map(|v| v.clamp(-10.0, 10.0)));
        out.push(sim.data.qfrc_constraint()[0].clamp(-10.0, 10.0));
    }

    fn reset_noise(&mut self, _sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, qpos, self.reset_noise_scale);
        add_normal(rng, qvel, self.reset_noise_scale);
    }

    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info) {
        sim.do_simulation(action);
        let [x, _, y] = sim.data.site_xpos()[0];
        let terminated = y <= 1.0;
        let v = sim.qvel();
        let (v1, v2) = (v[1], v[2]);
        // Gymnasium squares NumPy float64 scalars with `**`: libm's pow.
        let sq = |v: f64| match dtype {
            ActionDtype::F64 => v.powi(2),
            ActionDtype::F32 => pow2(v),
        };
        let dist_penalty = 0.01 * sq(x) + sq(y - 2.0);
        let vel_penalty = 1e-3 * sq(v1) + 5e-3 * sq(v2);
        let alive_bonus = if terminated { 0.0 } else { self.healthy_reward };
        let reward = alive_bonus - dist_penalty - vel_penalty;
        let mut info = Info::with_capacity(12);
        info.push("reward_survive", alive_bonus);
        info.push("distance_penalty", -dist_penalty);
        info.push("velocity_penalty", -vel_penalty);
        (reward, terminated, info)
    }
}
