//! Classic control in pure Rust: `Pendulum-v1` and `MountainCarContinuous-v0`,
//! step for step as Gymnasium 1.4.0 computes them (including NumPy's float32
//! rounding where Gymnasium stores its state as float32).

use rand::Rng as _;
use rpsa_core::Rng;

use crate::EnvError;
use crate::env::{BoxSpace, Env, EnvState, Info, Step, check_action};
use crate::kwargs::Kwargs;
use crate::numpy::{ActionDtype, pow2, pow2_f32};

/// `Pendulum-v1`: swing a pendulum up and hold it (Gymnasium's `PendulumEnv`).
pub struct Pendulum {
    g: f64,
    th: f64,
    thdot: f64,
    obs_space: BoxSpace,
    act_space: BoxSpace,
}

impl Pendulum {
    pub const ID: &'static str = "Pendulum-v1";
    const MAX_SPEED: f64 = 8.0;
    const MAX_TORQUE: f64 = 2.0;
    const DT: f64 = 0.05;
    const M: f64 = 1.0;
    const L: f64 = 1.0;

    /// Keyword arguments: `g` (gravity, default 10.0).
    pub fn new(kwargs: &Kwargs) -> Result<Self, EnvError> {
        kwargs.check_known(Self::ID, &["g"])?;
        let g = kwargs.f64_or(Self::ID, "g", 10.0)?;
        Ok(Self {
            g,
            th: 0.0,
            thdot: 0.0,
            obs_space: BoxSpace::new(vec![-1.0, -1.0, -8.0], vec![1.0, 1.0, 8.0]),
            act_space: BoxSpace::uniform(1, -Self::MAX_TORQUE, Self::MAX_TORQUE),
        })
    }

    fn obs(&self) -> Vec<f64> {
        // Gymnasium returns float32 observations.
        [self.th.cos(), self.th.sin(), self.thdot]
            .iter()
            .map(|&x| x as f32 as f64)
            .collect()
    }
}

/// `((x + π) mod 2π) − π` with NumPy's floored modulo.
fn angle_normalize(x: f64) -> f64 {
    (x + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

impl Env for Pendulum {
    fn id(&self) -> &str {
        Self::ID
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    fn reset_with(&mut self, rng: &mut Rng) -> Vec<f64> {
        // uniform(low=-[π, 1], high=[π, 1])
        let pi = std::f64::consts::PI;
        self.th = -pi + 2.0 * pi * rng.random::<f64>();
        self.thdot = -1.0 + 2.0 * rng.random::<f64>();
        self.obs()
    }
    fn state(&self) -> Option<EnvState> {
        Some(EnvState::Classic(vec![self.th, self.thdot]))
    }
    fn reset_to_state(&mut self, state: &EnvState) -> Result<Vec<f64>, EnvError> {
        match state {
            EnvState::Classic(s) if s.len() == 2 => {
                self.th = s[0];
                self.thdot = s[1];
                Ok(self.obs())
            }
            _ => Err(EnvError::BadState {
                env: Self::ID.into(),
                message: "expected state [theta, theta_dot]".into(),
            }),
        }
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.step_as(action, ActionDtype::F64)
    }
    fn step_as(&mut self, action: &[f64], dtype: ActionDtype) -> Result<Step, EnvError> {
        check_action(Self::ID, &self.act_space, action)?;
        let (th, thdot, g, m, l, dt) = (self.th, self.thdot, self.g, Self::M, Self::L, Self::DT);
        // u = np.clip(u, -max_torque, max_torque)[0] keeps the action's dtype;
        // the state (θ, θ̇) is float64. With a float32 u, `0.001 * u**2` and
        // `3.0 / (m * l**2) * u` are float32 products (NEP 50), then promoted.
        let (u_cost, u_torque) = match dtype {
            ActionDtype::F64 => {
                let u = action[0].clamp(-Self::MAX_TORQUE, Self::MAX_TORQUE);
                (0.001 * (u * u), 3.0 / (m * l * l) * u)
            }
            ActionDtype::F32 => {
                let max = Self::MAX_TORQUE as f32;
                let u = (action[0] as f32).clamp(-max, max);
                (
                    (0.001f32 * pow2_f32(u)) as f64,
                    ((3.0 / (m * l * l)) as f32 * u) as f64,
                )
            }
        };
        // `**2` of the float64 state: libm's pow (as Gymnasium's NumPy scalars).
        let sq = |v: f64| match dtype {
            ActionDtype::F64 => v.powi(2),
            ActionDtype::F32 => pow2(v),
        };
        let costs = sq(angle_normalize(th)) + 0.1 * sq(thdot) + u_cost;
        let newthdot = thdot + (3.0 * g / (2.0 * l) * th.sin() + u_torque) * dt;
        let newthdot = newthdot.clamp(-Self::MAX_SPEED, Self::MAX_SPEED);
        let newth = th + newthdot * dt;
        self.th = newth;
        self.thdot = newthdot;
        Ok(Step {
            obs: self.obs(),
            reward: -costs,
            terminated: false,
            truncated: false,
            info: Info::default(),
        })
    }
}

/// A NumPy scalar or a Python float, with NEP 50's promotion rules: float32
/// with a Python float stays float32; float32 with float64 becomes float64.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Num {
    F32(f32),
    F64(f64),
    Py(f64),
}

impl Num {
    fn v(self) -> f64 {
        match self {
            Num::F32(x) => x as f64,
            Num::F64(x) | Num::Py(x) => x,
        }
    }

    fn binop(self, other: Num, op32: fn(f32, f32) -> f32, op64: fn(f64, f64) -> f64) -> Num {
        use Num::*;
        match (self, other) {
            (F32(a), F32(b)) => F32(op32(a, b)),
            (F32(a), Py(b)) => F32(op32(a, b as f32)),
            (Py(a), F32(b)) => F32(op32(a as f32, b)),
            (Py(a), Py(b)) => Py(op64(a, b)),
            (a, b) => F64(op64(a.v(), b.v())),
        }
    }

    fn add(self, o: Num) -> Num {
        self.binop(o, |a, b| a + b, |a, b| a + b)
    }
    fn sub(self, o: Num) -> Num {
        self.binop(o, |a, b| a - b, |a, b| a - b)
    }
    fn mul(self, o: Num) -> Num {
        self.binop(o, |a, b| a * b, |a, b| a * b)
    }
}

/// `MountainCarContinuous-v0` (Gymnasium's `Continuous_MountainCarEnv`).
pub struct MountainCarContinuous {
    goal_velocity: f64,
    position: Num,
    velocity: Num,
    obs_space: BoxSpace,
    act_space: BoxSpace,
}

impl MountainCarContinuous {
    pub const ID: &'static str = "MountainCarContinuous-v0";
    const MIN_POSITION: f64 = -1.2;
    const MAX_POSITION: f64 = 0.6;
    const MAX_SPEED: f64 = 0.07;
    const GOAL_POSITION: f64 = 0.45;
    const POWER: f64 = 0.0015;

    /// Keyword arguments: `goal_velocity` (default 0).
    pub fn new(kwargs: &Kwargs) -> Result<Self, EnvError> {
        kwargs.check_known(Self::ID, &["goal_velocity"])?;
        let goal_velocity = kwargs.f64_or(Self::ID, "goal_velocity", 0.0)?;
        let f = |x: f64| x as f32 as f64;
        Ok(Self {
            goal_velocity,
            position: Num::F64(0.0),
            velocity: Num::F64(0.0),
            obs_space: BoxSpace::new(
                vec![f(Self::MIN_POSITION), f(-Self::MAX_SPEED)],
                vec![f(Self::MAX_POSITION), f(Self::MAX_SPEED)],
            ),
            act_space: BoxSpace::uniform(1, -1.0, 1.0),
        })
    }

    fn obs(&self) -> Vec<f64> {
        vec![
            self.position.v() as f32 as f64,
            self.velocity.v() as f32 as f64,
        ]
    }
}

impl Env for MountainCarContinuous {
    fn id(&self) -> &str {
        Self::ID
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    fn reset_with(&mut self, rng: &mut Rng) -> Vec<f64> {
        // np.array([uniform(-0.6, -0.4), 0]): float64 until the first step.
        self.position = Num::F64(-0.6 + 0.2 * rng.random::<f64>());
        self.velocity = Num::F64(0.0);
        self.obs()
    }
    fn state(&self) -> Option<EnvState> {
        Some(EnvState::Classic(vec![
            self.position.v(),
            self.velocity.v(),
        ]))
    }
    fn reset_to_state(&mut self, state: &EnvState) -> Result<Vec<f64>, EnvError> {
        match state {
            EnvState::Classic(s) if s.len() == 2 => {
                self.position = Num::F64(s[0]);
                self.velocity = Num::F64(s[1]);
                Ok(self.obs())
            }
            _ => Err(EnvError::BadState {
                env: Self::ID.into(),
                message: "expected state [position, velocity]".into(),
            }),
        }
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.step_as(action, ActionDtype::F64)
    }
    fn step_as(&mut self, action: &[f64], dtype: ActionDtype) -> Result<Step, EnvError> {
        check_action(Self::ID, &self.act_space, action)?;
        let a = action[0];
        // min(max(action[0], -1.0), 1.0): the Python constant replaces the
        // NumPy scalar (of the action's dtype) where the action is out of range.
        let force = if a < -1.0 {
            Num::Py(-1.0)
        } else if a > 1.0 {
            Num::Py(1.0)
        } else {
            match dtype {
                ActionDtype::F64 => Num::F64(a),
                ActionDtype::F32 => Num::F32(a as f32),
            }
        };
        let mut position = self.position;
        let three_pos = Num::Py(3.0).mul(position);
        let cos_term = Num::Py(0.0025 * three_pos.v().cos());
        let rhs = force.mul(Num::Py(Self::POWER)).sub(cos_term);
        let mut velocity = self.velocity.add(rhs);
        if velocity.v() > Self::MAX_SPEED {
            velocity = Num::Py(Self::MAX_SPEED);
        }
        if velocity.v() < -Self::MAX_SPEED {
            velocity = Num::Py(-Self::MAX_SPEED);
        }
        position = position.add(velocity);
        if position.v() > Self::MAX_POSITION {
            position = Num::Py(Self::MAX_POSITION);
        }
        if position.v() < Self::MIN_POSITION {
            position = Num::Py(Self::MIN_POSITION);
        }
        if position.v() == Self::MIN_POSITION && velocity.v() < 0.0 {
            velocity = Num::Py(0.0);
        }
        let terminated = position.v() >= Self::GOAL_POSITION && velocity.v() >= self.goal_velocity;
        let mut reward = if terminated { 100.0 } else { 0.0 };
        // math.pow(action[0], 2): a Python float, in either dtype (the square
        // of a float32 is exact in f64).
        reward -= a.powi(2) * 0.1;
        // self.state = np.array([position, velocity], dtype=np.float32)
        self.position = Num::F32(position.v() as f32);
        self.velocity = Num::F32(velocity.v() as f32);
        Ok(Step {
            obs: self.obs(),
            reward,
            terminated,
            truncated: false,
            info: Info::default(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_normalize_matches_numpy_floored_modulo() {
        assert!((angle_normalize(0.0)).abs() < 1e-15);
        assert!(
            (angle_normalize(3.0 * std::f64::consts::PI) - (-std::f64::consts::PI)).abs() < 1e-12
        );
        assert!((angle_normalize(-0.5) + 0.5).abs() < 1e-15);
        assert!((angle_normalize(-7.0) - (-7.0 + 2.0 * std::f64::consts::PI)).abs() < 1e-12);
    }

    #[test]
    fn pendulum_upright_at_rest_has_zero_cost() {
        let mut env = Pendulum::new(&Kwargs::default()).unwrap();
        env.reset_to_state(&EnvState::Classic(vec![0.0, 0.0]))
            .unwrap();
        let s = env.step(&[0.0]).unwrap();
        assert_eq!(s.reward, 0.0);
        assert_eq!(s.obs, vec![1.0, 0.0, 0.0]);
    }

    #[test]
    fn pendulum_rejects_bad_actions() {
        let mut env = Pendulum::new(&Kwargs::default()).unwrap();
        env.reset(0);
        assert!(matches!(
            env.step(&[0.0, 1.0]),
            Err(EnvError::ActionDim { .. })
        ));
        assert!(matches!(
            env.step(&[f64::NAN]),
            Err(EnvError::ActionNotFinite { .. })
        ));
        // Out of range is clipped, as in Gymnasium.
        env.reset_to_state(&EnvState::Classic(vec![0.0, 0.0]))
            .unwrap();
        let a = env.step(&[5.0]).unwrap();
        env.reset_to_state(&EnvState::Classic(vec![0.0, 0.0]))
            .unwrap();
        let b = env.step(&[2.0]).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn mountain_car_reaches_goal_with_full_throttle_swing() {
        let mut env = MountainCarContinuous::new(&Kwargs::default()).unwrap();
        env.reset(3);
        let mut done = false;
        for t in 0..999 {
            let v = env.velocity.v();
            let a = if v >= 0.0 { 1.0 } else { -1.0 };
            let s = env.step(&[a]).unwrap();
            if s.terminated {
                assert!(s.reward > 99.0, "t={t}");
                done = true;
                break;
            }
        }
        assert!(done, "bang-bang controller should reach the goal");
    }

    #[test]
    fn num_promotion_follows_nep50() {
        assert_eq!(Num::F32(0.1).add(Num::Py(0.2)), Num::F32(0.1f32 + 0.2f32));
        assert_eq!(
            Num::F32(0.1).add(Num::F64(0.2)),
            Num::F64(0.1f32 as f64 + 0.2)
        );
        assert_eq!(Num::Py(0.1).add(Num::Py(0.2)), Num::Py(0.1 + 0.2));
    }
}
