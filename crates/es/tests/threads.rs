//! The population, and so every state, is the same whatever number of
//! threads samples it (each candidate has its own stream).

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{LambdaControl, RpsaConfig, Strategy};

fn run(threads: Option<usize>, rpsa: bool) -> (Vec<serde_json::Value>, Vec<u64>) {
    let dim = 1001;
    let mut es = registry::build(&EsConfig {
        kind: "r1es".into(),
        options: serde_json::json!({ "lambda": 7 }),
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
    .unwrap();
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
        states.push(es.state());
    }
    (states, bits)
}

#[test]
fn one_two_and_three_threads_give_identical_bits() {
    for rpsa in [false, true] {
        let (s1, b1) = run(Some(1), rpsa);
        for threads in [Some(2), Some(3), Some(16), None] {
            let (s, b) = run(threads, rpsa);
            assert!(b == b1, "populations differ with {threads:?} threads");
            for (a, b) in s.iter().zip(&s1) {
                assert_eq!(
                    serde_json::to_string(a).unwrap(),
                    serde_json::to_string(b).unwrap()
                );
            }
        }
        if rpsa {
            assert!(
                s1.iter().any(|s| s["inner"]["lambda"] != 7),
                "λ should change under this noise"
            );
        }
    }
}
