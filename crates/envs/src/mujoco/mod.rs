//! The MuJoCo v5 tasks of Gymnasium 1.4.0.
//!
//! [`MujocoEnv<T>`] is Gymnasium's `MujocoEnv` base class: it owns one
//! `MjData` on a shared `Arc<MjModel>` and steps it `frame_skip` times per
//! action; a [`Task`] (one file per Gymnasium task) supplies the observation,
//! the reward with its components, termination and the reset noise, exactly
//! as the task's `*_v5.py` computes them.
//!
//! Actions are written to `data.ctrl` unclipped, as Gymnasium does: MuJoCo
//! clamps out-of-range controls to `actuator_ctrlrange` inside the dynamics,
//! while the control costs see the raw action.

mod ant;
mod half_cheetah;
mod hopper;
mod humanoid;
mod inverted_double_pendulum;
mod inverted_pendulum;
mod planar;
mod reacher;
mod swimmer;
mod walker2d;

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

use mujoco_rs::mujoco_c::_mjtObjBase;
use mujoco_rs::wrappers::{MjData, MjModel};
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};
use rpsa_core::Rng;

pub use ant::Ant;
pub use half_cheetah::HalfCheetah;
pub use hopper::Hopper;
pub use humanoid::Humanoid;
pub use inverted_double_pendulum::InvertedDoublePendulum;
pub use inverted_pendulum::InvertedPendulum;
pub use reacher::Reacher;
pub use swimmer::Swimmer;
pub use walker2d::Walker2d;

use crate::EnvError;
use crate::env::{BoxSpace, Env, EnvState, Info, Step, check_action};
use crate::kwargs::Kwargs;
use crate::numpy::{ActionDtype, sum_sq_f32, sum_sq_f64};
use crate::registry::Registration;

/// The MuJoCo tasks' registrations, with the time limits Gymnasium registers.
pub fn registrations() -> Vec<Registration> {
    fn reg<T: Task>() -> Registration {
        Registration::new(T::ID, T::MAX_EPISODE_STEPS, |k| {
            Ok(Box::new(MujocoEnv::<T>::new(k)?) as Box<dyn Env>)
        })
    }
    vec![
        reg::<HalfCheetah>(),
        reg::<Hopper>(),
        reg::<Walker2d>(),
        reg::<Ant>(),
        reg::<Swimmer>(),
        reg::<Reacher>(),
        reg::<Humanoid>(),
        reg::<InvertedPendulum>(),
        reg::<InvertedDoublePendulum>(),
    ]
}

/// The default model file and `frame_skip` of MuJoCo task `id` (for raw-speed baselines).
pub fn task_model(id: &str) -> Option<(&'static str, usize)> {
    fn info<T: Task>() -> (&'static str, &'static str, usize) {
        (T::ID, T::XML, T::FRAME_SKIP)
    }
    [
        info::<HalfCheetah>(),
        info::<Hopper>(),
        info::<Walker2d>(),
        info::<Ant>(),
        info::<Swimmer>(),
        info::<Reacher>(),
        info::<Humanoid>(),
        info::<InvertedPendulum>(),
        info::<InvertedDoublePendulum>(),
    ]
    .into_iter()
    .find(|(i, _, _)| *i == id)
    .map(|(_, xml, fs)| (xml, fs))
}

/// The model handle every worker's `MjData` shares.
pub type SharedModel = Arc<MjModel>;

/// Loads a model once per process and file: every environment made from the
/// same asset shares one `Arc<MjModel>` (read-only during simulation).
pub fn shared_model(xml: &str) -> Result<SharedModel, EnvError> {
    static CACHE: OnceLock<Mutex<HashMap<String, SharedModel>>> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    if let Some(m) = cache.lock().unwrap_or_else(|e| e.into_inner()).get(xml) {
        return Ok(m.clone());
    }
    // A bare file name is one of Gymnasium's assets (hash-checked); anything
    // with a path separator is a user model (Gymnasium's `xml_file`).
    let model = if xml.contains('/') {
        crate::assets::load_model_file(&PathBuf::from(xml))?
    } else {
        crate::assets::load_model(xml)?
    };
    let model = Arc::new(model);
    cache
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(xml.to_string(), model.clone());
    Ok(model)
}

/// One MuJoCo simulation: Gymnasium's `MujocoEnv` state and helpers.
pub struct Sim {
    pub data: MjData<SharedModel>,
    pub frame_skip: usize,
    /// `data.qpos` / `data.qvel` right after `mj_makeData` (Gymnasium's `init_qpos`, `init_qvel`).
    pub init_qpos: Vec<f64>,
    pub init_qvel: Vec<f64>,
    /// `model.opt.timestep * frame_skip`.
    pub dt: f64,
    /// Call `mj_rnePostConstraint` after stepping (only tasks that read `cfrc_ext` need it).
    rne_post: bool,
}

impl Sim {
    fn new(model: SharedModel, frame_skip: usize, rne_post: bool) -> Self {
        let dt = model.ffi().opt.timestep * frame_skip as f64;
        let data = MjData::new(model);
        let init_qpos = data.qpos().to_vec();
        let init_qvel = data.qvel().to_vec();
        Self {
            data,
            frame_skip,
            init_qpos,
            init_qvel,
            dt,
            rne_post,
        }
    }

    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    pub fn nq(&self) -> usize {
        self.model().ffi().nq as usize
    }

    pub fn nv(&self) -> usize {
        self.model().ffi().nv as usize
    }

    pub fn nu(&self) -> usize {
        self.model().ffi().nu as usize
    }

    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Gymnasium's `set_state`: writes qpos and qvel, then `mj_forward`.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) {
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
    }

    /// Gymnasium's `do_simulation`: `ctrl[:] = action`, `frame_skip` ×
    /// `mj_step`, then `mj_rnePostConstraint` (for the tasks that read `cfrc_ext`;
    /// it only writes `cacc`, `cfrc_int`, `cfrc_ext`, which nothing else reads).
    pub fn do_simulation(&mut self, action: &[f64]) {
        self.data.ctrl_mut().copy_from_slice(action);
        for _ in 0..self.frame_skip {
            self.data.step();
        }
        if self.rne_post {
            self.data.rne_post_constraint();
        }
    }

    /// The id of body `name`, or an error about keyword argument `key` (the
    /// one that chose the model or the body).
    pub fn body_id(&self, env: &str, key: &str, name: &str) -> Result<usize, EnvError> {
        let found = if name.contains('\0') {
            None // mj_name2id takes a C string; no body has such a name.
        } else {
            self.model().name_to_id(_mjtObjBase::mjOBJ_BODY, name)
        };
        found.ok_or_else(|| EnvError::BadKwarg {
            env: env.into(),
            key: key.into(),
            message: format!("the model has no body named {name:?}"),
        })
    }

    /// Cartesian position of body `id`'s frame (Gymnasium's `get_body_com`).
    pub fn xpos(&self, id: usize) -> [f64; 3] {
        self.data.xpos()[id]
    }
}

/// `numpy.random.Generator.uniform(low, high)`: `low + (high - low)·U[0, 1)`.
pub fn uniform(rng: &mut Rng, low: f64, high: f64) -> f64 {
    low + (high - low) * rng.random::<f64>()
}

/// `numpy.random.Generator.standard_normal()`.
pub fn standard_normal(rng: &mut Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Adds `uniform(-scale, scale)` to each entry.
pub fn add_uniform(rng: &mut Rng, x: &mut [f64], scale: f64) {
    for v in x {
        *v += uniform(rng, -scale, scale);
    }
}

/// Adds `scale · standard_normal()` to each entry.
pub fn add_normal(rng: &mut Rng, x: &mut [f64], scale: f64) {
    for v in x {
        *v += scale * standard_normal(rng);
    }
}

/// `np.sum(np.square(x))`, left to right.
pub fn sum_sq(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// `np.sum(np.square(x))` of a float64 array: left to right for
/// [`ActionDtype::F64`] (the trainer's numerics), NumPy's pairwise order for
/// [`ActionDtype::F32`] (Gymnasium's, bit for bit).
pub fn sum_sq_as(x: impl IntoIterator<Item = f64>, dtype: ActionDtype) -> f64 {
    match dtype {
        ActionDtype::F64 => x.into_iter().map(|v| v * v).sum(),
        ActionDtype::F32 => sum_sq_f64(x),
    }
}

/// Gymnasium's `weight * np.sum(np.square(action))` for an action of
/// `dtype`: in f64 for [`ActionDtype::F64`]; for [`ActionDtype::F32`] the
/// squares, NumPy's pairwise sum and the product with the (Python float)
/// weight in f32, as NumPy computes them (NEP 50).
pub fn ctrl_cost(weight: f64, action: &[f64], dtype: ActionDtype) -> f64 {
    match dtype {
        ActionDtype::F64 => weight * sum_sq(action),
        ActionDtype::F32 => (weight as f32 * sum_sq_f32(action)) as f64,
    }
}

/// One Gymnasium MuJoCo v5 task on top of [`Sim`].
pub trait Task: Sized + Send + 'static {
    /// The Gymnasium ID, e.g. `"Hopper-v5"`.
    const ID: &'static str;
    /// The default `xml_file`.
    const XML: &'static str;
    /// The default `frame_skip`.
    const FRAME_SKIP: usize;
    /// The registered `max_episode_steps`.
    const MAX_EPISODE_STEPS: usize;
    /// Whether the task reads `cfrc_ext` (so `mj_rnePostConstraint` must run after each step).
    const NEEDS_CFRC_EXT: bool = false;
    /// The task's own keyword arguments (`xml_file` and `frame_skip` are accepted for every task).
    const KWARGS: &'static [&'static str];

    /// Reads the task's keyword arguments (already checked against `KWARGS`).
    fn new(kwargs: &Kwargs, sim: &Sim) -> Result<Self, EnvError>;
    /// The observation's length.
    fn obs_dim(&self, sim: &Sim) -> usize;
    /// Appends the observation (`_get_obs`) to `out`.
    fn write_obs(&self, sim: &Sim, out: &mut Vec<f64>);
    /// `reset_model`'s noise: `qpos` and `qvel` arrive holding `init_qpos`, `init_qvel`.
    fn reset_noise(&mut self, sim: &Sim, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]);
    /// Gymnasium's `step` minus the observation: runs `sim.do_simulation(action)`
    /// and returns `(reward, terminated, info)`; the action's terms are
    /// computed as Gymnasium does for an action of `dtype`.
    fn step(&mut self, sim: &mut Sim, action: &[f64], dtype: ActionDtype) -> (f64, bool, Info);
    /// `_get_reset_info()`.
    fn reset_info(&self, _sim: &Sim) -> Info {
        Info::default()
    }
}

/// A Gymnasium MuJoCo v5 environment (without the `TimeLimit`, which [`crate::make`] adds).
pub struct MujocoEnv<T: Task> {
    sim: Sim,
    task: T,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    qpos_buf: Vec<f64>,
    qvel_buf: Vec<f64>,
}

impl<T: Task> MujocoEnv<T> {
    /// `gym.make(T::ID, **kwargs).unwrapped`, on the process-wide shared model.
    pub fn new(kwargs: &Kwargs) -> Result<Self, EnvError> {
        let mut accepted: Vec<&str> = vec!["xml_file", "frame_skip"];
        accepted.extend_from_slice(T::KWARGS);
        kwargs.check_known(T::ID, &accepted)?;
        let xml = kwargs.str_opt(T::ID, "xml_file")?.unwrap_or(T::XML);
        let model = shared_model(xml)?;
        Self::with_model(model, kwargs)
    }

    /// As [`MujocoEnv::new`], on a model the caller shares between workers.
    pub fn with_model(model: SharedModel, kwargs: &Kwargs) -> Result<Self, EnvError> {
        let frame_skip = kwargs.usize_or(T::ID, "frame_skip", T::FRAME_SKIP)?;
        let sim = Sim::new(model, frame_skip, T::NEEDS_CFRC_EXT);
        let task = T::new(kwargs, &sim)?;
        let obs_space = BoxSpace::uniform(task.obs_dim(&sim), f64::NEG_INFINITY, f64::INFINITY);
        // Gymnasium: Box(actuator_ctrlrange.astype(float32)).
        let range = sim.model().actuator_ctrlrange();
        let low = range.iter().map(|r| r[0] as f32 as f64).collect();
        let high = range.iter().map(|r| r[1] as f32 as f64).collect();
        let (nq, nv) = (sim.nq(), sim.nv());
        Ok(Self {
            sim,
            task,
            obs_space,
            act_space: BoxSpace::new(low, high),
            qpos_buf: vec![0.0; nq],
            qvel_buf: vec![0.0; nv],
        })
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    pub fn task(&self) -> &T {
        &self.task
    }

    fn obs(&self) -> Vec<f64> {
        let mut obs = Vec::with_capacity(self.obs_space.dim());
        self.task.write_obs(&self.sim, &mut obs);
        obs
    }

    /// The `info` Gymnasium's `reset` returns (`_get_reset_info`).
    pub fn reset_info(&self) -> Info {
        self.task.reset_info(&self.sim)
    }
}

impl<T: Task> Env for MujocoEnv<T> {
    fn id(&self) -> &str {
        T::ID
    }

    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }

    fn reset_with(&mut self, rng: &mut Rng) -> Vec<f64> {
        // mj_resetData, then reset_model: set_state(init + noise).
        self.sim.data.reset();
        self.qpos_buf.copy_from_slice(&self.sim.init_qpos);
        self.qvel_buf.copy_from_slice(&self.sim.init_qvel);
        self.task
            .reset_noise(&self.sim, rng, &mut self.qpos_buf, &mut self.qvel_buf);
        self.sim.set_state(&self.qpos_buf, &self.qvel_buf);
        self.obs()
    }

    fn reset_to_state(&mut self, state: &EnvState) -> Result<Vec<f64>, EnvError> {
        let EnvState::Mujoco { qpos, qvel } = state else {
            return Err(EnvError::BadState {
                env: T::ID.into(),
                message: "expected qpos and qvel".into(),
            });
        };
        let (nq, nv) = (self.sim.nq(), self.sim.nv());
        if qpos.len() != nq || qvel.len() != nv {
            return Err(EnvError::BadState {
                env: T::ID.into(),
                message: format!(
                    "qpos has {} entries and qvel {}; the model has nq={nq}, nv={nv}",
                    qpos.len(),
                    qvel.len()
                ),
            });
        }
        // Gymnasium: reset() (mj_resetData + reset_model), then set_state(qpos, qvel).
        self.sim.data.reset();
        self.sim.set_state(qpos, qvel);
        Ok(self.obs())
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.step_as(action, ActionDtype::F64)
    }

    fn step_as(&mut self, action: &[f64], dtype: ActionDtype) -> Result<Step, EnvError> {
        check_action(T::ID, &self.act_space, action)?;
        let (reward, terminated, info) = self.task.step(&mut self.sim, action, dtype);
        Ok(Step {
            obs: self.obs(),
            reward,
            terminated,
            truncated: false,
            info,
        })
    }

    fn reset_info(&self) -> Info {
        self.task.reset_info(&self.sim)
    }

    fn state(&self) -> Option<EnvState> {
        Some(EnvState::Mujoco {
            qpos: self.sim.qpos().to_vec(),
            qvel: self.sim.qvel().to_vec(),
        })
    }

    fn dt(&self) -> Option<f64> {
        Some(self.sim.dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_task_makes_with_gymnasium_dims() {
        // (id, obs dim, action dim) as Gymnasium 1.4.0 reports them.
        let dims = [
            ("HalfCheetah-v5", 17, 6),
            ("Hopper-v5", 11, 3),
            ("Walker2d-v5", 17, 6),
            ("Ant-v5", 105, 8),
            ("Swimmer-v5", 8, 2),
            ("Reacher-v5", 10, 2),
            ("Humanoid-v5", 348, 17),
            ("InvertedPendulum-v5", 4, 1),
            ("InvertedDoublePendulum-v5", 9, 1),
        ];
        for (id, o, a) in dims {
            let mut env = crate::make(id, &Kwargs::default(), None).unwrap();
            assert_eq!(env.observation_space().dim(), o, "{id}");
            assert_eq!(env.action_space().dim(), a, "{id}");
            let obs = env.reset(0);
            assert_eq!(obs.len(), o, "{id}");
            let s = env.step(&vec![0.1; a]).unwrap();
            assert_eq!(s.obs.len(), o, "{id}");
            assert!(s.reward.is_finite(), "{id}");
        }
    }

    #[test]
    fn f32_actions_take_numpy_numerics_and_f64_ones_keep_the_trainers() {
        use crate::numpy::pairwise_sum;
        // Ant: eight actions, so NumPy's sum takes its eight-accumulator path.
        let action: Vec<f64> = [0.91f32, -0.33, 0.58, -0.97, 0.12, 0.77, -0.45, 0.64]
            .iter()
            .map(|&a| a as f64)
            .collect();
        let step = |dtype: Option<ActionDtype>| {
            let mut env = crate::make("Ant-v5", &Kwargs::default(), None).unwrap();
            env.reset(4);
            match dtype {
                None => env.step(&action).unwrap(),
                Some(d) => env.step_as(&action, d).unwrap(),
            }
        };
        let (plain, f64s, f32s) = (
            step(None),
            step(Some(ActionDtype::F64)),
            step(Some(ActionDtype::F32)),
        );
        assert_eq!(plain, f64s, "step is step_as(F64)");
        assert_eq!(
            plain.obs, f32s.obs,
            "the dtype does not change the dynamics"
        );
        let w = 0.5;
        assert_eq!(plain.info.get("reward_ctrl"), Some(-(w * sum_sq(&action))));
        let sq: Vec<f32> = action.iter().map(|&a| (a as f32) * (a as f32)).collect();
        let want = -((w as f32 * pairwise_sum(&sq)) as f64);
        assert_eq!(f32s.info.get("reward_ctrl"), Some(want));
        assert_ne!(f32s.info.get("reward_ctrl"), plain.info.get("reward_ctrl"));
    }

    #[test]
    fn state_and_dt_are_gymnasiums() {
        let mut env = crate::make("Hopper-v5", &Kwargs::default(), None).unwrap();
        assert_eq!(env.dt(), Some(0.002 * 4.0), "timestep * frame_skip");
        env.reset(3);
        let s = env.step(&[0.2, -0.4, 0.6]).unwrap();
        let Some(EnvState::Mujoco { qpos, qvel }) = env.state() else {
            panic!("a MuJoCo task has qpos and qvel");
        };
        assert_eq!(qpos[0], s.info.get("x_position").unwrap());
        let mut other = crate::make("Hopper-v5", &Kwargs::default(), None).unwrap();
        let obs = other
            .reset_to_state(&EnvState::Mujoco { qpos, qvel })
            .unwrap();
        assert_eq!(obs, s.obs, "state() restores the same observation");
        let mut p = crate::make("Pendulum-v1", &Kwargs::default(), None).unwrap();
        assert_eq!(p.dt(), None);
        p.reset_to_state(&EnvState::Classic(vec![0.5, -1.5]))
            .unwrap();
        assert_eq!(p.state(), Some(EnvState::Classic(vec![0.5, -1.5])));
    }

    #[test]
    fn bad_actions_are_errors() {
        let mut env = crate::make("Hopper-v5", &Kwargs::default(), None).unwrap();
        env.reset(0);
        assert!(matches!(
            env.step(&[0.0; 2]),
            Err(EnvError::ActionDim { .. })
        ));
        assert!(matches!(
            env.step(&[0.0, f64::NAN, 0.0]),
            Err(EnvError::ActionNotFinite { .. })
        ));
        assert!(matches!(
            env.step(&[0.0, f64::INFINITY, 0.0]),
            Err(EnvError::ActionNotFinite { .. })
        ));
        assert!(
            env.step(&[5.0, -5.0, 0.0]).is_ok(),
            "out-of-range actions are accepted, as in Gymnasium"
        );
    }

    #[test]
    fn bad_state_and_kwargs_are_errors() {
        let mut env = crate::make("Hopper-v5", &Kwargs::default(), None).unwrap();
        let e = env.reset_to_state(&EnvState::Mujoco {
            qpos: vec![0.0; 3],
            qvel: vec![0.0; 6],
        });
        assert!(matches!(e, Err(EnvError::BadState { .. })));
        assert!(matches!(
            env.reset_to_state(&EnvState::Classic(vec![0.0])),
            Err(EnvError::BadState { .. })
        ));
        let k = Kwargs::default().with("ctrl_cost_weight", "x");
        assert!(matches!(
            crate::make("Hopper-v5", &k, None).err(),
            Some(EnvError::BadKwarg { .. })
        ));
        let k = Kwargs::default().with("nope", 1.0);
        assert!(matches!(
            crate::make("Ant-v5", &k, None).err(),
            Some(EnvError::UnknownKwarg { .. })
        ));
        let k = Kwargs::default().with("main_body", "tor\0so");
        assert!(matches!(
            crate::make("Ant-v5", &k, None).err(),
            Some(EnvError::BadKwarg { .. })
        ));
        let k = Kwargs::default().with("main_body", 99);
        assert!(matches!(
            crate::make("Ant-v5", &k, None).err(),
            Some(EnvError::BadKwarg { .. })
        ));
        assert!(
            crate::make(
                "Ant-v5",
                &Kwargs::default().with("main_body", "torso"),
                None
            )
            .is_ok()
        );
        let k = Kwargs::default().with("xml_file", "/nonexistent/model.xml");
        assert!(crate::make("Ant-v5", &k, None).is_err());
        let k = Kwargs::default().with("frame_skip", 0);
        assert!(matches!(
            crate::make("Ant-v5", &k, None).err(),
            Some(EnvError::BadKwarg { .. })
        ));
    }

    #[derive(Clone, Copy, Debug)]
    enum Noise {
        Uniform(f64),
        Normal(f64),
    }

    /// Deviations from init_qpos / init_qvel over many resets.
    fn deviations<T: Task>() -> (Vec<f64>, Vec<f64>) {
        let mut env = MujocoEnv::<T>::new(&Kwargs::default()).unwrap();
        let (q0, v0) = (env.sim().init_qpos.clone(), env.sim().init_qvel.clone());
        let (mut dq, mut dv) = (Vec::new(), Vec::new());
        for seed in 0..300 {
            env.reset(seed);
            dq.extend(env.sim().qpos().iter().zip(&q0).map(|(a, b)| a - b));
            dv.extend(env.sim().qvel().iter().zip(&v0).map(|(a, b)| a - b));
        }
        (dq, dv)
    }

    fn check_noise(id: &str, what: &str, x: &[f64], noise: Noise) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let max = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        match noise {
            Noise::Uniform(s) => {
                assert!(
                    max <= s && max > 0.99 * s,
                    "{id} {what}: max |dev| {max} for U(±{s})"
                );
                let want = s / 3f64.sqrt();
                assert!(
                    (sd / want - 1.0).abs() < 0.05,
                    "{id} {what}: sd {sd}, U(±{s}) has {want}"
                );
            }
            Noise::Normal(s) => {
                assert!(
                    max > 2.5 * s,
                    "{id} {what}: max |dev| {max} too small for N(0, {s}²)"
                );
                assert!(
                    (sd / s - 1.0).abs() < 0.05,
                    "{id} {what}: sd {sd} for N(0, {s}²)"
                );
            }
        }
        assert!(mean.abs() < 0.1 * sd, "{id} {what}: mean {mean}");
    }

    #[test]
    fn reset_noise_follows_gymnasium_distributions() {
        use Noise::{Normal, Uniform};
        fn case<T: Task>(q: Noise, v: Noise) {
            let (dq, dv) = deviations::<T>();
            check_noise(T::ID, "qpos", &dq, q);
            check_noise(T::ID, "qvel", &dv, v);
        }
        case::<Hopper>(Uniform(5e-3), Uniform(5e-3));
        case::<Walker2d>(Uniform(5e-3), Uniform(5e-3));
        case::<HalfCheetah>(Uniform(0.1), Normal(0.1));
        case::<Swimmer>(Uniform(0.1), Uniform(0.1));
        case::<Ant>(Uniform(0.1), Normal(0.1));
        case::<Humanoid>(Uniform(1e-2), Uniform(1e-2));
        case::<InvertedPendulum>(Uniform(0.01), Uniform(0.01));
        case::<InvertedDoublePendulum>(Uniform(0.1), Normal(0.1));
    }

    #[test]
    fn reset_noise_has_gymnasium_scale() {
        // Hopper: uniform(-5e-3, 5e-3) on init_qpos / init_qvel.
        let mut env = MujocoEnv::<Hopper>::new(&Kwargs::default()).unwrap();
        let init_q = env.sim().init_qpos.clone();
        let mut max_dev: f64 = 0.0;
        for seed in 0..50 {
            env.reset(seed);
            for (a, b) in env.sim().qpos().iter().zip(&init_q) {
                max_dev = max_dev.max((a - b).abs());
            }
            assert!(env.sim().qvel().iter().all(|v| v.abs() <= 5e-3));
        }
        assert!(max_dev <= 5e-3 && max_dev > 4e-3, "{max_dev}");
        // Reacher: goal inside the disc of radius 0.2, goal velocity zero.
        let mut env = MujocoEnv::<Reacher>::new(&Kwargs::default()).unwrap();
        for seed in 0..50 {
            env.reset(seed);
            let q = env.sim().qpos();
            let (gx, gy) = (q[q.len() - 2], q[q.len() - 1]);
            assert!((gx * gx + gy * gy).sqrt() < 0.2);
            let v = env.sim().qvel();
            assert_eq!(&v[v.len() - 2..], &[0.0, 0.0]);
        }
    }
}
