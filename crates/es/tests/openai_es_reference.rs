//! OpenAI-ES against a NumPy transcription of the update of Salimans et
//! al.'s code (`scripts/reference/openai_es/openai_es_numpy.py` wrote
//! `tests/data/openai_es_numpy.json`, fed the normals this crate's
//! `OpenAiEs` draws): over 50 generations of three cases (rosenbrock
//! minimised, λ = 8, l2coeff 0.005; ellipsoid maximised through `Maximize`,
//! λ = 20, l2coeff 0.01; sphere with one pair and other Adam rates, no
//! decay), given the same fitness, θ and Adam's m and v after each tell agree
//! to 1e-12 (relative to the largest entry of the vector).

use rpsa_es::{Maximize, OpenAiEs, OpenAiEsConfig, Strategy};
use serde_json::Value;

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn reference() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/openai_es_numpy.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The largest |a_j − b_j| over the vector, relative to its largest |b_j|.
fn deviation(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(0.0f64, |s, b| s.max(b.abs())).max(1e-300);
    got.iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs() / scale)
        .fold(0.0, f64::max)
}

fn config(case: &Value) -> OpenAiEsConfig {
    OpenAiEsConfig {
        seed: case["seed"].as_u64().unwrap(),
        lambda: Some(case["lambda"].as_u64().unwrap() as usize),
        lr: case["lr"].as_f64().unwrap(),
        beta1: case["beta1"].as_f64().unwrap(),
        beta2: case["beta2"].as_f64().unwrap(),
        epsilon: case["epsilon"].as_f64().unwrap(),
        l2coeff: case["l2coeff"].as_f64().unwrap(),
        ..OpenAiEsConfig::default()
    }
}

/// Runs a case; returns the largest deviation seen (θ, m, v).
fn check_case<S: Strategy>(case: &Value, mut es: S, inner: fn(&S) -> &OpenAiEs) -> f64 {
    let mut worst = 0.0f64;
    let (n, lambda) = (es.dim(), es.lambda());
    let half = lambda / 2;
    let sigma = case["sigma"].as_f64().unwrap();
    let gens = case["generations"].as_array().unwrap();
    assert_eq!(gens.len(), 50);
    for (g, gen_) in gens.iter().enumerate() {
        let theta = es.mean().to_vec();
        let pop = es.ask().clone();
        // The normals NumPy was fed are the ones drawn, bit for bit, and the
        // pairs are θ ± σ ε.
        let eps: Vec<f64> = case["noise"][g]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(f64s)
            .collect();
        assert_eq!(&inner(&es).noise()[..half * n], &eps[..], "generation {g}");
        for k in 0..half {
            for j in 0..n {
                let e = eps[k * n + j];
                assert_eq!(pop.get(k)[j], theta[j] + sigma * e);
                assert_eq!(pop.get(k + half)[j], theta[j] - sigma * e);
            }
        }
        es.tell(&f64s(&gen_["fitness"])).unwrap();
        let (m, v) = inner(&es).moments();
        for (what, got, want) in [
            ("theta", es.mean(), f64s(&gen_["theta"])),
            ("m", m, f64s(&gen_["m"])),
            ("v", v, f64s(&gen_["v"])),
        ] {
            let d = deviation(got, &want);
            worst = worst.max(d);
            assert!(
                d <= 1e-12,
                "{} generation {g}: {what} deviates by {d:e} from NumPy's",
                case["function"]
            );
        }
    }
    worst
}

#[test]
fn openai_es_matches_the_numpy_transcription() {
    let json = reference();
    let cases = json["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    for case in cases {
        let es = OpenAiEs::new(
            config(case),
            f64s(&case["theta0"]),
            case["sigma"].as_f64().unwrap(),
        )
        .unwrap();
        let worst = match case["told"].as_str().unwrap() {
            "minimise" => check_case(case, es, |s| s),
            "maximise" => check_case(case, Maximize::new(es), |s| &s.0),
            other => panic!("told {other:?}"),
        };
        eprintln!("{}: largest deviation {worst:e}", case["function"]);
    }
}

/// Variants of the update, replayed on the reference's normals and fitness.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Variant {
    /// The code's update, written out again here.
    Transcription,
    /// Ranks `rank/(λ − 1)` in [0, 1], not centred.
    NonCentredRanks,
    /// The fitness itself in place of the ranks.
    RawFitness,
    /// The returns' sign flipped (ranking f as if larger were better).
    FlippedSign,
    /// Kingma & Ba's bias-corrected `m̂/(√v̂ + ε)`.
    TextbookAdam,
    /// No weight decay.
    NoDecay,
}

/// θ after each of the 50 generations of `case` under `variant` (case 0:
/// rosenbrock, minimised, fitness as told).
fn replay(case: &Value, variant: Variant) -> Vec<Vec<f64>> {
    let cfg = config(case);
    let mut theta = f64s(&case["theta0"]);
    let n = theta.len();
    let lambda = cfg.lambda.unwrap();
    let half = lambda / 2;
    let (mut m, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut out = Vec::new();
    for (g, gen_) in case["generations"].as_array().unwrap().iter().enumerate() {
        let f = f64s(&gen_["fitness"]);
        let eps: Vec<Vec<f64>> = case["noise"][g]
            .as_array()
            .unwrap()
            .iter()
            .map(f64s)
            .collect();
        // Returns R = −f; ranks 0 for the lowest return.
        let returns: Vec<f64> = f
            .iter()
            .map(|x| {
                if variant == Variant::FlippedSign {
                    *x
                } else {
                    -x
                }
            })
            .collect();
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&a, &b| returns[a].total_cmp(&returns[b]));
        let mut u = vec![0.0; lambda];
        for (r, &i) in order.iter().enumerate() {
            u[i] = match variant {
                Variant::NonCentredRanks => r as f64 / (lambda - 1) as f64,
                Variant::RawFitness => returns[i],
                _ => r as f64 / (lambda - 1) as f64 - 0.5,
            };
        }
        let s = (g + 1) as f64;
        let l2 = if variant == Variant::NoDecay {
            0.0
        } else {
            cfg.l2coeff
        };
        for j in 0..n {
            let gj: f64 = (0..half)
                .map(|k| (u[k] - u[k + half]) * eps[k][j])
                .sum::<f64>()
                / lambda as f64;
            let grad = -gj + l2 * theta[j];
            m[j] = cfg.beta1 * m[j] + (1.0 - cfg.beta1) * grad;
            v[j] = cfg.beta2 * v[j] + (1.0 - cfg.beta2) * grad * grad;
            theta[j] -= if variant == Variant::TextbookAdam {
                let (mh, vh) = (
                    m[j] / (1.0 - cfg.beta1.powf(s)),
                    v[j] / (1.0 - cfg.beta2.powf(s)),
                );
                cfg.lr * mh / (vh.sqrt() + cfg.epsilon)
            } else {
                let a = cfg.lr * (1.0 - cfg.beta2.powf(s)).sqrt() / (1.0 - cfg.beta1.powf(s));
                a * m[j] / (v[j].sqrt() + cfg.epsilon)
            };
        }
        out.push(theta.clone());
    }
    out
}

/// The check can fail: the same normals and fitness replayed through the
/// update with one thing changed leave the 1e-12 band, except the centring of
/// the ranks, which mirrored pairs cancel (`u_k − u_{k+λ/2}` is the same
/// for ranks in [0, 1] and in [−½, ½]): no test of mirrored sampling alone
/// can tell it apart.
#[test]
fn the_reference_tells_the_variants_apart() {
    let json = reference();
    let case = &json["cases"][0];
    assert_eq!(case["told"], "minimise");
    let want: Vec<Vec<f64>> = case["generations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| f64s(&g["theta"]))
        .collect();
    let worst = |variant| {
        replay(case, variant)
            .iter()
            .zip(&want)
            .map(|(a, b)| deviation(a, b))
            .fold(0.0, f64::max)
    };
    assert!(worst(Variant::Transcription) <= 1e-12);
    assert!(worst(Variant::NonCentredRanks) <= 1e-12);
    for variant in [
        Variant::RawFitness,
        Variant::FlippedSign,
        Variant::TextbookAdam,
        Variant::NoDecay,
    ] {
        let d = worst(variant);
        eprintln!("{variant:?}: largest deviation {d:e}");
        assert!(d > 1e-9, "{variant:?} stays within {d:e} of the reference");
    }
}
