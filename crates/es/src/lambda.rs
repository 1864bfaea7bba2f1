//! Population-size control as a layer over any strategy that ranks its
//! generations: [`LambdaControl`] chooses it, [`Rpsa`] is RPSA (eqs. 16-20 of
//! the paper, see [`crate::rpsa`] for the equations and the decisions taken
//! where the paper is silent).
//!
//! `Rpsa<S>` is a [`Strategy`] itself: `ask` is `S`'s; `tell` tells `S`, ranks
//! the generation just told against the one before it (both as `S` ranked
//! them, [`Resizable::ranked_fitness`]), updates ψ and λ̃ and hands `S` the
//! new λ before its next `ask`. It minimises, as `S` does; wrap it in
//! [`crate::Maximize`] (outside, so that the ranks are those of `S`).

use rpsa_core::Metrics;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::rpsa::{self, LambdaBounds, RpsaConfig, RpsaState};
use crate::strategy::{Objective, Population, Strategy};

/// A strategy whose population size may change between generations and
/// that keeps the fitness of the generation it was last told, ranked.
pub trait Resizable: Strategy {
    /// Sets λ of the next `ask` (between a `tell` and the next `ask`);
    /// recomputes whatever depends on λ (weights, μ).
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError>;

    /// The fitness of the generation last told, sorted ascending (F_t of
    /// eq. 16), in the strategy's own (minimising) sign; before the first
    /// `tell`, what [`Strategy::tell_initial_fitness`] put there, or empty.
    fn ranked_fitness(&self) -> &[f64];
}

/// `[es.lambda]`: how λ evolves from generation to generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum LambdaControl {
    /// λ stays at its initial value.
    #[default]
    Fixed,
    /// RPSA (eqs. 16-20).
    Rpsa(RpsaConfig),
}

impl LambdaControl {
    /// The name of the rule (`fixed`, `rpsa`).
    pub fn kind(&self) -> &'static str {
        match self {
            LambdaControl::Fixed => "fixed",
            LambdaControl::Rpsa(_) => "rpsa",
        }
    }

    /// RPSA's settings when the rule is RPSA.
    pub fn rpsa(&self) -> Option<&RpsaConfig> {
        match self {
            LambdaControl::Rpsa(c) => Some(c),
            LambdaControl::Fixed => None,
        }
    }
}

/// What [`Rpsa`] carries from generation to generation: the inner strategy's
/// state and ψ, λ̃.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RpsaLayerState<T> {
    pub inner: T,
    pub rpsa: RpsaState,
}

/// RPSA over the strategy `S` (see the module docs).
#[derive(Debug, Clone)]
pub struct Rpsa<S> {
    inner: S,
    cfg: RpsaConfig,
    bounds: LambdaBounds,
    state: RpsaState,
    /// F_t while a generation is told (reused).
    prev: Vec<f64>,
}

impl<S: Resizable> Rpsa<S> {
    /// RPSA over `inner`, whose current λ is the initial λ0 (the bounds'
    /// defaults are relative to it).
    pub fn new(inner: S, cfg: RpsaConfig) -> Result<Self, EsError> {
        let lambda0 = inner.lambda();
        let bounds = cfg.validate(lambda0)?;
        Ok(Self {
            inner,
            cfg,
            bounds,
            state: RpsaState::new(lambda0),
            prev: Vec::new(),
        })
    }

    pub fn inner(&self) -> &S {
        &self.inner
    }

    pub fn inner_mut(&mut self) -> &mut S {
        &mut self.inner
    }

    pub fn config(&self) -> &RpsaConfig {
        &self.cfg
    }

    /// The resolved λ bounds.
    pub fn bounds(&self) -> LambdaBounds {
        self.bounds
    }

    /// ψ and λ̃.
    pub fn rpsa_state(&self) -> &RpsaState {
        &self.state
    }

    /// Tells the inner strategy by `tell` (its [`Strategy::tell`], or another
    /// route of its own such as [`crate::R1es::tell_population`]), then
    /// applies eqs. (16)-(20) (see [`Strategy::tell`] of this type).
    pub fn tell_inner_with(
        &mut self,
        tell: impl FnOnce(&mut S) -> Result<Metrics, EsError>,
    ) -> Result<Metrics, EsError> {
        let t = self.inner.generation();
        self.prev.clear();
        self.prev.extend_from_slice(self.inner.ranked_fitness());
        let mut m = tell(&mut self.inner)?;
        let mut r = f64::NAN;
        let mut next = self.inner.lambda();
        if t > 0 && !self.prev.is_empty() {
            r = rpsa::rank_difference(&self.prev, self.inner.ranked_fitness());
            next = rpsa::update(&self.cfg, self.bounds, &mut self.state, r);
            self.inner.set_lambda(next)?;
        }
        m.set("es/rpsa_r", r)
            .set("es/rpsa_psi", self.state.psi)
            .set("es/lambda_next", next as f64);
        Ok(m)
    }
}

impl<S: Resizable> Strategy for Rpsa<S> {
    type State = RpsaLayerState<S::State>;

    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn lambda(&self) -> usize {
        self.inner.lambda()
    }
    fn generation(&self) -> u64 {
        self.inner.generation()
    }
    fn ask(&mut self) -> &Population {
        self.inner.ask()
    }
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        self.inner.inject(index, x)
    }

    /// `S`'s `tell`, then eqs. (16)-(20) from the second generation on: the
    /// copies of f(m0) that may stand in for the generation before the first
    /// (for R1-ES's success rule, as PyPop7 does) are no sampled population,
    /// and ranking one against them gives r ≈ +1, a spurious jump of λ.
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        self.tell_inner_with(|s| s.tell(fitness))
    }

    fn mean(&self) -> &[f64] {
        self.inner.mean()
    }
    fn sigma(&self) -> f64 {
        self.inner.sigma()
    }
    fn finite_state(&self) -> Vec<(&'static str, &[f64])> {
        let mut v = self.inner.finite_state();
        v.push(("rpsa.psi", std::slice::from_ref(&self.state.psi)));
        v.push((
            "rpsa.lambda_real",
            std::slice::from_ref(&self.state.lambda_real),
        ));
        v
    }

    fn state(&self) -> Self::State {
        RpsaLayerState {
            inner: self.inner.state(),
            rpsa: self.state.clone(),
        }
    }

    fn set_state(&mut self, state: Self::State) -> Result<(), EsError> {
        let RpsaLayerState { inner, rpsa } = state;
        if !(rpsa.psi.is_finite()
            && rpsa.lambda_real.is_finite()
            && rpsa.lambda_real >= self.bounds.min as f64
            && rpsa.lambda_real <= self.bounds.max as f64)
        {
            return Err(EsError::IncompatibleState(format!(
                "RPSA state psi = {}, lambda_real = {}: psi must be finite and lambda_real in [{}, {}]",
                rpsa.psi, rpsa.lambda_real, self.bounds.min, self.bounds.max
            )));
        }
        let before = self.inner.state();
        self.inner.set_state(inner)?;
        let lambda = self.inner.lambda();
        if lambda < self.bounds.min || lambda > self.bounds.max {
            self.inner.set_state(before)?;
            return Err(EsError::IncompatibleState(format!(
                "lambda = {lambda} outside RPSA's [{}, {}]",
                self.bounds.min, self.bounds.max
            )));
        }
        self.state = rpsa;
        Ok(())
    }

    /// Reads this layer's states and the states written when RPSA lived
    /// inside R1-ES: the inner strategy's state with an `rpsa` entry.
    fn decode_state(&self, json: &[u8]) -> Result<Self::State, EsError> {
        let bad = |e: String| EsError::IncompatibleState(format!("RPSA state: {e}"));
        let mut v: serde_json::Value =
            serde_json::from_slice(json).map_err(|e| bad(e.to_string()))?;
        let legacy = v.get("inner").is_none();
        if !legacy {
            return serde_json::from_value(v).map_err(|e| bad(e.to_string()));
        }
        let rpsa = v
            .as_object_mut()
            .and_then(|o| o.remove("rpsa"))
            .filter(|r| !r.is_null())
            .ok_or_else(|| bad("neither `inner` nor an `rpsa` entry".into()))?;
        let rpsa: RpsaState = serde_json::from_value(rpsa).map_err(|e| bad(e.to_string()))?;
        let text = serde_json::to_vec(&v).map_err(|e| bad(e.to_string()))?;
        let inner = self.inner.decode_state(&text)?;
        Ok(RpsaLayerState { inner, rpsa })
    }

    fn tell_initial_fitness(&mut self, fitness_of_mean: f64) {
        self.inner.tell_initial_fitness(fitness_of_mean)
    }
    fn objective(&self) -> Objective {
        self.inner.objective()
    }
    fn set_threads(&mut self, threads: Option<usize>) {
        self.inner.set_threads(threads)
    }
}
