#!/usr/bin/env python3
"""The injection ablation (REPORT.md 4.5): RPSA-RL with the paper's plain replacement of the worst
candidate by the SAC actor (`es.r1es.clip_injection = false`, runs/plain/) against the paper grid's
clipped rpsa-rl runs (results/paper_grid/runs/<task>/rpsa-rl/seed{0,1,2}), Hopper-v5 and
Walker2d-v5, 100k steps.

  python3 results/injection_ablation/compare.py [--plain results/injection_ablation/runs/plain]
          [--clipped results/paper_grid/runs] [--steps 100000] [--out results/injection_ablation/report.md]

A task is compared when at least 2 of its plain runs are finished (an evaluation at step >= 100000).
Per run, as crates/results does (`RunData::cut_at`, `report_grid`, `stats::trapezoid_mean`):
- *final*: the evaluation standing for grid step 100000;
- *AUC*: the trapezoid mean over 0-100k of the curve interpolated linearly at the union of all the
  task's runs' grid steps (the 5k grid), held at its end values;
for the reported policy (`eval/return`) and the ES mean (`eval/es_mean`). Tests: paired by seed
(the plain and clipped runs of a seed are the same computation until the first injection whose step
the clip shortens) and Welch, both t tests with the t distribution from the regularised incomplete
beta (results/noise_study/analyse.py). Also, from metrics.jsonl (generations ending by 100k): how often
the injected SAC actor was the best candidate (`charts/injected_return` = `es/best_f`),
`es/inject_clip`, σ and λ. Standard library only.
"""
import argparse
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "noise_study"))
import analyse as A  # noqa: E402  (statistics and the jsonl reader)

TASKS = ["Hopper-v5", "Walker2d-v5"]
SEEDS = [0, 1, 2]
COMMAND = "`python3 results/injection_ablation/compare.py`"


def load(d, steps):
    ev = A.load_jsonl(os.path.join(d, "eval.jsonl")) if os.path.isfile(os.path.join(d, "eval.jsonl")) else []
    for e in ev:
        e.setdefault("grid_step", e["step"])
    # RunData::cut_at(steps)
    keep = [e for e in ev if e["grid_step"] <= steps]
    if keep and keep[-1]["step"] < steps and len(ev) > len(keep):
        keep.append(dict(ev[len(keep)], grid_step=steps))
    done = bool(keep) and keep[-1]["step"] >= steps
    m = [r for r in A.load_jsonl(os.path.join(d, "metrics.jsonl")) if r.get("es/lambda") is not None
         and r["step"] <= steps] if os.path.isfile(os.path.join(d, "metrics.jsonl")) else []
    return {"dir": d, "evals": keep, "done": done, "last": ev[-1]["step"] if ev else 0, "m": m}


def interp(xs, ys, x):
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = next(k for k in range(len(xs)) if xs[k] > x)
    x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


def trapezoid_mean(xs, ys):
    if len(xs) == 1:
        return ys[0]
    return sum(0.5 * (ys[i] + ys[i - 1]) * (xs[i] - xs[i - 1]) for i in range(1, len(xs))) / (xs[-1] - xs[0])


def report_points(runs, steps):
    hi = min(steps if r["done"] else min(r["evals"][-1]["grid_step"], steps) for r in runs)
    lo = min(max(r["evals"][0]["grid_step"] for r in runs), hi)
    pts = {g for r in runs for g in (e["grid_step"] for e in r["evals"]) if lo < g < hi} | {lo, hi}
    return sorted(pts)


def auc(r, key, pts):
    xs = [e["grid_step"] for e in r["evals"]]
    ys = [e[key] for e in r["evals"]]
    return trapezoid_mean(pts, [interp(xs, ys, p) for p in pts])


def at_step(m, key, s, done=True):
    """The value of `key` of the last generation ending at or before step s (NaN past the end of
    an unfinished run)."""
    if not done and m and s > m[-1]["step"]:
        return float("nan")
    v = [r[key] for r in m if r["step"] <= s and r.get(key) is not None]
    return v[-1] if v else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plain", default="results/injection_ablation/runs/plain")
    ap.add_argument("--clipped", default="results/paper_grid/runs")
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--out", default="results/injection_ablation/report.md")
    a = ap.parse_args()
    fmt, fp, ms = A.fmt, A.fp, A.ms

    L = []
    w = L.append
    w("# Injection ablation: plain replacement against the clipped step\n")
    w(f"Made by {COMMAND} (defaults: `--plain results/injection_ablation/runs/plain --clipped "
      f"results/paper_grid/runs --steps {a.steps}`). *plain*: rpsa-rl with `es.r1es.clip_injection = false` "
      "(`configs/experiments/injection_ablation.toml`: the SAC actor replaces the worst candidate as it "
      "is, Algorithm 1 line 29); *clipped*: the paper grid's rpsa-rl runs (the injected step scaled down "
      "to Mahalanobis norm √n + 2n/(n + 2)), same seeds, everything else the same. The clipped runs were "
      "made on an AVX2 machine, the plain ones on AVX-512 (`meta.json`): SAC's bits differ across "
      "instruction sets, its statistics do not, so the pairing by seed shares m0 and the first "
      "generations but not SAC's exact trajectory.\n")

    status = []
    data = {}
    for task in TASKS:
        for s in SEEDS:
            pd = os.path.join(a.plain, task, "rpsa-rl", f"seed{s}")
            cd = os.path.join(a.clipped, task, "rpsa-rl", f"seed{s}")
            p = load(pd, a.steps) if os.path.isdir(pd) else None
            c = load(cd, a.steps) if os.path.isdir(cd) else None
            data[(task, s)] = (p, c)
            if p is None:
                status.append(f"{task} seed {s}: plain not started")
            elif not p["done"]:
                status.append(f"{task} seed {s}: plain at {p['last']:.0f} steps (not finished)")
            if c is None or not c["done"]:
                status.append(f"{task} seed {s}: clipped run missing or unfinished")
    w("**Runs.** " + ("; ".join(status) + "." if status else f"All 6 plain runs reached {a.steps} steps.") + "\n")

    w("## Returns\n")
    w(f"{COMMAND}. Mean ± sd over the seeds in *seeds* (those with a finished plain run; the clipped "
      "column uses the same seeds); *Δ*: plain − clipped, mean of the per-seed differences; *p pair*: "
      "paired t over seeds; *p pair Holm*: Holm over the tasks compared; *p W*: Welch. *reported*: `eval/return`, the policy the hybrid reports (the "
      "better of ES mean and SAC actor on the selection episodes); *ES mean*: `eval/es_mean`.\n")
    w("| task | seeds | policy | measure | clipped | plain | Δ | per-seed Δ | p pair | p pair Holm | p W |")
    w("|---|---|---|---|---|---|---:|---|---:|---:|---:|")
    summary = []
    compared = []
    for task in TASKS:
        ss = [s for s in SEEDS if data[(task, s)][0] and data[(task, s)][0]["done"]
              and data[(task, s)][1] and data[(task, s)][1]["done"]]
        if len(ss) < 2:
            continue
        compared.append((task, ss))
        runs = [data[(task, s)][k] for s in ss for k in (0, 1)]
        pts = report_points(runs, a.steps)
        for key, pol in [("eval/return", "reported"), ("eval/es_mean", "ES mean")]:
            for meas in ["final", "AUC"]:
                def val(r):
                    return r["evals"][-1][key] if meas == "final" else auc(r, key, pts)
                cl = [val(data[(task, s)][1]) for s in ss]
                pl = [val(data[(task, s)][0]) for s in ss]
                ds = [x - y for x, y in zip(pl, cl)]
                _, _, _, pp = A.one_sample(ds)
                _, _, _, pw = A.welch(pl, cl)
                summary.append((task, pol, meas, cl, pl, ds, pp, pw, ss))
    # Holm over the tasks compared, per policy and measure (on the paired p)
    holm_of = {}
    for pol in ["reported", "ES mean"]:
        for meas in ["final", "AUC"]:
            rows = [x for x in summary if x[1] == pol and x[2] == meas]
            for x, h in zip(rows, A.holm([x[6] for x in rows])):
                holm_of[(x[0], pol, meas)] = h
    summary = [x + (holm_of[(x[0], x[1], x[2])],) for x in summary]
    for task, pol, meas, cl, pl, ds, pp, pw, ss, h in sorted(summary, key=lambda x: TASKS.index(x[0])):
        w(f"| {task} | {','.join(map(str, ss))} | {pol} | {meas} | {ms(cl)} | {ms(pl)} "
          f"| {fmt(statistics.fmean(ds))} | {', '.join(fmt(d) for d in ds)} | {fp(pp)} | {fp(h)} | {fp(pw)} |")
    if not compared:
        w("No task has 2 finished plain runs yet.\n")
    w("")
    fin = [(t, s_, k) for t, ss in compared for s_ in ss for k in (0, 1)]
    es_rep = sum(1 for t, s_, k in fin if not data[(t, s_)][k]["evals"][-1].get("eval/chose_sac"))
    w(f"At {a.steps // 1000}k the reported policy is the ES mean in {es_rep} of the {len(fin)} runs compared.\n")

    w("## Mechanism, per run\n")
    w(f"{COMMAND}, from metrics.jsonl (generations ending by {a.steps // 1000}k). *gens*: generations; "
      "*SAC best*: generations in which the injected SAC actor had the best fitness of the population "
      "(`charts/injected_return` = `es/best_f`), count and share; *clip, first 3 / last 5*: median "
      "`es/inject_clip` (1 = the actor's step put in whole; always 1 for plain); *σ at 25k/50k/100k*, "
      "*λ at 100k*: of the last generation ending by then; *SAC reported*: evaluations (of those up to "
      "100k) in which the reported policy was the SAC actor (`eval/chose_sac`); *SAC best at step*: the "
      "generations' last steps where the SAC actor was the best candidate, with its return.\n")
    w("| task | seed | rule | gens | SAC best | clip, first 3 | clip, last 5 | σ at 25k | σ at 50k | σ at 100k "
      "| λ at 100k | SAC reported | SAC best at step (its return) |")
    w("|---|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---|---|")
    mech = {}
    for task in TASKS:
        for s in SEEDS:
            for k, rule in [(1, "clipped"), (0, "plain")]:
                r = data[(task, s)][k]
                if r is None or not r["m"]:
                    continue
                m = r["m"]
                bests = [g for g in m if g.get("charts/injected_return") is not None
                         and g["charts/injected_return"] >= g["es/best_f"] - 1e-9 * max(1.0, abs(g["es/best_f"]))]
                best = len(bests)
                where = ", ".join(f"{g['step'] / 1000:.1f}k ({g['charts/injected_return']:.0f})" for g in bests)
                inj = sum(1 for g in m if g.get("charts/injected_return") is not None)
                clip = [g["es/inject_clip"] for g in m if g.get("es/inject_clip") is not None]
                ch = [e.get("eval/chose_sac") for e in r["evals"] if e.get("eval/chose_sac") is not None]
                mech[(task, s, rule)] = (best, inj)
                tag = "" if r["done"] else f" (to {m[-1]['step']:.0f})"
                dn = r["done"]
                sg = [at_step(m, "es/sigma", st, dn) for st in (25000, 50000, a.steps)]
                lam = at_step(m, "es/lambda", a.steps, dn)
                w(f"| {task} | {s} | {rule}{tag} | {len(m)} | {best}/{inj} ({100 * best / max(inj, 1):.0f}%) "
                  f"| {statistics.median(clip[:3]):.2g} | {statistics.median(clip[-5:]):.2g} "
                  f"| {' | '.join(f'{x:.2e}' if x == x else '–' for x in sg)} | {fmt(lam, 0)} "
                  f"| {int(sum(ch))}/{len(ch)} | {where} |")
    w("")
    w("σ per generation (es/sigma; *clip*: es/inject_clip), clipped against plain, at the generations "
      "ending nearest to each 10k:\n")
    w("| task | seed | rule | " + " | ".join(f"{k}k" for k in range(10, a.steps // 1000 + 1, 10)) + " |")
    w("|---|---:|---|" + "---:|" * (a.steps // 10000) + "")
    for task in TASKS:
        for s in SEEDS:
            for k, rule in [(1, "clipped"), (0, "plain")]:
                r = data[(task, s)][k]
                if r is None or not r["m"]:
                    continue
                cells = []
                for st in range(10000, a.steps + 1, 10000):
                    sg = at_step(r["m"], "es/sigma", st, r["done"])
                    cp = at_step(r["m"], "es/inject_clip", st, r["done"])
                    cells.append(f"{sg:.1e} ({cp:.2g})" if sg == sg else "–")
                w(f"| {task} | {s} | {rule} | " + " | ".join(cells) + " |")
    w("")
    text = "\n".join(L) + "\n"
    open(a.out, "w").write(text)
    sys.stderr.write(f"wrote {a.out}\n")


if __name__ == "__main__":
    main()
