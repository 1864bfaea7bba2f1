//! The diagonal CEM against a NumPy transcription of CEM-RL's `sepCEM`
//! (`scripts/reference/cem/cem_numpy.py` wrote `tests/data/cem_numpy.json`):
//! over 50 generations of two cases (antithetic λ = 10 at CEM-RL's initial
//! variance 1e-3; plain λ = 9 at 0.25), given the same populations (every
//! candidate injected) and scores, the mean, the variances and the damping
//! after each tell agree to 1e-12.

use rpsa_es::{Cem, CemConfig, Maximize, Strategy};
use serde_json::Value;

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(what: &str, got: &[f64], want: &[f64], g: usize) {
    assert_eq!(got.len(), want.len());
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        let tol = 1e-12 * b.abs().max(1e-3);
        assert!(
            (a - b).abs() <= tol,
            "generation {g}: {what}[{i}] = {a}, NumPy {b}"
        );
    }
}

#[test]
fn cem_matches_the_numpy_transcription_of_sepcem() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/cem_numpy.json");
    let json: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = json["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 2);
    for case in cases {
        let lambda = case["lambda"].as_u64().unwrap() as usize;
        let cfg = CemConfig {
            lambda,
            antithetic: case["antithetic"].as_bool().unwrap(),
            ..CemConfig::default()
        };
        let sigma0 = case["sigma_init"].as_f64().unwrap().sqrt();
        // CEM-RL maximises its scores: through Maximize, as the trainer does.
        let mut es = Maximize::new(Cem::new(cfg, f64s(&case["m0"]), sigma0).unwrap());
        let gens = case["generations"].as_array().unwrap();
        assert_eq!(gens.len(), 50);
        for (g, gen_) in gens.iter().enumerate() {
            es.ask();
            for (k, x) in gen_["population"].as_array().unwrap().iter().enumerate() {
                assert_eq!(es.inject(k, &f64s(x)).unwrap(), 1.0);
            }
            es.tell(&f64s(&gen_["scores"])).unwrap();
            close("mean", es.mean(), &f64s(&gen_["mean"]), g);
            close("var", es.0.variances(), &f64s(&gen_["var"]), g);
            close("damp", &[es.0.damp()], &[gen_["damp"].as_f64().unwrap()], g);
        }
    }
}

/// The check can fail: the same populations with the 1/p left out of the
/// variance (the textbook weighted variance) disagree from the first tell.
#[test]
fn the_reference_tells_the_extra_one_over_p_apart() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/cem_numpy.json");
    let json: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let case = &json["cases"][0];
    let g0 = &case["generations"][0];
    let m0 = f64s(&case["m0"]);
    let pop: Vec<Vec<f64>> = g0["population"]
        .as_array()
        .unwrap()
        .iter()
        .map(f64s)
        .collect();
    let scores = f64s(&g0["scores"]);
    let mut idx: Vec<usize> = (0..pop.len()).collect();
    idx.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    let p = pop.len() / 2;
    let w: Vec<f64> = (1..=p)
        .map(|i| ((p as f64 + 1.0) / i as f64).ln())
        .collect();
    let s: f64 = w.iter().sum();
    let damp = g0["damp"].as_f64().unwrap();
    let textbook: Vec<f64> = (0..m0.len())
        .map(|j| {
            (0..p)
                .map(|k| w[k] / s * (pop[idx[k]][j] - m0[j]).powi(2))
                .sum::<f64>()
                + damp
        })
        .collect();
    let want = f64s(&g0["var"]);
    assert!(
        textbook
            .iter()
            .zip(&want)
            .any(|(a, b)| (a - b).abs() > 1e-9 * b.abs()),
        "the textbook variance passed"
    );
}
