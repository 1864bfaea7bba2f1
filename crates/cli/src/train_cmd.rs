//! `rpsa train`, `rpsa resume`, `rpsa eval`: the hybrid trainer's command line.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rpsa_core::lock::{self, RunLock};
use rpsa_erl::{Algo, GenerationReport, TrainConfig, Trainer};

#[derive(Args)]
pub struct TrainArgs {
    /// Algorithm: rpsa-rl, r1es-rl, r1es or sac
    #[arg(long, default_value = "rpsa-rl")]
    pub algo: String,
    /// Gymnasium ID of the environment (see `rpsa env list`)
    #[arg(long, default_value = "Pendulum-v1")]
    pub env: String,
    /// Total environment steps (every rollout counts)
    #[arg(long, default_value_t = 30_000)]
    pub steps: u64,
    /// Seed of every random draw
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// TOML file overriding the preset (same keys as the run's config.toml)
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one key, e.g. --set sac.batch_size=256 --set es.sigma0=0.1 (repeatable)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Run directory (default runs/<algo>/<env>/seed<seed>)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Rollout worker threads (0: all cores); results do not depend on it
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar (one line per evaluation instead)
    #[arg(long)]
    pub quiet: bool,
    /// Stop at the first checkpoint at or after STEPS (continue with `rpsa resume`)
    #[arg(long, value_name = "STEPS")]
    pub pause_at: Option<u64>,
}

#[derive(Args)]
pub struct ResumeArgs {
    /// Run directory written by `rpsa train`
    pub dir: PathBuf,
    /// No progress bar
    #[arg(long)]
    pub quiet: bool,
    /// Stop at the first checkpoint at or after STEPS (continue with `rpsa resume` again)
    #[arg(long, value_name = "STEPS")]
    pub pause_at: Option<u64>,
}

#[derive(Args)]
pub struct EvalArgs {
    /// Run directory written by `rpsa train`
    pub dir: PathBuf,
    /// Deterministic episodes
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Seed of the episodes' initial states
    #[arg(long, default_value_t = 12345)]
    pub seed: u64,
}

fn progress(quiet: bool, target: u64, done: u64) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(target);
    pb.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps  {msg}  ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_position(done);
    pb
}

fn drive(mut trainer: Trainer, quiet: bool, pause_at: Option<u64>) -> Result<()> {
    if let Some(p) = pause_at {
        if trainer.config().checkpoint_every_steps == 0 {
            bail!("--pause-at {p} needs checkpoints: checkpoint_every_steps is 0");
        }
        if p < trainer.config().steps && trainer.total_steps() >= p {
            println!(
                "paused: {} steps already (--pause-at {p}); nothing to do in {}",
                trainer.total_steps(),
                trainer.dir().display()
            );
            return Ok(());
        }
        trainer.stop_after_checkpoint_at = Some(p);
    }
    let pb = progress(quiet, trainer.config().steps, trainer.total_steps());
    let mut last_eval = f64::NAN;
    let dir = trainer.dir().to_path_buf();
    let result = trainer.run(|r: &GenerationReport| {
        if let Some(e) = &r.eval {
            last_eval = e.get("eval/return").unwrap_or(f64::NAN);
            if quiet {
                println!(
                    "step {:>9}  eval/return {:>10.2}  {:>7.0} steps/s",
                    r.total_steps, last_eval, r.steps_per_s
                );
            }
        }
        let train = r
            .metrics
            .get("charts/best_return")
            .or_else(|| r.metrics.get("charts/sac_return"))
            .unwrap_or(f64::NAN);
        let lambda = r
            .metrics
            .get("es/lambda")
            .map(|l| format!("  λ {l:.0}"))
            .unwrap_or_default();
        pb.set_position(r.total_steps.min(r.target_steps));
        pb.set_message(format!(
            "gen {}  train {train:.1}  eval {last_eval:.1}{lambda}  {:.0} steps/s",
            r.generation, r.steps_per_s
        ));
    });
    pb.finish_and_clear();
    result.with_context(|| {
        format!(
            "training in {} stopped; the last checkpoint there is intact",
            dir.display()
        )
    })?;
    if trainer.total_steps() < trainer.config().steps {
        println!(
            "paused at the checkpoint of step {} (--pause-at); continue with `rpsa resume {}`",
            trainer.total_steps(),
            dir.display()
        );
    } else {
        println!(
            "done: {} steps; final eval/return {last_eval:.2}; run directory {}",
            trainer.total_steps(),
            dir.display()
        );
    }
    Ok(())
}

pub fn train(args: &TrainArgs) -> Result<()> {
    let algo = Algo::parse(&args.algo)?;
    let base = TrainConfig::preset(algo, &args.env, args.steps, args.seed);
    let file = match &args.config {
        Some(p) => {
            Some(std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
        }
        None => None,
    };
    let mut sets = args.sets.clone();
    if let Some(t) = args.threads {
        sets.push(format!("threads={t}"));
    }
    let cfg = TrainConfig::resolve(base, file.as_deref(), &sets)?;
    let out = args.out.clone().unwrap_or_else(|| {
        Path::new("runs")
            .join(cfg.algo.name())
            .join(&cfg.env)
            .join(format!("seed{}", cfg.seed))
    });
    // Held until the run stops; a grid runner parent hands its lock over.
    let _lock = RunLock::acquire_handed(&out, lock::handed_by_env())?;
    let trainer = Trainer::create(cfg, &out)?;
    drive(trainer, args.quiet, args.pause_at)
}

pub fn resume(args: &ResumeArgs) -> Result<()> {
    let _lock = RunLock::acquire_handed(&args.dir, lock::handed_by_env())?;
    let trainer =
        Trainer::resume(&args.dir).with_context(|| format!("resuming {}", args.dir.display()))?;
    drive(trainer, args.quiet, args.pause_at)
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let mut trainer =
        Trainer::resume(&args.dir).with_context(|| format!("loading {}", args.dir.display()))?;
    let (name, returns) = trainer.evaluate_deployed(args.episodes, args.seed)?;
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    println!(
        "{} {} ({name} policy, {} steps): {mean:.2} ± {std:.2} over {} episodes",
        trainer.config().algo.name(),
        trainer.config().env,
        trainer.total_steps(),
        returns.len()
    );
    println!(
        "{}",
        serde_json::json!({"mean": mean, "std": std, "episodes": returns.len(), "policy": name, "returns": returns})
    );
    Ok(())
}
