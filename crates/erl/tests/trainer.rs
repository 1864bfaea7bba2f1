//! The trainer end to end on Pendulum-v1 with small networks: every preset
//! runs; results do not depend on the thread count; a run interrupted after a
//! checkpoint and resumed ends with exactly the metrics of an uninterrupted run.

mod common;

use std::path::Path;

use rpsa_erl::{Algo, TrainConfig, Trainer};

fn small(algo: Algo, steps: u64, threads: usize) -> TrainConfig {
    let mut extra = vec![
        "checkpoint_every_steps=1000".to_string(),
        format!("threads={threads}"),
        format!("grad_threads={threads}"),
    ];
    if algo.is_cem_rl() {
        extra.push("es.cem={lambda = 4}".into());
    }
    common::pendulum(algo, steps, 7, &common::small_sets(algo, &extra))
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

#[test]
fn every_preset_runs_and_logs() {
    for algo in Algo::ALL {
        let tmp = tempfile::tempdir().unwrap();
        let mut t = Trainer::create(small(algo, 1600, 2), tmp.path()).unwrap();
        t.run(|_| {}).unwrap();
        assert!(t.total_steps() >= 1600);
        let metrics = read(tmp.path(), "metrics.jsonl");
        let eval = read(tmp.path(), "eval.jsonl");
        assert!(metrics.lines().count() >= 2, "{algo:?}");
        // An evaluation at the 1000-step grid point and one at the end.
        assert!(eval.lines().count() >= 2, "{algo:?}: {eval}");
        for line in eval.lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            assert!(v["eval/return"].as_f64().unwrap().is_finite());
        }
        if let Some(kind) = algo.learner() {
            assert!(
                metrics.contains("losses/critic"),
                "{algo:?} did no gradient step"
            );
            // CEM-RL's learner trains candidates and is not evaluated itself.
            if algo.is_cem_rl() {
                assert!(!eval.contains(&format!("\"eval/{kind}\"")), "{eval}");
                assert!(metrics.contains("\"charts/trained_members\":2.0"));
                continue;
            }
            // Columns and checkpoint sections take the learner's name.
            assert!(
                eval.contains(&format!("\"eval/{kind}\"")),
                "{algo:?}: {eval}"
            );
            assert!(metrics.contains(&format!("\"charts/{kind}_return\"")));
            let csv = read(tmp.path(), "eval.csv");
            assert!(
                csv.lines()
                    .next()
                    .unwrap()
                    .contains(&format!("eval/{kind}"))
            );
            for other in rpsa_agents::learner::KINDS.iter().filter(|k| **k != kind) {
                assert!(!eval.contains(&format!("eval/{other}")), "{algo:?}");
            }
        } else {
            assert!(!metrics.contains("losses/critic"));
        }
        if algo.uses_es() {
            assert!(metrics.contains("es/sigma"));
        }
        assert!(tmp.path().join("checkpoint.bin").exists());
        assert!(tmp.path().join("config.toml").exists());
    }
}

#[test]
fn thread_count_does_not_change_results() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let mut t1 = Trainer::create(small(Algo::RpsaRl, 1500, 1), a.path()).unwrap();
    t1.run(|_| {}).unwrap();
    let mut t2 = Trainer::create(small(Algo::RpsaRl, 1500, 2), b.path()).unwrap();
    t2.run(|_| {}).unwrap();
    assert_eq!(
        read(a.path(), "metrics.jsonl"),
        read(b.path(), "metrics.jsonl")
    );
    assert_eq!(read(a.path(), "eval.jsonl"), read(b.path(), "eval.jsonl"));
}

#[test]
fn resume_after_interruption_is_bit_exact() {
    for algo in [
        Algo::RpsaRl,
        Algo::R1es,
        Algo::RpsaTd3,
        Algo::Td3,
        Algo::CemRl,
    ] {
        let full = tempfile::tempdir().unwrap();
        let mut t = Trainer::create(small(algo, 3000, 2), full.path()).unwrap();
        t.run(|_| {}).unwrap();

        let cut = tempfile::tempdir().unwrap();
        let mut t = Trainer::create(small(algo, 3000, 2), cut.path()).unwrap();
        t.stop_after_checkpoint_at = Some(1500);
        t.run(|_| {}).unwrap();
        assert!(t.total_steps() < 3000);
        drop(t);
        // Lines written after the checkpoint (a crash would leave them) are cut on resume.
        let mut t = Trainer::resume(cut.path()).unwrap();
        t.run(|_| {}).unwrap();
        for f in ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"] {
            assert_eq!(
                read(full.path(), f),
                read(cut.path(), f),
                "{algo:?}: {f} differs after resume"
            );
        }
    }
}

/// CEM-RL with SAC's critic in TD3's place (`learner.kind = "sac"`).
fn cem_rl_sac(steps: u64, threads: usize) -> TrainConfig {
    let sets: Vec<String> = [
        "learner.kind=sac",
        "sac.hidden=[16, 16]",
        "sac.batch_size=32",
        "sac.learning_starts=200",
        "sac.buffer_size=5000",
        "es.cem={lambda = 4}",
        "eval.every_steps=1000",
        "eval.episodes=2",
        "checkpoint_every_steps=1000",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([
        format!("threads={threads}"),
        format!("grad_threads={threads}"),
    ])
    .collect();
    TrainConfig::resolve(
        TrainConfig::preset(Algo::CemRl, "Pendulum-v1", steps, 7),
        None,
        &sets,
    )
    .unwrap()
}

#[test]
fn cem_rl_with_sac_trains_resumes_bit_exactly_and_ignores_threads() {
    let cfg = cem_rl_sac(3000, 2);
    assert_eq!((cfg.algo, cfg.learner.kind.as_str()), (Algo::CemRl, "sac"));
    assert!(cfg.td3.is_none());
    let full = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(cfg, full.path()).unwrap();
    t.run(|_| {}).unwrap();
    assert!(t.total_steps() >= 3000);
    let metrics = read(full.path(), "metrics.jsonl");
    assert!(
        metrics.contains("\"charts/trained_members\":2.0"),
        "{metrics}"
    );
    assert!(metrics.contains("losses/critic") && metrics.contains("losses/alpha"));
    let eval = read(full.path(), "eval.jsonl");
    assert!(!eval.contains("\"eval/sac\""), "{eval}");
    for line in eval.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(v["eval/return"].as_f64().unwrap().is_finite());
    }
    assert!(read(full.path(), "config.toml").contains("[learner]\nkind = \"sac\""));

    let cut = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(cem_rl_sac(3000, 2), cut.path()).unwrap();
    t.stop_after_checkpoint_at = Some(1500);
    t.run(|_| {}).unwrap();
    assert!(t.total_steps() < 3000);
    drop(t);
    let mut t = Trainer::resume(cut.path()).unwrap();
    assert_eq!(t.config().learner.kind, "sac");
    t.run(|_| {}).unwrap();
    for f in ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"] {
        assert_eq!(
            read(full.path(), f),
            read(cut.path(), f),
            "{f} differs after resume"
        );
    }

    let one = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(cem_rl_sac(3000, 1), one.path()).unwrap();
    t.run(|_| {}).unwrap();
    for f in ["metrics.jsonl", "eval.jsonl"] {
        assert_eq!(
            read(full.path(), f),
            read(one.path(), f),
            "{f}: 1 thread vs 2"
        );
    }
}

#[test]
fn corrupt_or_foreign_checkpoint_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(Algo::Sac, 600, 1), tmp.path()).unwrap();
    t.run(|_| {}).unwrap();
    drop(t);
    let ck = tmp.path().join("checkpoint.bin");
    let mut bytes = std::fs::read(&ck).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&ck, &bytes).unwrap();
    let e = Trainer::resume(tmp.path()).err().unwrap().to_string();
    assert!(e.contains("corrupt"), "{e}");
    std::fs::write(&ck, b"not a checkpoint").unwrap();
    let e = Trainer::resume(tmp.path()).err().unwrap().to_string();
    assert!(e.contains("not an rpsa-rl checkpoint"), "{e}");
}

#[test]
fn refuses_to_overwrite_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(Algo::R1es, 300, 1), tmp.path()).unwrap();
    t.run(|_| {}).unwrap();
    let e = Trainer::create(small(Algo::R1es, 300, 1), tmp.path())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("already holds a run"), "{e}");
}

/// `evaluate_breakdown` plays `evaluate_deployed`'s episodes (same returns,
/// bit for bit) and can pick either policy of a hybrid; asking a run for a
/// policy it does not have is an error that names it.
#[test]
fn breakdown_plays_the_deployed_episodes_and_picks_a_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(Algo::RpsaRl, 1200, 1), tmp.path()).unwrap();
    t.run(|_| {}).unwrap();
    let (name, returns) = t.evaluate_deployed(3, 5).unwrap();
    let (name_b, eps) = t.evaluate_breakdown(None, 3, 5).unwrap();
    assert_eq!(name, name_b);
    assert_eq!(returns, eps.iter().map(|e| e.ret).collect::<Vec<_>>());
    // Pendulum-v1: 200 steps, always truncated, no reward terms, no x.
    assert!(
        eps.iter()
            .all(|e| e.len == 200 && e.truncated && !e.terminated)
    );
    assert!(
        eps.iter()
            .all(|e| e.terms.is_empty() && e.mean_x_velocity.is_none())
    );
    let (es, es_eps) = t.evaluate_breakdown(Some("es_mean"), 3, 5).unwrap();
    let (sac, sac_eps) = t.evaluate_breakdown(Some("sac"), 3, 5).unwrap();
    assert_eq!((es.as_str(), sac.as_str()), ("es_mean", "sac"));
    assert_ne!(
        es_eps, sac_eps,
        "the ES mean and the SAC actor are different policies"
    );
    let chosen = if name == "sac" { &sac_eps } else { &es_eps };
    assert_eq!(chosen, &eps);
    let e = t
        .evaluate_breakdown(Some("nope"), 1, 5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown policy \"nope\""), "{e}");

    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(Algo::Sac, 600, 1), tmp.path()).unwrap();
    t.run(|_| {}).unwrap();
    let e = t
        .evaluate_breakdown(Some("es_mean"), 1, 5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("has no ES") && e.contains("sac run"), "{e}");
    let e = t
        .evaluate_breakdown(Some("td3"), 1, 5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("has no td3 actor"), "{e}");
    // A TD3 hybrid's learner policy goes by its name.
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(Algo::RpsaTd3, 1200, 1), tmp.path()).unwrap();
    t.run(|_| {}).unwrap();
    let (td3, _) = t.evaluate_breakdown(Some("td3"), 1, 5).unwrap();
    assert_eq!(td3, "td3");
    let e = t
        .evaluate_breakdown(Some("sac"), 1, 5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("has no sac actor"), "{e}");
}

/// Rewrites the `machine` section of a run's checkpoint, as if another
/// machine had written it.
fn pretend_checkpoint_from(dir: &Path, isa: &str) {
    let path = dir.join("checkpoint.bin");
    let mut ck = rpsa_core::Checkpoint::read(&path, rpsa_erl::trainer::CHECKPOINT_KIND).unwrap();
    let section = ck
        .sections
        .iter_mut()
        .find(|(n, _)| n == "machine")
        .expect("a checkpoint says which machine wrote it");
    section.1 = serde_json::to_vec(&serde_json::json!({"isa": isa, "cpu": "elsewhere"})).unwrap();
    ck.write(&path).unwrap();
}

#[test]
fn a_move_to_another_instruction_set_is_recorded_once_in_meta() {
    let here = rpsa_core::Machine::this().clone();
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(Algo::Sac, 3000, 1), tmp.path()).unwrap();
    t.stop_after_checkpoint_at = Some(1000);
    t.run(|_| {}).unwrap();
    let stopped_at = t.total_steps();
    drop(t);
    let meta = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(&read(dir, "meta.json")).unwrap()
    };
    assert_eq!(meta(tmp.path())["machine"]["isa"], here.isa.as_str());
    assert!(meta(tmp.path()).get("isa_changes").is_none());

    // Resumed where it was written: no move.
    let t = Trainer::resume(tmp.path()).unwrap();
    assert!(t.isa_change().is_none());
    drop(t);

    pretend_checkpoint_from(tmp.path(), "other-isa");
    // Evaluating a checkpoint is not a move: nothing is written.
    let t = Trainer::resume(tmp.path()).unwrap();
    let change = t.isa_change().cloned().expect("the move is seen");
    assert_eq!(
        (change.step, change.from.as_str(), change.to.as_str()),
        (stopped_at, "other-isa", here.isa.as_str())
    );
    drop(t);
    assert!(meta(tmp.path()).get("isa_changes").is_none());

    // Training on records it at the next checkpoint, and only once.
    let mut t = Trainer::resume(tmp.path()).unwrap();
    t.stop_after_checkpoint_at = Some(2000);
    t.run(|_| {}).unwrap();
    drop(t);
    let expected = serde_json::json!([{"step": stopped_at, "from": "other-isa", "to": here.isa}]);
    assert_eq!(meta(tmp.path())["isa_changes"], expected);
    // That checkpoint was written here: the next resume sees no move.
    let mut t = Trainer::resume(tmp.path()).unwrap();
    assert!(t.isa_change().is_none());
    t.run(|_| {}).unwrap();
    assert_eq!(meta(tmp.path())["isa_changes"], expected);
    assert_eq!(meta(tmp.path())["seed"], 7);
}

#[test]
fn a_move_with_a_corrupt_meta_is_an_error_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(Algo::Sac, 2000, 1), tmp.path()).unwrap();
    t.stop_after_checkpoint_at = Some(500);
    t.run(|_| {}).unwrap();
    drop(t);
    pretend_checkpoint_from(tmp.path(), "other-isa");
    std::fs::write(tmp.path().join("meta.json"), b"{ not json").unwrap();
    let ck_before = std::fs::read(tmp.path().join("checkpoint.bin")).unwrap();
    let mut t = Trainer::resume(tmp.path()).unwrap();
    let Err(e) = t.run(|_| {}) else {
        panic!("the move cannot be recorded with a corrupt meta.json");
    };
    let e = e.to_string();
    assert!(e.contains("meta.json") && e.contains("not JSON"), "{e}");
    // The checkpoint it would have replaced is still there, unchanged.
    assert_eq!(
        std::fs::read(tmp.path().join("checkpoint.bin")).unwrap(),
        ck_before
    );
}
