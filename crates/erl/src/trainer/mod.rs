//! One code path for the four algorithms (Algorithm 1 of the paper).
//!
//! A generation t is a sequence of phases, each a method of [`Trainer`] named
//! after the lines of Algorithm 1 it implements (`phases.rs`):
//! 1. `ask_and_rollouts` (lines 5-11): R1-ES samples λ_t actors (eq. 10) over
//!    the *deterministic part* of the SAC actor's flat parameter vector (trunk
//!    and mean head, see `rpsa_agents::policy`): the log-std head does not
//!    change a deterministic episode, so searching it would only dilute the
//!    ES. Each candidate runs one episode with its deterministic action;
//!    fitness = episode return, maximised. Episodes run in parallel; each
//!    one's reset seed is a function of (seed, t, i) only. Every transition
//!    goes into SAC's replay buffer, in job order: the order in which the
//!    generation's environment steps are counted. With `rl-to-es` injection
//!    (line 29, every ω generations) the SAC actor plays one more
//!    deterministic episode beside them.
//! 2. `tell` (lines 12-21, and line 29 `rl-to-es`): the R1-ES update (eqs.
//!    11-15) and RPSA's λ update (eqs. 16-20). The injected SAC actor
//!    replaces the worst candidate in ranking and recombination; R1-ES clips
//!    its search step (x − m)/σ in norm (Hansen's injection of external
//!    solutions).
//! 3. `es_steps_updates_and_evaluations` (lines 24-27 for the ES episodes'
//!    steps): the gradient steps owed to each of those steps
//!    (`hybrid.updates_per_env_step` each), taken in step order, each
//!    sampling only the transitions of the steps before it; and the
//!    evaluations that fall on the step grid in between.
//! 4. `inject_es_to_rl` (line 29, `es-to-rl`): the best candidate is copied
//!    into the SAC actor (its log-std head kept; its Adam moments reset).
//! 5. `sac_episode` (lines 22-23; all of SAC alone): the SAC actor's
//!    stochastic episode into the buffer, with SAC's own gradient steps
//!    after each step as Stable-Baselines3 takes them, and the evaluations
//!    that fall on the grid.
//! 6. `log_generation`: one line of `metrics.jsonl` and `timing.jsonl`.
//!
//! `r1es` keeps no buffer and takes no gradient step; `sac` has no ES (1, 2, 4).
//! Every environment step counts towards `steps`; evaluation episodes do not.
//! With `budget = "generation"` (the default) a generation is never cut:
//! the last one may pass `steps`. With `budget = "exact"` the run stops at
//! exactly `steps`: the last generation's episodes are cut in the order
//! their steps are counted, and the ES is not told a generation whose ES
//! episodes were cut ([`crate::Budget::Exact`]).
//!
//! **Evaluations are honest about their step.** The grid is step 0, every
//! multiple of `eval.every_steps` and the budget `steps`. The evaluation
//! labelled s (`step == grid_step == s`) deploys the policies as they stood
//! after exactly s environment steps: the ES mean after the last generation
//! whose steps all lie at or before s, and the SAC actor with the gradient
//! steps owed for the first s steps, none of which saw a later transition.
//! A hybrid's reported policy is chosen on selection episodes held out from
//! the test episodes that report it (see `evaluate`). The test
//! `evaluations_use_nothing_after_their_step` checks this by changing every
//! reward after step s and comparing.

mod phases;

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rand::RngCore;
use rpsa_agents::learner::{self, OffPolicyLearner};
use rpsa_agents::{ActorLayout, FlatPolicy, ReplayBuffer};
use rpsa_core::rng::{derive_rng, streams, sub_seed};
use rpsa_core::{Checkpoint, LogOffsets, Machine, Metrics, Rng, RunDir, RunLogs};
use rpsa_envs::rollout::EpisodeBreakdown;
use rpsa_envs::{Env, Kwargs, TimeLimit, make};
use rpsa_es::DynStrategy;
use serde::{Deserialize, Serialize};

use crate::ErlError;
use crate::config::TrainConfig;
use crate::dist::{Coordinator, Transport};
use crate::factory::{build_es, rollout_envs, rollout_threads};
use crate::rollout::{Job, run_parallel};
use crate::workers::{LocalThreads, Workers};

/// Kind tag of the trainer's checkpoints.
pub const CHECKPOINT_KIND: &str = "rpsa-train-v2";
/// Kind tag of the checkpoints written before the evaluation protocol and
/// the SB3 collection loop (a clear error: they cannot be continued).
const OLD_CHECKPOINT_KIND: &str = "rpsa-train-v1";
/// File names inside a run directory (see [`RunDir`]).
pub const CONFIG_FILE: &str = RunDir::CONFIG;
pub const CHECKPOINT_FILE: &str = RunDir::CHECKPOINT;
pub const METRICS_FILE: &str = RunDir::METRICS;
pub const METRICS_CSV: &str = RunDir::METRICS_CSV;
pub const EVAL_FILE: &str = RunDir::EVAL;
pub const EVAL_CSV: &str = RunDir::EVAL_CSV;
pub const TIMING_FILE: &str = RunDir::TIMING;
pub const META_FILE: &str = RunDir::META;

/// Columns of `metrics.csv` (the JSONL file has every key).
pub const METRICS_COLUMNS: &[&str] = &[
    "step",
    "generation",
    "episodes",
    "updates",
    "es/lambda",
    "es/sigma",
    "charts/best_return",
    "charts/mean_return",
    "charts/sac_return",
    "losses/critic",
    "losses/actor",
    "losses/alpha",
    "charts/alpha",
];
/// Columns of `eval.csv`.
pub const EVAL_COLUMNS: &[&str] = &[
    "step",
    "grid_step",
    "eval/return",
    "eval/return_std",
    "eval/es_mean",
    "eval/sac",
    "select/es_mean",
    "select/sac",
];

/// `columns` with the learner's name in place of `sac` (`eval/sac` →
/// `eval/td3`): the one place a column takes the learner's name.
pub fn columns_for(columns: &[&str], learner: &str) -> Vec<String> {
    columns
        .iter()
        .map(|c| match *c {
            "charts/sac_return" => format!("charts/{learner}_return"),
            "eval/sac" => format!("eval/{learner}"),
            "select/sac" => format!("select/{learner}"),
            other => other.to_string(),
        })
        .collect()
}

fn as_strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// The off-policy half of a run: the learner, its replay buffer and the
/// environment of its own training episodes (an evaluation may fall in the
/// middle of one). Present for every algorithm but R1-ES alone.
pub(crate) struct Rl {
    pub learner: Box<dyn OffPolicyLearner>,
    pub buffer: ReplayBuffer,
    pub env: Box<dyn Env>,
}

/// Makes one environment of a run whose environments the caller provides
/// ([`Trainer::create_with_envs`]), e.g. one that steps a Python object.
pub type EnvFactory = Arc<dyn Fn() -> Result<Box<dyn Env>, ErlError> + Send + Sync>;

/// Counters that a checkpoint restores.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Counters {
    total_steps: u64,
    generation: u64,
    episodes: u64,
    updates: u64,
    /// Fractional gradient steps owed to the ES candidates' environment steps.
    update_debt: f64,
    /// Index of the next checkpoint on the step grid.
    next_checkpoint: u64,
    /// Lengths of the log files at the checkpoint.
    #[serde(flatten)]
    offsets: LogOffsets,
    /// Wall time of the run before this process, seconds.
    wall_before: f64,
    /// The policy the last evaluation chose: "sac" or "es_mean".
    deployed: String,
    /// Step of the last evaluation.
    last_eval_step: Option<u64>,
    /// CEM-RL: the environment steps of the last generation, which set the
    /// next generation's gradient steps (0 before the first; left out of the
    /// checkpoint of other schemes).
    #[serde(default, skip_serializing_if = "is_zero")]
    prev_gen_steps: u64,
}

fn is_zero(x: &u64) -> bool {
    *x == 0
}

/// What the caller sees after each generation (for progress bars).
#[derive(Debug, Clone)]
pub struct GenerationReport {
    pub total_steps: u64,
    pub target_steps: u64,
    pub generation: u64,
    pub metrics: Metrics,
    /// The last evaluation made during the generation, if any.
    pub eval: Option<Metrics>,
    /// Every evaluation made during the generation.
    pub evals: Vec<Metrics>,
    /// The generation's training episodes (ES candidates, the injected
    /// actor, the learner's own), in the order their steps are counted.
    pub episodes: Vec<EpisodeRecord>,
    pub steps_per_s: f64,
}

/// One training episode of a generation ([`GenerationReport::episodes`]).
/// Evaluation and selection episodes are not training episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Who played it: `"es"` (a candidate of the ES), `"injected"` (the
    /// learner's actor evaluated among them, `rl-to-es`), or the learner's
    /// kind (`"sac"`, `"td3"`) for its own episode.
    pub source: &'static str,
    /// The candidate's index in the generation's population (`"es"` only).
    pub index: Option<usize>,
    /// The return the trainer used (with `reward_noise_std`, the noisy one).
    pub ret: f64,
    /// Environment steps of the episode (those the budget left it, in the
    /// generation `budget = "exact"` cuts).
    pub len: u64,
    /// Environment steps of the run at the episode's last step.
    pub step: u64,
}

/// How [`Trainer::run`] ended (an error aside).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The budget `steps` was reached.
    Finished,
    /// `stop_after_checkpoint_at` was reached; a checkpoint is written.
    Paused,
    /// The stop flag was set; a checkpoint is written after the last
    /// complete generation.
    Stopped,
}

/// One evaluation episode as the policy saw it: each step's observation and
/// the action it gave (environment scale).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Trajectory {
    pub obs: Vec<Vec<f64>>,
    pub actions: Vec<Vec<f64>>,
}

/// The trainer of one run directory.
pub struct Trainer {
    cfg: TrainConfig,
    dir: RunDir,
    /// One environment per rollout worker (ES episodes, evaluations).
    envs: Vec<Box<dyn Env>>,
    layout: ActorLayout,
    det_dim: usize,
    es: Option<Box<dyn DynStrategy>>,
    /// The learner, its buffer and its environment ([`Rl`]).
    rl: Option<Rl>,
    /// The learner's warm-up actions (stream `WARMUP`).
    rng_warmup: Rng,
    /// The learner's exploration noise (stream `POLICY`).
    rng_act: Rng,
    /// Batches and reparameterisation noise of the gradient steps (stream `REPLAY`).
    rng_update: Rng,
    c: Counters,
    logs: RunLogs,
    started: Instant,
    steps_at_start: u64,
    /// The `grad_threads` workers SAC's gradient steps may use: the fused
    /// engine's side-by-side halves, burn-flex's split matmuls (results do
    /// not depend on its size; tested in rpsa-agents).
    pool: std::sync::Arc<rayon::ThreadPool>,
    /// Stop (without error) once a checkpoint has been written at or after
    /// this many steps: lets tests interrupt a run at a known point.
    pub stop_after_checkpoint_at: Option<u64>,
    /// A request to stop at the next safe point: when the flag is set (by a
    /// signal handler, Ctrl-C in Python, a batch system's warning signal),
    /// `run` finishes the generation in progress, writes a checkpoint and
    /// returns [`RunEnd::Stopped`]. `rpsa resume` then continues the run
    /// bit-exactly.
    pub stop_flag: Option<Arc<AtomicBool>>,
    /// The other ranks of a run across processes ([`Trainer::distribute`]).
    workers: Box<dyn Workers>,
    /// Test hook: adds a large constant to the reward of every environment
    /// step after this one, so that a test can check that no evaluation at
    /// or before it used a later step.
    #[doc(hidden)]
    pub tamper_after: Option<u64>,
    /// Set when the checkpoint this run resumed from was written on a
    /// machine of another instruction set ([`Trainer::isa_change`]); the
    /// flag says whether `meta.json` has it yet.
    isa_change: Option<(IsaChange, bool)>,
}

/// A run continued on a machine of another instruction set than the one that
/// wrote its checkpoint. A SAC-using run's matmuls round differently on AVX2
/// and AVX-512 (gemm's kernels), so from `step` on it is not the same bits as
/// the run made on either machine alone; the ES and the environments are the
/// same bits on both. Kept in `meta.json`'s `isa_changes`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct IsaChange {
    /// The environment steps taken when the run moved.
    pub step: u64,
    /// The instruction set of the machine that wrote the checkpoint.
    pub from: String,
    /// This machine's.
    pub to: String,
}

/// Appends `change` to `meta.json`'s `isa_changes` (once: a run cut between
/// this and its checkpoint sees the same move again).
fn record_isa_change(dir: &RunDir, change: &IsaChange) -> Result<(), ErlError> {
    let path = dir.meta();
    let mut meta = dir
        .read_meta()
        .map_err(|e| {
            ErlError::Data(format!(
                "{e}; cannot record that the run moved from {} to {} at step {}",
                change.from, change.to, change.step
            ))
        })?
        .unwrap_or_else(|| serde_json::json!({}));
    let Some(obj) = meta.as_object_mut() else {
        return Err(ErlError::Data(format!(
            "{}: not a JSON object",
            path.display()
        )));
    };
    let entry = serde_json::to_value(change).map_err(json_err)?;
    let list = obj
        .entry("isa_changes")
        .or_insert_with(|| serde_json::Value::Array(Vec::new()));
    let Some(list) = list.as_array_mut() else {
        return Err(ErlError::Data(format!(
            "{}: isa_changes is not a list",
            path.display()
        )));
    };
    if !list.contains(&entry) {
        list.push(entry);
    }
    dir.write_meta(&meta)?;
    Ok(())
}

fn episode_seed(seed: u64, path: &[u64]) -> u64 {
    derive_rng(seed, path).next_u64()
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// The error of a learner's phase in a run without one (a bug, not a panic).
pub(crate) fn no_learner(cfg: &TrainConfig) -> ErlError {
    ErlError::Data(format!(
        "algo {} has no off-policy learner for this phase",
        cfg.algo.name()
    ))
}

fn json_err(e: serde_json::Error) -> ErlError {
    ErlError::Data(e.to_string())
}

impl Trainer {
    /// Starts a new run in `dir` (created; must not hold a run already).
    pub fn create(cfg: TrainConfig, dir: &Path) -> Result<Self, ErlError> {
        if cfg.foreign_env {
            return Err(ErlError::Config(
                "foreign_env = true: the run's environment comes from a factory; \
                 use Trainer::create_with_envs (rpsa.train(env=callable) in Python)"
                    .into(),
            ));
        }
        Self::create_inner(cfg, dir, None)
    }

    /// Starts a new run in `dir` whose environments `factory` makes (one per
    /// rollout worker and one for SAC's episodes) instead of
    /// [`rpsa_envs::make`]; `cfg.env` is only the environment's label. The
    /// run's config says `foreign_env = true` and its meta `"env_source":
    /// "factory"`, so that [`Trainer::resume`] (and `rpsa resume`) refuse it:
    /// it continues with [`Trainer::resume_with_envs`]. Such a run uses one
    /// rollout worker (a foreign environment, e.g. one stepped under
    /// Python's GIL, need not be usable from several threads); results do not
    /// depend on the number anyway.
    pub fn create_with_envs(
        mut cfg: TrainConfig,
        dir: &Path,
        factory: EnvFactory,
    ) -> Result<Self, ErlError> {
        cfg.foreign_env = true;
        Self::create_inner(cfg, dir, Some(&factory))
    }

    fn create_inner(
        cfg: TrainConfig,
        dir: &Path,
        factory: Option<&EnvFactory>,
    ) -> Result<Self, ErlError> {
        cfg.validate()?;
        let rd = RunDir::new(dir);
        if rd.holds_run() {
            return Err(ErlError::Config(format!(
                "{} already holds a run; use `rpsa resume {}` or choose another --out",
                dir.display(),
                dir.display()
            )));
        }
        rd.create()?;
        rd.write_config(&cfg.to_toml()?)?;
        let mut meta = serde_json::json!({
            "program": "rpsa-rl",
            "version": env!("CARGO_PKG_VERSION"),
            "algo": cfg.algo.name(),
            "env": cfg.env,
            "seed": cfg.seed,
            "machine": Machine::this(),
        });
        if cfg.foreign_env {
            meta["env_source"] = "factory".into();
        }
        rd.write_meta(&meta)?;
        Self::build(cfg, rd, Counters::default(), factory)
    }

    /// Continues the run in `dir` from its checkpoint.
    pub fn resume(dir: &Path) -> Result<Self, ErlError> {
        Self::resume_inner(dir, None)
    }

    /// Continues a run started with [`Trainer::create_with_envs`], with
    /// environments from `factory` again (the checkpoint holds what the
    /// trainer owns, not the environment).
    pub fn resume_with_envs(dir: &Path, factory: EnvFactory) -> Result<Self, ErlError> {
        Self::resume_inner(dir, Some(&factory))
    }

    fn resume_inner(dir: &Path, factory: Option<&EnvFactory>) -> Result<Self, ErlError> {
        let rd = RunDir::new(dir);
        let text = rpsa_core::fsio::read(&rd.config())?;
        let text = String::from_utf8(text)
            .map_err(|_| ErlError::Config(format!("{}: not UTF-8", rd.config().display())))?;
        let cfg = TrainConfig::from_toml(&text)?;
        match (cfg.foreign_env, factory.is_some()) {
            (true, false) => {
                return Err(ErlError::Config(format!(
                    "{}: foreign_env = true: this run steps an environment of the caller's \
                     ({:?}), which a checkpoint cannot hold; resume it from Python with \
                     rpsa.resume({:?}, env=<the same env callable>)",
                    dir.display(),
                    cfg.env,
                    dir.display().to_string()
                )));
            }
            (false, true) => {
                return Err(ErlError::Config(format!(
                    "{}: this run uses the built-in environment {:?}; resume it without an \
                     environment factory",
                    dir.display(),
                    cfg.env
                )));
            }
            _ => {}
        }
        let path = rd.checkpoint();
        if !path.exists() {
            return Err(ErlError::Config(format!(
                "{} has no checkpoint yet ({} is missing): nothing to continue; start it \
                 afresh in place with its own config: `rpsa train --config {} --out {} --restart`",
                dir.display(),
                CHECKPOINT_FILE,
                rd.config().display(),
                dir.display()
            )));
        }
        let ck = match Checkpoint::read(&path, CHECKPOINT_KIND) {
            Err(e) if Checkpoint::read(&path, OLD_CHECKPOINT_KIND).is_ok() => {
                return Err(ErlError::Config(format!(
                    "{}: written by an older rpsa ({OLD_CHECKPOINT_KIND}: evaluations after the \
                     generation, SAC's old collection rule); this version cannot continue it \
                     bit-exactly, start the run again ({e})",
                    path.display()
                )));
            }
            r => r?,
        };
        let bad = |what: &str, e: String| {
            ErlError::Data(format!("{}: section {what}: {e}", path.display()))
        };
        let c: Counters = serde_json::from_slice(ck.require(&path, "counters")?)
            .map_err(|e| bad("counters", e.to_string()))?;
        let mut t = Self::build(cfg, rd, c, factory)?;
        // Checkpoints of older versions do not say where they were written.
        if let Some(bytes) = ck.get("machine") {
            let then: Machine =
                serde_json::from_slice(bytes).map_err(|e| bad("machine", e.to_string()))?;
            let here = Machine::this();
            if then.isa != here.isa {
                let change = IsaChange {
                    step: t.c.total_steps,
                    from: then.isa,
                    to: here.isa.clone(),
                };
                t.isa_change = Some((change, false));
            }
        }
        for (name, rng) in [
            ("rng_warmup", &mut t.rng_warmup),
            ("rng_act", &mut t.rng_act),
            ("rng_update", &mut t.rng_update),
        ] {
            *rng = serde_json::from_slice(ck.require(&path, name)?)
                .map_err(|e| bad(name, e.to_string()))?;
        }
        if let Some(es) = t.es.as_mut() {
            es.set_state_bytes(ck.require(&path, "es")?)
                .map_err(|e| bad("es", e.to_string()))?;
        }
        if let Some(rl) = t.rl.as_mut() {
            // The learner's section is named after its kind ("sac", "td3").
            let kind = rl.learner.kind();
            rl.learner = learner::load(kind, ck.require(&path, kind)?)?;
            rl.buffer = ReplayBuffer::from_bytes(ck.require(&path, "buffer")?)?;
        }
        Ok(t)
    }

    fn build(
        cfg: TrainConfig,
        dir: RunDir,
        c: Counters,
        factory: Option<&EnvFactory>,
    ) -> Result<Self, ErlError> {
        let kwargs = Kwargs(cfg.env_kwargs.clone());
        let limit = (cfg.max_episode_steps > 0).then_some(cfg.max_episode_steps);
        let make_env = || -> Result<Box<dyn Env>, ErlError> {
            match factory {
                None => Ok(make(&cfg.env, &kwargs, limit)?),
                Some(f) => {
                    let env = f()?;
                    Ok(match limit {
                        Some(n) => Box::new(TimeLimit::new(env, n)),
                        None => env,
                    })
                }
            }
        };
        let threads = rollout_threads(&cfg);
        let grad_threads = if cfg.grad_threads == 0 {
            threads
        } else {
            cfg.grad_threads
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(grad_threads)
            .thread_name(|i| format!("rpsa-grad-{i}"))
            .build()
            .map_err(|e| {
                ErlError::Threads(format!("cannot start {grad_threads} gradient threads: {e}"))
            })?;
        let envs = match factory {
            None => rollout_envs(&cfg, threads)?,
            Some(_) => vec![make_env()?],
        };
        let obs_dim = envs[0].observation_space().dim();
        let space = envs[0].action_space().clone();
        // A learner exists for every algorithm at construction: its actor's
        // initial parameters are the ES's m0, so that all start from the same
        // network (R1-ES alone takes SAC's).
        let learner = learner::build(
            &cfg.actor_config(),
            obs_dim,
            &space.low,
            &space.high,
            sub_seed(cfg.seed, streams::NET_INIT),
        )?;
        let layout = learner.actor_layout().clone();
        let det_dim = layout.deterministic_dim();
        let es = if cfg.algo.uses_es() {
            let m0 = learner.actor_flat_f64()[..det_dim].to_vec();
            Some(build_es(&cfg, m0)?)
        } else {
            None
        };
        let kind = learner.kind();
        let rl = if cfg.algo.uses_rl() {
            let buffer = ReplayBuffer::new(learner.buffer_size(), obs_dim, space.dim())?;
            Some(Rl {
                learner,
                buffer,
                env: make_env()?,
            })
        } else {
            None
        };
        let (mc, ec) = (
            columns_for(METRICS_COLUMNS, kind),
            columns_for(EVAL_COLUMNS, kind),
        );
        let logs = dir.open_logs(
            &c.offsets,
            &as_strs(&mc),
            &as_strs(&ec),
            cfg.log.tensorboard,
        )?;
        let rng_warmup = derive_rng(cfg.seed, &[streams::WARMUP]);
        let rng_act = derive_rng(cfg.seed, &[streams::POLICY]);
        let rng_update = derive_rng(cfg.seed, &[streams::REPLAY]);
        let steps_at_start = c.total_steps;
        Ok(Self {
            cfg,
            dir,
            envs,
            layout,
            det_dim,
            es,
            rl,
            rng_warmup,
            rng_act,
            rng_update,
            c,
            logs,
            started: Instant::now(),
            steps_at_start,
            pool: std::sync::Arc::new(pool),
            stop_after_checkpoint_at: None,
            stop_flag: None,
            workers: Box::new(LocalThreads),
            tamper_after: None,
            isa_change: None,
        })
    }

    /// Whether this run resumed from a checkpoint written on a machine of
    /// another instruction set (see [`IsaChange`]).
    pub fn isa_change(&self) -> Option<&IsaChange> {
        self.isa_change.as_ref().map(|(c, _)| c)
    }

    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    pub fn total_steps(&self) -> u64 {
        self.c.total_steps
    }

    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// Whether a stop has been requested through [`Trainer::stop_flag`].
    pub fn stop_requested(&self) -> bool {
        self.stop_flag
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// Runs until `steps` environment steps, calling `observe` after every
    /// generation; stops early (with a checkpoint) at a pause point or on a
    /// stop request, as the returned [`RunEnd`] says.
    pub fn run(&mut self, mut observe: impl FnMut(&GenerationReport)) -> Result<RunEnd, ErlError> {
        let pool = self.pool.clone();
        if self.c.total_steps == 0 && self.c.last_eval_step.is_none() {
            // The grid's first point: the initial policies.
            let mean = self.es.as_ref().map(|es| es.mean().to_vec());
            pool.install(|| self.evaluate(0, mean.as_deref()))?;
        }
        while self.c.total_steps < self.cfg.steps {
            let (metrics, evals, episodes) = pool.install(|| self.generation())?;
            let elapsed = self.started.elapsed().as_secs_f64();
            let report = GenerationReport {
                total_steps: self.c.total_steps,
                target_steps: self.cfg.steps,
                generation: self.c.generation,
                metrics,
                eval: evals.last().cloned(),
                evals,
                episodes,
                steps_per_s: (self.c.total_steps - self.steps_at_start) as f64 / elapsed.max(1e-9),
            };
            observe(&report);
            let every = self.cfg.checkpoint_every_steps;
            if every > 0 && self.c.total_steps >= self.c.next_checkpoint.max(1) * every {
                self.c.next_checkpoint = self.c.total_steps / every + 1;
                self.checkpoint()?;
                if self
                    .stop_after_checkpoint_at
                    .is_some_and(|s| self.c.total_steps >= s)
                {
                    return Ok(RunEnd::Paused);
                }
            }
            if self.stop_requested() && self.c.total_steps < self.cfg.steps {
                // A checkpoint between the grid's: the next one stays where it
                // was, so a stopped and resumed run writes the same files.
                self.checkpoint()?;
                return Ok(RunEnd::Stopped);
            }
        }
        // The budget is a grid point: the last generation evaluated it.
        self.checkpoint()?;
        Ok(RunEnd::Finished)
    }

    /// One generation of Algorithm 1 (see the module docs for its phases);
    /// returns its metrics record, the evaluation records it made and its
    /// training episodes.
    fn generation(&mut self) -> Result<(Metrics, Vec<Metrics>, Vec<EpisodeRecord>), ErlError> {
        let mut g =
            phases::Generation::new(self.c.generation, self.cfg.hybrid.omega, self.c.total_steps);
        if self.cfg.algo.is_cem_rl() {
            let rec = self.cem_rl_generation(&mut g)?;
            return Ok((rec, g.evals, g.episodes));
        }
        let rollouts = match self.es.is_some() {
            true => {
                let r = self.ask_and_rollouts(&mut g)?;
                self.tell(&mut g, &r)?;
                Some(r)
            }
            false => None,
        };
        self.es_steps_updates_and_evaluations(&mut g)?;
        if let Some(r) = &rollouts {
            self.inject_es_to_rl(&g, r)?;
        }
        if self.rl.is_some() {
            self.learner_episode(&mut g)?;
        }
        let rec = self.log_generation(&mut g)?;
        Ok((rec, g.evals, g.episodes))
    }

    /// The registry name of the run's learner (`None`: R1-ES alone).
    pub fn learner_kind(&self) -> Option<&'static str> {
        self.rl.as_ref().map(|rl| rl.learner.kind())
    }

    /// The policy the last evaluation chose (for `rpsa eval`).
    pub fn deployed_policy(&self) -> Result<(String, FlatPolicy), ErlError> {
        let name = if self.c.deployed.is_empty() {
            self.learner_kind().unwrap_or("es_mean")
        } else {
            self.c.deployed.as_str()
        };
        self.policy(Some(name))
    }

    /// The policy `name` ("es_mean": the ES mean; the learner's kind, e.g.
    /// "sac" or "td3": its actor), or the deployed one for `None`
    /// ([`Self::deployed_policy`]).
    pub fn policy(&self, name: Option<&str>) -> Result<(String, FlatPolicy), ErlError> {
        match name {
            None => self.deployed_policy(),
            Some("es_mean") => match &self.es {
                Some(es) => Ok((
                    "es_mean".into(),
                    FlatPolicy::from_f64(self.layout.clone(), es.mean())?,
                )),
                None => Err(ErlError::Data(format!(
                    "policy es_mean: {} has no ES (it is a {} run)",
                    self.dir.path().display(),
                    self.cfg.algo.name()
                ))),
            },
            Some(name) if self.learner_kind() == Some(name) => {
                let rl = self.rl.as_ref().ok_or_else(|| no_learner(&self.cfg))?;
                Ok((name.into(), rl.learner.flat_policy()?))
            }
            Some(name) if rpsa_agents::learner::KINDS.contains(&name) => {
                Err(ErlError::Data(format!(
                    "policy {name}: {} has no {name} actor (it is a {} run)",
                    self.dir.path().display(),
                    self.cfg.algo.name()
                )))
            }
            Some(other) => Err(ErlError::Data(format!(
                "unknown policy {other:?}: expected es_mean or {}",
                self.learner_kind().unwrap_or("a learner's name (sac, td3)")
            ))),
        }
    }

    /// What an exported policy file says of the policy `name` of this run:
    /// its name, the run's algorithm, environment, seed and steps, and the
    /// version of rpsa that wrote it (the `extra` metadata of
    /// [`rpsa_agents::export`]).
    pub fn policy_description(&self, name: &str) -> std::collections::BTreeMap<String, String> {
        std::collections::BTreeMap::from([
            ("policy".to_string(), name.to_string()),
            ("algo".to_string(), self.cfg.algo.name().to_string()),
            ("env".to_string(), self.cfg.env.clone()),
            ("seed".to_string(), self.cfg.seed.to_string()),
            ("steps".to_string(), self.c.total_steps.to_string()),
            (
                "rpsa_version".to_string(),
                env!("CARGO_PKG_VERSION").to_string(),
            ),
        ])
    }

    /// [`Self::evaluate_deployed`]'s episodes (the same seeds, so the same
    /// returns) of the policy `name` ([`Self::policy`]), with what each did:
    /// length, reward terms, x velocity ([`EpisodeBreakdown`]).
    pub fn evaluate_breakdown(
        &mut self,
        name: Option<&str>,
        episodes: usize,
        seed: u64,
    ) -> Result<(String, Vec<EpisodeBreakdown>), ErlError> {
        self.evaluate_recorded(name, episodes, seed, None)
    }

    /// [`Self::evaluate_breakdown`], also keeping each episode's
    /// observations and the actions the policy gave for them in `record`
    /// (one [`Trajectory`] an episode) where it is given.
    pub fn evaluate_recorded(
        &mut self,
        name: Option<&str>,
        episodes: usize,
        seed: u64,
        mut record: Option<&mut Vec<Trajectory>>,
    ) -> Result<(String, Vec<EpisodeBreakdown>), ErlError> {
        let (name, policy) = self.policy(name)?;
        let mut scratch = rpsa_agents::Scratch::new(policy.layout());
        let env = self
            .envs
            .first_mut()
            .ok_or_else(|| ErlError::Data("no environment".into()))?;
        let mut out = Vec::with_capacity(episodes);
        for e in 0..episodes as u64 {
            let mut traj = record.as_ref().map(|_| Trajectory::default());
            let mut act = |obs: &[f64], a: &mut [f64]| -> Result<(), ErlError> {
                policy.act_with(obs, a, &mut scratch)?;
                if let Some(t) = traj.as_mut() {
                    t.obs.push(obs.to_vec());
                    t.actions.push(a.to_vec());
                }
                Ok(())
            };
            let seed = episode_seed(seed, &[streams::EVAL, u64::MAX, e]);
            out.push(crate::rollout::run_episode_breakdown(
                env.as_mut(),
                seed,
                &mut act,
            )?);
            if let (Some(r), Some(t)) = (record.as_deref_mut(), traj) {
                r.push(t);
            }
        }
        Ok((name, out))
    }

    /// Runs `episodes` deterministic episodes of the deployed policy from
    /// seeds derived from `seed`; returns their returns.
    pub fn evaluate_deployed(
        &mut self,
        episodes: usize,
        seed: u64,
    ) -> Result<(String, Vec<f64>), ErlError> {
        let (name, policy) = self.deployed_policy()?;
        let jobs: Vec<Job> = (0..episodes as u64)
            .map(|e| Job {
                policy: &policy,
                seed: episode_seed(seed, &[streams::EVAL, u64::MAX, e]),
                candidate: None,
            })
            .collect();
        let eps = run_parallel(&mut self.envs, &jobs, false)?;
        Ok((name, eps.iter().map(|e| e.ret).collect()))
    }

    /// Writes everything needed to continue bit-exactly, atomically.
    pub fn checkpoint(&mut self) -> Result<(), ErlError> {
        self.c.offsets = self.logs.sync()?;
        let mut c = self.c.clone();
        c.wall_before += self.started.elapsed().as_secs_f64();
        // The move goes into meta.json before the checkpoint that hides it
        // (the next resume compares with this machine).
        if let Some((change, recorded @ false)) = &mut self.isa_change {
            record_isa_change(&self.dir, change)?;
            *recorded = true;
        }
        let mut ck = Checkpoint::new(CHECKPOINT_KIND);
        ck.add("counters", serde_json::to_vec(&c).map_err(json_err)?);
        ck.add(
            "machine",
            serde_json::to_vec(Machine::this()).map_err(json_err)?,
        );
        ck.add(
            "rng_warmup",
            serde_json::to_vec(&self.rng_warmup).map_err(json_err)?,
        );
        ck.add(
            "rng_act",
            serde_json::to_vec(&self.rng_act).map_err(json_err)?,
        );
        ck.add(
            "rng_update",
            serde_json::to_vec(&self.rng_update).map_err(json_err)?,
        );
        if let Some(es) = &self.es {
            ck.add("es", es.state_bytes()?);
        }
        if let Some(rl) = &self.rl {
            ck.add(rl.learner.kind(), rl.learner.save_state()?);
            ck.add("buffer", rl.buffer.to_bytes());
        }
        ck.write(&self.dir.checkpoint())?;
        Ok(())
    }

    /// Plays this run's episodes across the ranks of `transport` (this
    /// process is rank 0; the others run [`crate::dist::serve`]) from now on.
    /// The run's files are the same bytes as without it.
    pub fn distribute(&mut self, transport: Box<dyn Transport>) -> Result<(), ErlError> {
        if self.cfg.algo.is_cem_rl() {
            // Its trained candidates would have to travel to the other ranks.
            return Err(ErlError::Config(format!(
                "algo {}: runs in one process (its trained candidates are not sent to other ranks)",
                self.cfg.algo
            )));
        }
        let es_state = match &self.es {
            Some(es) => Some(
                String::from_utf8(es.state_bytes()?)
                    .map_err(|e| ErlError::Data(format!("ES state: {e}")))?,
            ),
            None => None,
        };
        self.workers = Box::new(Coordinator::start(
            transport,
            self.cfg.to_toml()?,
            es_state,
        )?);
        Ok(())
    }

    /// Traffic and remote episodes of a distributed run so far.
    pub fn dist_stats(&self) -> Option<crate::dist::DistStats> {
        self.workers.stats()
    }

    /// Plays `jobs` (in parallel, on this process's threads and, when
    /// distributed, on the other ranks); the episodes in job order.
    fn play(
        &mut self,
        jobs: &[Job<'_>],
        record: bool,
        generation: Option<u64>,
    ) -> Result<Vec<rpsa_envs::rollout::Episode>, ErlError> {
        self.workers.play(&mut self.envs, jobs, record, generation)
    }

    /// Sets the run's budget to `steps` total environment steps and rewrites
    /// the run directory's config.toml (atomically) to say so, so that
    /// `rpsa resume --steps N` can extend a run, finished or not. Nothing in
    /// training but the stopping rule and the evaluation grid's last point
    /// depends on the budget: a run extended from a checkpoint continues as a
    /// run started with `steps` would have, except that an old budget off the
    /// `eval.every_steps` grid keeps its evaluation, and that a generation
    /// `budget = "exact"` cut at the old budget stays cut (the run goes on
    /// from it with the next generation). `steps` below the steps
    /// already taken is an error naming both.
    pub fn extend_steps(&mut self, steps: u64) -> Result<(), ErlError> {
        if steps < self.c.total_steps {
            return Err(ErlError::Config(format!(
                "steps = {steps} is below the {} steps this run has already taken; allowed: >= {}",
                self.c.total_steps, self.c.total_steps
            )));
        }
        let mut cfg = self.cfg.clone();
        cfg.steps = steps;
        cfg.validate()?;
        self.dir.write_config(&cfg.to_toml()?)?;
        self.cfg = cfg;
        Ok(())
    }
}
