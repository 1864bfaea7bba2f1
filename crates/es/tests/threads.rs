//! The population, and so every state, is the same whatever number of
//! threads samples it (each candidate has its own stream).

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{DynStrategy, LambdaControl, RpsaConfig};

/// The kinds that sample on threads (the CEM samples on one).
const KINDS: [&str; 5] = ["r1es", "rmes", "lmmaes", "sepcmaes", "openai-es"];

fn run(kind: &str, threads: Option<usize>, rpsa: bool) -> (Vec<serde_json::Value>, Vec<u64>) {
    let dim = 1001;
    let mut es = registry::build(&EsConfig {
        kind: kind.into(),
        options: serde_json::json!({ "lambda": 8 }),
        lambda: if rpsa {
            LambdaControl::Rpsa(RpsaConfig::default())
        } else {
            LambdaControl::Fixed
        },
        seed: 5,
        m0: vec![1.0; dim],
        sigma0: 0.3,
        maximize: false,
    })
    .unwrap_or_else(|e| panic!("{kind}: {e}"));
    es.set_threads(threads);
    let mut p = NoisyProblem::new(
        Problem::new(TestFunction::Sphere, dim),
        if rpsa {
            Noise::Additive(50.0)
        } else {
            Noise::None
        },
        5,
    );
    es.tell_initial_fitness(p.eval(&vec![1.0; dim]));
    let mut states = Vec::new();
    let mut bits = Vec::new();
    for _ in 0..12 {
        let pop = es.ask();
        bits.extend(pop.as_flat().iter().map(|v| v.to_bits()));
        let f: Vec<f64> = pop.iter().map(|x| p.eval(x)).collect();
        es.tell(&f).unwrap();
        states.push(serde_json::from_slice(&es.state_bytes().unwrap()).unwrap());
    }
    (states, bits)
}

#[test]
fn one_two_and_three_threads_give_identical_bits() {
    for kind in KINDS {
        for rpsa in [false, true] {
            let (s1, b1) = run(kind, Some(1), rpsa);
            for threads in [Some(2), Some(3), Some(16), None] {
                let (s, b) = run(kind, threads, rpsa);
                assert!(
                    b == b1,
                    "{kind}: populations differ with {threads:?} threads"
                );
                for (a, b) in s.iter().zip(&s1) {
                    assert_eq!(
                        serde_json::to_string(a).unwrap(),
                        serde_json::to_string(b).unwrap(),
                        "{kind}, {threads:?} threads"
                    );
                }
            }
            if rpsa && kind == "r1es" {
                assert!(
                    s1.iter().any(|s| s["inner"]["lambda"] != 8),
                    "λ should change under this noise"
                );
            }
        }
    }
}
