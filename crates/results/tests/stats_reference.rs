//! rpsa-results' statistics against SciPy's, on the seeded samples of
//! `scripts/reference/stats/gen_reference.py` (values in
//! `tests/data/stats_reference.json`): the probability of improvement per
//! task (Mann–Whitney U over n·m) and over tasks, and Welch's t-test.

use rpsa_results::stats;
use serde_json::Value;

fn reference() -> Value {
    let text = include_str!("data/stats_reference.json");
    serde_json::from_str(text).expect("stats_reference.json is JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

#[test]
fn probability_of_improvement_matches_scipy_mann_whitney() {
    let doc = reference();
    let cases = doc["cases"].as_array().unwrap();
    assert!(cases.len() >= 20);
    let mut ties = 0;
    for (k, case) in cases.iter().enumerate() {
        let samples: Vec<(Vec<f64>, Vec<f64>)> = case["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (floats(&t["x"]), floats(&t["y"])))
            .collect();
        for (t, (x, y)) in case["tasks"].as_array().unwrap().iter().zip(&samples) {
            let want = t["prob_greater"].as_f64().unwrap();
            let got = stats::prob_greater(x, y);
            assert!(
                (got - want).abs() < 1e-12,
                "case {k}: {got} vs scipy {want}"
            );
            ties += x.iter().filter(|a| y.contains(a)).count();
        }
        let views: Vec<(&[f64], &[f64])> = samples
            .iter()
            .map(|(x, y)| (x.as_slice(), y.as_slice()))
            .collect();
        let want = case["prob_improvement"].as_f64().unwrap();
        let got = stats::prob_improvement(&views);
        assert!((got - want).abs() < 1e-12, "case {k}: {got} vs {want}");
        let (lo, hi) = stats::prob_improvement_ci(&views, 0.95, 2000, k as u64);
        assert!(
            lo <= got && got <= hi,
            "case {k}: {got} outside [{lo}, {hi}]"
        );
    }
    // The reference exercises the half-counted ties.
    assert!(ties > 10, "{ties} ties");
}

#[test]
fn welch_matches_scipy_ttest_ind() {
    let doc = reference();
    let mut n = 0;
    for case in doc["cases"].as_array().unwrap() {
        for t in case["tasks"].as_array().unwrap() {
            let Some(w) = t["welch"].as_object() else {
                continue;
            };
            let (x, y) = (floats(&t["x"]), floats(&t["y"]));
            let got = stats::welch_t_test(&x, &y).expect("n >= 2 a side");
            let rel = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
            assert!(rel(got.t, w["t"].as_f64().unwrap()), "t {got:?} vs {w:?}");
            assert!(
                rel(got.df, w["df"].as_f64().unwrap()),
                "df {got:?} vs {w:?}"
            );
            assert!(
                (got.p - w["p"].as_f64().unwrap()).abs() < 1e-8,
                "p {got:?} vs {w:?}"
            );
            n += 1;
        }
    }
    assert!(n > 50, "{n} tests compared");
}
