//! What the trainer's tests share: the `--set` values of a small run, so that
//! a Pendulum-v1 run of a few thousand steps takes a second or two.
#![allow(dead_code)] // each test file uses a part

use rpsa_erl::{Algo, TrainConfig};

/// A small run of `algo`: 16-16 networks, batches of 32, learning from step
/// 200 out of a 5000-transition buffer (TD3's too when it is the learner),
/// λ = 4, two evaluation episodes every 1000 steps; then `extra`.
pub fn small_sets(algo: Algo, extra: &[String]) -> Vec<String> {
    let sac = [
        "sac.hidden=[16, 16]",
        "sac.batch_size=32",
        "sac.learning_starts=200",
        "sac.buffer_size=5000",
    ];
    let td3 = [
        "td3.hidden=[16, 16]",
        "td3.batch_size=32",
        "td3.learning_starts=200",
        "td3.buffer_size=5000",
    ];
    let common = [
        "eval.every_steps=1000",
        "eval.episodes=2",
        "es.r1es.lambda=4",
    ];
    let td3: &[&str] = if algo.learner() == Some("td3") {
        &td3
    } else {
        &[]
    };
    sac.iter()
        .chain(&common)
        .chain(td3)
        .map(|s| s.to_string())
        .chain(extra.iter().cloned())
        .collect()
}

/// The preset of `algo` on Pendulum-v1 for `steps` with `seed`, under `sets`.
pub fn pendulum(algo: Algo, steps: u64, seed: u64, sets: &[String]) -> TrainConfig {
    TrainConfig::resolve(
        TrainConfig::preset(algo, "Pendulum-v1", steps, seed),
        None,
        sets,
    )
    .unwrap()
}
