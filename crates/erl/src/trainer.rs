//! One code path for the four algorithms (Algorithm 1 of the paper).
//!
//! One generation t:
//! 1. R1-ES samples λ_t actors (eq. 10, Algorithm 1 lines 5-8) over the
//!    *deterministic part* of the SAC actor's flat parameter vector (trunk and
//!    mean head, see `rpsa_agents::policy`): the log-std head does not change
//!    a deterministic episode, so searching it would only dilute the ES.
//! 2. Each candidate runs one episode with its deterministic action
//!    (line 10); fitness = episode return, maximised (the ES minimises −return).
//!    Every transition goes into SAC's replay buffer. Episodes run in parallel;
//!    each one's reset seed is a function of (seed, t, i) only.
//! 3. Injection (line 29, `hybrid.injection`, every ω generations):
//!    `rl-to-es` (default, ERL's reading): the SAC actor is evaluated with the
//!    candidates and replaces the worst of them in ranking and recombination;
//!    R1-ES clips its search step (x − m)/σ in norm (Hansen's injection of
//!    external solutions). `es-to-rl`: the best candidate is copied into the
//!    SAC actor (its log-std head kept; its Adam moments reset).
//! 4. R1-ES update (eqs. 11-15) and RPSA's λ update (eqs. 16-20): `tell`.
//! 5. The SAC actor runs one stochastic episode into the buffer (line 23)
//!    with SAC's own gradient steps interleaved (`sac.train_freq`,
//!    `sac.gradient_steps`; uniform random actions before
//!    `sac.learning_starts`).
//! 6. Gradient steps for the ES candidates' environment steps (lines 25-27):
//!    `hybrid.updates_per_env_step` × those steps (fractions carried over).
//!    With the defaults the run does one gradient step per environment step.
//!
//! `r1es` skips 3, 5 and 6 and keeps no buffer; `sac` has no ES (1-4).
//! Every environment step counts towards `steps`; evaluation episodes do not.
//! A generation is never cut: the last one may pass `steps`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::{Rng as _, RngCore};
use rpsa_agents::{ActorLayout, FlatPolicy, ReplayBuffer, Sac};
use rpsa_core::observers::{CsvWriter, JsonlWriter};
use rpsa_core::rng::{derive_rng, mix64, streams};
use rpsa_core::{Checkpoint, Metrics, Rng};
use rpsa_envs::{Env, Kwargs, make};
use rpsa_es::{Injection, R1es, Strategy};
use serde::{Deserialize, Serialize};

use crate::ErlError;
use crate::config::{InjectionMode, TrainConfig};
use crate::rollout::{Job, push_transitions, run_parallel};

/// Kind tag of the trainer's checkpoints.
pub const CHECKPOINT_KIND: &str = "rpsa-train-v1";
/// File names inside a run directory.
pub const CONFIG_FILE: &str = "config.toml";
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const METRICS_CSV: &str = "metrics.csv";
pub const EVAL_FILE: &str = "eval.jsonl";
pub const EVAL_CSV: &str = "eval.csv";
pub const TIMING_FILE: &str = "timing.jsonl";
pub const META_FILE: &str = "meta.json";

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
];

/// Reset-seed slot of the SAC actor's stochastic episode in a generation.
const SAC_EPISODE_SLOT: u64 = u64::MAX;
/// Reset-seed slot of the injected SAC actor's deterministic episode.
const INJECT_SLOT: u64 = u64::MAX - 1;

/// Counters that a checkpoint restores.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct Counters {
    total_steps: u64,
    generation: u64,
    episodes: u64,
    updates: u64,
    /// Fractional gradient steps owed to the ES candidates' environment steps.
    update_debt: f64,
    /// Index of the next evaluation on the step grid.
    next_eval: u64,
    /// Index of the next checkpoint on the step grid.
    next_checkpoint: u64,
    /// Lengths of the metric files at the checkpoint.
    metrics_bytes: u64,
    metrics_csv_bytes: u64,
    eval_bytes: u64,
    eval_csv_bytes: u64,
    timing_bytes: u64,
    /// Wall time of the run before this process, seconds.
    wall_before: f64,
    /// The policy the last evaluation chose: "sac" or "es_mean".
    deployed: String,
    /// Step count of the last evaluation.
    last_eval_step: Option<u64>,
}

/// What the caller sees after each generation (for progress bars).
#[derive(Debug, Clone)]
pub struct GenerationReport {
    pub total_steps: u64,
    pub target_steps: u64,
    pub generation: u64,
    pub metrics: Metrics,
    pub eval: Option<Metrics>,
    pub steps_per_s: f64,
}

/// The trainer of one run directory.
pub struct Trainer {
    cfg: TrainConfig,
    dir: PathBuf,
    /// One environment per rollout worker.
    envs: Vec<Box<dyn Env>>,
    layout: ActorLayout,
    det_dim: usize,
    es: Option<R1es>,
    sac: Option<Sac>,
    buffer: Option<ReplayBuffer>,
    /// SAC's action noise, warm-up actions and replay sampling (one serialised stream).
    rng: Rng,
    c: Counters,
    metrics: JsonlWriter,
    metrics_csv: CsvWriter,
    eval: JsonlWriter,
    eval_csv: CsvWriter,
    timing: JsonlWriter,
    started: Instant,
    steps_at_start: u64,
    /// The `grad_threads` workers SAC's gradient steps may use: the fused
    /// engine's side-by-side halves, burn-flex's split matmuls (results do
    /// not depend on its size; tested in rpsa-agents).
    pool: std::sync::Arc<rayon::ThreadPool>,
    /// Stop (without error) once a checkpoint has been written at or after
    /// this many steps: lets tests interrupt a run at a known point.
    pub stop_after_checkpoint_at: Option<u64>,
}

fn sub_seed(seed: u64, stream: u64) -> u64 {
    mix64(seed ^ mix64(stream))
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

impl Trainer {
    /// Starts a new run in `dir` (created; must not hold a run already).
    pub fn create(cfg: TrainConfig, dir: &Path) -> Result<Self, ErlError> {
        cfg.validate()?;
        if dir.join(CHECKPOINT_FILE).exists() || dir.join(METRICS_FILE).exists() {
            return Err(ErlError::Config(format!(
                "{} already holds a run; use `rpsa resume {}` or choose another --out",
                dir.display(),
                dir.display()
            )));
        }
        std::fs::create_dir_all(dir).map_err(|source| rpsa_core::FsError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
        rpsa_core::atomic_write(&dir.join(CONFIG_FILE), cfg.to_toml()?.as_bytes())?;
        let meta = serde_json::json!({
            "program": "rpsa-rl",
            "version": env!("CARGO_PKG_VERSION"),
            "algo": cfg.algo.name(),
            "env": cfg.env,
            "seed": cfg.seed,
        });
        rpsa_core::atomic_write(
            &dir.join(META_FILE),
            serde_json::to_string_pretty(&meta)
                .expect("json")
                .as_bytes(),
        )?;
        Self::build(cfg, dir, Counters::default())
    }

    /// Continues the run in `dir` from its checkpoint.
    pub fn resume(dir: &Path) -> Result<Self, ErlError> {
        let text = rpsa_core::fsio::read(&dir.join(CONFIG_FILE))?;
        let text = String::from_utf8(text).map_err(|_| {
            ErlError::Config(format!("{}: not UTF-8", dir.join(CONFIG_FILE).display()))
        })?;
        let cfg = TrainConfig::from_toml(&text)?;
        let path = dir.join(CHECKPOINT_FILE);
        if !path.exists() {
            return Err(ErlError::Config(format!(
                "{} has no checkpoint yet ({} is missing); start it again with `rpsa train`",
                dir.display(),
                CHECKPOINT_FILE
            )));
        }
        let ck = Checkpoint::read(&path, CHECKPOINT_KIND)?;
        let bad = |what: &str, e: String| {
            ErlError::Data(format!("{}: section {what}: {e}", path.display()))
        };
        let c: Counters = serde_json::from_slice(ck.require(&path, "counters")?)
            .map_err(|e| bad("counters", e.to_string()))?;
        let mut t = Self::build(cfg, dir, c)?;
        t.rng = serde_json::from_slice(ck.require(&path, "rng")?)
            .map_err(|e| bad("rng", e.to_string()))?;
        if let Some(es) = t.es.as_mut() {
            let state = serde_json::from_slice(ck.require(&path, "es")?)
                .map_err(|e| bad("es", e.to_string()))?;
            es.set_state(state)?;
        }
        if t.sac.is_some() {
            t.sac = Some(Sac::load_state(ck.require(&path, "sac")?)?);
            t.buffer = Some(ReplayBuffer::from_bytes(ck.require(&path, "buffer")?)?);
        }
        Ok(t)
    }

    fn build(cfg: TrainConfig, dir: &Path, c: Counters) -> Result<Self, ErlError> {
        let kwargs = Kwargs(cfg.env_kwargs.clone());
        let limit = (cfg.max_episode_steps > 0).then_some(cfg.max_episode_steps);
        let threads = if cfg.threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            cfg.threads
        };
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
        let envs = (0..threads)
            .map(|_| make(&cfg.env, &kwargs, limit))
            .collect::<Result<Vec<_>, _>>()?;
        let obs_dim = envs[0].observation_space().dim();
        let space = envs[0].action_space().clone();
        // The SAC agent exists for every algorithm at construction: its actor's
        // initial parameters are the ES's m0, so all four start from the same network.
        let sac = Sac::new(
            cfg.sac.clone(),
            obs_dim,
            &space.low,
            &space.high,
            sub_seed(cfg.seed, streams::NET_INIT),
        )?;
        let layout = sac.actor_layout().clone();
        let det_dim = layout.deterministic_dim();
        let es = if cfg.algo.uses_es() {
            let m0 = sac.actor_flat_f64()[..det_dim].to_vec();
            let mut r1 = cfg.es.r1es.clone();
            r1.seed = sub_seed(cfg.seed, streams::ES);
            Some(R1es::new(r1, m0, cfg.es.sigma0)?)
        } else {
            None
        };
        let (sac, buffer) = if cfg.algo.uses_sac() {
            let buffer = ReplayBuffer::new(cfg.sac.buffer_size, obs_dim, space.dim())?;
            (Some(sac), Some(buffer))
        } else {
            (None, None)
        };
        let cols = |c: &[&str]| c.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let metrics = JsonlWriter::open(&dir.join(METRICS_FILE), c.metrics_bytes)?;
        let metrics_csv = CsvWriter::open(
            &dir.join(METRICS_CSV),
            cols(METRICS_COLUMNS),
            c.metrics_csv_bytes,
        )?;
        let eval = JsonlWriter::open(&dir.join(EVAL_FILE), c.eval_bytes)?;
        let eval_csv = CsvWriter::open(&dir.join(EVAL_CSV), cols(EVAL_COLUMNS), c.eval_csv_bytes)?;
        let timing = JsonlWriter::open(&dir.join(TIMING_FILE), c.timing_bytes)?;
        let rng = derive_rng(cfg.seed, &[streams::REPLAY]);
        let steps_at_start = c.total_steps;
        Ok(Self {
            cfg,
            dir: dir.to_path_buf(),
            envs,
            layout,
            det_dim,
            es,
            sac,
            buffer,
            rng,
            c,
            metrics,
            metrics_csv,
            eval,
            eval_csv,
            timing,
            started: Instant::now(),
            steps_at_start,
            pool: std::sync::Arc::new(pool),
            stop_after_checkpoint_at: None,
        })
    }

    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    pub fn total_steps(&self) -> u64 {
        self.c.total_steps
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Runs until `steps` environment steps, calling `observe` after every generation.
    pub fn run(&mut self, mut observe: impl FnMut(&GenerationReport)) -> Result<(), ErlError> {
        let pool = self.pool.clone();
        while self.c.total_steps < self.cfg.steps {
            let (metrics, eval) = pool.install(|| self.generation())?;
            let elapsed = self.started.elapsed().as_secs_f64();
            let report = GenerationReport {
                total_steps: self.c.total_steps,
                target_steps: self.cfg.steps,
                generation: self.c.generation,
                metrics,
                eval,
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
                    return Ok(());
                }
            }
        }
        // The end of the run: a last evaluation unless the last generation made one, and a checkpoint.
        if self.c.last_eval_step != Some(self.c.total_steps) {
            self.evaluate(self.c.total_steps)?;
        }
        self.checkpoint()
    }

    /// One generation; returns its metrics record and the evaluation record if one ran.
    fn generation(&mut self) -> Result<(Metrics, Option<Metrics>), ErlError> {
        let t = self.c.generation;
        let seed = self.cfg.seed;
        let mut m = Metrics::new();
        let (mut rollout_s, mut es_s, mut sac_ep_s, mut grad_s) = (0.0, 0.0, 0.0, 0.0);
        let mut es_steps = 0u64;
        let sync = t.is_multiple_of(self.cfg.hybrid.omega);

        // 1-4: the ES generation.
        if let Some(es) = self.es.as_mut() {
            let t0 = Instant::now();
            let pop = es.ask();
            let lambda = pop.len();
            let mut policies = Vec::with_capacity(lambda + 1);
            for x in pop.iter() {
                policies.push(FlatPolicy::from_f64(self.layout.clone(), x)?);
            }
            let es_to_rl =
                sync && self.cfg.hybrid.injection == InjectionMode::EsToRl && self.sac.is_some();
            let candidates: Vec<Vec<f64>> = if es_to_rl {
                pop.iter().map(|x| x.to_vec()).collect()
            } else {
                Vec::new()
            };
            let inject =
                sync && self.cfg.hybrid.injection == InjectionMode::RlToEs && self.sac.is_some();
            let sac_det: Option<Vec<f64>> = if inject {
                let flat = self.sac.as_ref().expect("sac present").actor_flat_f64();
                policies.push(FlatPolicy::from_f64(
                    self.layout.clone(),
                    &flat[..self.det_dim],
                )?);
                Some(flat[..self.det_dim].to_vec())
            } else {
                None
            };
            let jobs: Vec<Job> = policies
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let slot = if i < lambda { i as u64 } else { INJECT_SLOT };
                    Job {
                        policy: p,
                        seed: episode_seed(seed, &[streams::ENV_RESET, t, slot]),
                    }
                })
                .collect();
            let episodes = run_parallel(&mut self.envs, &jobs, self.buffer.is_some())?;
            rollout_s += t0.elapsed().as_secs_f64();
            if let Some(buffer) = self.buffer.as_mut() {
                for tr in episodes.iter().filter_map(|e| e.transitions.as_ref()) {
                    push_transitions(tr, buffer)?;
                }
            }
            for ep in &episodes {
                es_steps += ep.len as u64;
            }
            self.c.episodes += episodes.len() as u64;
            let returns: Vec<f64> = episodes[..lambda].iter().map(|e| e.ret).collect();
            // The ES minimises: fitness = −return.
            let fitness: Vec<f64> = returns.iter().map(|r| -r).collect();
            let t1 = Instant::now();
            let es_metrics = match &sac_det {
                Some(x) => {
                    let inj = Injection {
                        x,
                        fitness: -episodes[lambda].ret,
                    };
                    m.set("charts/injected_return", episodes[lambda].ret);
                    es.tell_with_injection(&fitness, &[inj])?
                }
                None => es.tell(&fitness)?,
            };
            es_s += t1.elapsed().as_secs_f64();
            let (mean_ret, _) = mean_std(&returns);
            let best = returns.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            m.set("charts/best_return", best)
                .set("charts/mean_return", mean_ret);
            m.set("es/lambda", lambda as f64)
                .set("es/sigma", es.sigma());
            m.extend(&es_metrics);
            m.set("es/next_lambda", es.lambda() as f64);
            if let (true, Some(sac)) = (es_to_rl, self.sac.as_mut()) {
                let bi = returns
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map(|(i, _)| i)
                    .unwrap_or(0);
                let mut flat = sac.actor_flat_f64();
                flat[..self.det_dim].copy_from_slice(&candidates[bi]);
                sac.set_actor_flat_f64(&flat)?;
                sac.reset_actor_optimizer();
            }
        }
        self.c.total_steps += es_steps;

        // 5: the SAC actor's stochastic episode, with SAC's own gradient steps interleaved.
        let mut loss_sums = Metrics::new();
        let mut n_updates = 0u64;
        if let (Some(sac), Some(buffer)) = (self.sac.as_mut(), self.buffer.as_mut()) {
            let t0 = Instant::now();
            let env = self.envs[0].as_mut();
            let cfg = &self.cfg.sac;
            let mut obs = env.reset(episode_seed(
                seed,
                &[streams::ENV_RESET, t, SAC_EPISODE_SLOT],
            ));
            let (mut ret, mut len) = (0.0, 0u64);
            let space = env.action_space().clone();
            let mut grad_time = 0.0;
            loop {
                let action: Vec<f64> = if self.c.total_steps < cfg.learning_starts as u64 {
                    (0..space.dim())
                        .map(|j| self.rng.random_range(space.low[j]..=space.high[j]))
                        .collect()
                } else {
                    sac.act(&obs, &mut self.rng)?
                };
                let step = env.step(&action)?;
                if !step.reward.is_finite() {
                    return Err(ErlError::Data(format!(
                        "{}: non-finite reward {}",
                        env.id(),
                        step.reward
                    )));
                }
                buffer.push(&obs, &action, step.reward, &step.obs, step.terminated)?;
                ret += step.reward;
                len += 1;
                self.c.total_steps += 1;
                if self
                    .c
                    .total_steps
                    .is_multiple_of(cfg.train_freq.max(1) as u64)
                    && ready(buffer, cfg)
                {
                    let g0 = Instant::now();
                    for _ in 0..cfg.gradient_steps {
                        let um = sac.update(buffer, &mut self.rng)?;
                        accumulate(&mut loss_sums, &um);
                        n_updates += 1;
                    }
                    grad_time += g0.elapsed().as_secs_f64();
                }
                if step.terminated || step.truncated {
                    break;
                }
                obs = step.obs;
            }
            self.c.episodes += 1;
            m.set("charts/sac_return", ret)
                .set("charts/sac_length", len as f64);
            sac_ep_s += t0.elapsed().as_secs_f64() - grad_time;
            grad_s += grad_time;

            // 6: gradient steps for the ES candidates' environment steps.
            let g0 = Instant::now();
            self.c.update_debt += self.cfg.hybrid.updates_per_env_step * es_steps as f64;
            if ready(buffer, cfg) {
                while self.c.update_debt >= 1.0 {
                    let um = sac.update(buffer, &mut self.rng)?;
                    accumulate(&mut loss_sums, &um);
                    n_updates += 1;
                    self.c.update_debt -= 1.0;
                }
            } else {
                self.c.update_debt = 0.0;
            }
            grad_s += g0.elapsed().as_secs_f64();
            m.set("charts/alpha", sac.alpha());
        }
        self.c.updates += n_updates;
        if n_updates > 0 {
            for (k, v) in &loss_sums.entries {
                if k.starts_with("losses/") {
                    m.set(k.clone(), v / n_updates as f64);
                }
            }
        }
        self.c.generation += 1;
        let mut rec = Metrics::new();
        rec.set("step", self.c.total_steps as f64)
            .set("generation", t as f64)
            .set("episodes", self.c.episodes as f64)
            .set("updates", self.c.updates as f64);
        rec.extend(&m);
        self.metrics.write(&rec)?;
        self.metrics_csv.write(&rec)?;
        let wall = self.c.wall_before + self.started.elapsed().as_secs_f64();
        let mut tm = Metrics::new();
        tm.set("step", self.c.total_steps as f64)
            .set("time/wall_s", wall)
            .set("time/rollout_s", rollout_s)
            .set("time/es_update_s", es_s)
            .set("time/sac_episode_s", sac_ep_s)
            .set("time/gradient_s", grad_s);
        self.timing.write(&tm)?;

        // Evaluation on the step grid.
        let every = self.cfg.eval.every_steps;
        let mut eval = None;
        if self.c.total_steps >= self.c.next_eval * every {
            let grid = (self.c.total_steps / every) * every;
            eval = Some(self.evaluate(grid)?);
        }
        Ok((rec, eval))
    }

    /// Deterministic evaluation episodes of the policies the algorithm deploys.
    fn evaluate(&mut self, grid_step: u64) -> Result<Metrics, ErlError> {
        let k = self.c.next_eval;
        let n = self.cfg.eval.episodes;
        let seeds: Vec<u64> = (0..n as u64)
            .map(|e| episode_seed(self.cfg.seed, &[streams::EVAL, k, e]))
            .collect();
        let mut candidates: Vec<(&str, FlatPolicy)> = Vec::new();
        if let Some(es) = &self.es {
            candidates.push((
                "es_mean",
                FlatPolicy::from_f64(self.layout.clone(), es.mean())?,
            ));
        }
        if let Some(sac) = &self.sac {
            candidates.push(("sac", sac.flat_policy()?));
        }
        let mut rec = Metrics::new();
        rec.set("step", self.c.total_steps as f64)
            .set("grid_step", grid_step as f64);
        let mut best: Option<(&str, f64, f64)> = None;
        for (name, policy) in &candidates {
            let jobs: Vec<Job> = seeds.iter().map(|&s| Job { policy, seed: s }).collect();
            let eps = run_parallel(&mut self.envs, &jobs, false)?;
            let rets: Vec<f64> = eps.iter().map(|e| e.ret).collect();
            let (mean, std) = mean_std(&rets);
            rec.set(format!("eval/{name}"), mean)
                .set(format!("eval/{name}_std"), std);
            if best.is_none_or(|b| mean > b.1) {
                best = Some((name, mean, std));
            }
        }
        let (name, mean, std) = best.expect("every algorithm deploys a policy");
        // The reported return is the better of the deployed policies (the hybrid
        // would ship that one); both are logged.
        rec.set("eval/return", mean).set("eval/return_std", std);
        self.c.deployed = name.to_string();
        self.c.last_eval_step = Some(self.c.total_steps);
        self.eval.write(&rec)?;
        self.eval_csv.write(&rec)?;
        self.c.next_eval = self.c.total_steps / self.cfg.eval.every_steps + 1;
        Ok(rec)
    }

    /// The policy the last evaluation chose (for `rpsa eval`).
    pub fn deployed_policy(&self) -> Result<(String, FlatPolicy), ErlError> {
        let name = if self.c.deployed.is_empty() {
            if self.sac.is_some() { "sac" } else { "es_mean" }
        } else {
            self.c.deployed.as_str()
        };
        let policy = match (name, &self.es, &self.sac) {
            ("es_mean", Some(es), _) => FlatPolicy::from_f64(self.layout.clone(), es.mean())?,
            (_, _, Some(sac)) => sac.flat_policy()?,
            (_, Some(es), None) => FlatPolicy::from_f64(self.layout.clone(), es.mean())?,
            _ => return Err(ErlError::Data("no policy to deploy".into())),
        };
        Ok((name.to_string(), policy))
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
            })
            .collect();
        let eps = run_parallel(&mut self.envs, &jobs, false)?;
        Ok((name, eps.iter().map(|e| e.ret).collect()))
    }

    /// Writes everything needed to continue bit-exactly, atomically.
    pub fn checkpoint(&mut self) -> Result<(), ErlError> {
        self.c.metrics_bytes = self.metrics.sync()?;
        self.c.metrics_csv_bytes = self.metrics_csv.sync()?;
        self.c.eval_bytes = self.eval.sync()?;
        self.c.eval_csv_bytes = self.eval_csv.sync()?;
        self.c.timing_bytes = self.timing.sync()?;
        let mut c = self.c.clone();
        c.wall_before += self.started.elapsed().as_secs_f64();
        let mut ck = Checkpoint::new(CHECKPOINT_KIND);
        ck.add(
            "counters",
            serde_json::to_vec(&c).map_err(|e| ErlError::Data(e.to_string()))?,
        );
        ck.add(
            "rng",
            serde_json::to_vec(&self.rng).map_err(|e| ErlError::Data(e.to_string()))?,
        );
        if let Some(es) = &self.es {
            ck.add(
                "es",
                serde_json::to_vec(es.state()).map_err(|e| ErlError::Data(e.to_string()))?,
            );
        }
        if let (Some(sac), Some(buffer)) = (&self.sac, &self.buffer) {
            ck.add("sac", sac.save_state()?);
            ck.add("buffer", buffer.to_bytes());
        }
        ck.write(&self.dir.join(CHECKPOINT_FILE))?;
        Ok(())
    }

    /// Sets the run's budget to `steps` total environment steps and rewrites
    /// the run directory's config.toml (atomically) to say so, so that
    /// `rpsa resume` of a finished run can extend it. Nothing else in
    /// training depends on the budget, so a run extended from a checkpoint
    /// continues as a run started with `steps` would have. `steps` below the
    /// steps already taken is an error naming both.
    pub fn extend_steps(&mut self, steps: u64) -> Result<(), ErlError> {
        let taken = self.total_steps();
        if steps < taken {
            return Err(ErlError::Config(format!(
                "steps = {steps} is below the {taken} steps this run has already taken; allowed: >= {taken}"
            )));
        }
        let mut cfg = self.cfg.clone();
        cfg.steps = steps;
        cfg.validate()?;
        rpsa_core::atomic_write(&self.dir.join(CONFIG_FILE), cfg.to_toml()?.as_bytes())?;
        self.cfg = cfg;
        Ok(())
    }
}

fn ready(buffer: &ReplayBuffer, cfg: &rpsa_agents::SacConfig) -> bool {
    buffer.len() >= cfg.learning_starts.max(cfg.batch_size)
}

fn accumulate(sums: &mut Metrics, m: &Metrics) {
    for (k, v) in &m.entries {
        let prev = sums.get(k).unwrap_or(0.0);
        sums.set(k.clone(), prev + v);
    }
}
