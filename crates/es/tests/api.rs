//! The ask/tell contract: injection, the maximising adapter, checkpoints and
//! error paths.

use std::ops::ControlFlow;

use approx::assert_relative_eq;
use rpsa_es::functions::sphere;
use rpsa_es::{
    Driver, EsError, Injection, LambdaControl, Maximize, R1es, R1esConfig, Rpsa, RpsaConfig,
    Stopping, Strategy,
};

fn es(dim: usize, seed: u64) -> R1es {
    R1es::new(
        R1esConfig {
            seed,
            ..R1esConfig::default()
        },
        vec![3.0; dim],
        1.0,
    )
    .unwrap()
}

#[test]
fn one_generation_by_hand() {
    // The mean after one tell is the weighted sum of the best μ candidates (eq. 11).
    let mut s = es(6, 1);
    let pop = s.ask().clone();
    let f: Vec<f64> = pop.iter().map(sphere).collect();
    let mut order: Vec<usize> = (0..f.len()).collect();
    order.sort_by(|&a, &b| f[a].total_cmp(&f[b]));
    let w = s.weights().to_vec();
    let mut expected = vec![0.0; 6];
    for (k, wk) in w.iter().enumerate() {
        for (e, x) in expected.iter_mut().zip(pop.get(order[k])) {
            *e += wk * x;
        }
    }
    let m0 = s.mean().to_vec();
    s.tell(&f).unwrap();
    for (a, b) in s.mean().iter().zip(&expected) {
        assert_relative_eq!(a, b, epsilon = 1e-12);
    }
    // Eq. (12) with √(c(2−c)μ_eff), from p_0 = 0.
    let c = s.c();
    let scale = (c * (2.0 - c) * s.mu_eff()).sqrt();
    for ((p, m1), m0) in s.state().path.iter().zip(s.mean()).zip(&m0) {
        assert_relative_eq!(*p, scale * (m1 - m0) / 1.0, epsilon = 1e-12);
    }
    // Without an initial fitness, the first tell leaves σ and s alone.
    assert_eq!(s.sigma(), 1.0);
    assert_eq!(s.state().s, 0.0);
}

#[test]
fn asking_twice_gives_the_same_population_and_reuses_the_buffer() {
    let mut s = es(50, 2);
    let a = s.ask().clone();
    let b = s.ask().clone();
    assert_eq!(a, b);
    assert_eq!(a.len(), s.lambda());
    assert_eq!(a.dim(), 50);
}

#[test]
fn injection_replaces_the_worst_and_clips_the_step() {
    let dim = 20;
    let mut s = es(dim, 3);
    let lambda = s.lambda();
    let pop = s.ask().clone();
    let f: Vec<f64> = pop.iter().map(sphere).collect();
    let worst = (0..lambda).max_by(|&a, &b| f[a].total_cmp(&f[b])).unwrap();
    let before: Vec<Vec<f64>> = pop.iter().map(<[f64]>::to_vec).collect();
    // A far-away solution: its step is shortened to norm c_y = √n + 2n/(n+2).
    let far = vec![1000.0; dim];
    let m = s.mean().to_vec();
    let sigma = s.sigma();
    // Recompute the expected mean: the injected (clipped) point first, then the
    // best μ−1 of the others.
    let metrics = s
        .tell_with_injection(
            &f,
            &[Injection {
                x: &far,
                fitness: -1.0,
            }],
        )
        .unwrap();
    let clip = metrics.get("es/inject_clip").unwrap();
    assert!(clip < 0.1, "clip factor {clip}");
    assert_eq!(metrics.get("es/injected"), Some(1.0));
    // The injected one has the best fitness, so it carries the largest weight:
    // the mean moved towards `far` by w_1 σ · clipped step.
    let n = dim as f64;
    let c_y = n.sqrt() + 2.0 * n / (n + 2.0);
    // p_0 = 0, so C = (1 − c_cov) I and the Mahalanobis norm is ‖y‖/√(1 − c_cov).
    let y_norm = (1000.0 - 3.0) / sigma * n.sqrt() / (1.0 - s.c_cov()).sqrt();
    assert_relative_eq!(clip, c_y / y_norm, max_relative = 1e-12);
    let clipped: Vec<f64> = m
        .iter()
        .map(|mi| mi + sigma * clip * (1000.0 - mi) / sigma)
        .collect();
    let mut f2 = f.clone();
    f2[worst] = -1.0;
    let mut order: Vec<usize> = (0..lambda).collect();
    order.sort_by(|&a, &b| f2[a].total_cmp(&f2[b]));
    assert_eq!(order[0], worst);
    let w = s.weights().to_vec();
    let mut expected = vec![0.0; dim];
    for (k, wk) in w.iter().enumerate() {
        let x = if order[k] == worst {
            &clipped
        } else {
            &before[order[k]]
        };
        for (e, xi) in expected.iter_mut().zip(x) {
            *e += wk * xi;
        }
    }
    for (a, b) in s.mean().iter().zip(&expected) {
        assert_relative_eq!(a, b, epsilon = 1e-9);
    }
}

#[test]
fn injection_without_clipping_enters_as_it_is() {
    let dim = 20;
    let cfg = R1esConfig {
        seed: 3,
        clip_injection: false,
        ..R1esConfig::default()
    };
    let mut s = R1es::new(cfg, vec![3.0; dim], 0.5).unwrap();
    s.ask();
    let far = vec![1000.0; dim];
    assert_eq!(s.inject(0, &far).unwrap(), 1.0);
    assert_eq!(s.ask().get(0), &far[..]);
    // The same solution is clipped by default.
    let mut c = es(dim, 3);
    c.ask();
    assert!(c.inject(0, &far).unwrap() < 0.1);
    // The key is left out of a written config when it is on.
    let text = serde_json::to_string(&R1esConfig::default()).unwrap();
    assert!(!text.contains("clip_injection"), "{text}");
}

#[test]
fn inject_errors() {
    let mut s = es(4, 0);
    assert!(matches!(
        s.inject(0, &[0.0; 4]),
        Err(EsError::NotAsked { .. })
    ));
    s.ask();
    assert!(matches!(
        s.inject(99, &[0.0; 4]),
        Err(EsError::InjectIndex { .. })
    ));
    assert!(matches!(
        s.inject(0, &[0.0; 3]),
        Err(EsError::Dimension { .. })
    ));
    assert!(matches!(
        s.inject(0, &[f64::NAN; 4]),
        Err(EsError::NonFinite { .. })
    ));
    // A near solution is not clipped.
    let near = s.mean().to_vec();
    assert_eq!(s.inject(0, &near).unwrap(), 1.0);
    assert_eq!(s.ask().get(0), &near[..]);
}

#[test]
fn tell_errors() {
    let mut s = es(4, 0);
    assert!(matches!(s.tell(&[0.0; 8]), Err(EsError::NotAsked { .. })));
    let lambda = s.ask().len();
    assert!(matches!(
        s.tell(&vec![0.0; lambda + 1]),
        Err(EsError::FitnessLength { .. })
    ));
    let mut f = vec![1.0; lambda];
    f[2] = f64::NAN;
    assert!(matches!(s.tell(&f), Err(EsError::NanFitness { index: 2 })));
    f[2] = f64::INFINITY;
    assert!(s.tell(&f).is_ok());
}

#[test]
fn config_errors_name_the_field() {
    let e = R1es::new(R1esConfig::default(), vec![0.0; 3], -1.0).unwrap_err();
    assert!(e.to_string().contains("sigma0"), "{e}");
    let e = R1es::new(
        R1esConfig {
            lambda: Some(1),
            ..R1esConfig::default()
        },
        vec![0.0; 3],
        1.0,
    )
    .unwrap_err();
    assert!(e.to_string().contains("lambda"), "{e}");
    let e = R1es::new(R1esConfig::default(), vec![], 1.0).unwrap_err();
    assert!(e.to_string().contains("m0"), "{e}");
    let e = serde_json::from_str::<R1esConfig>(r#"{"c_sigma": 0.3}"#).unwrap_err();
    assert!(e.to_string().contains("unknown field"), "{e}");
    // RPSA is no R1-ES setting but the λ rule over it.
    let e =
        serde_json::from_str::<R1esConfig>(r#"{"seed": 4, "rpsa": {"r_star": 0.1}}"#).unwrap_err();
    assert!(e.to_string().contains("rpsa"), "{e}");
    let l: LambdaControl = serde_json::from_str(r#"{"kind": "rpsa", "r_star": 0.2}"#).unwrap();
    assert_eq!(l.rpsa().map(|r| r.r_star), Some(0.2));
    let e = serde_json::from_str::<LambdaControl>(r#"{"kind": "rpsa", "r_sta": 0.2}"#).unwrap_err();
    assert!(e.to_string().contains("r_sta"), "{e}");
    let e = serde_json::from_str::<LambdaControl>(r#"{"kind": "grow"}"#).unwrap_err();
    assert!(e.to_string().contains("grow"), "{e}");
}

#[test]
fn maximize_flips_the_sign_once() {
    // Maximising −sphere is minimising sphere: same trajectory, opposite signs.
    let mut min = es(8, 5);
    let mut max = Maximize::new(es(8, 5));
    for _ in 0..30 {
        let f: Vec<f64> = min.ask().iter().map(sphere).collect();
        let returns: Vec<f64> = max.ask().iter().map(|x| -sphere(x)).collect();
        let a = min.tell(&f).unwrap();
        let b = max.tell(&returns).unwrap();
        assert_eq!(a.get("es/best_f").unwrap(), -b.get("es/best_f").unwrap());
        assert_eq!(a.get("es/sigma"), b.get("es/sigma"));
    }
    assert_eq!(min.mean(), max.mean());
    // And the driver stops on a target in the caller's sign.
    let stop = Stopping {
        target: Some(-1e-6),
        max_evaluations: Some(20_000),
        ..Stopping::default()
    };
    let s = Driver::new(Maximize::new(es(8, 6)), stop)
        .run(|x| -sphere(x), |_| ControlFlow::Continue(()))
        .unwrap();
    assert_eq!(s.reason, rpsa_es::StopReason::TargetReached);
    assert!(s.best_f >= -1e-6 && s.best_f <= 0.0, "{}", s.best_f);
}

#[test]
fn injection_under_maximize_replaces_the_lowest_return() {
    let mut m = Maximize::new(es(5, 7));
    let lambda = m.ask().len();
    let returns: Vec<f64> = (0..lambda).map(|i| i as f64).collect(); // candidate 0 is the worst
    let x = m.ask().get(lambda - 1).to_vec(); // inject a copy of the best one
    m.tell_with_injection(
        &returns,
        &[Injection {
            x: &x,
            fitness: 100.0,
        }],
    )
    .unwrap();
    // The new mean is the weighted sum with the injected copy (in slot 0) first.
    assert!(m.inner().state().prev_fitness[0] == -100.0);
}

#[test]
fn checkpoint_resume_equals_an_uninterrupted_run() {
    let dir = tempdir();
    let path = dir.join("cp.json");
    let cfg = R1esConfig {
        seed: 9,
        ..R1esConfig::default()
    };
    let make = || {
        Rpsa::new(
            R1es::new(cfg.clone(), vec![2.0; 12], 0.7).unwrap(),
            RpsaConfig::default(),
        )
        .unwrap()
    };
    let stop = |g| Stopping {
        max_generations: Some(g),
        ..Stopping::default()
    };
    let mut full = Driver::new(make(), stop(40));
    let sf = full.run(sphere, |_| ControlFlow::Continue(())).unwrap();

    let mut first = Driver::new(make(), stop(15));
    first.run(sphere, |_| ControlFlow::Continue(())).unwrap();
    first.save(&path).unwrap();
    let mut second = Driver::new(make(), stop(40));
    second.load(&path).unwrap();
    let ss = second.run(sphere, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(full.strategy.state(), second.strategy.state());
    assert_eq!(sf, ss);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_checkpoint_of_infinite_fitness_loads_back() {
    // Every fitness inf: best_f, prev_fitness stay inf; JSON has no inf.
    let dir = tempdir();
    let path = dir.join("inf.json");
    let stop = |g| Stopping {
        max_generations: Some(g),
        ..Stopping::default()
    };
    let inf = |_: &[f64]| f64::INFINITY;
    let mut first = Driver::new(es(6, 3), stop(2));
    first.run(inf, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(first.best_f(), f64::INFINITY);
    first.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(r#""best_f":"inf""#), "{text}");
    let mut second = Driver::new(es(6, 3), stop(5));
    second.load(&path).unwrap();
    assert_eq!(second.best_f(), f64::INFINITY);
    assert_eq!(first.strategy.state(), second.strategy.state());
    let mut straight = Driver::new(es(6, 3), stop(5));
    let a = straight.run(inf, |_| ControlFlow::Continue(())).unwrap();
    let b = second.run(inf, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(straight.strategy.state(), second.strategy.state());
    assert_eq!(a.evaluations, b.evaluations);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn set_state_rejects_a_foreign_state() {
    use rpsa_es::DynStrategy as _;
    let a = es(4, 0);
    let mut b = es(5, 0);
    assert!(matches!(
        b.set_state(a.state().clone()),
        Err(EsError::Dimension { .. })
    ));
    let mut with_rpsa = Rpsa::new(es(4, 1), RpsaConfig::default()).unwrap();
    let mut plain = es(4, 0);
    let e = plain
        .set_state_bytes(&with_rpsa.state_bytes().unwrap())
        .unwrap_err();
    assert!(e.to_string().contains("inner"), "{e}");
    let e = with_rpsa
        .set_state_bytes(&plain.state_bytes().unwrap())
        .unwrap_err();
    assert!(e.to_string().contains("rpsa"), "{e}");
    // A state written when RPSA lived inside R1-ES: R1-ES's fields with an
    // `rpsa` entry. The layer reads it; R1-ES alone drops a null `rpsa`.
    let mut v: serde_json::Value = serde_json::from_slice(&plain.state_bytes().unwrap()).unwrap();
    v["rpsa"] = serde_json::json!({ "psi": 0.25, "lambda_real": 11.5 });
    let legacy = serde_json::to_vec(&v).unwrap();
    with_rpsa.set_state_bytes(&legacy).unwrap();
    assert_eq!(with_rpsa.rpsa_state().lambda_real, 11.5);
    assert_eq!(with_rpsa.inner().state(), plain.state());
    v["rpsa"] = serde_json::Value::Null;
    es(4, 2)
        .set_state_bytes(&serde_json::to_vec(&v).unwrap())
        .unwrap();
}

#[test]
fn driver_counts_evaluations_like_pypop7() {
    // The initial mean is the first evaluation; a target met by it stops at once.
    let mut d = Driver::new(
        es(3, 0),
        Stopping {
            target: Some(100.0),
            ..Stopping::default()
        },
    );
    let s = d.run(sphere, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!((s.evaluations, s.generations), (1, 0));
    // A budget stops mid-generation.
    let mut d = Driver::new(
        es(3, 0),
        Stopping {
            max_evaluations: Some(10),
            ..Stopping::default()
        },
    );
    let s = d.run(sphere, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(s.evaluations, 10);
    assert_eq!(s.reason, rpsa_es::StopReason::MaxEvaluations);
    // The observer can stop the run.
    let mut d = Driver::new(es(3, 0), Stopping::default());
    let s = d
        .run(sphere, |m| {
            if m.get("es/generation") == Some(4.0) {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
    assert_eq!(s.generations, 5);
    assert_eq!(s.reason, rpsa_es::StopReason::ObserverStopped);
}

fn tempdir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "rpsa-es-test-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn ask_into_and_tell_population_follow_ask_and_tell_bit_for_bit() {
    let cfg = R1esConfig {
        seed: 7,
        lambda: Some(12),
        ..R1esConfig::default()
    };
    let rpsa = RpsaConfig {
        lambda_min: Some(4),
        ..RpsaConfig::default()
    };
    let f = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>();
    let make = || {
        Rpsa::new(
            R1es::new(cfg.clone(), vec![1.0; 9], 0.3).unwrap(),
            rpsa.clone(),
        )
        .unwrap()
    };
    let (mut a, mut b) = (make(), make());
    a.tell_initial_fitness(9.0);
    b.tell_initial_fitness(9.0);
    let mut lambdas = Vec::new();
    for _ in 0..40 {
        let pa = a.ask().as_flat().to_vec();
        let mut pb = vec![0.0; b.lambda() * 9];
        b.inner().ask_into(&mut pb).unwrap();
        assert_eq!(pa, pb);
        let fit: Vec<f64> = pa.chunks(9).map(f).collect();
        lambdas.push(pa.len() / 9);
        a.tell(&fit).unwrap();
        b.tell_inner_with(|s| s.tell_population(&pb, &fit)).unwrap();
        assert_eq!(a.state(), b.state());
    }
    assert!(
        lambdas.iter().any(|&l| l != 12),
        "RPSA moved λ: {lambdas:?}"
    );
    // A non-finite parent row is refused, and the state is left as it was.
    let mut pb = vec![0.0; b.lambda() * 9];
    b.inner().ask_into(&mut pb).unwrap();
    let before = b.state();
    pb[0] = f64::NAN;
    let mut fit = vec![1.0; b.lambda()];
    fit[0] = 0.0;
    assert!(matches!(
        b.tell_inner_with(|s| s.tell_population(&pb, &fit)),
        Err(EsError::NonFinite { .. })
    ));
    assert_eq!(b.state(), before);
    assert!(b.inner().ask_into(&mut [0.0; 3]).is_err());
}
