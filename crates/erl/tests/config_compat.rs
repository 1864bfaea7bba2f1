//! Configs written before `[learner]` existed: the presets' TOML as it was
//! (`tests/data/presets/`, written by the presets before the section was
//! added) and committed runs' `config.toml` load and mean what they meant.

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
        assert!(
            text.contains(&format!("[learner]\nkind = \"{kind}\"\n")),
            "{algo}: {text}"
        );
        assert_eq!(without_learner(&text), old, "{algo}");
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
    assert_eq!(cfg.td3.as_ref().map(|t| t.learning_starts), Some(10_000));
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
