//! RPSA on the noisy sphere: λ grows with the noise strength, and at an equal
//! evaluation budget the noise-free f of its mean beats fixed-λ R1-ES. The
//! full table comes from `cargo run --release -p rpsa-es --example noise`.

use std::ops::ControlFlow;

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{
    Driver, InitialMean, LambdaControl, R1es, R1esConfig, Rpsa, RpsaConfig, SignConvention,
    Stopping, Strategy,
};

const DIM: usize = 10;
const BUDGET: u64 = 20_000;

/// (median true f of the final mean, median over seeds of the mean λ over
/// generations) over seeds 0..5.
fn run(noise: Noise, rpsa: Option<RpsaConfig>) -> (f64, f64) {
    let (mut fs, mut ls) = (Vec::new(), Vec::new());
    for seed in 0..5 {
        let m0 = InitialMean::Uniform {
            lo: -10.0,
            hi: 10.0,
        }
        .sample(DIM, seed);
        let es = registry::build(&EsConfig {
            kind: "r1es".into(),
            options: serde_json::Value::Null,
            lambda: rpsa
                .clone()
                .map_or(LambdaControl::Fixed, LambdaControl::Rpsa),
            seed,
            m0,
            sigma0: 20.0 / 3.0,
            maximize: false,
        })
        .unwrap();
        let mut p = NoisyProblem::new(Problem::new(TestFunction::Sphere, DIM), noise, seed);
        let mut d = Driver::new(
            es,
            Stopping {
                max_evaluations: Some(BUDGET),
                ..Stopping::default()
            },
        );
        let (mut lsum, mut gens) = (0.0, 0.0);
        d.run(
            |x| p.eval(x),
            |m| {
                lsum += m.get("es/lambda").unwrap_or(0.0);
                gens += 1.0;
                ControlFlow::Continue(())
            },
        )
        .unwrap();
        fs.push(p.true_value(d.strategy.mean()));
        ls.push(lsum / gens);
    }
    fs.sort_by(f64::total_cmp);
    ls.sort_by(f64::total_cmp);
    (fs[2], ls[2])
}

#[test]
fn lambda_grows_with_noise() {
    let rpsa = Some(RpsaConfig::default());
    let mean_lambda = |n| run(n, rpsa.clone()).1;
    let clean = mean_lambda(Noise::None);
    assert!(
        clean < 1.5 * 10.0,
        "noiseless mean λ should stay near λ0 = 10: {clean}"
    );
    for s in [0.01, 0.1, 1.0] {
        let l = mean_lambda(Noise::Additive(s));
        assert!(
            l > 3.0 * clean,
            "additive {s}: mean λ {l} vs {clean} noiseless"
        );
    }
    // Multiplicative noise grows with f: negligible near the optimum at 0.1,
    // dominating at 0.5.
    let weak = mean_lambda(Noise::Multiplicative(0.1));
    let strong = mean_lambda(Noise::Multiplicative(0.5));
    assert!(strong > 3.0 * weak, "multiplicative: {strong} vs {weak}");
}

#[test]
fn rpsa_beats_fixed_lambda_under_noise() {
    for noise in [
        Noise::Additive(0.1),
        Noise::Additive(1.0),
        Noise::Multiplicative(0.3),
    ] {
        let (fixed, _) = run(noise, None);
        let (rpsa, _) = run(noise, Some(RpsaConfig::default()));
        assert!(
            rpsa < fixed,
            "{noise}: true f of the mean: RPSA {rpsa:.3e} vs R1-ES {fixed:.3e}"
        );
    }
}

#[test]
fn literal_sign_shrinks_lambda_under_noise() {
    // The printed eq. (19): with indistinguishable generations λ goes down.
    let lit = RpsaConfig {
        sign: SignConvention::Literal,
        lambda_min: Some(4),
        ..RpsaConfig::default()
    };
    let cfg = R1esConfig {
        seed: 0,
        ..R1esConfig::default()
    };
    let mut es = Rpsa::new(R1es::new(cfg, vec![0.0; DIM], 1.0).unwrap(), lit).unwrap();
    let mut p = NoisyProblem::new(
        Problem::new(TestFunction::Sphere, DIM),
        Noise::Additive(100.0),
        0,
    );
    for _ in 0..60 {
        let f: Vec<f64> = es.ask().iter().map(|x| p.eval(x)).collect();
        es.tell(&f).unwrap();
    }
    assert!(es.lambda() < 10, "λ = {}", es.lambda());
}
