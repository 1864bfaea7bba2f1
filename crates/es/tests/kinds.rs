//! Rm-ES and OpenAI-ES through the registry: their own validated sections
//! (unknown keys and out-of-range values named), RPSA layered over each
//! (OpenAI-ES keeping λ even), and checkpoints through `DynStrategy`.

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{DynStrategy, LambdaControl, RpsaConfig};
use serde_json::{Value, json};

fn config(kind: &str, options: Value, lambda: LambdaControl) -> EsConfig {
    EsConfig {
        kind: kind.into(),
        options,
        lambda,
        seed: 5,
        m0: vec![1.0; 12],
        sigma0: 0.3,
        maximize: true,
    }
}

fn error(kind: &str, options: Value, lambda: LambdaControl) -> String {
    match registry::build(&config(kind, options, lambda)) {
        Ok(_) => panic!("{kind}: built"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn both_kinds_are_registered() {
    let kinds = registry::kinds();
    assert!(kinds.contains(&"rmes".to_string()), "{kinds:?}");
    assert!(kinds.contains(&"openai-es".to_string()), "{kinds:?}");
}

#[test]
fn unknown_keys_and_bad_values_are_named() {
    let fixed = || LambdaControl::Fixed;
    let e = error("rmes", json!({ "pathz": 3 }), fixed());
    assert!(e.contains("es.rmes") && e.contains("pathz"), "{e}");
    let e = error("openai-es", json!({ "stepsize": 0.1 }), fixed());
    assert!(e.contains("es.openai-es") && e.contains("stepsize"), "{e}");
    for (kind, options, field) in [
        ("rmes", json!({ "paths": 0 }), "paths"),
        ("rmes", json!({ "generation_gap": 0 }), "generation_gap"),
        ("rmes", json!({ "q_star": 2.0 }), "q_star"),
        ("openai-es", json!({ "lambda": 9 }), "lambda"),
        ("openai-es", json!({ "beta1": 1.5 }), "beta1"),
        ("openai-es", json!({ "lr": -0.1 }), "lr"),
        ("openai-es", json!({ "l2coeff": -1.0 }), "l2coeff"),
    ] {
        let e = error(kind, options, fixed());
        assert!(e.contains(field), "{kind}: {e}");
    }
    // RPSA's bounds must be even for mirrored pairs.
    let odd = RpsaConfig {
        lambda_max: Some(41),
        ..RpsaConfig::default()
    };
    let e = error(
        "openai-es",
        json!({ "lambda": 8 }),
        LambdaControl::Rpsa(odd),
    );
    assert!(
        e.contains("es.lambda.lambda_max") && e.contains("41"),
        "{e}"
    );
}

/// Runs `gens` generations on a noisy sphere (returns −f, maximised) and
/// returns the λ of each.
fn run(es: &mut Box<dyn DynStrategy>, gens: usize, seed: u64) -> Vec<usize> {
    let mut problem = NoisyProblem::new(
        Problem::new(TestFunction::Sphere, es.dim()),
        Noise::Additive(1.0),
        seed,
    );
    let mut lambdas = Vec::new();
    for _ in 0..gens {
        lambdas.push(es.lambda());
        let returns: Vec<f64> = es.ask().iter().map(|x| -problem.eval(x)).collect();
        es.tell(&returns).unwrap();
    }
    lambdas
}

#[test]
fn rpsa_layers_over_both_and_resumes() {
    for (kind, options) in [
        ("rmes", json!({ "lambda": 7 })),
        ("openai-es", json!({ "lambda": 8, "lr": 0.05 })),
    ] {
        let cfg = config(kind, options, LambdaControl::Rpsa(RpsaConfig::default()));
        let mut es = registry::build(&cfg).unwrap();
        let lambda0 = es.lambda();
        let lambdas = run(&mut es, 40, 1);
        // Under noise λ grows (r ≈ 0 < r*), within [λ0, 10 λ0].
        assert!(lambdas.iter().any(|&l| l > lambda0), "{kind}: {lambdas:?}");
        assert!(
            lambdas
                .iter()
                .all(|&l| (lambda0..=10 * lambda0).contains(&l)),
            "{kind}: {lambdas:?}"
        );
        if kind == "openai-es" {
            assert!(lambdas.iter().all(|l| l % 2 == 0), "{lambdas:?}");
        }
        // A checkpoint taken here, restored into a fresh build, continues
        // with the same populations.
        let bytes = es.state_bytes().unwrap();
        let mut back = registry::build(&cfg).unwrap();
        back.set_state_bytes(&bytes).unwrap();
        for _ in 0..5 {
            let a = es.ask().as_flat().to_vec();
            let b = back.ask().as_flat().to_vec();
            assert_eq!(a, b, "{kind}");
            let f: Vec<f64> = a
                .chunks(12)
                .map(|x| -x.iter().map(|v| v * v).sum::<f64>())
                .collect();
            es.tell(&f).unwrap();
            back.tell(&f).unwrap();
        }
        assert_eq!(es.state_bytes().unwrap(), back.state_bytes().unwrap());
    }
}
