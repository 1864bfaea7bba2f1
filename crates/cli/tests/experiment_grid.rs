//! End to end: a tiny experiment grid on Pendulum-v1 (r1es and sac, 2 seeds,
//! 600 steps) through `rpsa experiment --until 400` (breadth-first: SAC
//! pauses at its 400-step checkpoint, r1es's 800-step generation finishes
//! it), `rpsa experiment` (the paused runs resume), again (everything
//! skipped), `--status`, `rpsa plot` and `rpsa report` (also `--steps 400`).

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_rpsa");

fn rpsa(args: &[&str]) -> Output {
    let out = Command::new(BIN).args(args).output().expect("run rpsa");
    assert!(
        out.status.success(),
        "rpsa {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn last_step(path: &Path) -> f64 {
    let text = std::fs::read_to_string(path).unwrap();
    let last = text.lines().last().unwrap();
    serde_json::from_str::<serde_json::Value>(last).unwrap()["step"]
        .as_f64()
        .unwrap()
}

#[test]
fn tiny_grid_runs_skips_reports_and_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = tmp.path().join("grid");
    let file = tmp.path().join("tiny.toml");
    std::fs::write(
        &file,
        format!(
            r#"name = "tiny"
out = {:?}
algos = ["r1es", "sac"]
envs = ["Pendulum-v1"]
seeds = [0, 1]
steps = 600
parallel = 2

[overrides]
"sac.hidden" = [16, 16]
"sac.batch_size" = 32
"sac.learning_starts" = 200
"sac.buffer_size" = 5000
"eval.every_steps" = 200
"eval.episodes" = 2
"es.r1es.lambda" = 4
"checkpoint_every_steps" = 200
"#,
            grid.display().to_string()
        ),
    )
    .unwrap();
    let f = file.to_str().unwrap();

    let first = stdout(&rpsa(&["experiment", f, "--until", "400"]));
    assert!(
        first.contains("0 already done, 0 already paused at until, 4 started"),
        "{first}"
    );
    let status = stdout(&rpsa(&["experiment", f, "--status", "--until", "400"]));
    assert!(
        status.contains("2 done, 2 paused at until = 400, 0 running, 0 partial, 0 left")
            && status.contains("continue with a larger --until"),
        "{status}"
    );
    let sac0 = grid.join("Pendulum-v1").join("sac").join("seed0");
    assert_eq!(last_step(&sac0.join("metrics.jsonl")), 400.0);
    let log = std::fs::read_to_string(sac0.join("train.log")).unwrap();
    assert!(
        log.contains("--pause-at 400") && log.contains("paused at the checkpoint of step 400"),
        "{log}"
    );
    // The paused runs cut at 400 are the whole grid at that budget.
    let rep400 = stdout(&rpsa(&[
        "report",
        grid.to_str().unwrap(),
        "--steps",
        "400",
        "--out",
        tmp.path().join("r400").to_str().unwrap(),
    ]));
    assert!(
        rep400.contains("| Pendulum-v1 |") && rep400.contains("(n=2)"),
        "{rep400}"
    );

    let second = stdout(&rpsa(&["experiment", f]));
    assert!(
        second.contains("2 already done, 0 already paused at until, 0 started, 2 resumed"),
        "{second}"
    );
    for algo in ["r1es", "sac"] {
        for seed in [0, 1] {
            let dir = grid
                .join("Pendulum-v1")
                .join(algo)
                .join(format!("seed{seed}"));
            assert!(
                last_step(&dir.join("eval.jsonl")) >= 600.0,
                "{}",
                dir.display()
            );
            assert!(dir.join("checkpoint.bin").exists());
            assert!(!dir.join("run.lock").exists());
            let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
            assert!(
                cfg.contains("threads = 1") && cfg.contains("batch_size = 32"),
                "{cfg}"
            );
        }
    }

    let again = stdout(&rpsa(&["experiment", f]));
    assert!(
        again.contains("4 already done, 0 already paused at until, 0 started, 0 resumed"),
        "{again}"
    );

    let status = stdout(&rpsa(&["experiment", f, "--status"]));
    assert!(
        status.contains("4 done, 0 paused at until = -, 0 running, 0 partial, 0 left")
            && status.contains("finished"),
        "{status}"
    );

    let figs = tmp.path().join("figs");
    rpsa(&[
        "plot",
        grid.to_str().unwrap(),
        "--out",
        figs.to_str().unwrap(),
    ]);
    for name in [
        "figure2.png",
        "figure2.svg",
        "Pendulum-v1.png",
        "Pendulum-v1.svg",
    ] {
        assert!(
            std::fs::metadata(figs.join(name)).unwrap().len() > 1000,
            "{name}"
        );
    }

    let rep = stdout(&rpsa(&["report", grid.to_str().unwrap()]));
    assert!(
        rep.contains("| Pendulum-v1 |") && rep.contains("(n=2)"),
        "{rep}"
    );
    let csv = std::fs::read_to_string(grid.join("report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2, "{csv}");
    assert!(grid.join("report.md").exists() && grid.join("tests.csv").exists());
    // The grid's 4 runs were all made here, and each says so.
    let here = rpsa_core::Machine::this();
    assert!(
        rep.contains(&format!(
            "| Pendulum-v1 | {} ({}): 4 | none |",
            here.isa, here.cpu
        )),
        "{rep}"
    );

    // The grid's r1es runs as a reference row beside the whole grid, one
    // algorithm kept: `sac` and the label `ref`.
    let refs = format!("ref={}", grid.join("Pendulum-v1/r1es").display());
    let with_ref = stdout(&rpsa(&[
        "report",
        grid.to_str().unwrap(),
        "--reference",
        &refs,
        "--algos",
        "sac,ref",
        "--out",
        tmp.path().join("rref").to_str().unwrap(),
    ]));
    assert!(
        with_ref.contains("| task | steps | sac | ref |") && with_ref.contains("`sac` − `ref`"),
        "{with_ref}"
    );
    for (args, want) in [
        (vec!["--algos", "nope"], "no run of \"nope\""),
        (vec!["--reference", "sac=x"], "algorithm's name"),
    ] {
        let out = Command::new(BIN)
            .arg("report")
            .arg(&grid)
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(want),
            "{args:?}: {err}"
        );
    }
}
