//! `budget = "exact"`: a run stops at exactly `steps`, for every preset of
//! the ERL scheme; the cut does not depend on the thread count, a cut run
//! resumes bit-exactly and can be extended; the default rule is unchanged.

mod common;

use std::path::Path;

use rpsa_erl::{Algo, Budget, TrainConfig, Trainer};

fn small(algo: Algo, steps: u64, threads: usize, budget: &str) -> TrainConfig {
    let extra = [
        "eval.select_episodes=2".to_string(),
        "checkpoint_every_steps=1000".into(),
        format!("threads={threads}"),
        format!("budget={budget}"),
    ];
    common::pendulum(algo, steps, 5, &common::small_sets(algo, &extra))
}

fn lines(dir: &Path, name: &str) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join(name))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

/// Runs `cfg` in `dir`; returns the steps of every training episode reported.
fn run(cfg: TrainConfig, dir: &Path) -> (Trainer, u64) {
    let mut t = Trainer::create(cfg, dir).unwrap();
    let mut played = 0;
    t.run(|r| played += r.episodes.iter().map(|e| e.len).sum::<u64>())
        .unwrap();
    (t, played)
}

#[test]
fn an_exact_budget_ends_every_preset_at_its_steps() {
    // Pendulum's episodes are 200 steps; a generation is 200 (sac, td3),
    // 800 (r1es) or 1200 steps (the hybrids): 1537 and 2337 are none of
    // their multiples. 1537 cuts the ES candidates of a hybrid's second
    // generation, 2337 the learner's episode of r1es-rl's second.
    for (algo, steps) in [
        (Algo::RpsaRl, 1537),
        (Algo::R1esRl, 1537),
        (Algo::R1esRl, 2337),
        (Algo::R1es, 1537),
        (Algo::Sac, 1537),
        (Algo::Td3, 1537),
        (Algo::RpsaTd3, 1537),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let (t, played) = run(small(algo, steps, 2, "exact"), tmp.path());
        assert_eq!(t.total_steps(), steps, "{algo:?}");
        assert_eq!(played, steps, "{algo:?}: the episodes reported");
        let metrics = lines(tmp.path(), "metrics.jsonl");
        let last = metrics.last().unwrap();
        assert_eq!(last["step"], steps as f64, "{algo:?}: {last}");
        let cut = last["charts/cut_episodes"].as_f64();
        assert!(cut.is_some_and(|c| c >= 1.0), "{algo:?}: {last}");
        let eval = lines(tmp.path(), "eval.jsonl");
        let last_eval = eval.last().unwrap();
        assert_eq!(last_eval["step"], steps as f64, "{algo:?}");
        assert!(last_eval["eval/return"].as_f64().unwrap().is_finite());
        assert!(!last.to_string().contains("null"), "{algo:?}: {last}");
        assert!(
            metrics
                .iter()
                .all(|m| m["step"].as_f64().unwrap() <= steps as f64),
            "{algo:?}"
        );
        // The ES is not told the generation whose ES episodes were cut: σ
        // and λ stay as the previous generation left them.
        if algo.uses_es() && steps == 1537 {
            let prev = &metrics[metrics.len() - 2];
            assert_eq!(last["es/sigma"], prev["es/sigma"], "{algo:?}");
            assert_eq!(last["es/lambda"], prev["es/next_lambda"], "{algo:?}");
            assert!(last.get("es/best_f").is_none(), "{algo:?}: {last}");
        }
        // The same run under the default rule passes its budget.
        let tmp = tempfile::tempdir().unwrap();
        let (t, _) = run(small(algo, steps, 2, "generation"), tmp.path());
        assert!(t.total_steps() > steps, "{algo:?}");
        assert!(!read(tmp.path(), "config.toml").contains("budget"));
        assert!(!read(tmp.path(), "metrics.jsonl").contains("cut_episodes"));
    }
}

#[test]
fn a_budget_met_by_whole_episodes_cuts_nothing() {
    // r1es-rl: the four candidates and the injected actor take 1000 steps,
    // the learner's episode none; the ES is told as always.
    let tmp = tempfile::tempdir().unwrap();
    let (t, played) = run(small(Algo::R1esRl, 1000, 1, "exact"), tmp.path());
    assert_eq!((t.total_steps(), played), (1000, 1000));
    let metrics = lines(tmp.path(), "metrics.jsonl");
    assert_eq!(metrics.len(), 1);
    assert!(metrics[0].get("charts/cut_episodes").is_none());
    assert!(metrics[0].get("charts/sac_return").is_none());
    assert!(
        metrics[0].get("es/best_f").is_some(),
        "told: {}",
        metrics[0]
    );
    assert!(read(tmp.path(), "config.toml").contains("budget = \"exact\""));
}

#[test]
fn the_cut_does_not_depend_on_the_thread_count() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    run(small(Algo::RpsaRl, 1537, 1, "exact"), a.path());
    run(small(Algo::RpsaRl, 1537, 3, "exact"), b.path());
    for f in ["metrics.jsonl", "eval.jsonl"] {
        assert_eq!(read(a.path(), f), read(b.path(), f), "{f}");
    }
}

#[test]
fn an_exact_run_resumes_bit_exactly_and_extends_past_its_cut() {
    for algo in [Algo::RpsaRl, Algo::Sac] {
        let full = tempfile::tempdir().unwrap();
        run(small(algo, 2537, 2, "exact"), full.path());

        let cut = tempfile::tempdir().unwrap();
        let mut t = Trainer::create(small(algo, 2537, 2, "exact"), cut.path()).unwrap();
        t.stop_after_checkpoint_at = Some(1000);
        t.run(|_| {}).unwrap();
        assert!(t.total_steps() < 2537);
        drop(t);
        let mut t = Trainer::resume(cut.path()).unwrap();
        t.run(|_| {}).unwrap();
        assert_eq!(t.total_steps(), 2537);
        for f in ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"] {
            assert_eq!(read(full.path(), f), read(cut.path(), f), "{algo:?}: {f}");
        }

        // A run cut at its budget goes on from the cut, to the new budget exactly.
        let mut t = Trainer::resume(full.path()).unwrap();
        t.extend_steps(3101).unwrap();
        t.run(|_| {}).unwrap();
        assert_eq!(t.total_steps(), 3101, "{algo:?}");
        let metrics = lines(full.path(), "metrics.jsonl");
        assert_eq!(metrics.last().unwrap()["step"], 3101.0);
        let steps: Vec<f64> = metrics
            .iter()
            .map(|m| m["step"].as_f64().unwrap())
            .collect();
        assert!(steps.contains(&2537.0), "{steps:?}");
        assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
        let eval = lines(full.path(), "eval.jsonl");
        assert_eq!(eval.last().unwrap()["step"], 3101.0);
    }
}

#[test]
fn the_budget_rule_is_checked_and_named() {
    let cfg = small(Algo::Sac, 100, 1, "exact");
    assert_eq!(cfg.budget, Budget::Exact);
    assert_eq!(
        small(Algo::Sac, 100, 1, "generation").budget,
        Budget::Generation
    );
    let preset = TrainConfig::preset(Algo::Sac, "Pendulum-v1", 100, 0);
    assert_eq!(preset.budget, Budget::Generation);
    let e = TrainConfig::resolve(preset.clone(), None, &["budget=sharp".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("budget") && e.contains("generation") && e.contains("exact"),
        "{e}"
    );
    let e = TrainConfig::resolve(
        TrainConfig::preset(Algo::CemRl, "Pendulum-v1", 100, 0),
        None,
        &["budget=exact".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("budget") && e.contains("cem-rl"), "{e}");
    // From a file too, and back.
    let c = TrainConfig::resolve(preset, Some("budget = \"exact\"\n"), &[]).unwrap();
    assert_eq!(c.budget, Budget::Exact);
    assert_eq!(TrainConfig::from_toml(&c.to_toml().unwrap()).unwrap(), c);
}
