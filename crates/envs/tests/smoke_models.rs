//! Loads every MuJoCo model the project uses and steps it.
#![cfg(feature = "mujoco")]

use rpsa_envs::assets::load_model;

const MODELS: &[&str] = &[
    "half_cheetah.xml",
    "hopper.xml",
    "walker2d_v5.xml",
    "ant.xml",
    "swimmer.xml",
    "reacher.xml",
    "humanoid.xml",
    "inverted_pendulum.xml",
    "inverted_double_pendulum.xml",
];

#[test]
fn every_model_loads_and_steps() {
    for name in MODELS {
        let model = load_model(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut data = model.make_data();
        let nu = model.ffi().nu as usize;
        assert!(nu > 0, "{name} has no actuators");
        let q0: Vec<f64> = data.qpos().to_vec();
        for t in 0..50 {
            let ctrl = data.ctrl_mut();
            for (i, c) in ctrl.iter_mut().enumerate() {
                *c = (0.3 * (t as f64 + i as f64)).sin();
            }
            data.step();
        }
        let q1: Vec<f64> = data.qpos().to_vec();
        assert!(q1.iter().all(|x| x.is_finite()), "{name}: non-finite qpos");
        assert!(
            q0.iter().zip(&q1).any(|(a, b)| a != b),
            "{name}: state did not change"
        );
        assert!(data.time() > 0.0, "{name}: time did not advance");
    }
}
