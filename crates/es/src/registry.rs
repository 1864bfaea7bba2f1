//! Strategies by name: [`build`] makes a `Box<dyn DynStrategy>` from an
//! [`EsConfig`] (the kind, its own options, the λ rule, seed, m0, σ0), with
//! RPSA layered over it when asked ([`crate::Rpsa`]) and [`crate::Maximize`]
//! outside when the caller maximises.
//!
//! Adding an ES is its own file plus one line in [`builtin`]; a crate that
//! depends on this one adds its own with [`register`] (a test of the trainer
//! trains with a strategy registered that way).

use std::collections::BTreeMap;
use std::sync::{LazyLock, RwLock};

use serde::de::DeserializeOwned;

use crate::EsError;
use crate::cem::{Cem, CemConfig};
use crate::dynamic::DynStrategy;
use crate::lambda::{LambdaControl, Resizable, Rpsa};
use crate::lmmaes::{Lmmaes, LmmaesConfig};
use crate::openai_es::{OpenAiEs, OpenAiEsConfig};
use crate::r1es::{R1es, R1esConfig};
use crate::rmes::{Rmes, RmesConfig};
use crate::sepcmaes::{SepCmaes, SepCmaesConfig};
use crate::strategy::Maximize;

/// Everything [`build`] needs to make a strategy.
#[derive(Debug, Clone, PartialEq)]
pub struct EsConfig {
    /// The registered name, e.g. `"r1es"`.
    pub kind: String,
    /// The kind's own settings as a JSON object (its section of a config,
    /// `[es.<kind>]`); keys it leaves out take the kind's defaults, unknown
    /// keys are an error naming them.
    pub options: serde_json::Value,
    /// How λ evolves (`[es.lambda]`).
    pub lambda: LambdaControl,
    /// Seed of every draw of the strategy (any `seed` in `options` is replaced).
    pub seed: u64,
    /// Initial mean m0 (its length is the dimension n).
    pub m0: Vec<f64>,
    /// Initial step size σ0.
    pub sigma0: f64,
    /// Whether `tell` reads fitness as larger-is-better (RL returns).
    pub maximize: bool,
}

/// Makes the strategy of a kind from a config (see [`finish`] for the λ rule
/// and the sign).
pub type Builder = fn(&EsConfig) -> Result<Box<dyn DynStrategy>, EsError>;

fn builtin() -> BTreeMap<String, Builder> {
    let mut m: BTreeMap<String, Builder> = BTreeMap::new();
    m.insert("r1es".into(), build_r1es);
    m.insert("sepcmaes".into(), build_sepcmaes);
    m.insert("lmmaes".into(), build_lmmaes);
    m.insert("cem".into(), build_cem);
    m.insert("rmes".into(), build_rmes);
    m.insert("openai-es".into(), build_openai_es);
    m
}

static REGISTRY: LazyLock<RwLock<BTreeMap<String, Builder>>> =
    LazyLock::new(|| RwLock::new(builtin()));

/// Adds a kind. A name already taken is an error (built-in kinds cannot be
/// replaced).
pub fn register(kind: &str, builder: Builder) -> Result<(), EsError> {
    let mut r = REGISTRY.write().unwrap_or_else(|p| p.into_inner());
    if r.contains_key(kind) {
        return Err(EsError::Registry(format!(
            "an ES kind named {kind:?} is already registered"
        )));
    }
    r.insert(kind.to_string(), builder);
    Ok(())
}

/// The registered kinds, sorted.
pub fn kinds() -> Vec<String> {
    let r = REGISTRY.read().unwrap_or_else(|p| p.into_inner());
    r.keys().cloned().collect()
}

/// Whether `kind` is registered.
pub fn is_registered(kind: &str) -> bool {
    let r = REGISTRY.read().unwrap_or_else(|p| p.into_inner());
    r.contains_key(kind)
}

/// Whether `kind`'s section takes `key = value`: the kind is built on a
/// two-dimensional problem with that option alone (its other settings at
/// their defaults). A caller that moves a setting from one kind's section to
/// another (the trainer carries a preset's λ0 to the kind that replaces
/// R1-ES) asks the kind itself, so that no list of kinds has to be kept.
pub fn takes_option(kind: &str, key: &str, value: serde_json::Value) -> bool {
    let mut options = serde_json::Map::new();
    options.insert(key.to_string(), value);
    build(&EsConfig {
        kind: kind.to_string(),
        options: serde_json::Value::Object(options),
        lambda: LambdaControl::Fixed,
        seed: 0,
        m0: vec![0.0; 2],
        sigma0: 1.0,
        maximize: false,
    })
    .is_ok()
}

/// Builds the strategy `cfg.kind` names.
pub fn build(cfg: &EsConfig) -> Result<Box<dyn DynStrategy>, EsError> {
    let builder = {
        let r = REGISTRY.read().unwrap_or_else(|p| p.into_inner());
        r.get(&cfg.kind).copied()
    };
    match builder {
        Some(b) => {
            let es = b(cfg)?;
            // The population (λ × n) and what a strategy keeps per candidate
            // (its normals, a copy): refused before the first `ask` allocates it.
            let (lambda, n) = (es.lambda(), es.dim());
            let bytes = rpsa_core::memory::product(&[lambda, n, 8, 3]);
            rpsa_core::memory::check(&format!("es.{}.lambda", cfg.kind), lambda, bytes)?;
            Ok(es)
        }
        None => Err(EsError::Registry(format!(
            "unknown ES kind {:?}; registered: {}",
            cfg.kind,
            kinds().join(", ")
        ))),
    }
}

/// A kind's options from [`EsConfig::options`] (`null` or a missing key: the
/// defaults), with errors that name the kind's section.
pub fn options<T: DeserializeOwned>(cfg: &EsConfig) -> Result<T, EsError> {
    let v = match &cfg.options {
        serde_json::Value::Null => serde_json::Value::Object(Default::default()),
        v => v.clone(),
    };
    serde_json::from_value(v).map_err(|e| EsError::Registry(format!("es.{}: {e}", cfg.kind)))
}

/// The λ rule and the sign over a freshly built strategy: `Rpsa<S>` when
/// `cfg.lambda` is RPSA, then `Maximize` when `cfg.maximize`.
pub fn finish<S: Resizable + Send + 'static>(
    s: S,
    cfg: &EsConfig,
) -> Result<Box<dyn DynStrategy>, EsError> {
    Ok(match (&cfg.lambda, cfg.maximize) {
        (LambdaControl::Fixed, false) => Box::new(s),
        (LambdaControl::Fixed, true) => Box::new(Maximize::new(s)),
        (LambdaControl::Rpsa(r), false) => Box::new(Rpsa::new(s, r.clone())?),
        (LambdaControl::Rpsa(r), true) => Box::new(Maximize::new(Rpsa::new(s, r.clone())?)),
    })
}

fn build_r1es(cfg: &EsConfig) -> Result<Box<dyn DynStrategy>, EsError> {
    let mut o: R1esConfig = options(cfg)?;
    o.seed = cfg.seed;
    finish(R1es::new(o, cfg.m0.clone(), cfg.sigma0)?, cfg)
}

fn build_sepcmaes(cfg: &EsConfig) -> Result<Box<dyn DynStrategy>, EsError> {
    let mut o: SepCmaesConfig = options(cfg)?;
    o.seed = cfg.seed;
    finish(SepCmaes::new(o, cfg.m0.clone(), cfg.sigma0)?, cfg)
}

fn build_lmmaes(cfg: &EsConfig) -> Result<Box<dyn DynStrategy>, EsError> {
    let mut o: LmmaesConfig = options(cfg)?;
    o.seed = cfg.seed;
    finish(Lmmaes::new(o, cfg.m0.clone(), cfg.sigma0)?, cfg)
}

fn build_cem(cfg: &EsConfig) -> Result<Box<dyn DynStrategy>, EsError> {
    let mut o: CemConfig = options(cfg)?;
    o.seed = cfg.seed;
    finish(Cem::new(o, cfg.m0.clone(), cfg.sigma0)?, cfg)
}

fn build_rmes(cfg: &EsConfig) -> Result<Box<dyn DynStrategy>, EsError> {
    let mut o: RmesConfig = options(cfg)?;
    o.seed = cfg.seed;
    finish(Rmes::new(o, cfg.m0.clone(), cfg.sigma0)?, cfg)
}

/// σ0 is OpenAI-ES's fixed noise standard deviation. Under RPSA, λ must stay
/// even (mirrored pairs): the resolved bounds λ_min, λ_max must be even, and
/// an odd λ from eq. (20) is rounded up ([`OpenAiEs`]'s `set_lambda`), which
/// keeps it inside them.
fn build_openai_es(cfg: &EsConfig) -> Result<Box<dyn DynStrategy>, EsError> {
    let mut o: OpenAiEsConfig = options(cfg)?;
    o.seed = cfg.seed;
    let es = OpenAiEs::new(o, cfg.m0.clone(), cfg.sigma0)?;
    if let LambdaControl::Rpsa(r) = &cfg.lambda {
        let b = r.validate(crate::Strategy::lambda(&es))?;
        if let Some((field, v)) = [("lambda_min", b.min), ("lambda_max", b.max)]
            .into_iter()
            .find(|(_, v)| v % 2 == 1)
        {
            return Err(EsError::Registry(format!(
                "es.lambda.{field} = {v}: openai-es samples mirrored pairs, so RPSA's \
                 bounds must be even"
            )));
        }
    }
    finish(es, cfg)
}
