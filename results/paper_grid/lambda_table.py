#!/usr/bin/env python3
"""RPSA's own evidence (issue #13): per task, where the population size lambda grew, by how
much, and whether the return followed. RPSA-RL and R1-ES-RL share their seeds: a pair of runs
with the same seed is the same computation until RPSA first changes lambda, so the per-seed
difference (rpsa-rl minus r1es-rl) isolates RPSA's effect.

Per task, up to step S (default 100000; every run must have reached it):
- gens: RPSA-RL's generations that ended at or before S (mean over seeds);
- lambda at S: the population size of the last generation at or before S (mean, min-max over seeds);
- max lambda: the largest population size by S (mean, max over seeds);
- grew: the share of RPSA-RL's generations (all seeds) that ran with lambda > lambda0;
- first change: the step of the first generation with lambda != lambda0 (median over the seeds where
  it changed; "never" if it did not);
- sigma at S: the step size, RPSA-RL and R1-ES-RL (mean over seeds);
- paired differences at S of the ES mean's test return (eval/es_mean) and of the reported return
  (eval/return), mean over seeds, with the number of seeds where RPSA-RL is ahead / behind / equal;
- r: Pearson's correlation over seeds between RPSA-RL's mean lambda over its generations and the
  paired difference of the ES mean's return (n/a when lambda never moved or n < 3).
  python3 results/paper_grid/lambda_table.py [--steps S] [--envs A,B] [runs dir] > results/paper_grid/lambda.md"""
import argparse
import json
import math
import os
import statistics

TASKS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Swimmer-v5", "Reacher-v5"]
SEEDS = range(5)
LAMBDA0 = 10.0


def load(path):
    rows = []
    if os.path.exists(path):
        for line in open(path):
            if line.endswith("\n") and line.strip():
                rows.append(json.loads(line))
    return rows


def at(records, s, key):
    """The value of `key` in the last record with step <= s (None if none)."""
    v = None
    for r in records:
        if r["step"] <= s and r.get(key) is not None:
            v = r[key]
    return v


def eval_at(evals, s, key):
    for r in evals:
        if r["grid_step"] == s:
            return r.get(key)
    return None


def pearson(xs, ys):
    if len(xs) < 3:
        return None
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    syy = sum((y - my) ** 2 for y in ys)
    if sxx == 0 or syy == 0:
        return None
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / math.sqrt(sxx * syy)


def signed(x, nd=0):
    return "n/a" if x is None else f"{x:+.{nd}f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="?", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "runs"))
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--envs", default=None, help="comma-separated tasks; default: all six")
    a = ap.parse_args()
    tasks = a.envs.split(",") if a.envs else TASKS
    s = a.steps
    print(f"RPSA-RL's population size and step size by step {s}, against R1-ES-RL (lambda fixed at "
          f"{LAMBDA0:.0f}), seeds {SEEDS.start}-{SEEDS.stop - 1}. Paired differences are rpsa-rl minus "
          f"r1es-rl of the same seed; `+/-/=`: seeds ahead / behind / equal.\n")
    print("| task | gens | lambda at S | max lambda | grew | first change | sigma at S (rpsa-rl / r1es-rl) "
          "| paired Δ ES mean (+/-/=) | paired Δ reported (+/-/=) | r(mean lambda, Δ ES mean) |")
    print("|---|---:|---|---|---:|---:|---|---|---|---:|")
    missing = []
    for task in tasks:
        gens, lam_s, lam_max, grew, total, first, mean_lam = [], [], [], 0, 0, [], []
        sig_p, sig_r, d_es, d_rep = [], [], [], []
        for seed in SEEDS:
            dp = os.path.join(a.runs, task, "rpsa-rl", f"seed{seed}")
            dr = os.path.join(a.runs, task, "r1es-rl", f"seed{seed}")
            mp, mr = load(os.path.join(dp, "metrics.jsonl")), load(os.path.join(dr, "metrics.jsonl"))
            ep, er = load(os.path.join(dp, "eval.jsonl")), load(os.path.join(dr, "eval.jsonl"))
            es_p, es_r = eval_at(ep, s, "eval/es_mean"), eval_at(er, s, "eval/es_mean")
            rp, rr = eval_at(ep, s, "eval/return"), eval_at(er, s, "eval/return")
            if None in (es_p, es_r, rp, rr):
                missing.append(f"{task} seed{seed}")
                continue
            g = [r for r in mp if r["step"] <= s and r.get("es/lambda") is not None]
            lams = [r["es/lambda"] for r in g]
            gens.append(len(g))
            lam_s.append(lams[-1])
            lam_max.append(max(lams))
            grew += sum(1 for x in lams if x > LAMBDA0)
            total += len(lams)
            ch = [r["step"] for r in g if r["es/lambda"] != LAMBDA0]
            if ch:
                first.append(ch[0])
            mean_lam.append(statistics.fmean(lams))
            sig_p.append(at(mp, s, "es/sigma"))
            sig_r.append(at(mr, s, "es/sigma"))
            d_es.append(es_p - es_r)
            d_rep.append(rp - rr)
        if not gens:
            print(f"| {task} | – | – | – | – | – | – | – | – | – |")
            continue

        def count(ds):
            return f"{sum(d > 0 for d in ds)}/{sum(d < 0 for d in ds)}/{sum(d == 0 for d in ds)}"

        r = pearson(mean_lam, d_es)
        first_s = f"{statistics.median(first):.0f} ({len(first)} of {len(gens)})" if first else "never"
        print(f"| {task} | {statistics.fmean(gens):.1f} | {statistics.fmean(lam_s):.1f} "
              f"({min(lam_s):.0f}-{max(lam_s):.0f}) | {statistics.fmean(lam_max):.1f} (max {max(lam_max):.0f}) "
              f"| {100 * grew / total:.0f}% | {first_s} "
              f"| {statistics.fmean(sig_p):.3g} / {statistics.fmean(sig_r):.3g} "
              f"| {signed(statistics.fmean(d_es), 1)} ({count(d_es)}) "
              f"| {signed(statistics.fmean(d_rep), 1)} ({count(d_rep)}) "
              f"| {'n/a' if r is None else f'{r:+.2f}'} |")
    if missing:
        print(f"\nNot yet at step {s} (left out): {', '.join(missing)}.")


if __name__ == "__main__":
    main()
