//! The environment benchmark without the CLI (which pulls in burn):
//! `cargo run --release -p rpsa-envs --example bench_env -- [STEPS] [ID ...]`.
//! `rpsa bench env` prints the same figures.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let steps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let mut ids: Vec<&str> = args.iter().skip(1).map(String::as_str).collect();
    if ids.is_empty() {
        ids = vec!["Hopper-v5", "HalfCheetah-v5", "Ant-v5", "Humanoid-v5"];
    }
    println!(
        "{:<16} {:>3} {:>12} {:>14} {:>12} {:>7} {:>12} {:>12} {:>8}",
        "env",
        "fs",
        "env steps/s",
        "mj_step/s",
        "raw/fs",
        "ratio",
        "1 thread",
        "2 threads",
        "scaling"
    );
    for id in ids {
        let b = rpsa_envs::bench::bench_env(id, steps, 3, &[1, 2])?;
        let t1 = b.threads[0].1;
        let t2 = b.threads[1].1;
        println!(
            "{:<16} {:>3} {:>12.0} {:>14.0} {:>12.0} {:>7.3} {:>12.0} {:>12.0} {:>8.2}",
            b.id,
            b.frame_skip,
            b.env_steps_per_s,
            b.mj_steps_per_s,
            b.raw_env_steps_per_s,
            b.ratio,
            t1,
            t2,
            t2 / t1
        );
    }
    Ok(())
}
