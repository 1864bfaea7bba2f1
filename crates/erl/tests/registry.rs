//! The strategy plug point from the outside: a strategy this crate and
//! `rpsa-es` know nothing of, registered by name, trains a run, resumes from
//! its checkpoint, and takes RPSA's λ control as any strategy does.

use rand::Rng as _;
use rpsa_core::Metrics;
use rpsa_erl::{Algo, TrainConfig, Trainer};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{EsError, Population, Resizable, Strategy};
use serde::{Deserialize, Serialize};

/// (μ/μ, λ) random search with a fixed step size: the mean moves to the
/// average of the better half. Small, but a real strategy.
struct Toy {
    seed: u64,
    sigma: f64,
    state: ToyState,
    pop: Population,
    asked: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ToyState {
    generation: u64,
    mean: Vec<f64>,
    lambda: usize,
    ranked: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ToyOptions {
    lambda: usize,
}

impl Strategy for Toy {
    type State = ToyState;
    fn dim(&self) -> usize {
        self.state.mean.len()
    }
    fn lambda(&self) -> usize {
        self.state.lambda
    }
    fn generation(&self) -> u64 {
        self.state.generation
    }
    fn ask(&mut self) -> &Population {
        if !self.asked {
            self.pop.resize(self.state.lambda);
            for i in 0..self.state.lambda {
                let mut rng = rpsa_core::derive_rng(self.seed, &[self.state.generation, i as u64]);
                for (x, m) in self.pop.get_mut(i).iter_mut().zip(&self.state.mean) {
                    *x = m + self.sigma * rng.sample::<f64, _>(rand_distr::StandardNormal);
                }
            }
            self.asked = true;
        }
        &self.pop
    }
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        self.pop.get_mut(index).copy_from_slice(x);
        Ok(1.0)
    }
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        let mut idx: Vec<usize> = (0..fitness.len()).collect();
        idx.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]));
        let mu = (fitness.len() / 2).max(1);
        let n = self.dim();
        let mut mean = vec![0.0; n];
        for &i in &idx[..mu] {
            for (m, x) in mean.iter_mut().zip(self.pop.get(i)) {
                *m += x / mu as f64;
            }
        }
        self.state.mean = mean;
        self.state.ranked = idx.iter().map(|&i| fitness[i]).collect();
        self.state.generation += 1;
        self.asked = false;
        let mut m = Metrics::new();
        m.set("es/best_f", self.state.ranked[0]);
        Ok(m)
    }
    fn mean(&self) -> &[f64] {
        &self.state.mean
    }
    fn sigma(&self) -> f64 {
        self.sigma
    }
    fn state(&self) -> ToyState {
        self.state.clone()
    }
    fn set_state(&mut self, state: ToyState) -> Result<(), EsError> {
        self.state = state;
        self.asked = false;
        Ok(())
    }
}

impl Resizable for Toy {
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError> {
        self.state.lambda = lambda;
        self.asked = false;
        Ok(())
    }
    fn ranked_fitness(&self) -> &[f64] {
        &self.state.ranked
    }
}

fn build_toy(cfg: &EsConfig) -> Result<Box<dyn rpsa_es::DynStrategy>, EsError> {
    let o: ToyOptions = registry::options(cfg)?;
    let toy = Toy {
        seed: cfg.seed,
        sigma: cfg.sigma0,
        state: ToyState {
            generation: 0,
            mean: cfg.m0.clone(),
            lambda: o.lambda,
            ranked: Vec::new(),
        },
        pop: Population::new(cfg.m0.len()),
        asked: false,
    };
    registry::finish(toy, cfg)
}

fn register() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| registry::register("toy", build_toy).unwrap());
}

fn config(extra: &[&str]) -> Result<TrainConfig, rpsa_erl::ErlError> {
    let mut sets: Vec<String> = [
        "es.kind=toy",
        "es.toy={lambda = 6}",
        "eval.every_steps=1000",
        "eval.episodes=1",
        "checkpoint_every_steps=1000",
        "threads=1",
    ]
    .map(String::from)
    .to_vec();
    sets.extend(extra.iter().map(|s| s.to_string()));
    TrainConfig::resolve(
        TrainConfig::preset(Algo::R1es, "Pendulum-v1", 3000, 7),
        None,
        &sets,
    )
}

fn lines(dir: &std::path::Path, f: &str) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join(f))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_strategy_registered_outside_trains_and_resumes() {
    register();
    assert!(registry::kinds().contains(&"toy".to_string()));
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    let mut t = Trainer::create(config(&[]).unwrap(), &full).unwrap();
    t.run(|_| {}).unwrap();
    let m = lines(&full, "metrics.jsonl");
    assert!(m.len() >= 2);
    assert!(m.iter().all(|r| r["es/lambda"] == 6.0));
    // The mean moved: the evaluations at 0 and at the end differ.
    let e = lines(&full, "eval.jsonl");
    assert_ne!(
        e.first().unwrap()["eval/es_mean"],
        e.last().unwrap()["eval/es_mean"]
    );

    // Stopped at its first checkpoint and resumed: the same bytes.
    let part = tmp.path().join("part");
    let mut t = Trainer::create(config(&[]).unwrap(), &part).unwrap();
    t.stop_after_checkpoint_at = Some(1000);
    t.run(|_| {}).unwrap();
    let mut t = Trainer::resume(&part).unwrap();
    t.run(|_| {}).unwrap();
    for f in ["metrics.jsonl", "eval.jsonl"] {
        assert_eq!(
            std::fs::read_to_string(full.join(f)).unwrap(),
            std::fs::read_to_string(part.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn rpsa_layers_over_a_registered_strategy() {
    register();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let cfg = config(&["es.lambda.kind=rpsa", "es.lambda.lambda_max=12"]).unwrap();
    let mut t = Trainer::create(cfg, &dir).unwrap();
    t.run(|_| {}).unwrap();
    let m = lines(&dir, "metrics.jsonl");
    // RPSA's metrics are there from the second generation on, λ within bounds.
    assert!(
        m[1]["es/rpsa_r"].as_f64().is_some_and(f64::is_finite),
        "{}",
        m[1]
    );
    assert!(m.iter().all(|r| {
        let l = r["es/lambda"].as_f64().unwrap();
        (6.0..=12.0).contains(&l)
    }));
}

#[test]
fn a_registered_kinds_section_is_checked_by_its_builder() {
    register();
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(&["es.toy={lambda = 6, sigma = 1.0}"]).unwrap();
    let err = Trainer::create(cfg, &tmp.path().join("run")).err().unwrap();
    let msg = err.to_string();
    assert!(msg.contains("es.toy") && msg.contains("sigma"), "{msg}");
    let err = config(&["es.kind=nope"]).unwrap_err().to_string();
    assert!(err.contains("es.kind") && err.contains("toy"), "{err}");
}

/// The toy's builder, except that its one option is named `mu` (no `lambda`):
/// a kind with no population key.
fn build_toy_mu(cfg: &EsConfig) -> Result<Box<dyn rpsa_es::DynStrategy>, EsError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct MuOptions {
        #[serde(default)]
        #[allow(dead_code)]
        mu: usize,
    }
    let _: MuOptions = registry::options(cfg)?;
    let cfg = EsConfig {
        options: serde_json::json!({ "lambda": 4 }),
        ..cfg.clone()
    };
    build_toy(&cfg)
}

#[test]
fn a_registered_kind_that_takes_lambda_keeps_the_presets_lambda0() {
    register();
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| registry::register("toy-mu", build_toy_mu).unwrap());
    let preset = TrainConfig::preset(Algo::RpsaRl, "Pendulum-v1", 3000, 7);
    assert_eq!(preset.es.r1es.lambda, Some(10));
    // The toy takes `lambda`: the preset's λ0 goes to its section.
    let c = TrainConfig::resolve(preset.clone(), None, &["es.kind=toy".into()]).unwrap();
    assert_eq!(c.es.sections["toy"]["lambda"].as_integer(), Some(10));
    // Its own value wins.
    let c = TrainConfig::resolve(
        preset.clone(),
        None,
        &["es.kind=toy".into(), "es.toy.lambda=7".into()],
    )
    .unwrap();
    assert_eq!(c.es.sections["toy"]["lambda"].as_integer(), Some(7));
    // A kind without the key gets no section (its builder would refuse it).
    let c = TrainConfig::resolve(preset, None, &["es.kind=toy-mu".into()]).unwrap();
    assert!(!c.es.sections.contains_key("toy-mu"), "{:?}", c.es.sections);
    assert!(!registry::takes_option("toy-mu", "lambda", 10.into()));
    assert!(registry::takes_option("toy", "lambda", 10.into()));
}
