//! Invariants, checked on random inputs (proptest).

use proptest::prelude::*;
use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::ranking::{argsort, midranks, recombination_weights};
use rpsa_es::rpsa::{LambdaBounds, RpsaState, rank_difference, update};
use rpsa_es::{R1es, R1esConfig, Rpsa, RpsaConfig, SignConvention, Strategy as _, WeightScheme};

fn scheme() -> impl proptest::strategy::Strategy<Value = WeightScheme> {
    prop_oneof![Just(WeightScheme::LiZhang), Just(WeightScheme::Pypop7)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn weights_positive_and_sum_to_one(lambda in 2usize..5000, scheme in scheme()) {
        let (w, mu_eff) = recombination_weights(lambda, scheme);
        prop_assert_eq!(w.len(), lambda / 2);
        prop_assert!(w.iter().all(|&x| x > 0.0));
        prop_assert!(w.windows(2).all(|p| p[0] >= p[1]));
        prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        prop_assert!(mu_eff >= 1.0 && mu_eff <= w.len() as f64 + 1e-9);
    }

    #[test]
    fn ranks_are_a_permutation(v in prop::collection::vec(-1e3f64..1e3, 1..200)) {
        let mut idx = Vec::new();
        argsort(&v, &mut idx);
        let mut seen = vec![false; v.len()];
        for &i in &idx { prop_assert!(!seen[i]); seen[i] = true; }
        prop_assert!(idx.windows(2).all(|p| v[p[0]] <= v[p[1]]));
        // Mid-ranks of distinct values are exactly 1..=n; in general they sum to n(n+1)/2.
        let r = midranks(&v);
        let n = v.len() as f64;
        prop_assert!((r.iter().sum::<f64>() - n * (n + 1.0) / 2.0).abs() < 1e-9);
    }

    #[test]
    fn rank_difference_in_unit_interval(a in prop::collection::vec(-10f64..10.0, 1..60), b in prop::collection::vec(-10f64..10.0, 1..60)) {
        let r = rank_difference(&a, &b);
        prop_assert!((-1.0..=1.0).contains(&r), "r = {}", r);
        prop_assert!((r + rank_difference(&b, &a)).abs() < 1e-12);
    }

    #[test]
    fn lambda_within_bounds(rs in prop::collection::vec(-1f64..1.0, 1..300), min in 2usize..20, span in 0usize..200, literal in any::<bool>()) {
        let cfg = RpsaConfig { sign: if literal { SignConvention::Literal } else { SignConvention::NoiseGrows }, ..RpsaConfig::default() };
        let bounds = LambdaBounds { min, max: min + span };
        let mut st = RpsaState::new(min);
        for r in rs {
            let l = update(&cfg, bounds, &mut st, r);
            prop_assert!(l >= bounds.min && l <= bounds.max);
            prop_assert!(st.lambda_real >= bounds.min as f64 && st.lambda_real <= bounds.max as f64);
        }
    }

    #[test]
    fn runs_keep_sigma_finite_positive_and_lambda_in_bounds(
        seed in 0u64..1000, dim in 1usize..30, noise in 0f64..2.0, sigma0 in 1e-3f64..10.0,
        function in prop_oneof![Just(TestFunction::Sphere), Just(TestFunction::Rosenbrock), Just(TestFunction::Cigar)],
    ) {
        let cfg = R1esConfig { seed, ..R1esConfig::default() };
        let rpsa = RpsaConfig { lambda_max: Some(60), ..RpsaConfig::default() };
        let mut es = Rpsa::new(R1es::new(cfg, vec![1.0; dim], sigma0).unwrap(), rpsa).unwrap();
        let bounds = es.bounds();
        let mut p = NoisyProblem::new(Problem::new(function, dim), Noise::Additive(noise), seed);
        for _ in 0..40 {
            let f: Vec<f64> = es.ask().iter().map(|x| p.eval(x)).collect();
            es.tell(&f).unwrap();
            let s = es.sigma();
            prop_assert!(s.is_finite() && s > 0.0, "sigma = {}", s);
            prop_assert!(es.lambda() >= bounds.min && es.lambda() <= bounds.max);
            prop_assert_eq!(es.inner().weights().len(), es.lambda() / 2);
        }
    }

    #[test]
    fn same_seed_same_state_sequence(seed in 0u64..1000, dim in 1usize..20) {
        let run = || {
            let cfg = R1esConfig { seed, ..R1esConfig::default() };
            let mut es = Rpsa::new(R1es::new(cfg, vec![2.0; dim], 1.0).unwrap(), RpsaConfig::default()).unwrap();
            es.tell_initial_fitness(4.0 * dim as f64);
            let mut p = NoisyProblem::new(Problem::new(TestFunction::Sphere, dim), Noise::Additive(0.1), seed);
            let mut states = Vec::new();
            for _ in 0..15 {
                let f: Vec<f64> = es.ask().iter().map(|x| p.eval(x)).collect();
                es.tell(&f).unwrap();
                states.push(es.state().clone());
            }
            states
        };
        prop_assert_eq!(run(), run());
    }
}
