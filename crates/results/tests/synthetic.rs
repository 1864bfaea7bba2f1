//! Synthetic run directories (hand-written config.toml / eval.jsonl /
//! metrics.jsonl / timing.jsonl) through loading, curves, report and plots.

use std::path::Path;

use approx::assert_relative_eq;
use rpsa_results::{Band, Policy, RunData, build_curves, load_runs, plot, report};

fn write_run(
    dir: &Path,
    algo: &str,
    env: &str,
    seed: u64,
    steps: u64,
    evals: &[(u64, u64, f64)],
    checkpoint: bool,
) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("config.toml"),
        format!("algo = \"{algo}\"\nenv = \"{env}\"\nsteps = {steps}\nseed = {seed}\nthreads = 1\n\n[eval]\nevery_steps = 100\n"),
    )
    .unwrap();
    let mut ev = String::new();
    let mut me = String::new();
    let mut ti = String::new();
    for (i, &(step, grid, ret)) in evals.iter().enumerate() {
        ev.push_str(&format!(
            "{{\"step\":{step},\"grid_step\":{grid},\"eval/return\":{ret},\"eval/return_std\":1.0,\"eval/sac\":{ret}}}\n"
        ));
        me.push_str(&format!(
            "{{\"step\":{step},\"generation\":{i},\"es/lambda\":10}}\n"
        ));
        ti.push_str(&format!(
            "{{\"step\":{step},\"time/wall_s\":{}}}\n",
            step as f64 / 50.0
        ));
    }
    std::fs::write(dir.join("eval.jsonl"), ev).unwrap();
    std::fs::write(dir.join("metrics.jsonl"), me).unwrap();
    std::fs::write(dir.join("timing.jsonl"), ti).unwrap();
    if checkpoint {
        std::fs::write(dir.join("checkpoint.bin"), b"x").unwrap();
    }
}

/// Two tasks × two algorithms × three seeds; the seeds differ by a constant offset.
fn grid(root: &Path) {
    for env in ["Hopper-v5", "Pendulum-v1"] {
        for (algo, slope) in [("sac", 1.0), ("rpsa-rl", 2.0)] {
            for seed in 0..3u64 {
                let off = seed as f64;
                let evals: Vec<(u64, u64, f64)> = [0u64, 100, 200, 300]
                    .iter()
                    .map(|&g| (g + 3, g, slope * g as f64 + off))
                    .collect();
                write_run(
                    &root.join(env).join(algo).join(format!("seed{seed}")),
                    algo,
                    env,
                    seed,
                    300,
                    &evals,
                    true,
                );
            }
        }
    }
}

#[test]
fn load_group_report_and_plot() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("runs");
    grid(&root);
    // An unfinished run is left out unless asked for.
    write_run(
        &root.join("Hopper-v5/sac/seed9"),
        "sac",
        "Hopper-v5",
        9,
        300,
        &[(3, 0, 0.0), (103, 100, 1.0)],
        true,
    );
    let (runs, dropped) = load_runs(std::slice::from_ref(&root), false).unwrap();
    assert_eq!(runs.len(), 12);
    assert_eq!(dropped.len(), 1);
    assert_eq!(dropped[0].seed, 9);
    let (all, _) = load_runs(std::slice::from_ref(&root), true).unwrap();
    assert_eq!(all.len(), 13);

    let envs = build_curves(&runs, Band::Std).unwrap();
    assert_eq!(envs.len(), 2);
    assert_eq!(envs[0].env, "Hopper-v5"); // paper order before others
    assert_eq!(envs[0].range, (0.0, 300.0));
    assert_eq!(envs[0].curves[0].grid, vec![0.0, 100.0, 200.0, 300.0]);
    let sac = envs[0].curve("sac").unwrap();
    assert_eq!(sac.mean, vec![1.0, 101.0, 201.0, 301.0]);
    assert_relative_eq!(sac.hi[0] - sac.mean[0], 1.0); // std of {0, 1, 2}

    let rows = report::rows(&envs);
    let r = rows
        .iter()
        .find(|r| r.env == "Hopper-v5" && r.algo == "rpsa-rl")
        .unwrap();
    assert_relative_eq!(r.final_return.mean, 601.0);
    assert_relative_eq!(r.final_return.std, 1.0);
    // AUC: a line 2g + off over [0, 300] has mean value 300 + off.
    assert_relative_eq!(r.auc.mean, 301.0);
    let w = r.final_return.vs_sac.unwrap();
    // Equal variances (1) and n = 3: t = 300 / sqrt(2/3), df = 4.
    assert_relative_eq!(w.t, 300.0 / (2.0f64 / 3.0).sqrt(), epsilon = 1e-9);
    assert_relative_eq!(w.df, 4.0, epsilon = 1e-9);
    assert!(w.p < 1e-6);
    assert_eq!(r.final_return.mark(), " *↑");
    let s = rows.iter().find(|r| r.algo == "sac").unwrap();
    assert!(s.final_return.vs_sac.is_none());

    let out = tmp.path().join("out");
    let rep = report::Report::new(&envs, std::slice::from_ref(&root), &[]);
    let files = rep.write(&out).unwrap();
    let md = std::fs::read_to_string(&files[0]).unwrap();
    // Seeds 600, 601, 602: every bootstrap mean lies in [600, 602].
    let (lo, hi) = r.final_return.ci95;
    assert!((600.0..=601.0).contains(&lo) && (601.0..=602.0).contains(&hi) && lo < hi);
    assert!(
        md.contains("| Hopper-v5 | 300 |")
            && md.contains("601 ± 1.00 [")
            && md.contains("(n=3) *↑")
            && md.contains("Welch")
            && md.contains("### RPSA-RL beats SAC"),
        "{md}"
    );
    let csv = std::fs::read_to_string(&files[1]).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * 2);
    assert!(
        csv.contains("Hopper-v5,rpsa-rl,final,3,0;1;2,0.0,300.0,601.0,1.0,"),
        "{csv}"
    );
    // tests.csv: the claim against SAC on both tasks and both statistics; no
    // R1-ES-RL here, so the other claim is untested.
    let tests = std::fs::read_to_string(&files[2]).unwrap();
    assert_eq!(tests.lines().count(), 1 + 2 * 2, "{tests}");
    assert!(
        tests
            .lines()
            .skip(1)
            .all(|l| l.starts_with("rpsa-rl,sac,") && l.contains(",supported,")),
        "{tests}"
    );
    assert!(
        md.contains("Not tested: the runs lack one of the two algorithms."),
        "{md}"
    );
    // aggregates.csv: the claim against SAC pooled over the two tasks, once
    // per statistic; RPSA-RL wins every seed pair on both.
    let agg = std::fs::read_to_string(&files[3]).unwrap();
    assert!(files[3].ends_with("aggregates.csv"));
    assert_eq!(agg.lines().count(), 1 + 2, "{agg}");
    assert!(
        agg.lines().skip(1).all(|l| l.starts_with("rpsa-rl,sac,")
            && l.contains(",true,2,")
            && l.ends_with(",1.0,1.0,1.0,supported")),
        "{agg}"
    );

    for band in [
        Band::Std,
        Band::Ci95 {
            resamples: 200,
            seed: 1,
        },
    ] {
        let envs = build_curves(&runs, band).unwrap();
        let written = plot::figure2(&envs, band, &out).unwrap();
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        for n in [
            "figure2.png",
            "figure2.svg",
            "Hopper-v5.png",
            "Hopper-v5.svg",
            "Pendulum-v1.png",
            "Pendulum-v1.svg",
        ] {
            assert!(names.contains(&n.to_string()), "{names:?}");
        }
        for p in &written {
            assert!(
                std::fs::metadata(p).unwrap().len() > 1000,
                "{} is too small",
                p.display()
            );
        }
        let svg = std::fs::read_to_string(out.join("figure2.svg")).unwrap();
        assert!(
            svg.contains("environment steps")
                && svg.contains("evaluation return")
                && svg.contains("rpsa-rl (n=3)")
        );
        assert!(svg.contains(&band.label(3)[..4]));
    }
}

#[test]
fn bad_files_name_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("r");
    write_run(
        &d,
        "sac",
        "Hopper-v5",
        0,
        100,
        &[(0, 0, 1.0), (100, 100, 2.0)],
        true,
    );
    std::fs::write(
        d.join("eval.jsonl"),
        "{\"step\": 0, \"eval/return\": 1}\n{\"step\": 1}\n",
    )
    .unwrap();
    let e = RunData::load(&d).unwrap_err().to_string();
    assert!(
        e.contains("eval.jsonl") && e.contains("line 2") && e.contains("eval/return"),
        "{e}"
    );
    std::fs::write(d.join("config.toml"), "algo = 3\n").unwrap();
    let e = RunData::load(&d).unwrap_err().to_string();
    assert!(e.contains("config.toml") && e.contains("algo"), "{e}");
    std::fs::write(d.join("config.toml"), "algo = [\n").unwrap();
    assert!(
        RunData::load(&d)
            .unwrap_err()
            .to_string()
            .contains("config.toml")
    );
    let e = load_runs(&[tmp.path().join("nope")], false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope"), "{e}");
    let e = load_runs(
        &[tmp.path().join("r").join("..").join("r").join("missing")],
        false,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("missing"), "{e}");
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert!(
        load_runs(&[empty], false)
            .unwrap_err()
            .to_string()
            .contains("no run directories")
    );
}

#[test]
fn metric_curves_and_policies_come_from_their_keys() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("runs");
    let evals = [(0, 0, 1.0), (100, 100, 2.0), (200, 200, 3.0)];
    write_run(
        &root.join("a"),
        "rpsa-rl",
        "Hopper-v5",
        0,
        200,
        &evals,
        true,
    );
    // es/lambda from metrics.jsonl: one point per generation, at its step.
    let r = RunData::load_metric(&root.join("a"), "es/lambda")
        .unwrap()
        .unwrap();
    assert_eq!(
        r.evals.iter().map(|e| e.step).collect::<Vec<_>>(),
        vec![0, 100, 200]
    );
    assert!(
        r.evals
            .iter()
            .all(|e| e.ret == 10.0 && e.step == e.grid_step)
    );
    // A key no record has: no curve, not an error.
    assert!(
        RunData::load_metric(&root.join("a"), "es/nope")
            .unwrap()
            .is_none()
    );
    // The SAC actor's test returns; no ES mean in this run's records.
    let sac = RunData::load_policy(&root.join("a"), Policy::Sac)
        .unwrap()
        .unwrap();
    assert_eq!(sac.evals[2].ret, 3.0);
    assert!(
        RunData::load_policy(&root.join("a"), Policy::EsMean)
            .unwrap()
            .is_none()
    );
    assert!(
        Policy::parse("best")
            .unwrap_err()
            .to_string()
            .contains("es_mean")
    );
    // Steps that do not increase are an error naming the file.
    std::fs::write(
        root.join("a/metrics.jsonl"),
        "{\"step\":100,\"es/lambda\":10}\n{\"step\":100,\"es/lambda\":11}\n",
    )
    .unwrap();
    let e = RunData::load_metric(&root.join("a"), "es/lambda")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("metrics.jsonl") && e.contains("does not increase"),
        "{e}"
    );
}

#[test]
fn reference_rows_take_their_label_and_are_tested_against() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("runs");
    grid(&root);
    let refs_root = tmp.path().join("sb3");
    for seed in 0..3u64 {
        let evals: Vec<(u64, u64, f64)> = [0u64, 100, 200, 300]
            .iter()
            .map(|&g| (g, g, 3.0 * g as f64 + seed as f64))
            .collect();
        write_run(
            &refs_root.join(format!("Hopper-v5/sac/seed{seed}")),
            "sac",
            "Hopper-v5",
            seed,
            300,
            &evals,
            false,
        );
    }
    let spec = format!("sac-sb3={}", refs_root.display());
    let reference = rpsa_results::parse_reference(&spec).unwrap();
    let (runs, _) = rpsa_results::load_runs_with_references(
        std::slice::from_ref(&root),
        std::slice::from_ref(&reference),
        false,
        None,
        Policy::Reported,
    )
    .unwrap();
    assert_eq!(runs.len(), 12 + 3);
    assert_eq!(runs.iter().filter(|r| r.algo == "sac-sb3").count(), 3);
    let envs = build_curves(&runs, Band::Std).unwrap();
    let rep = report::Report::new(&envs, std::slice::from_ref(&root), &[reference]);
    let md = rep.markdown();
    assert!(
        md.contains("| rpsa-rl | sac | sac-sb3 |") && md.contains("`sac-sb3` = `"),
        "{md}"
    );
    // RPSA-RL and SAC against the reference, on Hopper only.
    let against: Vec<(&str, &str)> = rep
        .comparisons
        .iter()
        .filter(|c| c.against == "sac-sb3" && c.metric == report::Metric::Final)
        .map(|c| (c.algo.as_str(), c.env.as_str()))
        .collect();
    assert_eq!(
        against,
        vec![("rpsa-rl", "Hopper-v5"), ("sac", "Hopper-v5")]
    );
    let sac = rep
        .comparisons
        .iter()
        .find(|c| c.algo == "sac" && c.against == "sac-sb3" && c.metric == report::Metric::Final)
        .unwrap();
    assert_relative_eq!(sac.diff, 301.0 - 901.0);
    assert!(!sac.claim);

    for bad in ["sac=x", "nolabel", "=x", "a b=x", "lbl="] {
        let e = rpsa_results::parse_reference(bad).unwrap_err().to_string();
        assert!(
            e.contains("--reference") && e.contains("LABEL=DIR"),
            "{bad}: {e}"
        );
    }
}
