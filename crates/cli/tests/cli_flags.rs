//! The `rpsa train` and `rpsa resume` command lines as a user drives them:
//! flags override a `--config` file (flag > `--set` > file > preset),
//! `rpsa resume DIR --steps N` extends a finished run to what a run trained
//! straight to N logs, and a finished run reports its last evaluation.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_rpsa");

/// Small networks and a dense evaluation grid: runs of a few thousand
/// Pendulum-v1 steps take a second or two.
const SMALL: &[&str] = &[
    "sac.hidden=[16, 16]",
    "sac.batch_size=32",
    "sac.learning_starts=200",
    "sac.buffer_size=20000",
    "eval.every_steps=1000",
    "eval.episodes=2",
    "checkpoint_every_steps=1000",
    "es.r1es.lambda=4",
    "threads=2",
];

fn rpsa(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn fails(out: Output) -> String {
    assert!(
        !out.status.success(),
        "succeeded:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `rpsa train` with the small settings, then `extra`, into `out`.
fn train(out: &Path, extra: &[&str]) -> Output {
    let mut c = Command::new(BIN);
    c.arg("train");
    for s in SMALL {
        c.args(["--set", s]);
    }
    c.args(extra).arg("--quiet").arg("--out").arg(out);
    c.output().unwrap()
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(f).display()))
}

/// A top-level key of a run's config.toml, as written (`"sac"`, `3`).
fn top_key(dir: &Path, key: &str) -> String {
    let text = read(dir, "config.toml");
    text.lines()
        .take_while(|l| !l.starts_with('['))
        .find_map(|l| {
            let (k, v) = l.split_once('=')?;
            (k.trim() == key).then(|| v.trim().to_string())
        })
        .unwrap_or_else(|| panic!("no top-level {key} in config.toml:\n{text}"))
}

/// Whether the run's config.toml says `[es.lambda] kind = "rpsa"`.
fn has_rpsa_table(dir: &Path) -> bool {
    let text = read(dir, "config.toml");
    let mut lines = text.lines().skip_while(|l| l.trim() != "[es.lambda]");
    lines.next().is_some()
        && lines
            .take_while(|l| !l.starts_with('['))
            .any(|l| l.replace(' ', "") == "kind=\"rpsa\"")
}

/// The `step` of the last record of a JSONL file of the run.
fn last_step(dir: &Path, f: &str) -> u64 {
    let t = read(dir, f);
    let v: serde_json::Value = serde_json::from_str(t.lines().last().unwrap()).unwrap();
    v["step"].as_f64().unwrap() as u64
}

/// A config file as a user would write one; none of its values is a default.
fn write_config(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn flags_override_the_config_file() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let file = write_config(
        t,
        "run.toml",
        "algo = \"sac\"\nenv = \"MountainCarContinuous-v0\"\nsteps = 600\nseed = 5\n",
    );
    let file = file.to_str().unwrap();
    let pendulum = ["--env", "Pendulum-v1"];

    // No flag: the file's values (not the flags' defaults 30000 and 0).
    let d = t.join("file");
    ok(train(&d, &[&["--config", file][..], &pendulum].concat()));
    assert_eq!(top_key(&d, "steps"), "600");
    assert_eq!(top_key(&d, "seed"), "5");
    assert_eq!(top_key(&d, "algo"), "\"sac\"");

    // --env over the file's MountainCarContinuous-v0.
    assert_eq!(top_key(&d, "env"), "\"Pendulum-v1\"");

    // --seed over the file's 5.
    let d = t.join("seed");
    ok(train(
        &d,
        &[&["--config", file, "--seed", "3"][..], &pendulum].concat(),
    ));
    assert_eq!(top_key(&d, "seed"), "3");
    assert_eq!(top_key(&d, "steps"), "600");

    // --steps over the file's 600: the run stops at 200 (one SAC episode).
    let d = t.join("steps");
    ok(train(
        &d,
        &[&["--config", file, "--steps", "200"][..], &pendulum].concat(),
    ));
    assert_eq!(top_key(&d, "steps"), "200");
    assert_eq!(last_step(&d, "metrics.jsonl"), 200);

    // --algo over the file's sac.
    let d = t.join("algo");
    ok(train(
        &d,
        &[
            &["--config", file, "--algo", "r1es", "--steps", "200"][..],
            &pendulum,
        ]
        .concat(),
    ));
    assert_eq!(top_key(&d, "algo"), "\"r1es\"");
    assert!(!has_rpsa_table(&d));

    // A flag beats a --set of the same key, which beats the file.
    let d = t.join("set");
    ok(train(
        &d,
        &[
            &[
                "--config",
                file,
                "--set",
                "seed=9",
                "--seed",
                "4",
                "--set",
                "steps=400",
            ][..],
            &pendulum,
        ]
        .concat(),
    ));
    assert_eq!(top_key(&d, "seed"), "4");
    assert_eq!(top_key(&d, "steps"), "400");
    assert_eq!(last_step(&d, "metrics.jsonl"), 400);

    // Neither flag nor file: the documented defaults.
    let d = t.join("defaults");
    ok(train(&d, &["--algo", "sac", "--steps", "200"]));
    assert_eq!(top_key(&d, "seed"), "0");
    assert_eq!(top_key(&d, "env"), "\"Pendulum-v1\"");

    let help = ok(rpsa(&["train", "--help"]));
    assert!(
        help.contains("Precedence") && help.contains("--set KEY=VALUE (later ones win) >"),
        "{help}"
    );
}

#[test]
fn algo_flag_brings_its_own_preset_over_a_file_of_another_algo() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    // The config.toml of an rpsa-rl run (with its [es.lambda] kind = "rpsa") ...
    let rpsa = t.join("rpsa");
    ok(train(
        &rpsa,
        &[
            "--algo",
            "rpsa-rl",
            "--steps",
            "200",
            "--set",
            "es.sigma0=0.2",
        ],
    ));
    assert!(has_rpsa_table(&rpsa));
    let rpsa_file = rpsa.join("config.toml");
    // ... run as r1es-rl: the table is gone, the file's other settings stay.
    let fixed = t.join("fixed");
    ok(train(
        &fixed,
        &["--config", rpsa_file.to_str().unwrap(), "--algo", "r1es-rl"],
    ));
    assert_eq!(top_key(&fixed, "algo"), "\"r1es-rl\"");
    assert!(!has_rpsa_table(&fixed), "{}", read(&fixed, "config.toml"));
    assert!(read(&fixed, "config.toml").contains("sigma0 = 0.2"));
    // And back: r1es-rl's config.toml as rpsa-rl gets the preset's table.
    let back = t.join("back");
    let fixed_file = fixed.join("config.toml");
    ok(train(
        &back,
        &[
            "--config",
            fixed_file.to_str().unwrap(),
            "--algo",
            "rpsa-rl",
        ],
    ));
    assert_eq!(top_key(&back, "algo"), "\"rpsa-rl\"");
    assert!(has_rpsa_table(&back));
    // A bad name is an error naming the flag and the allowed names.
    let err = fails(train(&t.join("bad"), &["--algo", "ppo", "--steps", "200"]));
    assert!(
        err.contains("--algo") && err.contains("ppo") && err.contains("r1es-rl"),
        "{err}"
    );
}

/// The files that must not depend on how a run got to its budget.
const LOGS: [&str; 4] = ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"];

/// The `eval/return` of the last record of eval.jsonl, printed as `drive` prints it.
fn last_eval_printed(dir: &Path) -> String {
    let t = read(dir, "eval.jsonl");
    let v: serde_json::Value = serde_json::from_str(t.lines().last().unwrap()).unwrap();
    format!(
        "final eval/return {:.2}",
        v["eval/return"].as_f64().unwrap()
    )
}

#[test]
fn resume_steps_extends_a_finished_run_to_a_straight_runs_logs() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let run = ["--algo", "rpsa-rl", "--seed", "3"];
    let straight = t.join("straight");
    let out = ok(train(&straight, &[&run[..], &["--steps", "4000"]].concat()));
    assert!(out.contains(&last_eval_printed(&straight)), "{out}");

    let short = t.join("short");
    ok(train(&short, &[&run[..], &["--steps", "2000"]].concat()));
    let taken = last_step(&short, "metrics.jsonl");
    assert!((2000..4000).contains(&taken), "{taken}");

    // A finished run resumed reports the evaluation its eval.jsonl ends with.
    let out = ok(rpsa(&["resume", short.to_str().unwrap(), "--quiet"]));
    assert!(
        out.contains(&last_eval_printed(&short)) && !out.contains("NaN"),
        "{out}"
    );

    // Below the steps taken: an error naming both numbers.
    let err = fails(rpsa(&[
        "resume",
        short.to_str().unwrap(),
        "--steps",
        "1000",
        "--quiet",
    ]));
    assert!(
        err.contains("1000") && err.contains(&taken.to_string()),
        "{err}"
    );
    assert_eq!(top_key(&short, "steps"), "2000");

    let out = ok(rpsa(&[
        "resume",
        short.to_str().unwrap(),
        "--steps",
        "4000",
        "--quiet",
    ]));
    assert!(out.contains(&last_eval_printed(&short)), "{out}");
    assert_eq!(top_key(&short, "steps"), "4000");
    assert!(last_step(&short, "metrics.jsonl") >= 4000);
    assert!(last_step(&short, "eval.jsonl") >= 4000);
    for f in LOGS {
        assert_eq!(read(&straight, f), read(&short, f), "{f} differs");
    }
}

#[test]
fn a_run_extended_from_a_budget_off_the_eval_grid_keeps_its_end_evaluation() {
    // SAC on Pendulum-v1: one 200-step episode per generation, so a 1500-step
    // budget ends at 1600, between the 1000 and 2000 grid points. The budget
    // is a point of the evaluation grid: an evaluation at exactly 1500 that a
    // run trained straight to 3000 does not make. Training does not see it:
    // metrics are identical.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let run = ["--algo", "sac", "--seed", "1"];
    let straight = t.join("straight");
    ok(train(&straight, &[&run[..], &["--steps", "3000"]].concat()));
    let short = t.join("short");
    ok(train(&short, &[&run[..], &["--steps", "1500"]].concat()));
    assert_eq!(last_step(&short, "metrics.jsonl"), 1600);
    assert_eq!(last_step(&short, "eval.jsonl"), 1500);
    ok(rpsa(&[
        "resume",
        short.to_str().unwrap(),
        "--steps",
        "3000",
        "--quiet",
    ]));
    assert_eq!(
        read(&straight, "metrics.jsonl"),
        read(&short, "metrics.jsonl")
    );
    let s = read(&straight, "eval.jsonl");
    let e = read(&short, "eval.jsonl");
    let extra: Vec<&str> = e.lines().filter(|l| !s.lines().any(|x| x == *l)).collect();
    assert_eq!(extra.len(), 1, "{e}");
    let v: serde_json::Value = serde_json::from_str(extra[0]).unwrap();
    assert_eq!(
        (v["step"].as_f64(), v["grid_step"].as_f64()),
        (Some(1500.0), Some(1500.0)),
        "{v}"
    );
    let without: Vec<&str> = e.lines().filter(|l| *l != extra[0]).collect();
    assert_eq!(without, s.lines().collect::<Vec<_>>());
}

#[test]
fn rpsa_es_goes_through_the_registry() {
    let es = |extra: &[&str]| {
        let mut c = Command::new(BIN);
        c.args([
            "es",
            "--fn",
            "sphere",
            "--dim",
            "20",
            "--seed",
            "3",
            "--max-evals",
            "3000",
            "--no-target",
            "--quiet",
            "--rpsa",
        ]);
        c.args(extra);
        c.output().unwrap()
    };
    let default = ok(es(&[]));
    // --es r1es is the default kind; the JSON summary is the same bytes.
    assert_eq!(ok(es(&["--es", "r1es"])), default);
    assert!(default.contains("\"final_lambda\""), "{default}");
    // A kind's own option: --opt, as the section's key.
    assert_ne!(ok(es(&["--opt", "c_s=0.5"])), default);
    let err = fails(es(&["--es", "cmaes"]));
    assert!(err.contains("cmaes") && err.contains("r1es"), "{err}");
    let err = fails(es(&["--opt", "c_sigma=0.5"]));
    assert!(err.contains("es.r1es") && err.contains("c_sigma"), "{err}");
}

#[test]
fn eval_refuses_zero_episodes() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(
        Command::new(BIN)
            .args(["eval", tmp.path().to_str().unwrap(), "--episodes", "0"])
            .output()
            .unwrap(),
    );
    assert!(err.contains("--episodes") && err.contains("0"), "{err}");
}

/// `--set $'seed=3\nsteps=1000'` is refused, naming the value, and no run
/// directory is made (it used to drop everything after the line break).
#[test]
fn set_refuses_a_value_with_a_line_break() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let err = fails(rpsa(&[
        "train",
        "--algo",
        "r1es",
        "--env",
        "Pendulum-v1",
        "--set",
        "seed=3\nsteps=1000",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(
        err.contains("line break") && err.contains("seed=3"),
        "{err}"
    );
    assert!(!out.exists(), "a run directory was made");
}

/// `rpsa train --algo r1es` on Pendulum-v1 for `steps` with one `--set`,
/// expected to fail with exit status 1; its stderr.
fn r1es_train_fails(steps: &str, set: &str) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let out = Command::new(BIN)
        .args(["train", "--algo", "r1es", "--env", "Pendulum-v1"])
        .args(["--steps", steps, "--set", set, "--quiet", "--out"])
        .arg(tmp.path().join("run"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Sizes beyond the machine's memory are refused before they are allocated,
/// naming the setting and the memory it would take (they aborted the
/// process on a failed allocation, exit 134).
#[test]
fn sizes_beyond_memory_are_named_not_aborted() {
    let err = r1es_train_fails("100", "es.r1es.lambda=1000000000");
    assert!(
        err.contains("es.r1es.lambda = 1000000000") && err.contains("of memory"),
        "{err}"
    );
    let out = rpsa(&["es", "--dim", "10000000000000", "--max-evals", "10"]);
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--dim = 10000000000000") && err.contains("TiB"),
        "{err}"
    );
}

/// The learners' sizes beyond the machine's memory (replay buffer, network
/// widths) and an evaluation's episode count are refused before they are
/// allocated, naming the key and the memory, and leave no run directory (a
/// 10^11-episode evaluation aborted on a failed allocation, exit 134).
#[test]
fn learner_and_evaluation_sizes_beyond_memory_are_named_not_aborted() {
    for (algo, set, named) in [
        (
            "sac",
            "sac.buffer_size=100000000000",
            "sac.buffer_size = 100000000000",
        ),
        (
            "td3",
            "td3.buffer_size=100000000000",
            "td3.buffer_size = 100000000000",
        ),
        (
            "sac",
            "sac.hidden=[65536, 65536]",
            "sac.hidden = [65536, 65536]",
        ),
        (
            "td3",
            "td3.hidden=[65536, 65536]",
            "td3.hidden = [65536, 65536]",
        ),
        (
            "sac",
            "eval.episodes=100000000000",
            "eval.episodes = 100000000000",
        ),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let out = Command::new(BIN)
            .args(["train", "--algo", algo, "--env", "Pendulum-v1"])
            .args(["--steps", "100", "--set", set, "--quiet", "--out"])
            .arg(&run)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{set}: {out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(named) && err.contains("of memory"), "{err}");
        assert!(!run.exists(), "{set}: a run directory was left");
    }
    let out = rpsa(&["eval", "--episodes", "1000000000000", "nowhere"]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--episodes") && err.contains("1..=100000"),
        "{err}"
    );
}

/// A σ0 that puts the candidates beyond an actor's f32 range blames the ES
/// (it blamed SAC in a run without one) and says that no checkpoint exists
/// (it claimed an intact one).
#[test]
fn a_runaway_es_is_blamed_on_the_es_and_no_checkpoint_is_claimed() {
    let err = r1es_train_fails("1000", "es.sigma0=1e150");
    assert!(
        err.contains("ES: candidate 0 of generation 0") && !err.contains("SAC"),
        "{err}"
    );
    assert!(
        err.contains("before its first checkpoint") && !err.contains("intact"),
        "{err}"
    );
}

/// A run paused at its first checkpoint (800 steps: one generation of
/// R1-ES with λ = 4) with `sets`, then resumed; the resumed run must fail
/// with exit status 1. Returns its stderr, after checking that the failure
/// left the checkpoint and the logs byte for byte as the pause wrote them,
/// with no metric logged as `null` after it.
fn resumed_run_fails(algo: &str, sets: &[&str]) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let mut args = vec!["--algo", algo, "--env", "Pendulum-v1", "--steps", "4000"];
    args.extend(["--seed", "0", "--pause-at", "800"]);
    args.extend(["--set", "checkpoint_every_steps=800"]);
    for s in sets {
        args.extend(["--set", s]);
    }
    ok(train(&run, &args));
    let before = snapshot(&run);
    assert!(before.iter().any(|(p, _)| p.ends_with("checkpoint.bin")));
    let out = Command::new(BIN)
        .args(["resume", "--quiet"])
        .arg(&run)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let logs = [
        "checkpoint.bin",
        "metrics.jsonl",
        "eval.jsonl",
        "metrics.csv",
    ];
    let after = snapshot(&run);
    for (p, bytes) in before
        .iter()
        .filter(|(p, _)| logs.iter().any(|l| p.ends_with(l)))
    {
        let now = after.iter().find(|(q, _)| q == p).map(|(_, b)| b);
        assert_eq!(now, Some(bytes), "{} changed", p.display());
    }
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// An ES whose tell leaves σ infinite (d_σ so small that one step-size
/// update overflows) is caught at that tell, naming the ES kind, the
/// quantity and the generation; the checkpoint before it stays as it was.
#[test]
fn a_diverged_es_state_is_caught_after_its_tell() {
    let err = resumed_run_fails("r1es", &["es.r1es.lambda=4", "es.r1es.d_sigma=1e-300"]);
    assert!(
        err.contains("ES r1es: state sigma[0] = inf after the tell of generation 1"),
        "{err}"
    );
    assert!(err.contains("checkpoint is intact"), "{err}");
}

/// `rpsa report --include-partial` over a run whose eval.jsonl holds no
/// evaluation says so (it advised --include-partial although it was given)
/// and writes no empty table (it wrote a malformed one and exited 0).
#[test]
fn report_names_a_run_without_evaluations_and_writes_no_empty_table() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("runs/Pendulum-v1/r1es/seed0");
    let out = train(&run, &["--algo", "r1es", "--steps", "400"]);
    ok(out);
    std::fs::write(run.join("eval.jsonl"), b"").unwrap();
    let dest = tmp.path().join("report");
    let out = rpsa(&[
        "report",
        tmp.path().join("runs").to_str().unwrap(),
        "--include-partial",
        "--out",
        dest.to_str().unwrap(),
    ]);
    let err = fails(out);
    assert!(
        err.contains("has no evaluation") && !err.contains("use --include-partial"),
        "{err}"
    );
    assert!(err.contains("no run to"), "{err}");
    assert!(
        !dest.join("report.md").exists(),
        "an empty table was written"
    );
}

/// `rpsa report --auc-from STEPS` starts the AUC range there (the range
/// column says so); a start at the budget is an error that names the flag,
/// and writes nothing.
#[test]
fn report_auc_from_starts_the_range_later_and_names_a_start_past_the_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("runs/Pendulum-v1/r1es/seed0");
    let out = train(
        &run,
        &[
            "--algo",
            "r1es",
            "--steps",
            "800",
            "--set",
            "eval.every_steps=200",
        ],
    );
    ok(out);
    let report = |from: &str, dest: &Path| {
        rpsa(&[
            "report",
            tmp.path().join("runs").to_str().unwrap(),
            "--auc-from",
            from,
            "--out",
            dest.to_str().unwrap(),
        ])
    };
    let dest = tmp.path().join("later");
    ok(report("400", &dest));
    let md = std::fs::read_to_string(dest.join("report.md")).unwrap();
    assert!(md.contains("| 400–800 |"), "{md}");
    let dest = tmp.path().join("past");
    let err = fails(report("800", &dest));
    assert!(err.contains("--auc-from") && err.contains("800"), "{err}");
    assert!(!dest.join("report.md").exists());
}

/// Every file under `dir` and its bytes, sorted: what "nothing changed" means.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// `rpsa resume DIR` of a run without a checkpoint fails saying so and
/// giving the command that restarts it in place; the run's config.toml.
fn resume_gives_the_restart_command(dir: &Path) -> PathBuf {
    let d = dir.to_str().unwrap();
    let e = fails(rpsa(&["resume", d]));
    let cfg = dir.join("config.toml");
    let hint = format!("rpsa train --config {} --out {d} --restart", cfg.display());
    assert!(
        e.contains("has no checkpoint yet") && e.contains(&hint),
        "{e}"
    );
    cfg
}

/// `--pause-at 0` leaves a run directory without a checkpoint: `resume` says
/// so and gives the command that starts it afresh in place, which ends with
/// the files of a run trained straight.
#[test]
fn a_run_paused_at_step_zero_is_no_dead_end() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, straight) = (tmp.path().join("run"), tmp.path().join("straight"));
    let args = ["--algo", "r1es", "--steps", "1600", "--seed", "2"];
    let out = ok(train(&dir, &[&args[..], &["--pause-at", "0"]].concat()));
    assert!(out.contains("nothing to do"), "{out}");
    assert!(!dir.join("checkpoint.bin").exists());
    let d = dir.to_str().unwrap();
    let cfg = resume_gives_the_restart_command(&dir);
    let cfg = cfg.to_str().unwrap();
    ok(rpsa(&[
        "train",
        "--config",
        cfg,
        "--out",
        d,
        "--restart",
        "--quiet",
    ]));
    ok(train(&straight, &args));
    for f in LOGS {
        assert_eq!(read(&dir, f), read(&straight, f), "{f}");
    }
}

/// A run without a checkpoint is no dead end: `resume` says how to start it
/// afresh, that command restarts it in place with its own config (the files
/// of a run trained straight), and `--restart` refuses, changing nothing, a
/// run that has a checkpoint.
#[test]
fn a_run_without_a_checkpoint_restarts_in_place() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let (dir, straight) = (t.join("run"), t.join("straight"));
    let args = ["--algo", "r1es", "--steps", "2000", "--seed", "3"];
    ok(train(&dir, &args));
    ok(train(&straight, &args));
    std::fs::remove_file(dir.join("checkpoint.bin")).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let d = dir.to_str().unwrap();
    let cfg = resume_gives_the_restart_command(&dir);
    let e = fails(train(&dir, &args));
    assert!(e.contains("already holds a run"), "{e}");
    // The command the message gives.
    ok(rpsa(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        d,
        "--restart",
        "--quiet",
    ]));
    for f in [
        "metrics.jsonl",
        "eval.jsonl",
        "metrics.csv",
        "eval.csv",
        "config.toml",
    ] {
        assert_eq!(read(&dir, f), read(&straight, f), "{f}");
    }
    assert_eq!(read(&dir, "notes.txt"), "mine");
    // Now it has a checkpoint: --restart refuses and leaves every byte.
    let before = snapshot(&dir);
    let e = fails(train(&dir, &[&args[..], &["--restart"]].concat()));
    assert!(
        e.contains("has a checkpoint") && e.contains(&format!("rpsa resume {d}")),
        "{e}"
    );
    assert_eq!(snapshot(&dir), before);
    // --restart names the directory it needs.
    let e = fails(rpsa(&["train", "--restart"]));
    assert!(e.contains("--out"), "{e}");
}

/// `rpsa report` over a run whose eval.jsonl ends in a line cut in half (a
/// killed run, a full disk) warns, naming the file and the seeds its group
/// keeps, and uses the complete lines before it; a bad line in the middle
/// is an error naming the file and the line.
#[test]
fn report_warns_of_a_cut_last_line_and_names_a_bad_middle_line() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    for seed in ["0", "1"] {
        let run = runs.join(format!("Pendulum-v1/r1es/seed{seed}"));
        ok(train(
            &run,
            &["--algo", "r1es", "--steps", "1500", "--seed", seed],
        ));
    }
    let cut = runs.join("Pendulum-v1/r1es/seed1/eval.jsonl");
    let whole = std::fs::read_to_string(&cut).unwrap();
    let lines: Vec<&str> = whole.lines().collect();
    assert!(lines.len() >= 2, "{whole}");
    let last = lines[lines.len() - 1];
    let kept = lines[..lines.len() - 1].join("\n");
    std::fs::write(&cut, format!("{kept}\n{}", &last[..last.len() / 2])).unwrap();
    // `rpsa report` and `rpsa plot` read runs alike.
    let run_cmd = |cmd: &str, partial: bool| {
        let dest = tmp.path().join(format!("{cmd}{partial}"));
        let mut args = vec![
            cmd.to_string(),
            runs.display().to_string(),
            "--out".into(),
            dest.display().to_string(),
        ];
        if partial {
            args.push("--include-partial".into());
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        (rpsa(&args), dest)
    };
    for (cmd, written) in [("report", "report.md"), ("plot", "figure2.png")] {
        for (partial, seeds) in [(false, 1), (true, 2)] {
            let (out, dest) = run_cmd(cmd, partial);
            let err = String::from_utf8_lossy(&out.stderr).into_owned();
            ok(out);
            let warning = format!(
                "warning: {} ends in a cut line {}",
                cut.display(),
                lines.len()
            );
            assert!(err.contains(&warning), "{cmd}: {err}");
            assert!(
                err.contains(&format!("r1es on Pendulum-v1 keeps {seeds} seed(s)")),
                "{cmd}: {err}"
            );
            assert!(dest.join(written).exists(), "{cmd}: {err}");
        }
    }
    std::fs::write(&cut, format!("{}\nnot json\n{last}\n", lines[0])).unwrap();
    for cmd in ["report", "plot"] {
        let err = fails(run_cmd(cmd, true).0);
        assert!(
            err.contains(&cut.display().to_string()) && err.contains("line 2"),
            "{cmd}: {err}"
        );
    }
}
