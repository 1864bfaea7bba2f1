//! `rpsa train`, `rpsa resume`, `rpsa eval`: the hybrid trainer's command line.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rpsa_core::RunDir;
use rpsa_core::lock::{self, RunLock};
use rpsa_erl::dist::Transport;
use rpsa_erl::trainer::EVAL_FILE;
use rpsa_erl::{Algo, GenerationReport, RunArgs, RunEnd, TrainConfig, Trainer};

use crate::ranks::Ranks;
use crate::signals;

/// Where a setting comes from, each source overriding the ones before it.
const PRECEDENCE: &str = "\
Precedence, highest first: a flag (--algo, --env, --steps, --seed, --threads) >
--set KEY=VALUE (later ones win) > the --config file > the algorithm's preset.
A flag or file that is not given leaves the layer below in place; with none of
them: --algo rpsa-rl --env Pendulum-v1 --steps 30000 --seed 0. The preset is
that of the algorithm finally chosen: --algo rpsa-rl over a fixed-λ file brings
RPSA's [es.lambda] kind = \"rpsa\", --algo r1es-rl over an rpsa-rl file sets
kind = \"fixed\". Any other pairing is a --set, e.g. --set es.lambda.kind=rpsa
with --algo r1es (R1-ES alone with RPSA).";

#[derive(Args)]
#[command(after_help = PRECEDENCE)]
pub struct TrainArgs {
    /// Algorithm: rpsa-rl, r1es-rl, r1es, sac, td3 or rpsa-td3 [default: rpsa-rl, or the config file's]
    #[arg(long)]
    pub algo: Option<String>,
    /// Gymnasium ID of the environment (see `rpsa env list`) [default: Pendulum-v1, or the config file's]
    #[arg(long)]
    pub env: Option<String>,
    /// Total environment steps (every rollout counts) [default: 30000, or the config file's]
    #[arg(long)]
    pub steps: Option<u64>,
    /// Seed of every random draw [default: 0, or the config file's]
    #[arg(long)]
    pub seed: Option<u64>,
    /// TOML file overriding the preset (same keys as the run's config.toml); flags and --set override it
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one key, e.g. --set sac.batch_size=256 --set es.sigma0=0.1 (repeatable; overrides --config, not the flags)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Run directory (default runs/<algo>/<env>/seed<seed>; `<algo>+<learner>` for a
    /// learner other than the preset's)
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
    /// Start afresh in --out DIR where a run stopped before its first
    /// checkpoint (a full disk, `--pause-at 0`, a deleted checkpoint.bin):
    /// its files are replaced. A run with a checkpoint is refused (continue
    /// it with `rpsa resume DIR`)
    #[arg(long, requires = "out")]
    pub restart: bool,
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
    /// Set the run's budget to STEPS total environment steps (extends a
    /// finished run; rewrites its config.toml); not below the steps taken
    #[arg(long, value_name = "STEPS")]
    pub steps: Option<u64>,
}

#[derive(Args)]
pub struct EvalArgs {
    /// Run directory written by `rpsa train`
    pub dir: PathBuf,
    /// Deterministic episodes (1 to 100000)
    #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    pub episodes: usize,
    /// Seed of the episodes' initial states
    #[arg(long, default_value_t = 12345)]
    pub seed: u64,
    /// The policy to evaluate: es_mean (the ES mean), or the learner's actor
    /// by the learner's name (sac, td3); default: the one the run's last
    /// evaluation chose
    #[arg(long, value_parser = ["es_mean", "sac", "td3"])]
    pub policy: Option<String>,
    /// Also show what each episode did: its length, how it ended, the sums of
    /// the task's reward terms (reward_forward, reward_survive, ...), the mean
    /// x velocity and the last x position
    #[arg(long)]
    pub breakdown: bool,
    /// Also write each episode's observations and actions to FILE (JSON:
    /// policy, seed, and per episode `obs`, `actions`, `return`), e.g. to
    /// check an exported policy against them
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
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
    let stop = signals::install()?;
    trainer.stop_flag = Some(stop.clone());
    // A run that a grid runner started stops (with a checkpoint) when the
    // runner dies, e.g. with its MPI job: the runner's next sitting resumes it.
    let parent = lock::handed_by_env().map(|_| std::os::unix::process::parent_id());
    let pb = progress(quiet, trainer.config().steps, trainer.total_steps());
    let dir = trainer.dir().to_path_buf();
    // A resumed run starts from the evaluation its files already hold.
    let mut last_eval = last_evaluation(&dir)?.map_or(f64::NAN, |(_, r)| r);
    let result = trainer.run(|r: &GenerationReport| {
        if parent.is_some_and(|p| p != std::os::unix::process::parent_id()) {
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }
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
    let end = result.with_context(|| {
        // Say what exists: a checkpoint (continue from it) or none yet.
        if dir.join(rpsa_erl::trainer::CHECKPOINT_FILE).is_file() {
            format!(
                "training in {} stopped; its last checkpoint is intact (`rpsa resume {}` continues from it)",
                dir.display(),
                dir.display()
            )
        } else {
            format!(
                "training in {} stopped before its first checkpoint; nothing to resume",
                dir.display()
            )
        }
    })?;
    if end == RunEnd::Stopped {
        return Err(signals::Stopped(format!(
            "stopped on a signal at step {} of {}, with a checkpoint; continue with `rpsa resume {}` \
             (exit status {})",
            trainer.total_steps(),
            trainer.config().steps,
            dir.display(),
            signals::STOPPED_EXIT
        ))
        .into());
    }
    if trainer.total_steps() < trainer.config().steps {
        println!(
            "paused at the checkpoint of step {} (--pause-at); continue with `rpsa resume {}`",
            trainer.total_steps(),
            dir.display()
        );
    } else {
        // The file, not this process's reports: a finished run resumed (or
        // extended by nothing) evaluates nothing new.
        let last = match last_evaluation(&dir)? {
            Some((step, ret)) => format!("final eval/return {ret:.2} (at step {step})"),
            None => "no evaluation".to_string(),
        };
        println!(
            "done: {} steps; {last}; run directory {}",
            trainer.total_steps(),
            dir.display()
        );
    }
    Ok(())
}

/// The step and `eval/return` of the last record of the run's eval.jsonl
/// (`None` when it has none yet).
fn last_evaluation(dir: &Path) -> Result<Option<(u64, f64)>> {
    let path = dir.join(EVAL_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let Some((n, line)) = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .last()
    else {
        return Ok(None);
    };
    let bad = |what: &str| anyhow::anyhow!("{} line {}: {what}", path.display(), n + 1);
    let v: serde_json::Value =
        serde_json::from_str(line).map_err(|e| bad(&format!("not JSON: {e}")))?;
    let step = v["step"]
        .as_f64()
        .ok_or_else(|| bad("no numeric \"step\""))?;
    let ret = v["eval/return"]
        .as_f64()
        .ok_or_else(|| bad("no numeric \"eval/return\""))?;
    Ok(Some((step as u64, ret)))
}

/// The config of `rpsa train`: preset < `--config` file < `--set`s < flags
/// (the flags go to [`TrainConfig::resolve`] as `--set`s after the user's).
pub fn resolve_config(args: &TrainArgs) -> Result<TrainConfig> {
    let file = match &args.config {
        Some(p) => {
            Some(std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
        }
        None => None,
    };
    let run = RunArgs {
        // Checked here so that a bad name is reported as the flag's.
        algo: args
            .algo
            .as_deref()
            .map(Algo::parse)
            .transpose()
            .context("--algo")?,
        env: args.env.clone(),
        steps: args.steps,
        seed: args.seed,
        threads: args.threads,
    };
    Ok(TrainConfig::from_layers(file.as_deref(), &args.sets, &run)?)
}

pub fn train(args: &TrainArgs, ranks: &Ranks) -> Result<()> {
    with_ranks(ranks, |transport| {
        let cfg = resolve_config(args)?;
        let out = args.out.clone().unwrap_or_else(|| {
            Path::new("runs")
                .join(cfg.label())
                .join(&cfg.env)
                .join(format!("seed{}", cfg.seed))
        });
        // Held until the run stops; a grid runner parent hands its lock over.
        let _lock = RunLock::acquire_handed(&out, lock::handed_by_env())?;
        if let Some(note) = _lock.took_over() {
            eprintln!("rpsa: {note}");
        }
        if args.restart {
            let rd = RunDir::new(&out);
            if rd.checkpoint().exists() {
                bail!(
                    "--restart: {} has a checkpoint; continue it with `rpsa resume {}` (or \
                     remove the directory to start over)",
                    out.display(),
                    out.display()
                );
            }
            rd.remove_run()?;
        }
        let mut trainer = Trainer::create(cfg, &out)?;
        if let Some(t) = transport.take() {
            trainer.distribute(t)?;
        }
        drive(trainer, args.quiet, args.pause_at)
    })
}

pub fn resume(args: &ResumeArgs, ranks: &Ranks) -> Result<()> {
    with_ranks(ranks, |transport| {
        let _lock = RunLock::acquire_handed(&args.dir, lock::handed_by_env())?;
        if let Some(note) = _lock.took_over() {
            eprintln!("rpsa: {note}");
        }
        let mut trainer = Trainer::resume(&args.dir)
            .with_context(|| format!("resuming {}", args.dir.display()))?;
        if let Some(ch) = trainer.isa_change()
            && trainer.config().algo.uses_rl()
        {
            eprintln!(
                "note: {}'s checkpoint was written on a machine with {}, this one has {}: SAC's \
                 matmuls round differently on the two, so from step {} on this run is not the \
                 same bits as one made on either alone (recorded in meta.json's isa_changes)",
                args.dir.display(),
                ch.from,
                ch.to,
                ch.step
            );
        }
        if let Some(n) = args.steps {
            trainer
                .extend_steps(n)
                .with_context(|| format!("--steps {n} for {}", args.dir.display()))?;
        }
        if let Some(t) = transport.take() {
            trainer.distribute(t)?;
        }
        drive(trainer, args.quiet, args.pause_at)
    })
}

/// Rank 0 of an MPI job (or a process on its own): runs `f` with the
/// transport to the other ranks, if any; if `f` fails before it hands the
/// transport to a trainer, the other ranks are told that no run is coming.
fn with_ranks(
    ranks: &Ranks,
    f: impl FnOnce(&mut Option<Box<dyn Transport>>) -> Result<()>,
) -> Result<()> {
    let mut transport = ranks.transport();
    let result = f(&mut transport);
    if let Some(mut t) = transport {
        rpsa_erl::dist::cancel(t.as_mut());
    }
    result
}

/// A rank other than 0 of `mpirun ... rpsa train|resume`: plays the episodes
/// rank 0 hands out until its run ends.
pub fn serve(ranks: &Ranks) -> Result<()> {
    // Signals are rank 0's to act on; here they must not end the process.
    let _ignored = signals::install()?;
    let mut t = ranks
        .transport()
        .context("rank > 0 without a transport to rank 0")?;
    rpsa_erl::dist::serve(t.as_mut())
        .with_context(|| format!("rank {} of {}", ranks.rank(), ranks.size()))
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let mut trainer =
        Trainer::resume(&args.dir).with_context(|| format!("loading {}", args.dir.display()))?;
    let mut record = args.record.as_ref().map(|_| Vec::new());
    let (name, returns, breakdown) = if args.breakdown || args.policy.is_some() || record.is_some()
    {
        let (name, eps) = trainer.evaluate_recorded(
            args.policy.as_deref(),
            args.episodes,
            args.seed,
            record.as_mut(),
        )?;
        if let (Some(path), Some(trajs)) = (&args.record, &record) {
            let episodes: Vec<_> = trajs
                .iter()
                .zip(&eps)
                .map(|(t, e)| serde_json::json!({"obs": t.obs, "actions": t.actions, "return": e.ret}))
                .collect();
            let json = serde_json::json!({"policy": name, "seed": args.seed, "episodes": episodes});
            rpsa_core::fsio::atomic_write(path, json.to_string().as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        let returns: Vec<f64> = eps.iter().map(|e| e.ret).collect();
        (name, returns, Some(eps))
    } else {
        let (name, returns) = trainer.evaluate_deployed(args.episodes, args.seed)?;
        (name, returns, None)
    };
    let (mean, std) = mean_std(&returns);
    println!(
        "{} {} ({name} policy, {} steps): {mean:.2} ± {std:.2} over {} episodes",
        trainer.config().algo.name(),
        trainer.config().env,
        trainer.total_steps(),
        returns.len()
    );
    let mut json = serde_json::json!({"mean": mean, "std": std, "episodes": returns.len(), "policy": name, "returns": returns});
    if let (true, Some(eps)) = (args.breakdown, breakdown) {
        print!("{}", breakdown_table(&eps));
        json["breakdown"] = serde_json::to_value(&eps)?;
    }
    println!("{json}");
    Ok(())
}

/// Mean and population standard deviation (the evaluation's convention).
fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let std = (xs.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    (mean, std)
}

/// One line per episode and a mean line: length, how it ended, each reward
/// term's sum, mean x velocity, last x position.
fn breakdown_table(eps: &[rpsa_envs::rollout::EpisodeBreakdown]) -> String {
    use std::fmt::Write as _;
    let keys: Vec<&str> = eps
        .first()
        .map(|e| e.terms.iter().map(|(k, _)| k.as_str()).collect())
        .unwrap_or_default();
    let opt = |x: Option<f64>| x.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"));
    let mut out = format!(
        "{:>8} {:>10} {:>6} {:>10}",
        "episode", "return", "len", "ended"
    );
    for k in &keys {
        write!(out, " {k:>15}").unwrap();
    }
    writeln!(out, " {:>11} {:>11}", "x_velocity", "x_final").unwrap();
    let mut row = |label: String,
                   ret: f64,
                   len: f64,
                   ended: &str,
                   terms: Vec<f64>,
                   xv: Option<f64>,
                   xf: Option<f64>| {
        write!(out, "{label:>8} {ret:>10.2} {len:>6.0} {ended:>10}").unwrap();
        for t in terms {
            write!(out, " {t:>15.2}").unwrap();
        }
        writeln!(out, " {:>11} {:>11}", opt(xv), opt(xf)).unwrap();
    };
    for (i, e) in eps.iter().enumerate() {
        let ended = if e.terminated {
            "terminated"
        } else if e.truncated {
            "truncated"
        } else {
            "-"
        };
        let terms = keys.iter().map(|k| e.term(k).unwrap_or(f64::NAN)).collect();
        row(
            i.to_string(),
            e.ret,
            e.len as f64,
            ended,
            terms,
            e.mean_x_velocity,
            e.final_x_position,
        );
    }
    let n = eps.len().max(1) as f64;
    let mean_of =
        |f: &dyn Fn(&rpsa_envs::rollout::EpisodeBreakdown) -> Option<f64>| -> Option<f64> {
            let v: Option<Vec<f64>> = eps.iter().map(f).collect();
            v.map(|v| v.iter().sum::<f64>() / n)
        };
    let terminated = eps.iter().filter(|e| e.terminated).count();
    let terms = keys
        .iter()
        .map(|k| mean_of(&|e| e.term(k)).unwrap_or(f64::NAN))
        .collect();
    row(
        "mean".into(),
        mean_of(&|e| Some(e.ret)).unwrap_or(f64::NAN),
        mean_of(&|e| Some(e.len as f64)).unwrap_or(f64::NAN),
        &format!("{terminated}/{} term", eps.len()),
        terms,
        mean_of(&|e| e.mean_x_velocity),
        mean_of(&|e| e.final_x_position),
    );
    out
}
