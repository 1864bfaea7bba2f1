//! The evaluation protocol (issue #13): every evaluation is labelled with the
//! step it was made at, uses nothing from a later step, and a hybrid's
//! reported policy is chosen on held-out selection episodes.

use std::path::Path;

use rpsa_erl::{Algo, TrainConfig, Trainer};

/// Pendulum-v1 (200-step episodes), λ = 4: a hybrid generation is 800 ES
/// steps then a 200-step SAC episode. Evaluations every 300 steps fall in
/// the ES steps (300, 600, 1500, ...), in the SAC episode (900) and at a
/// generation's end (3000).
fn cfg(algo: Algo, steps: u64) -> TrainConfig {
    let sets: Vec<String> = [
        "sac.hidden=[16, 16]",
        "sac.batch_size=32",
        "sac.learning_starts=100",
        "sac.buffer_size=10000",
        "eval.every_steps=300",
        "eval.episodes=2",
        "eval.select_episodes=2",
        "checkpoint_every_steps=1000",
        "es.r1es.lambda=4",
        "threads=2",
        "grad_threads=1",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(algo.is_cem_rl().then(|| "es.cem={lambda = 4}".to_string()))
    .collect();
    let mut c = TrainConfig::resolve(
        TrainConfig::preset(algo, "Pendulum-v1", steps, 11),
        None,
        &sets,
    )
    .unwrap();
    // TD3's networks and collection as small as SAC's.
    if let Some(t) = c.td3.as_mut() {
        (t.hidden, t.batch_size, t.buffer_size) = (vec![16, 16], 32, 10_000);
        c.learner.learning_starts = 100;
    }
    c
}

fn records(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("eval.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn run(algo: Algo, steps: u64, tamper_after: Option<u64>) -> Vec<serde_json::Value> {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(cfg(algo, steps), tmp.path()).unwrap();
    t.tamper_after = tamper_after;
    t.run(|_| {}).unwrap();
    records(tmp.path())
}

#[test]
fn every_evaluation_is_at_its_grid_step() {
    for algo in Algo::ALL {
        let recs = run(algo, 2100, None);
        let steps: Vec<u64> = recs
            .iter()
            .map(|r| r["step"].as_f64().unwrap() as u64)
            .collect();
        // 0, 300, 600, ...: every grid point up to the last step taken (a
        // generation is never cut, so points past the budget 2100 may be
        // evaluated too), each exactly once.
        let want: Vec<u64> = (0..steps.len() as u64).map(|k| 300 * k).collect();
        assert_eq!(steps, want, "{algo:?}");
        assert!(
            steps.contains(&2100),
            "{algo:?}: the budget is a grid point"
        );
        for r in &recs {
            assert_eq!(r["step"], r["grid_step"], "{algo:?}: {r}");
        }
    }
}

#[test]
fn evaluations_use_nothing_after_their_step() {
    // Every reward after step s is raised by 1000: the ES fitness, the
    // buffer, the SAC actor's episode. Evaluations labelled <= s must not
    // move by a bit; later ones must (or the tampering did nothing).
    for algo in Algo::ALL {
        let clean = run(algo, 3000, None);
        // s inside the ES steps (600), inside the SAC episode (900; for
        // r1es/sac an ordinary step), at a generation's end (1000).
        let mut changed = false;
        for s in [600u64, 900, 1000] {
            let dirty = run(algo, 3000, Some(s));
            assert_eq!(clean.len(), dirty.len());
            for (a, b) in clean.iter().zip(&dirty) {
                let step = a["step"].as_f64().unwrap() as u64;
                if step <= s {
                    assert_eq!(
                        a, b,
                        "{algo:?}: the evaluation at {step} saw a step after {s}"
                    );
                } else {
                    changed |= a != b;
                }
            }
        }
        // R1-ES is rank-based: a raised return may leave the ranking as it
        // was, so only require that some tampering showed at a later step.
        assert!(changed, "{algo:?}: tampering changed nothing");
    }
}

#[test]
fn hybrids_report_the_policy_chosen_on_held_out_episodes() {
    for algo in [Algo::RpsaRl, Algo::R1esRl, Algo::RpsaTd3] {
        let kind = algo.learner().unwrap();
        let (sel, ev) = (format!("select/{kind}"), format!("eval/{kind}"));
        let recs = run(algo, 3000, None);
        let mut chose = [0, 0];
        for r in &recs {
            let f = |k: &str| {
                r[k].as_f64()
                    .unwrap_or_else(|| panic!("{algo:?}: {k} missing in {r}"))
            };
            let (se, ss) = (f("select/es_mean"), f(&sel));
            let want = if se > ss { f("eval/es_mean") } else { f(&ev) };
            assert_eq!(f("eval/return"), want, "{r}");
            assert_eq!(
                f(&format!("eval/chose_{kind}")),
                if se > ss { 0.0 } else { 1.0 }
            );
            chose[(se <= ss) as usize] += 1;
            // The same policy on other seeds: the selection episodes are not
            // the test episodes (at step 0 both policies are the same network).
            assert_ne!(f(&sel), f(&ev), "{r}");
        }
        assert_eq!(chose[0] + chose[1], recs.len());
    }
    // One policy: no selection keys, the return is that policy's test return.
    for (algo, key) in [
        (Algo::R1es, "eval/es_mean"),
        (Algo::Sac, "eval/sac"),
        (Algo::Td3, "eval/td3"),
    ] {
        for r in run(algo, 1200, None) {
            for k in ["select/sac", "select/td3", "select/es_mean"] {
                assert!(r.get(k).is_none(), "{algo:?}: {r}");
            }
            assert_eq!(r["eval/return"], r[key]);
        }
    }
}
