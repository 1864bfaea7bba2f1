//! SAC and TD3 learn, through the trainer's learner loop (the code `rpsa train --algo sac`
//! ships): Pendulum-v1 with the SB3 preset reaches a mean evaluation return
//! (10 deterministic test episodes, every 1000 steps) >= -200 within 15k
//! steps. Slow (minutes in a debug build); run it with
//!   SEED=s cargo test --release -p rpsa-erl --test learning -- --ignored --nocapture

use rpsa_agents::SacConfig;
use rpsa_erl::{Algo, TrainConfig, Trainer};

/// Trains `cfg` on one thread, evaluating every 1000 steps on 10 episodes,
/// and asserts that some evaluation reaches -200.
fn learns(mut cfg: TrainConfig) {
    let seed = cfg.seed;
    cfg.eval.every_steps = 1000;
    cfg.eval.episodes = 10;
    cfg.threads = 1;
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(cfg, tmp.path()).unwrap();
    let mut best = f64::NEG_INFINITY;
    t.run(|r| {
        for e in &r.evals {
            let ret = e.get("eval/return").unwrap();
            eprintln!("seed {seed} step {} eval {ret:.1}", e.get("step").unwrap());
            best = best.max(ret);
        }
    })
    .unwrap();
    eprintln!("seed {seed}: best eval {best:.1}");
    assert!(best >= -200.0, "seed {seed}: best eval {best}");
}

#[test]
#[ignore]
fn pendulum_learns() {
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let mut cfg = TrainConfig::preset(Algo::Sac, "Pendulum-v1", 15_000, seed);
    cfg.sac = SacConfig::sb3();
    learns(cfg);
}

/// TD3 learns through the same loop (`rpsa train --algo td3`, its preset:
/// SB3's TD3 with the RL Zoo's exploration noise): Pendulum-v1 reaches a
/// mean evaluation return >= -200 within 15k steps. The seed is `SEED`, or
/// else drawn from the clock (and printed), so that no seed is tuned for.
///   SEED=s cargo test --release -p rpsa-erl --test learning td3 -- --ignored --nocapture
#[test]
#[ignore]
fn td3_pendulum_learns() {
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.subsec_nanos() as u64 % 1000)
        });
    learns(TrainConfig::preset(Algo::Td3, "Pendulum-v1", 15_000, seed));
}
