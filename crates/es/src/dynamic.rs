//! [`DynStrategy`]: the object-safe face of every [`Strategy`], so that a
//! caller (the trainer, the MPI replicas, `rpsa es`, Python) holds any ES as
//! `Box<dyn DynStrategy>`, built by name through [`crate::registry`], with
//! its state carried as bytes (JSON) in checkpoints and on the wire.

use rpsa_core::Metrics;

use crate::EsError;
use crate::strategy::{Injection, Objective, Population, Strategy};

/// An evolution strategy behind a trait object: [`Strategy`] without its
/// associated `State` type. Every `Strategy + Send` is one (a blanket impl);
/// see [`Strategy`] for what each method means.
pub trait DynStrategy: Send {
    fn dim(&self) -> usize;
    fn lambda(&self) -> usize;
    fn generation(&self) -> u64;
    fn ask(&mut self) -> &Population;
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError>;
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError>;
    fn tell_with_injection(
        &mut self,
        fitness: &[f64],
        injections: &[Injection<'_>],
    ) -> Result<Metrics, EsError>;
    fn tell_initial_fitness(&mut self, fitness_of_mean: f64);
    fn mean(&self) -> &[f64];
    fn sigma(&self) -> f64;
    fn objective(&self) -> Objective;
    fn set_threads(&mut self, threads: Option<usize>);
    /// The full state as JSON bytes (a checkpoint).
    fn state_bytes(&self) -> Result<Vec<u8>, EsError>;
    /// Restores a state from [`DynStrategy::state_bytes`] of a strategy built
    /// with the same configuration.
    fn set_state_bytes(&mut self, bytes: &[u8]) -> Result<(), EsError>;
}

impl<S: Strategy + Send> DynStrategy for S {
    fn dim(&self) -> usize {
        Strategy::dim(self)
    }
    fn lambda(&self) -> usize {
        Strategy::lambda(self)
    }
    fn generation(&self) -> u64 {
        Strategy::generation(self)
    }
    fn ask(&mut self) -> &Population {
        Strategy::ask(self)
    }
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        Strategy::inject(self, index, x)
    }
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        let t = Strategy::generation(self);
        let m = Strategy::tell(self, fitness)?;
        check_told(self, t)?;
        Ok(m)
    }
    fn tell_with_injection(
        &mut self,
        fitness: &[f64],
        injections: &[Injection<'_>],
    ) -> Result<Metrics, EsError> {
        let t = Strategy::generation(self);
        let m = Strategy::tell_with_injection(self, fitness, injections)?;
        check_told(self, t)?;
        Ok(m)
    }
    fn tell_initial_fitness(&mut self, fitness_of_mean: f64) {
        Strategy::tell_initial_fitness(self, fitness_of_mean)
    }
    fn mean(&self) -> &[f64] {
        Strategy::mean(self)
    }
    fn sigma(&self) -> f64 {
        Strategy::sigma(self)
    }
    fn objective(&self) -> Objective {
        Strategy::objective(self)
    }
    fn set_threads(&mut self, threads: Option<usize>) {
        Strategy::set_threads(self, threads)
    }
    fn state_bytes(&self) -> Result<Vec<u8>, EsError> {
        serde_json::to_vec(&Strategy::state(self))
            .map_err(|e| EsError::IncompatibleState(format!("ES state: {e}")))
    }
    fn set_state_bytes(&mut self, bytes: &[u8]) -> Result<(), EsError> {
        let state = Strategy::decode_state(self, bytes)?;
        Strategy::set_state(self, state)
    }
}

/// After the tell of generation `t`: σ and every quantity of
/// [`Strategy::finite_state`] are finite, else [`EsError::NonFiniteState`]
/// naming the first that is not. One pass over the state's vectors.
fn check_told<S: Strategy>(s: &S, t: u64) -> Result<(), EsError> {
    let sigma = s.sigma();
    let mut all = vec![("sigma", std::slice::from_ref(&sigma))];
    all.extend(s.finite_state());
    for (quantity, v) in all {
        if let Some(index) = first_non_finite(v) {
            return Err(EsError::NonFiniteState {
                quantity,
                index,
                value: v[index],
                generation: t,
            });
        }
    }
    Ok(())
}

/// The index of the first value of `v` that is not finite: 64 values at a
/// time without a branch (which vectorises, where a search that stops at
/// each value does not), then the one found within its 64.
fn first_non_finite(v: &[f64]) -> Option<usize> {
    const CHUNK: usize = 64;
    let chunk = v
        .chunks(CHUNK)
        .position(|c| c.iter().fold(false, |bad, x| bad | !x.is_finite()))?;
    let lo = chunk * CHUNK;
    v[lo..].iter().position(|x| !x.is_finite()).map(|i| lo + i)
}

/// A boxed strategy is a [`Strategy`] again (its state as a JSON value), so
/// that generic callers such as [`crate::Driver`] take any registered kind.
impl Strategy for Box<dyn DynStrategy> {
    type State = serde_json::Value;

    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn lambda(&self) -> usize {
        (**self).lambda()
    }
    fn generation(&self) -> u64 {
        (**self).generation()
    }
    fn ask(&mut self) -> &Population {
        (**self).ask()
    }
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        (**self).inject(index, x)
    }
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        (**self).tell(fitness)
    }
    fn tell_with_injection(
        &mut self,
        fitness: &[f64],
        injections: &[Injection<'_>],
    ) -> Result<Metrics, EsError> {
        (**self).tell_with_injection(fitness, injections)
    }
    fn mean(&self) -> &[f64] {
        (**self).mean()
    }
    fn sigma(&self) -> f64 {
        (**self).sigma()
    }
    /// The state as JSON (`null` if it cannot be encoded, which no strategy
    /// of this crate's state types can reach).
    fn state(&self) -> serde_json::Value {
        (**self)
            .state_bytes()
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or(serde_json::Value::Null)
    }
    fn set_state(&mut self, state: serde_json::Value) -> Result<(), EsError> {
        let bytes = serde_json::to_vec(&state)
            .map_err(|e| EsError::IncompatibleState(format!("ES state: {e}")))?;
        (**self).set_state_bytes(&bytes)
    }
    fn tell_initial_fitness(&mut self, fitness_of_mean: f64) {
        (**self).tell_initial_fitness(fitness_of_mean)
    }
    fn objective(&self) -> Objective {
        (**self).objective()
    }
    fn set_threads(&mut self, threads: Option<usize>) {
        (**self).set_threads(threads)
    }
}

#[cfg(test)]
mod tests {
    use super::first_non_finite;

    #[test]
    fn the_first_non_finite_value_is_found_wherever_it_is() {
        for n in [0usize, 1, 63, 64, 65, 200] {
            let v = vec![1.5; n];
            assert_eq!(first_non_finite(&v), None, "n = {n}");
            for at in (0..n).step_by(7).chain(n.checked_sub(1)) {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut w = v.clone();
                    w[at] = bad;
                    if at + 3 < n {
                        w[at + 3] = f64::NAN; // a later one does not hide it
                    }
                    assert_eq!(first_non_finite(&w), Some(at), "n = {n}, at {at}");
                }
            }
        }
    }
}
