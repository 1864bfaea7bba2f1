//! `rpsa demo`: loads a Gymnasium MuJoCo model on the real MuJoCo library and
//! steps it with seeded random controls.

use anyhow::{Context, Result};
use clap::Args;
use rand::Rng as _;
use rpsa_core::rng::{derive_rng, streams};

#[derive(Args)]
pub struct DemoArgs {
    /// MJCF asset of Gymnasium 1.4.0 to load (e.g. hopper.xml, half_cheetah.xml)
    #[arg(long, default_value = "hopper.xml")]
    pub model: String,
    /// Number of MuJoCo steps (mj_step calls)
    #[arg(long, default_value_t = 1000)]
    pub steps: usize,
    /// Seed of the random controls
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let model = rpsa_envs::assets::load_model(&args.model)
        .with_context(|| format!("loading {}", args.model))?;
    let mut data = model.make_data();
    let ffi = model.ffi();
    let (nq, nv, nu) = (ffi.nq as usize, ffi.nv as usize, ffi.nu as usize);
    let mut rng = derive_rng(args.seed, &[streams::POLICY]);
    let start = std::time::Instant::now();
    let x0 = data.qpos()[0];
    for _ in 0..args.steps {
        for c in data.ctrl_mut().iter_mut() {
            *c = rng.random_range(-1.0..=1.0);
        }
        data.step();
    }
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "MuJoCo {} | {}: nq={nq} nv={nv} nu={nu} | {} steps in {:.3}s ({:.0} steps/s), sim time {:.3}s, qpos[0] {:.4} -> {:.4}",
        mujoco_rs::mujoco_version(),
        args.model,
        args.steps,
        elapsed,
        args.steps as f64 / elapsed.max(1e-9),
        data.time(),
        x0,
        data.qpos()[0]
    );
    Ok(())
}
