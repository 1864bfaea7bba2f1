//! Golden values: a fixed seed pins the first 10 generations (m, σ, p, s, λ)
//! to 1e-12. The file is written by `RPSA_ES_BLESS=1 cargo test -p rpsa-es
//! --test golden`; any change to sampling, ranking or the updates shows here.

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{LambdaControl, R1esState, RpsaConfig, Strategy};
use serde::{Deserialize, Serialize};

#[derive(Debug, Serialize, Deserialize)]
struct Generation {
    mean: Vec<f64>,
    sigma: f64,
    path: Vec<f64>,
    s: f64,
    lambda: usize,
}

fn trajectory(function: TestFunction, noise: Noise, rpsa: Option<RpsaConfig>) -> Vec<Generation> {
    let dim = 5;
    let m0 = vec![1.5, -0.5, 2.0, 0.25, -1.0];
    // Fixed λ, or RPSA as the layer over R1-ES, built through the registry:
    // the pinned values are those recorded when RPSA lived inside R1-ES.
    let mut es = registry::build(&EsConfig {
        kind: "r1es".into(),
        options: serde_json::Value::Null,
        lambda: rpsa.map_or(LambdaControl::Fixed, LambdaControl::Rpsa),
        seed: 42,
        m0: m0.clone(),
        sigma0: 0.8,
        maximize: false,
    })
    .unwrap();
    let mut p = NoisyProblem::new(Problem::new(function, dim), noise, 42);
    es.tell_initial_fitness(p.eval(&m0));
    (0..10)
        .map(|_| {
            let f: Vec<f64> = es.ask().iter().map(|x| p.eval(x)).collect();
            es.tell(&f).unwrap();
            let v = es.state();
            let s: R1esState = serde_json::from_value(match v.get("inner") {
                Some(inner) => inner.clone(),
                None => v,
            })
            .unwrap();
            Generation {
                mean: s.mean.clone(),
                sigma: s.sigma,
                path: s.path.clone(),
                s: s.s,
                lambda: s.lambda,
            }
        })
        .collect()
}

fn cases() -> Vec<(&'static str, Vec<Generation>)> {
    vec![
        (
            "r1es_rosenbrock_n5",
            trajectory(TestFunction::Rosenbrock, Noise::None, None),
        ),
        (
            "rpsa_sphere_n5_additive1",
            trajectory(
                TestFunction::Sphere,
                Noise::Additive(1.0),
                Some(RpsaConfig {
                    c_lambda: 1.0,
                    ..RpsaConfig::default()
                }),
            ),
        ),
    ]
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

#[test]
fn first_ten_generations_are_pinned() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden_r1es.json");
    let now = cases();
    if std::env::var_os("RPSA_ES_BLESS").is_some() {
        let map: serde_json::Map<String, serde_json::Value> = now
            .iter()
            .map(|(k, v)| (k.to_string(), serde_json::to_value(v).unwrap()))
            .collect();
        std::fs::write(&path, serde_json::to_string_pretty(&map).unwrap() + "\n").unwrap();
    }
    let text = std::fs::read_to_string(&path)
        .expect("tests/data/golden_r1es.json (bless with RPSA_ES_BLESS=1)");
    let golden: std::collections::BTreeMap<String, Vec<Generation>> =
        serde_json::from_str(&text).unwrap();
    for (name, gens) in &now {
        let want = &golden[*name];
        assert_eq!(want.len(), 10);
        for (t, (a, b)) in gens.iter().zip(want).enumerate() {
            let ctx = format!("{name}, generation {t}");
            assert_eq!(a.lambda, b.lambda, "λ, {ctx}");
            assert!(
                close(a.sigma, b.sigma),
                "σ {} vs {}, {ctx}",
                a.sigma,
                b.sigma
            );
            assert!(close(a.s, b.s), "s {} vs {}, {ctx}", a.s, b.s);
            for (x, y) in a.mean.iter().zip(&b.mean).chain(a.path.iter().zip(&b.path)) {
                assert!(close(*x, *y), "m/p {x} vs {y}, {ctx}");
            }
        }
    }
    // The RPSA case must exercise a change of λ within the pinned window.
    let lambdas: Vec<usize> = golden["rpsa_sphere_n5_additive1"]
        .iter()
        .map(|g| g.lambda)
        .collect();
    assert!(
        lambdas.iter().any(|&l| l != lambdas[0]),
        "λ constant: {lambdas:?}"
    );
}
