//! `[learner]` (the learner's kind and the collection rules every learner
//! shares) and the configs written before it existed: the presets' TOML as
//! it was (`tests/data/presets/`, as the presets wrote it before the
//! section) and committed runs' `config.toml` load and mean what they
//! meant; the old keys (`sac.learning_starts`, `td3.learning_starts`, ...)
//! mean the new ones.

use std::path::{Path, PathBuf};

use rpsa_erl::{Algo, RunArgs, TrainConfig};

fn presets_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/presets")
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `text` without its `[learner]` table.
fn without_learner(text: &str) -> String {
    let start = text.find("[learner]\n").expect("a [learner] section");
    let end = start + text[start..].find("\n\n").expect("a section after it") + 2;
    format!("{}{}", &text[..start], &text[end..])
}

#[test]
fn every_preset_is_its_old_toml_plus_its_learner() {
    for algo in Algo::ALL {
        let old = std::fs::read_to_string(presets_dir().join(format!("{}.toml", algo.name())))
            .unwrap_or_else(|e| panic!("{algo}: {e}"));
        let now = TrainConfig::preset(algo, "Hopper-v5", 100_000, 3);
        let text = now.to_toml().unwrap();
        let kind = algo.learner().unwrap_or("none");
        let rules = "learning_starts = 100\ntrain_freq = 1\ngradient_steps = 1\n";
        assert!(
            text.contains(&format!("[learner]\nkind = \"{kind}\"\n{rules}\n")),
            "{algo}: {text}"
        );
        // The collection rules moved from the learners' sections to [learner].
        assert_eq!(without_learner(&text), old.replace(rules, ""), "{algo}");
        assert!(old.contains(rules), "{algo}");
        // The old text means the preset.
        assert_eq!(TrainConfig::from_toml(&old).unwrap(), now, "{algo}");
        let resolved = TrainConfig::resolve(
            TrainConfig::preset(Algo::RpsaRl, "Pendulum-v1", 10, 0),
            Some(&old),
            &[],
        )
        .unwrap();
        assert_eq!(resolved, now, "{algo}");
    }
}

#[test]
fn committed_runs_without_a_learner_section_load_as_before() {
    for (rel, algo, kind) in [
        (
            "results/paper_grid/runs/Hopper-v5/rpsa-rl/seed0",
            Algo::RpsaRl,
            Some("sac"),
        ),
        (
            "results/paper_grid/runs/Hopper-v5/r1es-rl/seed0",
            Algo::R1esRl,
            Some("sac"),
        ),
        (
            "results/paper_grid/runs/Hopper-v5/r1es/seed0",
            Algo::R1es,
            None,
        ),
        (
            "results/paper_grid/runs/Hopper-v5/sac/seed0",
            Algo::Sac,
            Some("sac"),
        ),
        (
            "results/learners_grid/runs/HalfCheetah-v5/td3/seed0",
            Algo::Td3,
            Some("td3"),
        ),
        (
            "results/learners_grid/runs/HalfCheetah-v5/rpsa-td3/seed0",
            Algo::RpsaTd3,
            Some("td3"),
        ),
    ] {
        let path = repo_root().join(rel).join("config.toml");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{rel}: {e}"));
        assert!(!text.contains("[learner]"), "{rel} is not an old config");
        let cfg = TrainConfig::from_toml(&text).unwrap_or_else(|e| panic!("{rel}: {e}"));
        assert_eq!(cfg.algo, algo, "{rel}");
        assert_eq!(cfg.learner.kind, kind.unwrap_or("none"), "{rel}");
        assert_eq!(cfg.learner_config().map(|l| l.kind()), kind, "{rel}");
        assert_eq!(cfg.td3.is_some(), kind == Some("td3"), "{rel}");
        // Written again, it reads back the same, now with its learner named.
        let again = cfg.to_toml().unwrap();
        assert!(again.contains("[learner]"), "{rel}");
        assert_eq!(TrainConfig::from_toml(&again).unwrap(), cfg, "{rel}");
    }
    // learners_grid's override still means TD3's collection start.
    let cfg = TrainConfig::from_toml(
        &std::fs::read_to_string(
            repo_root().join("results/learners_grid/runs/HalfCheetah-v5/td3/seed0/config.toml"),
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(cfg.learner.learning_starts, 10_000);
    assert_eq!(cfg.td3.as_ref().map(|t| t.learning_starts), Some(10_000));
    match cfg.learner_config() {
        Some(rpsa_agents::LearnerConfig::Td3(t)) => assert_eq!(t.learning_starts, 10_000),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_collection_rules_are_one_section_and_the_old_keys_mean_them() {
    let preset = |algo| TrainConfig::preset(algo, "Pendulum-v1", 10, 0);
    for (algo, old) in [(Algo::Sac, "sac"), (Algo::Td3, "td3"), (Algo::CemRl, "td3")] {
        let sets = [
            format!("{old}.learning_starts=500"),
            format!("{old}.train_freq=4"),
            format!("{old}.gradient_steps=2"),
        ];
        let a = TrainConfig::resolve(preset(algo), None, &sets).unwrap();
        let l = &a.learner;
        assert_eq!(
            (l.learning_starts, l.train_freq, l.gradient_steps),
            (500, 4, 2),
            "{algo}"
        );
        let b = TrainConfig::resolve(
            preset(algo),
            None,
            &[
                "learner.learning_starts=500".into(),
                "learner.train_freq=4".into(),
                "learner.gradient_steps=2".into(),
            ],
        )
        .unwrap();
        assert_eq!(a, b, "{algo}");
        let text = a.to_toml().unwrap();
        assert!(!text.contains("learning_starts = 100"), "{algo}: {text}");
        assert_eq!(text.matches("learning_starts").count(), 1, "{algo}: {text}");
        assert_eq!(TrainConfig::from_toml(&text).unwrap(), a, "{algo}");
        // A file in the old layout means the same.
        let old_file = format!(
            "algo = \"{algo}\"\n[{old}]\nlearning_starts = 500\ntrain_freq = 4\ngradient_steps = 2\n"
        );
        let c = TrainConfig::resolve(preset(Algo::RpsaRl), Some(&old_file), &[]).unwrap();
        assert_eq!(c, a, "{algo}");
        // The later layer wins, whichever key it uses.
        let d = TrainConfig::resolve(
            preset(algo),
            Some(&old_file),
            &["learner.learning_starts=7".into()],
        )
        .unwrap();
        assert_eq!(d.learner.learning_starts, 7, "{algo}");
        let e = TrainConfig::resolve(
            preset(algo),
            Some("[learner]\nlearning_starts = 9\n"),
            &[format!("{old}.learning_starts=8")],
        )
        .unwrap();
        assert_eq!(e.learner.learning_starts, 8, "{algo}");
        let rl = a.learner_config().unwrap();
        assert_eq!(rl.kind(), if old == "td3" { "td3" } else { "sac" });
    }
    // SAC's keys on a TD3 run were never used; they still are not.
    let t =
        TrainConfig::resolve(preset(Algo::Td3), None, &["sac.learning_starts=999".into()]).unwrap();
    assert_eq!(t.learner.learning_starts, 100);
    let e = TrainConfig::resolve(preset(Algo::Sac), None, &["learner.train_freq=0".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("learner.train_freq") && e.contains(">= 1"),
        "{e}"
    );
}

#[test]
fn the_learner_kind_is_a_key_that_names_the_pairing() {
    let with = |algo: Algo, sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        TrainConfig::from_layers(
            None,
            &sets,
            &RunArgs {
                algo: Some(algo),
                ..RunArgs::default()
            },
        )
    };
    // The paper's framework with TD3 is the rpsa-td3 preset, name and all.
    let a = with(Algo::RpsaRl, &["learner.kind=td3"]).unwrap();
    let b = with(Algo::RpsaTd3, &[]).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.algo, Algo::RpsaTd3);
    assert_eq!(a.learner_config().map(|l| l.kind()), Some("td3"));
    // And back: SAC in rpsa-td3 is rpsa-rl; TD3 alone with SAC is sac.
    assert_eq!(
        with(Algo::RpsaTd3, &["learner.kind=sac"]).unwrap(),
        with(Algo::RpsaRl, &[]).unwrap()
    );
    assert_eq!(
        with(Algo::Td3, &["learner.kind=sac"]).unwrap(),
        with(Algo::Sac, &[]).unwrap()
    );
    // The file's TD3 settings go with it when it is switched to SAC.
    let td3_file = with(Algo::Td3, &["td3.tau=0.01"])
        .unwrap()
        .to_toml()
        .unwrap();
    let c = TrainConfig::resolve(
        TrainConfig::preset(Algo::RpsaRl, "Pendulum-v1", 10, 0),
        Some(&td3_file),
        &["learner.kind=sac".into()],
    )
    .unwrap();
    assert_eq!((c.algo, c.td3.is_none()), (Algo::Sac, true));
    // A pairing no preset names keeps its algorithm.
    let c = with(Algo::R1esRl, &["learner.kind=td3"]).unwrap();
    assert_eq!((c.algo, c.learner.kind.as_str()), (Algo::R1esRl, "td3"));
    assert!(c.td3.is_some());
    let back = TrainConfig::from_toml(&c.to_toml().unwrap()).unwrap();
    assert_eq!(back, c);
    // Unknown kinds are named with the registered ones; "none" only for r1es.
    let e = with(Algo::RpsaRl, &["learner.kind=ppo"])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("learner.kind") && e.contains("ppo") && e.contains("sac, td3"),
        "{e}"
    );
    let e = with(Algo::RpsaRl, &["learner.kind=none"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("learner.kind") && e.contains("sac, td3"), "{e}");
    let e = with(Algo::R1es, &["learner.kind=sac"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("learner.kind") && e.contains("\"none\""), "{e}");
    assert!(with(Algo::R1es, &["learner.kind=none"]).is_ok());
    let e = with(Algo::RpsaRl, &["learner.kinds=td3"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("kinds") && e.contains("kind"), "{e}");
    // A [td3] section with a SAC learner is refused, naming the key to set.
    let text = TrainConfig::preset(Algo::Td3, "Pendulum-v1", 10, 0)
        .to_toml()
        .unwrap()
        .replace("kind = \"td3\"", "kind = \"sac\"");
    let e = TrainConfig::from_toml(&text).unwrap_err().to_string();
    assert!(e.contains("td3") && e.contains("learner.kind"), "{e}");
}
