//! The training configuration: one serde struct, presets per algorithm,
//! overridden by a TOML file and `--set key=value` pairs. Unknown keys are
//! errors that name the key and the keys allowed there.

use std::collections::BTreeMap;

use rpsa_agents::{LearnerConfig, SacConfig, Td3Config, learner};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{LambdaControl, R1esConfig, RpsaConfig};
use serde::{Deserialize, Serialize};

use crate::ErlError;

/// The four algorithms of the paper's comparison, as presets of one code
/// path; defined (with their names) in rpsa-core, so that the results
/// readers and the grid runner share them without linking the trainer.
pub use rpsa_core::algo::{Algo, UnknownAlgo};

impl From<UnknownAlgo> for ErlError {
    fn from(e: UnknownAlgo) -> Self {
        ErlError::Config(e.to_string())
    }
}

/// Which way Algorithm 1 line 29 moves an actor every ω generations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InjectionMode {
    /// ERL's reading (default): the SAC actor is evaluated with the ES
    /// candidates, replaces the worst of them and enters ranking and
    /// recombination; R1-ES clips its search step (x − m)/σ in norm.
    RlToEs,
    /// The other reading: the best ES candidate of the generation is copied
    /// into the SAC actor (its log-std head is kept).
    EsToRl,
    /// No exchange between the two.
    None,
}

/// When a run stops: the rule that meets the budget `steps`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Budget {
    /// At the end of the first generation whose steps reach `steps`
    /// (default; left out of `config.toml`): a generation is never cut, so
    /// the run may pass its budget by up to one generation (for SAC alone,
    /// one episode). The evaluation labelled `steps` is still made when
    /// exactly that many steps had been taken.
    #[default]
    Generation,
    /// At exactly `steps`: the last generation is cut. Its episodes are
    /// counted in the order their steps always are (the ES candidates in
    /// population order, the injected actor, then the learner's episode),
    /// and each keeps the steps the budget has left when its turn comes, so
    /// the cut depends only on the episodes, never on threads or ranks. A
    /// cut episode's steps are a truncation (the learner bootstraps through
    /// them); the steps it played past the budget are dropped unseen. When
    /// any ES episode of the generation is cut, the ES is not told that
    /// generation (its state stays that of the last complete generation,
    /// which the evaluation at `steps` deploys; a ranking over partial
    /// returns would be no ranking of the candidates), and `es-to-rl` does
    /// not copy from it.
    Exact,
}

impl Budget {
    fn is_generation(&self) -> bool {
        *self == Budget::Generation
    }
}

/// Settings of the ES side: which strategy (`kind`, a name of
/// [`rpsa_es::registry`]), its own section `[es.<kind>]`, and the λ rule
/// `[es.lambda]` layered over it.
///
/// Keys other than those below must name a registered kind (its section);
/// anything else is an error naming the key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EsSection {
    /// The strategy: a registered kind (`r1es`, or one a program registered).
    #[serde(default = "r1es_kind")]
    pub kind: String,
    /// Initial step size σ0 over the actor's flat parameter vector.
    pub sigma0: f64,
    /// How λ evolves: `[es.lambda] kind = "fixed" | "rpsa"` (with RPSA's
    /// settings beside `kind`). A config that predates the key and carries
    /// `[es.r1es.rpsa]` is read as `kind = "rpsa"` with those settings.
    #[serde(default)]
    pub lambda: LambdaControl,
    /// R1-ES parameters (`lambda` is λ0; `seed` is ignored: the run's seed is used).
    pub r1es: R1esConfig,
    /// The sections of other kinds, `[es.<kind>]`, handed to the kind's
    /// builder as they are (it names what it does not know).
    #[serde(flatten)]
    pub sections: BTreeMap<String, toml::Value>,
}

fn r1es_kind() -> String {
    "r1es".to_string()
}

impl EsSection {
    /// The λ rule of a preset: RPSA for rpsa-rl, fixed otherwise.
    fn lambda_of(algo: Algo) -> LambdaControl {
        if algo.uses_rpsa() {
            LambdaControl::Rpsa(RpsaConfig::default())
        } else {
            LambdaControl::Fixed
        }
    }

    /// What [`rpsa_es::registry::build`] needs for this section (maximising,
    /// the strategy's seed `seed`, initial mean `m0`).
    pub fn es_config(&self, seed: u64, m0: Vec<f64>) -> Result<EsConfig, ErlError> {
        let options = if self.kind == "r1es" {
            serde_json::to_value(&self.r1es)
        } else {
            self.sections
                .get(&self.kind)
                .map_or(Ok(serde_json::Value::Null), serde_json::to_value)
        }
        .map_err(|e| ErlError::Config(format!("es.{}: {e}", self.kind)))?;
        Ok(EsConfig {
            kind: self.kind.clone(),
            options,
            lambda: self.lambda.clone(),
            seed,
            m0,
            sigma0: self.sigma0,
            maximize: true,
        })
    }
}

/// The `[learner]` kind of a run without an off-policy learner (R1-ES alone).
pub const NO_LEARNER: &str = "none";

/// `[learner]`: which off-policy learner the run trains, by its registry name
/// ([`rpsa_agents::learner::KINDS`]); its settings are the section of that
/// name (`[sac]`, `[td3]`). Each preset sets it (SAC for `rpsa-rl`,
/// `r1es-rl`, `sac`; TD3 for `td3`, `rpsa-td3`, `cem-rl`; `"none"` for
/// `r1es`, the one preset without a learner, and only there).
///
/// A config without the section (written before it existed) means its
/// preset's learner. A pairing that another preset names is recorded under
/// that preset's name: `algo = "rpsa-rl"` with `kind = "td3"` is `rpsa-td3`
/// (and `sac` with TD3 is `td3`, and back), so that one pairing has one name
/// in run paths and reports.
///
/// It also holds the collection rules every learner shares (SB3's names;
/// [`rpsa_agents::Collection`]): uniformly random actions while the step
/// count j ≤ `learning_starts`, then after each step j > `learning_starts`
/// that is a multiple of `train_freq`, `gradient_steps` updates. A config
/// that predates them has them in the learner's own section
/// (`sac.learning_starts`, `td3.learning_starts`, ...), which is read, and
/// `--set` takes those keys too, as the `[learner]` ones when the section is
/// the run's learner's (a section of another learner never collected; its
/// keys are dropped).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerSection {
    /// `"sac"`, `"td3"` (a registered learner), or `"none"` for `algo = "r1es"`.
    pub kind: String,
    /// Environment steps with uniformly random actions before the first
    /// gradient step (the presets: 100, SB3's).
    pub learning_starts: usize,
    /// Environment steps between rounds of gradient steps (>= 1).
    pub train_freq: usize,
    /// Gradient steps per round.
    pub gradient_steps: usize,
}

/// The keys of [`LearnerSection`]'s collection rules, which configs before
/// it held in `[sac]` and `[td3]`.
pub const COLLECTION_KEYS: [&str; 3] = ["learning_starts", "train_freq", "gradient_steps"];

impl LearnerSection {
    /// The learner of preset `algo`, with its collection rules.
    pub fn of(algo: Algo) -> Self {
        let c = match algo.learner() {
            Some("td3") => {
                let t = Td3Config::sb3_zoo();
                (t.learning_starts, t.train_freq, t.gradient_steps)
            }
            _ => {
                let s = SacConfig::paper();
                (s.learning_starts, s.train_freq, s.gradient_steps)
            }
        };
        Self {
            kind: algo.learner().unwrap_or(NO_LEARNER).to_string(),
            learning_starts: c.0,
            train_freq: c.1,
            gradient_steps: c.2,
        }
    }

    /// The section (`sac`, `td3`) whose collection keys are the learner's
    /// in configs that predate `[learner]`: the learner's own, SAC's for
    /// R1-ES alone.
    fn legacy_section(kind: &str) -> &str {
        if kind == "td3" { "td3" } else { "sac" }
    }

    /// Whether it names a learner (not `"none"`).
    pub fn is_some(&self) -> bool {
        self.kind != NO_LEARNER
    }

    /// Checks the kind against the registry and against `algo`, which has a
    /// learner or not.
    fn validate(&self, algo: Algo) -> Result<(), ErlError> {
        let registered = learner::KINDS.contains(&self.kind.as_str());
        let allowed = match algo.learner() {
            None => format!("\"{NO_LEARNER}\" for algo {algo} (it trains no learner)"),
            Some(_) => format!(
                "a registered learner for algo {algo}: {}",
                learner::KINDS.join(", ")
            ),
        };
        if registered != algo.learner().is_some() || !(registered || self.kind == NO_LEARNER) {
            return Err(ErlError::Config(format!(
                "learner.kind = {:?}; allowed: {allowed}",
                self.kind
            )));
        }
        if self.train_freq == 0 {
            return Err(ErlError::Config(
                "learner.train_freq = 0; allowed: >= 1".into(),
            ));
        }
        Ok(())
    }
}

/// Who trains whom in a hybrid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Algorithm 1 of the paper (ERL's scheme): ES candidates and the
    /// learner's own episodes fill the buffer, the learner takes a gradient
    /// step per environment step, its actor joins the population (line 29).
    #[default]
    Erl,
    /// CEM-RL (Pourchot & Sigaud 2019, Algorithm 1): before each
    /// generation's episodes, the first half of the population is trained
    /// by the shared critic (which learns as many steps as the last
    /// generation took), then every candidate plays one episode and the
    /// trained actors are told to the ES as they are; the ES mean is the
    /// policy reported.
    CemRl,
}

impl Scheme {
    fn is_erl(&self) -> bool {
        *self == Scheme::Erl
    }
}

/// How the two halves of the hybrid exchange information and share compute.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HybridSection {
    /// Who trains whom: `"erl"` (default; left out of config.toml) or `"cem-rl"`.
    #[serde(default, skip_serializing_if = "Scheme::is_erl")]
    pub scheme: Scheme,
    /// Synchronisation period ω in generations (paper: 1).
    pub omega: u64,
    /// Direction of Algorithm 1 line 29.
    pub injection: InjectionMode,
    /// Gradient steps per environment step collected in a generation (the
    /// paper leaves "number of updates" open; default 1: as many as the
    /// environment steps of the generation).
    pub updates_per_env_step: f64,
}

/// An upper estimate of the memory one evaluation episode's result takes
/// while an evaluation runs (its return, length and reward breakdown).
const EPISODE_RESULT_BYTES: usize = 256;

/// Deterministic evaluation episodes on a step grid, logged to `eval.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSection {
    /// The grid: step 0, every multiple of this many environment steps, and
    /// the budget `steps`. The evaluation labelled s is made when exactly s
    /// steps have been taken (in the middle of a generation or an episode if
    /// that is where s falls), of the policies as they stood then.
    pub every_steps: u64,
    /// Test episodes per evaluation (per policy): what `eval/return` reports.
    pub episodes: usize,
    /// Selection episodes per evaluation and policy, for the hybrids only:
    /// the policy (ES mean or SAC actor) with the higher mean return over
    /// these is the one reported. Their reset seeds are held out from the
    /// test episodes'.
    #[serde(default = "five")]
    pub select_episodes: usize,
}

/// What the run writes besides its JSONL and CSV logs. Left out of
/// `config.toml` while everything in it is off.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogSection {
    /// Also write every record of `metrics.jsonl`, `eval.jsonl` and
    /// `timing.jsonl` as TensorBoard scalars, to
    /// `RUN_DIR/tensorboard/events.out.tfevents.*` (step = the record's
    /// environment steps, tag = its key; see [`rpsa_core::tensorboard`]).
    #[serde(default)]
    pub tensorboard: bool,
}

impl LogSection {
    fn is_off(&self) -> bool {
        *self == Self::default()
    }
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Largest `reward_noise_std` accepted (beyond it no task's reward is visible).
pub const MAX_REWARD_NOISE_STD: f64 = 1e6;

fn five() -> usize {
    5
}

fn one() -> usize {
    1
}

/// What `rpsa train`'s flags (`--algo`, `--env`, `--steps`, `--seed`,
/// `--threads`) and `rpsa.train()`'s keyword arguments of the same names
/// set: the top layer of [`TrainConfig::from_layers`]. `None` leaves the
/// layer below in place.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunArgs {
    pub algo: Option<Algo>,
    pub env: Option<String>,
    pub steps: Option<u64>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
}

impl RunArgs {
    /// The `key=value` overrides these arguments stand for, in the order
    /// [`TrainConfig::resolve`] applies them (after the user's `--set`s).
    pub fn overrides(&self) -> Vec<String> {
        let toml_str = |s: &str| serde_json::Value::String(s.to_string()).to_string();
        let mut sets = Vec::new();
        if let Some(a) = self.algo {
            sets.push(format!("algo={}", toml_str(a.name())));
        }
        if let Some(e) = &self.env {
            sets.push(format!("env={}", toml_str(e)));
        }
        if let Some(s) = self.steps {
            sets.push(format!("steps={s}"));
        }
        if let Some(s) = self.seed {
            sets.push(format!("seed={s}"));
        }
        if let Some(t) = self.threads {
            sets.push(format!("threads={t}"));
        }
        sets
    }
}

/// Everything a training run depends on. Written to the run directory as
/// `config.toml`, from which `rpsa resume` rebuilds the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Algorithm preset (one of [`Algo::NAMES`]).
    pub algo: Algo,
    /// Gymnasium ID of the environment (`rpsa env list`).
    pub env: String,
    /// Constructor keyword arguments of the environment.
    pub env_kwargs: serde_json::Map<String, serde_json::Value>,
    /// Overrides the registered time limit (0: keep it).
    pub max_episode_steps: usize,
    /// The environment is not made from `env` but by the caller's factory
    /// (a Python callable: `rpsa.train(env=callable)`); `env` is then only
    /// its label. Such a run resumes only with the factory again
    /// ([`crate::Trainer::resume_with_envs`]); `rpsa resume` refuses it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub foreign_env: bool,
    /// Total environment steps (every rollout counts: ES candidates, SAC
    /// episodes; evaluation episodes do not).
    pub steps: u64,
    /// How `steps` is met: `"generation"` (default) or `"exact"` ([`Budget`]).
    #[serde(default, skip_serializing_if = "Budget::is_generation")]
    pub budget: Budget,
    /// Seed of every random draw of the run.
    pub seed: u64,
    /// Worker threads for the ES rollouts (0: all cores). Results do not depend on it.
    pub threads: usize,
    /// Threads of one gradient step (0: `threads`). Results do not depend on
    /// it. The fused SAC engine runs the twin critics (and the actor's
    /// independent products) side by side on two: Hopper-v5 at 256-256 and
    /// batch 256 went from 180 to 215-225 steps/s with the second core free;
    /// burn-flex splits its large matmuls instead, which was slower (85
    /// against 102). The presets say 0; a config without the key means 1,
    /// what it ran with.
    #[serde(default = "one")]
    pub grad_threads: usize,
    /// Write a checkpoint after the first generation that reaches each
    /// multiple of this many environment steps (0: only at the end).
    pub checkpoint_every_steps: u64,
    /// Standard deviation σ_r of additive Gaussian noise on the reward of
    /// every training step (ES candidates' episodes, the injected actor's,
    /// SAC's own): what the ES ranks and what the replay buffer holds.
    /// Evaluation and selection episodes see the noise-free reward. The
    /// noise of an episode comes from its own stream `(seed, REWARD_NOISE,
    /// t, slot)`, so no other draw of the run changes with σ_r. Default 0
    /// (no noise; the key is then left out of `config.toml`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub reward_noise_std: f64,
    pub es: EsSection,
    /// `[learner]`: the off-policy learner and its collection rules
    /// ([`LearnerSection`]).
    pub learner: LearnerSection,
    /// SAC's settings: read by the SAC-using presets, and by R1-ES alone for
    /// its initial network (the SAC actor's deterministic part, so that all
    /// presets start from the same network). Its collection rules are
    /// `[learner]`'s, kept equal to them and not written here.
    #[serde(serialize_with = "without_collection")]
    pub sac: SacConfig,
    /// TD3's settings, present when `learner.kind = "td3"` and only then
    /// (the collection rules as in `sac`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "without_collection"
    )]
    pub td3: Option<Td3Config>,
    pub hybrid: HybridSection,
    pub eval: EvalSection,
    /// `[log]`: TensorBoard event files (off by default).
    #[serde(default, skip_serializing_if = "LogSection::is_off")]
    pub log: LogSection,
}

impl TrainConfig {
    /// The preset of `algo` (the paper's settings where it gives them).
    pub fn preset(algo: Algo, env: &str, steps: u64, seed: u64) -> Self {
        Self {
            algo,
            env: env.to_string(),
            env_kwargs: Default::default(),
            max_episode_steps: 0,
            foreign_env: false,
            steps,
            budget: Budget::Generation,
            seed,
            threads: 0,
            grad_threads: 0,
            checkpoint_every_steps: 50_000,
            reward_noise_std: 0.0,
            es: EsSection {
                // CEM-RL: its diagonal CEM at the paper's initial variance 1e-3.
                kind: if algo.is_cem_rl() {
                    "cem".into()
                } else {
                    r1es_kind()
                },
                sigma0: if algo.is_cem_rl() {
                    1e-3f64.sqrt()
                } else {
                    0.05
                },
                lambda: EsSection::lambda_of(algo),
                // The paper: λ0 = 10.
                r1es: R1esConfig {
                    lambda: Some(10),
                    ..R1esConfig::default()
                },
                sections: BTreeMap::new(),
            },
            learner: LearnerSection::of(algo),
            sac: SacConfig::paper(),
            td3: (algo.learner() == Some("td3")).then(Td3Config::sb3_zoo),
            hybrid: HybridSection {
                scheme: if algo.is_cem_rl() {
                    Scheme::CemRl
                } else {
                    Scheme::Erl
                },
                omega: 1,
                injection: InjectionMode::RlToEs,
                updates_per_env_step: 1.0,
            },
            eval: EvalSection {
                every_steps: 10_000,
                episodes: 10,
                select_episodes: 5,
            },
            log: LogSection::default(),
        }
    }

    /// The algorithm, environment, budget and seed of a run that names none
    /// (the CLI's and Python's defaults, written once).
    pub const DEFAULT_ALGO: Algo = Algo::RpsaRl;
    pub const DEFAULT_ENV: &'static str = "Pendulum-v1";
    pub const DEFAULT_STEPS: u64 = 30_000;
    pub const DEFAULT_SEED: u64 = 0;

    /// The config of a run from its layers, each over the one before: the
    /// preset of the defaults ([`Self::DEFAULT_ALGO`] ...), `file` (TOML
    /// text), the `sets` (`key=value`), then `args` (the flags or keyword
    /// arguments). The one function the CLI and Python resolve through.
    pub fn from_layers(
        file: Option<&str>,
        sets: &[String],
        args: &RunArgs,
    ) -> Result<Self, ErlError> {
        let base = Self::preset(
            Self::DEFAULT_ALGO,
            Self::DEFAULT_ENV,
            Self::DEFAULT_STEPS,
            Self::DEFAULT_SEED,
        );
        let mut all = sets.to_vec();
        all.extend(args.overrides());
        Self::resolve(base, file, &all)
    }

    /// Builds a config in layers, each overriding the one before: the preset
    /// `base`, then `file` (TOML text), then each `key=value` of `sets` in
    /// order (dotted keys, TOML values; bare words are strings). The command
    /// line appends its flags (`--algo`, `--env`, `--steps`, `--seed`,
    /// `--threads`) to `sets` after the user's `--set`s, so that a flag wins.
    ///
    /// The algorithm is settled first (the last `algo=` of `sets`, else the
    /// file's `algo`, else `base`'s), and the layers go over that algorithm's
    /// preset: switching to `rpsa-rl` brings RPSA's `[es.lambda]` from the
    /// preset, switching to a fixed-λ algorithm brings `kind = "fixed"`. A
    /// file's own `[es.lambda]` table is kept when its `algo` is the final
    /// one (or it names none), and dropped when `sets` switch to another
    /// algorithm. A config that predates `[es.lambda]` and carries
    /// `[es.r1es.rpsa]` is read as `[es.lambda] kind = "rpsa"` with its
    /// settings.
    pub fn resolve(
        base: TrainConfig,
        file: Option<&str>,
        sets: &[String],
    ) -> Result<Self, ErlError> {
        let to_value =
            |c: &TrainConfig| toml::Value::try_from(c).map_err(|e| ErlError::Config(e.to_string()));
        let mut overlay: Option<toml::Table> = match file {
            Some(text) => Some(
                toml::from_str(text).map_err(|e| ErlError::Config(format!("config file: {e}")))?,
            ),
            None => None,
        };
        let mut parsed = Vec::with_capacity(sets.len());
        for set in sets {
            if set.contains(['\n', '\r']) {
                return Err(ErlError::Config(format!(
                    "--set {set:?}: a value may not hold a line break; give each key=value \
                     as its own --set"
                )));
            }
            let (key, raw) = set.split_once('=').ok_or_else(|| {
                ErlError::Config(format!(
                    "--set {set:?}: expected key=value, e.g. sac.batch_size=256"
                ))
            })?;
            parsed.push((key.trim(), parse_value(raw.trim())));
        }
        let algo_of = |v: &toml::Value, from: &str| -> Result<Algo, ErlError> {
            let name = v.as_str().ok_or_else(|| {
                ErlError::Config(format!(
                    "{from}: algo = {v}; allowed: {}",
                    Algo::NAMES.join(", ")
                ))
            })?;
            Ok(Algo::parse(name)?)
        };
        let file_algo = match overlay.as_ref().and_then(|t| t.get("algo")) {
            Some(v) => Some(algo_of(v, "config file")?),
            None => None,
        };
        let mut set_algo = None;
        for (key, v) in &parsed {
            if *key == "algo" {
                set_algo = Some(algo_of(v, "--set algo")?);
            }
        }
        let algo = set_algo.or(file_algo).unwrap_or(base.algo);
        let mut b = base;
        if algo != b.algo {
            // The tagged sections of the new algorithm's preset.
            let preset = TrainConfig::preset(algo, &b.env, b.steps, b.seed);
            b.algo = algo;
            b.es.lambda = preset.es.lambda;
            b.learner = preset.learner;
            if preset.hybrid.scheme != b.hybrid.scheme {
                b.hybrid.scheme = preset.hybrid.scheme;
                b.es.kind = preset.es.kind;
                b.es.sigma0 = preset.es.sigma0;
            }
        }
        // The learner is settled next, as the algorithm was: the last
        // `learner.kind=` of `sets`, else the file's (when the file's
        // algorithm is the final one), else the preset's.
        let file_own = file_algo.is_none_or(|fa| fa == algo);
        let file_kind = overlay
            .as_ref()
            .and_then(|t| t.get("learner"))
            .and_then(|l| l.get("kind"))
            .and_then(|k| k.as_str())
            .map(str::to_string);
        let set_kind = parsed
            .iter()
            .rev()
            .find(|(k, _)| *k == "learner.kind")
            .and_then(|(_, v)| v.as_str().map(str::to_string));
        let kind = set_kind
            .or(file_kind.clone().filter(|_| file_own))
            .unwrap_or_else(|| b.learner.kind.clone());
        b.learner.kind = kind.clone();
        b.td3 = if kind == "td3" {
            b.td3.or_else(|| Some(Td3Config::sb3_zoo()))
        } else {
            None
        };
        if let Some(t) = overlay.as_mut() {
            migrate_lambda(t);
            // The file's λ rule and learner belong to the file's algorithm.
            if !file_own {
                if let Some(es) = t.get_mut("es").and_then(|es| es.as_table_mut()) {
                    es.remove("lambda");
                }
                if let Some(l) = t.get_mut("learner").and_then(|l| l.as_table_mut()) {
                    l.remove("kind");
                }
            }
            // Its [td3] section belongs to its own learner, TD3 (named, or
            // its algorithm's), and goes when the run's learner is another.
            let file_learner = file_kind
                .filter(|_| file_own)
                .or_else(|| file_algo.and_then(|fa| fa.learner().map(str::to_string)));
            if kind != "td3" && file_learner.as_deref() == Some("td3") {
                t.remove("td3");
            }
            // Collection rules in the learner's own section (configs that
            // predate [learner]) are [learner]'s, unless it names them.
            let own = LearnerSection::legacy_section(&kind);
            let moved: Vec<(String, toml::Value)> =
                match t.get_mut(own).and_then(|v| v.as_table_mut()) {
                    Some(sec) => COLLECTION_KEYS
                        .iter()
                        .filter_map(|k| sec.remove(*k).map(|v| (k.to_string(), v)))
                        .collect(),
                    None => Vec::new(),
                };
            if !moved.is_empty()
                && let Some(l) = t
                    .entry("learner")
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                    .as_table_mut()
            {
                for (k, v) in moved {
                    l.entry(k).or_insert(v);
                }
            }
        }
        let mut value = to_value(&b)?;
        // The sections left out of config.toml while off, present for `--set`.
        if let Some(t) = value.as_table_mut() {
            t.entry("log")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        }
        if let Some(t) = overlay {
            merge(&mut value, toml::Value::Table(t));
        }
        let own = LearnerSection::legacy_section(&kind);
        for (key, v) in parsed {
            // A collection key under the learner's own section is
            // [learner]'s (the key of configs that predate it).
            if let Some((section, k)) = key.split_once('.')
                && section == own
                && COLLECTION_KEYS.contains(&k)
            {
                set_path(&mut value, &format!("learner.{k}"), v)?;
                continue;
            }
            if key == "es.r1es.rpsa" || key.starts_with("es.r1es.rpsa.") {
                // The key of configs that predate `[es.lambda]`.
                let rest = key.trim_start_matches("es.r1es.rpsa");
                if rest.is_empty() {
                    let mut t = match v {
                        toml::Value::Table(t) => t,
                        other => {
                            return Err(ErlError::Config(format!(
                                "--set es.r1es.rpsa={other}: expected a table, e.g. {{}}"
                            )));
                        }
                    };
                    t.insert("kind".into(), toml::Value::String("rpsa".into()));
                    set_path(&mut value, "es.lambda", toml::Value::Table(t))?;
                } else {
                    set_path(&mut value, &format!("es.lambda{rest}"), v)?;
                }
                continue;
            }
            set_path(&mut value, key, v)?;
        }
        if let Some(t) = value.as_table_mut() {
            carry_lambda0(t);
        }
        Self::from_value(value)
    }

    /// Deserialises and validates a merged config tree.
    fn from_value(mut value: toml::Value) -> Result<Self, ErlError> {
        if let Some(t) = value.as_table_mut() {
            migrate_lambda(t);
            name_the_pairing(t);
            collection_into_learner(t);
        }
        let text = toml::to_string(&value).map_err(|e| ErlError::Config(e.to_string()))?;
        let mut cfg: TrainConfig = toml::from_str(&text).map_err(|e| {
            // The text is generated here, so its line numbers mean nothing to
            // whoever wrote the config: the error names the dotted key instead.
            let key = e.span().and_then(|s| key_at(&text, s.start));
            ErlError::Config(match key {
                Some(key) => format!("{key}: {}", e.message().trim_end()),
                None => e.message().trim_end().to_string(),
            })
        })?;
        cfg.sync_collection();
        cfg.validate()?;
        Ok(cfg)
    }

    /// Writes `[learner]`'s collection rules into the learner settings
    /// (`sac`, `td3`) that carry them for the learners' own use.
    fn sync_collection(&mut self) {
        let l = &self.learner;
        let rules = (l.learning_starts, l.train_freq, l.gradient_steps);
        (
            self.sac.learning_starts,
            self.sac.train_freq,
            self.sac.gradient_steps,
        ) = rules;
        if let Some(t) = self.td3.as_mut() {
            (t.learning_starts, t.train_freq, t.gradient_steps) = rules;
        }
    }

    /// Range checks, each naming the key and its allowed values.
    pub fn validate(&self) -> Result<(), ErlError> {
        let bad = |key: &str, value: String, allowed: &str| {
            Err(ErlError::Config(format!(
                "{key} = {value}; allowed: {allowed}"
            )))
        };
        if self.steps == 0 {
            return bad("steps", self.steps.to_string(), ">= 1");
        }
        // A NaN or an infinity given to a task reads as JSON null (JSON has
        // no such numbers), which config.toml could not hold either.
        fn holds_null(v: &serde_json::Value) -> bool {
            match v {
                serde_json::Value::Null => true,
                serde_json::Value::Array(a) => a.iter().any(holds_null),
                serde_json::Value::Object(o) => o.values().any(holds_null),
                _ => false,
            }
        }
        if let Some((k, _)) = self.env_kwargs.iter().find(|(_, v)| holds_null(v)) {
            return Err(ErlError::Config(format!(
                "env_kwargs.{k}: NaN and infinite numbers are not task settings; give a finite \
                 number"
            )));
        }
        if !(self.es.sigma0.is_finite() && self.es.sigma0 > 0.0) {
            return bad(
                "es.sigma0",
                self.es.sigma0.to_string(),
                "a finite number > 0",
            );
        }
        if !registry::is_registered(&self.es.kind) {
            return bad(
                "es.kind",
                format!("{:?}", self.es.kind),
                &format!("a registered ES kind: {}", registry::kinds().join(", ")),
            );
        }
        if let Some(k) = self
            .es
            .sections
            .keys()
            .find(|k| k.as_str() == "r1es" || !registry::is_registered(k))
        {
            return Err(ErlError::Config(format!(
                "es.{k}: unknown key; allowed: kind, sigma0, lambda, r1es, or the section of a \
                 registered ES kind ({})",
                registry::kinds().join(", ")
            )));
        }
        if self.es.r1es.lambda.is_some_and(|l| l < 2) {
            return bad(
                "es.r1es.lambda",
                format!("{:?}", self.es.r1es.lambda),
                ">= 2",
            );
        }
        if !(self.reward_noise_std.is_finite()
            && (0.0..=MAX_REWARD_NOISE_STD).contains(&self.reward_noise_std))
        {
            return bad(
                "reward_noise_std",
                self.reward_noise_std.to_string(),
                &format!("a finite number in [0, {MAX_REWARD_NOISE_STD:e}]"),
            );
        }
        if (self.hybrid.scheme == Scheme::CemRl) != self.algo.is_cem_rl() {
            return bad(
                "hybrid.scheme",
                format!("{:?}", self.hybrid.scheme),
                &format!(
                    "\"cem-rl\" with algo = \"{}\" and only there (\"erl\" otherwise)",
                    Algo::CemRl
                ),
            );
        }
        if self.budget == Budget::Exact && self.algo.is_cem_rl() {
            return bad(
                "budget",
                "\"exact\"".into(),
                &format!(
                    "\"generation\" for algo {} (its trained candidates enter the CEM's \
                     population before they play, and a cut generation is not told)",
                    Algo::CemRl
                ),
            );
        }
        if self.hybrid.omega == 0 {
            return bad("hybrid.omega", "0".into(), ">= 1");
        }
        if !(self.hybrid.updates_per_env_step.is_finite()
            && self.hybrid.updates_per_env_step >= 0.0)
        {
            return bad(
                "hybrid.updates_per_env_step",
                self.hybrid.updates_per_env_step.to_string(),
                "a finite number >= 0",
            );
        }
        if self.eval.episodes == 0 {
            return bad("eval.episodes", "0".into(), ">= 1");
        }
        // Each episode's result (its return and breakdown) is kept until
        // the evaluation ends: a count whose results do not fit is refused
        // before the first one is allocated.
        for (key, n) in [
            ("eval.episodes", self.eval.episodes),
            ("eval.select_episodes", self.eval.select_episodes),
        ] {
            let bytes = rpsa_core::memory::product(&[n, EPISODE_RESULT_BYTES]);
            rpsa_core::memory::check(key, n, bytes).map_err(|e| ErlError::Config(e.to_string()))?;
        }
        if self.eval.select_episodes == 0 && self.algo.is_hybrid() {
            return bad(
                "eval.select_episodes",
                "0".into(),
                ">= 1 (a hybrid chooses its reported policy on them)",
            );
        }
        if self.eval.every_steps == 0 {
            return bad("eval.every_steps", "0".into(), ">= 1");
        }
        if self.threads > 1024 {
            return bad("threads", self.threads.to_string(), "0 (all cores) to 1024");
        }
        if self.grad_threads > 1024 {
            return bad(
                "grad_threads",
                self.grad_threads.to_string(),
                "0 (as many as `threads`) to 1024",
            );
        }
        match self.algo {
            a if a.uses_rpsa() && self.es.lambda.rpsa().is_none() => {
                return bad(
                    "es.lambda.kind",
                    format!("{:?}", self.es.lambda.kind()),
                    &format!("\"rpsa\" for algo {a}"),
                );
            }
            // R1-ES alone may take RPSA (`--set es.lambda.kind=rpsa`): the
            // pure-ES pairing of the noise study. R1-ES-RL is the paper's
            // fixed-λ hybrid; with RPSA it is rpsa-rl.
            Algo::R1esRl if self.es.lambda.rpsa().is_some() => {
                return bad(
                    "es.lambda.kind",
                    "\"rpsa\"".into(),
                    &format!(
                        "\"fixed\" for the fixed-λ hybrid (use algo = \"{}\")",
                        Algo::RpsaRl
                    ),
                );
            }
            _ => {}
        }
        if let Some(r) = self.es.lambda.rpsa() {
            let lambda0 = self.es.r1es.lambda.unwrap_or(10);
            if self.es.kind == "r1es" {
                r.validate(lambda0)
                    .map_err(|e| ErlError::Config(format!("es.lambda: {e}")))?;
            }
        }
        self.learner.validate(self.algo)?;
        self.sac
            .validate()
            .map_err(|e| ErlError::Config(format!("sac: {e}")))?;
        match (self.learner.kind == "td3", &self.td3) {
            (true, None) => {
                return bad(
                    "td3",
                    "absent".into(),
                    "a [td3] section for learner.kind = \"td3\"",
                );
            }
            (true, Some(t)) => t
                .validate()
                .map_err(|e| ErlError::Config(format!("td3: {e}")))?,
            (false, Some(_)) => {
                return bad(
                    "td3",
                    "a [td3] section".into(),
                    &format!(
                        "none for learner.kind = {:?} (set learner.kind = \"td3\" to train TD3)",
                        self.learner.kind
                    ),
                );
            }
            (false, None) => {}
        }
        Ok(())
    }

    /// The settings of the run's off-policy learner (`None`: R1-ES alone).
    /// Its collection rules are `[learner]`'s, whatever the learner's own
    /// settings say.
    pub fn learner_config(&self) -> Option<LearnerConfig> {
        let l = &self.learner;
        match (l.kind.as_str(), &self.td3) {
            ("td3", Some(t)) => {
                let mut t = t.clone();
                (t.learning_starts, t.train_freq, t.gradient_steps) =
                    (l.learning_starts, l.train_freq, l.gradient_steps);
                Some(LearnerConfig::Td3(t))
            }
            ("sac", _) => {
                let mut s = self.sac.clone();
                (s.learning_starts, s.train_freq, s.gradient_steps) =
                    (l.learning_starts, l.train_freq, l.gradient_steps);
                Some(LearnerConfig::Sac(s))
            }
            _ => None,
        }
    }

    /// The settings whose network is the actor (and the ES's search space):
    /// the learner's, or SAC's for R1-ES alone.
    pub fn actor_config(&self) -> LearnerConfig {
        self.learner_config()
            .unwrap_or_else(|| LearnerConfig::Sac(self.sac.clone()))
    }

    /// The run's name in run paths and reports ([`Algo::label`]): its
    /// algorithm's, with `+<kind>` for a learner no preset of that name has.
    pub fn label(&self) -> String {
        self.algo.label(&self.learner.kind)
    }

    pub fn to_toml(&self) -> Result<String, ErlError> {
        toml::to_string_pretty(self).map_err(|e| ErlError::Config(e.to_string()))
    }

    pub fn from_toml(text: &str) -> Result<Self, ErlError> {
        let value: toml::Value =
            toml::from_str(text).map_err(|e| ErlError::Config(e.to_string()))?;
        Self::from_value(value)
    }
}

/// Reads the RPSA table of configs that predate `[es.lambda]`:
/// `[es.r1es.rpsa]` (RPSA's settings inside R1-ES's) becomes
/// `[es.lambda] kind = "rpsa"` with those settings, unless the same tree
/// names `[es.lambda]` itself, which then wins.
fn migrate_lambda(root: &mut toml::Table) {
    let Some(es) = root.get_mut("es").and_then(|v| v.as_table_mut()) else {
        return;
    };
    let legacy = es
        .get_mut("r1es")
        .and_then(|v| v.as_table_mut())
        .and_then(|r| r.remove("rpsa"));
    if let Some(toml::Value::Table(mut t)) = legacy
        && !es.contains_key("lambda")
    {
        t.insert("kind".into(), toml::Value::String("rpsa".into()));
        es.insert("lambda".into(), toml::Value::Table(t));
    }
}

/// Serialises a learner's settings without the collection rules, which
/// `[learner]` holds (through `serde_json`, whose maps keep the fields'
/// order; an absent optional field is left out, as TOML leaves it).
fn without_collection<T: Serialize, S: serde::Serializer>(c: &T, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::Error;
    let mut v = serde_json::to_value(c).map_err(S::Error::custom)?;
    if let Some(m) = v.as_object_mut() {
        // `retain` keeps the order of the rest (`remove` would not).
        m.retain(|k, x| !x.is_null() && !COLLECTION_KEYS.contains(&k.as_str()));
    }
    v.serialize(s)
}

/// Puts the collection rules of a config tree in `[learner]`: a key
/// `[learner]` lacks is taken from the learner's own section (configs that
/// predate it, `[sac]` for R1-ES alone); the sections' keys are then
/// dropped, and the learners' settings take `[learner]`'s values after
/// deserialisation.
fn collection_into_learner(root: &mut toml::Table) {
    let kind = root
        .get("learner")
        .and_then(|l| l.get("kind"))
        .and_then(|k| k.as_str())
        .unwrap_or(NO_LEARNER)
        .to_string();
    let own = LearnerSection::legacy_section(&kind);
    let mut found: Vec<(&str, toml::Value)> = Vec::new();
    for section in ["sac", "td3"] {
        if let Some(t) = root.get_mut(section).and_then(|v| v.as_table_mut()) {
            for k in COLLECTION_KEYS {
                if let Some(v) = t.remove(k)
                    && section == own
                {
                    found.push((k, v));
                }
            }
        }
    }
    if let Some(l) = root.get_mut("learner").and_then(|v| v.as_table_mut()) {
        for (k, v) in found {
            l.entry(k).or_insert(v);
        }
    }
    // The learners' sections need the keys to deserialise; their values are
    // replaced by [learner]'s.
    let rules: Vec<(&str, toml::Value)> = COLLECTION_KEYS
        .iter()
        .filter_map(|k| {
            let v = root.get("learner")?.get(*k)?.clone();
            Some((*k, v))
        })
        .collect();
    for section in ["sac", "td3"] {
        if let Some(t) = root.get_mut(section).and_then(|v| v.as_table_mut()) {
            for (k, v) in &rules {
                t.insert(k.to_string(), v.clone());
            }
        }
    }
}

/// A run that swaps the ES of an R1-ES preset (`--algo rpsa-rl --set
/// es.kind=lmmaes`) keeps the preset's population: `[es.r1es] lambda` (λ0 =
/// 10 in the paper's framework) becomes the new kind's `lambda` unless its
/// section names one, for any registered kind that takes a `lambda`
/// ([`registry::takes_option`]). Without it the kind's own default applies
/// (4 + ⌊3 ln n⌋, 37 for a 256-256 actor on Hopper), another algorithm's
/// budget per generation. CEM-RL's preset is left alone (its population is
/// the CEM's own, and it has no `[es.cem]` section to write). Only for new
/// runs (`resolve`): a run's config.toml already says what it used.
fn carry_lambda0(root: &mut toml::Table) {
    let algo = root
        .get("algo")
        .and_then(|v| v.as_str())
        .and_then(|s| Algo::parse(s).ok());
    if algo.is_none_or(|a| a.is_cem_rl()) {
        return;
    }
    let Some(es) = root.get_mut("es").and_then(|v| v.as_table_mut()) else {
        return;
    };
    let Some(kind) = es.get("kind").and_then(|k| k.as_str()).map(str::to_string) else {
        return;
    };
    let Some(l0) = es
        .get("r1es")
        .and_then(|r| r.get("lambda"))
        .and_then(|l| l.as_integer())
    else {
        return;
    };
    if kind == "r1es"
        || es.get(&kind).and_then(|s| s.get("lambda")).is_some()
        || !registry::takes_option(&kind, "lambda", serde_json::Value::from(l0))
    {
        return;
    }
    if let Some(sec) = es
        .entry(kind)
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
    {
        sec.entry("lambda").or_insert(toml::Value::Integer(l0));
    }
}

/// Reads `[learner]` of configs that predate it as their preset's learner,
/// and records a pairing that another preset names under that preset's name
/// (`rpsa-rl` with TD3 is `rpsa-td3`; see [`LearnerSection`]).
fn name_the_pairing(root: &mut toml::Table) {
    let Some(algo) = root
        .get("algo")
        .and_then(|v| v.as_str())
        .and_then(|s| Algo::parse(s).ok())
    else {
        return;
    };
    let learner = root
        .entry("learner")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(learner) = learner.as_table_mut() else {
        return;
    };
    let kind = learner
        .entry("kind")
        .or_insert_with(|| toml::Value::String(LearnerSection::of(algo).kind));
    if let Some(paired) = kind.as_str().and_then(|k| algo.with_learner(k)) {
        root.insert("algo".into(), toml::Value::String(paired.name().into()));
    }
}

/// The dotted key at byte `offset` of `text`, TOML as `toml::to_string`
/// writes it (`[table.header]` lines, then `key = value` lines): the key of
/// that line under the header above it, or the header itself.
fn key_at(text: &str, offset: usize) -> Option<String> {
    fn unquote(part: &str) -> String {
        let p = part.trim();
        match p.strip_prefix('"').and_then(|q| q.strip_suffix('"')) {
            Some(q) => q.to_string(),
            None => p.to_string(),
        }
    }
    fn split_path(path: &str) -> Vec<String> {
        // Splits at dots outside quotes.
        let (mut parts, mut cur, mut quoted) = (Vec::new(), String::new(), false);
        for ch in path.chars() {
            match ch {
                '"' => {
                    quoted = !quoted;
                    cur.push(ch);
                }
                '.' if !quoted => parts.push(unquote(&std::mem::take(&mut cur))),
                _ => cur.push(ch),
            }
        }
        parts.push(unquote(&cur));
        parts
    }
    let mut table: Vec<String> = Vec::new();
    let mut pos = 0;
    for line in text.split_inclusive('\n') {
        let end = pos + line.len();
        let t = line.trim();
        if t.starts_with('[') {
            let inner = t.trim_start_matches('[').trim_end_matches(']');
            table = split_path(inner);
            if offset < end {
                return Some(table.join("."));
            }
        } else if offset < end {
            let (key, _) = t.split_once('=')?;
            let mut path = table.clone();
            path.extend(split_path(key));
            return Some(path.join("."));
        }
        pos = end;
    }
    None
}

fn merge(base: &mut toml::Value, overlay: toml::Value) {
    match (base, overlay) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) if slot.is_table() && v.is_table() => merge(slot, v),
                    _ => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

fn parse_value(raw: &str) -> toml::Value {
    // A TOML value if it parses as one (numbers, booleans, arrays, quoted
    // strings, inline tables), else the bare text as a string.
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

fn set_path(root: &mut toml::Value, key: &str, value: toml::Value) -> Result<(), ErlError> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(ErlError::Config(format!("--set: malformed key {key:?}")));
    }
    let mut cur = root;
    for (depth, part) in parts.iter().enumerate() {
        let last = depth + 1 == parts.len();
        let table = cur.as_table_mut().ok_or_else(|| {
            ErlError::Config(format!(
                "--set {key}: {} is not a table",
                parts[..depth].join(".")
            ))
        })?;
        if last {
            // Unknown leaf names are caught (with the allowed names) when the
            // table is deserialised; optional keys absent from the preset are fine.
            table.insert(part.to_string(), value);
            return Ok(());
        }
        if !table.contains_key(*part)
            && depth == 1
            && parts[0] == "es"
            && registry::is_registered(part)
        {
            // A kind's own section, `[es.<kind>]`, exists once it has a key.
            table.insert(part.to_string(), toml::Value::Table(toml::Table::new()));
        }
        if !table.contains_key(*part) {
            let here = if depth == 0 {
                "the top level".to_string()
            } else {
                parts[..depth].join(".")
            };
            let known: Vec<&String> = table.keys().collect();
            return Err(ErlError::Config(format!(
                "--set {key}: unknown key {part:?} at {here}; known: {}",
                known
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        cur = table.get_mut(*part).expect("checked above");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rpsa_es::LambdaControl;

    fn base() -> TrainConfig {
        TrainConfig::preset(Algo::RpsaRl, "Pendulum-v1", 1000, 0)
    }

    #[test]
    fn presets_validate_and_roundtrip() {
        for algo in Algo::ALL {
            let c = TrainConfig::preset(algo, "Hopper-v5", 100, 3);
            c.validate().unwrap();
            let back = TrainConfig::from_toml(&c.to_toml().unwrap()).unwrap();
            assert_eq!(back, c);
        }
    }

    #[test]
    fn set_overrides_typed_values() {
        let c = TrainConfig::resolve(
            base(),
            None,
            &[
                "sac.batch_size=256".into(),
                "es.sigma0=0.1".into(),
                "hybrid.injection=es-to-rl".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.sac.batch_size, 256);
        assert_eq!(c.es.sigma0, 0.1);
        assert_eq!(c.hybrid.injection, InjectionMode::EsToRl);
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = TrainConfig::resolve(base(), None, &["sac.batchsize=256".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("batchsize") && e.contains("batch_size"), "{e}");
        let e = TrainConfig::resolve(base(), None, &["nope.x=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope") && e.contains("known"), "{e}");
        let e = TrainConfig::resolve(base(), Some("[eval]\nepisodez = 3\n"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("episodez") && e.contains("episodes"), "{e}");
    }

    #[test]
    fn type_errors_name_the_dotted_key_not_a_line() {
        let e = TrainConfig::resolve(base(), None, &["sac.batch_size=\"big\"".into()])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("config: sac.batch_size: invalid type"), "{e}");
        assert!(!e.contains("line"), "{e}");
        let e = TrainConfig::resolve(base(), Some("[eval]\nepisodez = 3\n"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("config: eval.episodez: unknown field"), "{e}");
        let e = TrainConfig::resolve(base(), None, &["sac.batchsize=3".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("config: sac.batchsize: unknown field `batchsize`"),
            "{e}"
        );
        assert!(!e.contains("line"), "{e}");
    }

    #[test]
    fn key_at_reads_headers_and_quoted_keys() {
        let text = "a = 1\n[x.\"y.z\"]\nb = 2\n\"c d\" = 3\n";
        assert_eq!(key_at(text, 0).as_deref(), Some("a"));
        let at = |s: &str| text.find(s).unwrap();
        assert_eq!(key_at(text, at("[x")).as_deref(), Some("x.y.z"));
        assert_eq!(key_at(text, at("2")).as_deref(), Some("x.y.z.b"));
        assert_eq!(key_at(text, at("3")).as_deref(), Some("x.y.z.c d"));
        assert_eq!(key_at(text, text.len()), None);
    }

    #[test]
    fn the_log_section_is_off_left_out_and_its_keys_checked() {
        assert!(!base().log.tensorboard);
        assert!(!base().to_toml().unwrap().contains("[log]"));
        let on = TrainConfig::resolve(base(), None, &["log.tensorboard=true".into()]).unwrap();
        assert!(on.log.tensorboard);
        let text = on.to_toml().unwrap();
        assert!(text.contains("[log]\ntensorboard = true"), "{text}");
        assert_eq!(TrainConfig::from_toml(&text).unwrap(), on);
        let file = TrainConfig::resolve(base(), Some("[log]\ntensorboard = true\n"), &[]).unwrap();
        assert_eq!(file, on);
        let off = TrainConfig::resolve(base(), None, &["log.tensorboard=false".into()]).unwrap();
        assert_eq!(off.to_toml().unwrap(), base().to_toml().unwrap());
        let e = TrainConfig::resolve(base(), None, &["log.tensorbord=true".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("tensorbord") && e.contains("tensorboard"), "{e}");
        let e = TrainConfig::resolve(base(), None, &["log.tensorboard=3".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("tensorboard") && e.contains("bool"), "{e}");
    }

    #[test]
    fn a_set_with_a_line_break_is_refused() {
        let e = TrainConfig::resolve(base(), None, &["seed=3\nsteps=1000".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("line break") && e.contains("seed=3"), "{e}");
    }

    #[test]
    fn a_non_finite_task_setting_is_refused_by_name() {
        for v in ["nan", "inf", "-inf", "[1.0, nan]"] {
            let e = TrainConfig::resolve(base(), None, &[format!("env_kwargs.a={v}")])
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("env_kwargs.a") && e.contains("finite"),
                "{v}: {e}"
            );
        }
        let c = TrainConfig::resolve(base(), None, &["env_kwargs.a=0.5".into()]).unwrap();
        assert!(toml::to_string(&c).unwrap().contains("a = 0.5"));
    }

    #[test]
    fn out_of_range_values_are_named() {
        let e = TrainConfig::resolve(base(), None, &["es.sigma0=-1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("es.sigma0") && e.contains("> 0"), "{e}");
        let e = TrainConfig::resolve(base(), None, &["eval.episodes=0".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("eval.episodes"), "{e}");
        let e = TrainConfig::resolve(base(), None, &["algo=\"ppo\"".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("ppo") || e.contains("algo"), "{e}");
    }

    #[test]
    fn r1es_alone_may_take_rpsa_but_r1es_rl_may_not() {
        let r1es = TrainConfig::preset(Algo::R1es, "Hopper-v5", 100, 0);
        let c = TrainConfig::resolve(
            r1es.clone(),
            None,
            &[
                "es.lambda.kind=rpsa".into(),
                "es.lambda.c_lambda=0.1".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.es.lambda.rpsa().map(|r| r.c_lambda), Some(0.1));
        let back = TrainConfig::from_toml(&c.to_toml().unwrap()).unwrap();
        assert_eq!(back, c);
        // The key of configs that predate [es.lambda] means the same.
        let legacy = TrainConfig::resolve(
            r1es.clone(),
            None,
            &["es.r1es.rpsa={}".into(), "es.r1es.rpsa.c_lambda=0.1".into()],
        )
        .unwrap();
        assert_eq!(legacy, c);
        let e = TrainConfig::resolve(
            TrainConfig::preset(Algo::R1esRl, "Hopper-v5", 100, 0),
            None,
            &["es.lambda.kind=rpsa".into()],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("es.lambda.kind") && e.contains("rpsa-rl"), "{e}");
        let e = TrainConfig::resolve(r1es.clone(), None, &["es.lambda.kind=grow".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("grow"), "{e}");
        let e = TrainConfig::resolve(r1es.clone(), None, &["es.kind=cmaes".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("es.kind") && e.contains("r1es"), "{e}");
        let e = TrainConfig::resolve(r1es, Some("[es.sepcma]\nx = 1\n"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("es.sepcma") && e.contains("unknown"), "{e}");
    }

    /// Swapping the ES of a preset keeps its λ0; a λ the new kind's section
    /// names wins; CEM-RL's preset is left as it is.
    #[test]
    fn another_es_kind_keeps_the_presets_lambda0() {
        let rpsa = TrainConfig::preset(Algo::RpsaRl, "Hopper-v5", 100, 0);
        assert_eq!(rpsa.es.r1es.lambda, Some(10));
        for kind in ["rmes", "lmmaes", "sepcmaes", "openai-es", "cem"] {
            let c = TrainConfig::resolve(rpsa.clone(), None, &[format!("es.kind={kind}")]).unwrap();
            assert_eq!(
                c.es.sections[kind]["lambda"].as_integer(),
                Some(10),
                "{kind}"
            );
            let opts = c.es.es_config(0, vec![0.0; 4]).unwrap().options;
            assert_eq!(opts["lambda"], 10, "{kind}");
            let c = TrainConfig::resolve(
                rpsa.clone(),
                None,
                &[format!("es.kind={kind}"), format!("es.{kind}.lambda=24")],
            )
            .unwrap();
            assert_eq!(
                c.es.sections[kind]["lambda"].as_integer(),
                Some(24),
                "{kind}"
            );
        }
        let cem = TrainConfig::preset(Algo::CemRl, "Hopper-v5", 100, 0);
        let c = TrainConfig::resolve(cem.clone(), None, &[]).unwrap();
        assert!(!c.es.sections.contains_key("cem"));
        assert_eq!(c.to_toml().unwrap(), cem.to_toml().unwrap());
    }

    #[test]
    fn a_config_that_predates_es_lambda_is_read() {
        // config.toml of an rpsa-rl run written before [es.lambda] existed.
        let mut text = base().to_toml().unwrap();
        let start = text.find("[es.lambda]").unwrap();
        let end = start + text[start..].find("\n\n").unwrap_or(text.len() - start);
        let lambda = text[start..end].to_string();
        text = text.replace(&lambda, "");
        let legacy = lambda
            .replace("[es.lambda]", "[es.r1es.rpsa]")
            .replace("kind = \"rpsa\"\n", "");
        text.push_str(&format!("\n{legacy}\n"));
        assert!(!text.contains("[es.lambda]"), "{text}");
        let c = TrainConfig::from_toml(&text).unwrap();
        assert_eq!(c, base());
    }

    #[test]
    fn file_may_switch_algorithm() {
        let c = TrainConfig::resolve(base(), Some("algo = \"r1es-rl\"\n"), &[]).unwrap();
        assert_eq!(c.algo, Algo::R1esRl);
        assert_eq!(c.es.lambda, LambdaControl::Fixed);
    }

    #[test]
    fn the_flags_layer_goes_over_sets_file_and_defaults() {
        let d = TrainConfig::from_layers(None, &[], &RunArgs::default()).unwrap();
        assert_eq!(
            (d.algo, d.env.as_str(), d.steps, d.seed),
            (Algo::RpsaRl, "Pendulum-v1", 30_000, 0)
        );
        let file = "steps = 500\nseed = 9\nenv = \"Hopper-v5\"\n";
        let sets = ["seed=4".to_string(), "steps=700".to_string()];
        let args = RunArgs {
            algo: Some(Algo::Td3),
            steps: Some(900),
            ..RunArgs::default()
        };
        let c = TrainConfig::from_layers(Some(file), &sets, &args).unwrap();
        assert_eq!(
            (c.algo, c.env.as_str(), c.steps, c.seed),
            (Algo::Td3, "Hopper-v5", 900, 4)
        );
        assert!(c.td3.is_some(), "the flag's algorithm brings its preset");
        let e = TrainConfig::from_layers(None, &["steps=0".into()], &RunArgs::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("steps"), "{e}");
    }

    #[test]
    fn later_layers_win() {
        let file = "steps = 100000\nseed = 5\nenv = \"Hopper-v5\"\n[eval]\nepisodes = 3\n";
        let c = TrainConfig::resolve(base(), Some(file), &[]).unwrap();
        assert_eq!((c.steps, c.seed, c.env.as_str()), (100_000, 5, "Hopper-v5"));
        let sets: Vec<String> = ["steps=10", "seed=3", "steps=20", "env=\"Walker2d-v5\""]
            .map(String::from)
            .to_vec();
        let c = TrainConfig::resolve(base(), Some(file), &sets).unwrap();
        assert_eq!((c.steps, c.seed, c.env.as_str()), (20, 3, "Walker2d-v5"));
        // What no layer names comes from the one below.
        assert_eq!(c.eval.episodes, 3);
    }

    #[test]
    fn set_algo_overrides_the_files_and_brings_its_preset() {
        // A fixed-λ file switched to rpsa-rl gets RPSA's table from the preset.
        let fixed = TrainConfig::preset(Algo::R1esRl, "Pendulum-v1", 500, 1);
        let mut text = fixed.to_toml().unwrap();
        text = text.replace("sigma0 = 0.05", "sigma0 = 0.2");
        assert!(text.contains("sigma0 = 0.2"), "{text}");
        let c = TrainConfig::resolve(base(), Some(&text), &["algo=\"rpsa-rl\"".into()]).unwrap();
        assert_eq!(c.algo, Algo::RpsaRl);
        assert_eq!(c.es.lambda, LambdaControl::Rpsa(RpsaConfig::default()));
        assert_eq!((c.es.sigma0, c.steps, c.seed), (0.2, 500, 1));

        // An rpsa-rl file switched to a fixed-λ algorithm loses its RPSA table.
        let rpsa = TrainConfig::preset(Algo::RpsaRl, "Pendulum-v1", 500, 1);
        let text = rpsa.to_toml().unwrap();
        assert!(text.contains("[es.lambda]"), "{text}");
        for (name, algo) in [
            ("r1es-rl", Algo::R1esRl),
            ("r1es", Algo::R1es),
            ("sac", Algo::Sac),
        ] {
            let c = TrainConfig::resolve(base(), Some(&text), &[format!("algo={name}")]).unwrap();
            assert_eq!(c.algo, algo);
            assert_eq!(c.es.lambda, LambdaControl::Fixed, "{name}");
        }
        // Switching back to the file's own algorithm keeps the file's table.
        let custom = text.replace("r_star = 0.1\n", "r_star = 0.25\n");
        assert_ne!(custom, text, "{text}");
        let c = TrainConfig::resolve(base(), Some(&custom), &["algo=rpsa-rl".into()]).unwrap();
        assert_eq!(c.es.lambda.rpsa().map(|r| r.r_star), Some(0.25));
    }

    #[test]
    fn a_files_own_inconsistency_is_still_an_error() {
        // A file that says r1es-rl and carries an RPSA table is refused when
        // nothing switches it to another algorithm.
        let rpsa = TrainConfig::preset(Algo::RpsaRl, "Pendulum-v1", 500, 1)
            .to_toml()
            .unwrap();
        let text = rpsa.replace("algo = \"rpsa-rl\"", "algo = \"r1es-rl\"");
        assert!(text.contains("algo = \"r1es-rl\""), "{text}");
        let e = TrainConfig::resolve(base(), Some(&text), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("es.lambda"), "{e}");
        let e = TrainConfig::resolve(base(), None, &["algo=3".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("algo") && e.contains("rpsa-rl"), "{e}");
    }
}
