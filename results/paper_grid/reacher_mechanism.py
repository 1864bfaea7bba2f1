#!/usr/bin/env python3
"""Reacher-v5, RPSA-RL against R1-ES-RL: what the logs say about why RPSA-RL's reported return
is behind (REPORT.md, "RPSA's mechanism").

Per algorithm and seed, from each run's metrics.jsonl (one record per generation) and eval.jsonl:
- gens: generations whose last step lies at or before S (the ones the evaluation labelled S sees);
  a generation running at S is not counted;
- injected: how many of those generations put the SAC actor into the ES (es/injected);
- SAC share: the SAC actor's own stochastic episodes (charts/sac_length, one a generation) as a share
  of the S transitions in the buffer (the buffer holds the whole run); in brackets with the injected
  actor's deterministic fitness episode added (it goes into the buffer too);
- sigma: es/sigma of the last generation at or before S, and its ln-decay per generation,
  (ln sigma0 - ln sigma_S) / (gens - 1), sigma0 = the first generation's sigma;
- lambda at S; chose SAC: eval/chose_sac of the evaluation labelled S (1 = the SAC actor reported);
- ES mean, SAC actor, reported: eval/es_mean, eval/sac, eval/return at S (10 test episodes).

  python3 results/paper_grid/reacher_mechanism.py [--steps 100000,200000] [RUNS] \
      > results/paper_grid/reacher_mechanism.md
RUNS defaults to results/paper_grid/runs. Standard library only."""
import argparse
import json
import math
import os
import statistics

ALGOS = ["rpsa-rl", "r1es-rl"]
SEEDS = range(5)
ENV = "Reacher-v5"


def load(path):
    rows = []
    for line in open(path):
        if line.endswith("\n") and line.strip():
            rows.append(json.loads(line))
    return rows


def run_at(d, s):
    m = load(os.path.join(d, "metrics.jsonl"))
    e = load(os.path.join(d, "eval.jsonl"))
    g = [r for r in m if r["step"] <= s and r.get("es/sigma") is not None]
    ev = [r for r in e if r["grid_step"] == s]
    if not g or not ev:
        return None
    ev = ev[-1]
    sac_steps = sum(r.get("charts/sac_length") or 0 for r in g)
    inj = sum(1 for r in g if (r.get("es/injected") or 0) > 0)
    # The injected actor's deterministic episode has the same length as a Reacher episode (50).
    inj_steps = sum(50 for r in g if (r.get("es/injected") or 0) > 0) if ENV == "Reacher-v5" else 0
    sig0, sig = g[0]["es/sigma"], g[-1]["es/sigma"]
    return {
        "gens": len(g),
        "injected": inj,
        "sac_share": sac_steps / s,
        "sac_share_det": (sac_steps + inj_steps) / s,
        "sigma": sig,
        "decay": (math.log(sig0) - math.log(sig)) / (len(g) - 1) if len(g) > 1 else float("nan"),
        "lambda": g[-1]["es/lambda"],
        "chose_sac": ev.get("eval/chose_sac"),
        "es_mean": ev.get("eval/es_mean"),
        "sac": ev.get("eval/sac"),
        "reported": ev.get("eval/return"),
    }


def rng(xs, fmt, mean_fmt=None):
    return f"{(mean_fmt or fmt)(statistics.fmean(xs))} ({fmt(min(xs))} to {fmt(max(xs))})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="?", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "runs"))
    ap.add_argument("--steps", default="100000,200000")
    a = ap.parse_args()
    marks = [int(x) for x in a.steps.split(",")]
    print(f"{ENV}, RPSA-RL against R1-ES-RL, seeds {SEEDS.start}-{SEEDS.stop - 1} "
          f"(`results/paper_grid/reacher_mechanism.py`). Mean over seeds (min to max).\n")
    print("| step | algorithm | gens | injected | SAC share of buffer (with its fitness episode) "
          "| lambda at S | sigma at S | sigma ln-decay / gen | chose SAC | ES mean | SAC actor | reported |")
    print("|---:|---|---|---|---|---|---|---|---:|---|---|---|")
    paired = {}
    for s in marks:
        for algo in ALGOS:
            rows = [run_at(os.path.join(a.runs, ENV, algo, f"seed{k}"), s) for k in SEEDS]
            if any(r is None for r in rows):
                print(f"| {s} | {algo} | not every seed at {s} | | | | | | | | | |")
                continue
            paired[(s, algo)] = rows
            col = lambda k: [r[k] for r in rows]
            pct = lambda x: f"{100 * x:.2f}%"
            print(f"| {s} | {algo} | {rng(col('gens'), lambda x: f'{x:.0f}', lambda x: f'{x:.1f}')} "
                  f"| {rng(col('injected'), lambda x: f'{x:.0f}', lambda x: f'{x:.1f}')} "
                  f"| {rng(col('sac_share'), pct)} [{pct(statistics.fmean(col('sac_share_det')))}] "
                  f"| {rng(col('lambda'), lambda x: f'{x:.0f}')} "
                  f"| {min(col('sigma')):.2g} to {max(col('sigma')):.2g} "
                  f"| {min(col('decay')):.3f} to {max(col('decay')):.3f} "
                  f"| {sum(1 for x in col('chose_sac') if x == 1)}/{len(rows)} "
                  f"| {rng(col('es_mean'), lambda x: f'{x:.2f}')} "
                  f"| {rng(col('sac'), lambda x: f'{x:.2f}')} "
                  f"| {rng(col('reported'), lambda x: f'{x:.2f}')} |")
    print("\nPaired by seed (rpsa-rl minus r1es-rl; seeds ahead / behind):\n")
    print("| step | ES mean | SAC actor | reported |")
    print("|---:|---|---|---|")
    for s in marks:
        if (s, "rpsa-rl") not in paired or (s, "r1es-rl") not in paired:
            continue
        p, r = paired[(s, "rpsa-rl")], paired[(s, "r1es-rl")]
        cells = []
        for k in ("es_mean", "sac", "reported"):
            d = [x[k] - y[k] for x, y in zip(p, r)]
            cells.append(f"{statistics.fmean(d):+.2f} ({sum(x > 0 for x in d)}/{sum(x < 0 for x in d)})")
        print(f"| {s} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
