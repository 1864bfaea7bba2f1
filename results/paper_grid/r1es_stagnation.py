#!/usr/bin/env python3
"""R1-ES alone: is its step-size collapse noise or stagnation? (REPORT.md, "RPSA's mechanism").

R1-ES's success rule (eqs. 13-15) shrinks sigma whenever the new generation does not out-rank the
previous one by q* = 0.3. That happens under a dominating evaluation noise (the two generations cannot
be told apart) and also on a plateau (they can, and the new one is simply no better). Per task, from
the runs' metrics.jsonl and eval.jsonl (seeds 0-4, cut at --steps):
- noise / spread: the ES mean's test-episode sd (eval/es_mean_std, 10 episodes of one fixed policy:
  the evaluation noise) over the spread of the candidates' returns (es/best_f - es/worst_f) of the
  last generation before that evaluation; median over the evaluations from 5k to the step where sigma
  fell below 1e-4, then median (min-max) over seeds. Against the same ratio when the candidates differ
  by noise alone (10 test episodes and 10 candidates of one policy under Gaussian noise, simulated: about
  0.32). Well below it: the candidates' ranking is mostly their real differences, not noise;
- sigma < 1e-4 from: the first step with es/sigma below 1e-4 (median over seeds);
- return then / at S: the ES mean's test return at the first evaluation at or after that step and at
  S (mean over seeds). Level: the run was already on its plateau when sigma collapsed;
- spread at S: the candidates' spread in the last generation, relative to |median| (median over seeds):
  with sigma ~ 1e-10 or less the candidates are one policy (the actor is f32), so this is the
  evaluation noise of the start states alone.

  python3 results/paper_grid/r1es_stagnation.py [--steps 1000000] [RUNS] > results/paper_grid/r1es_1m/stagnation.md
Standard library only."""
import argparse
import json
import os
import random
import statistics

TASKS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Swimmer-v5", "Reacher-v5"]
SEEDS = range(5)


def load(path):
    return [json.loads(l) for l in open(path) if l.endswith("\n") and l.strip()]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="?", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "runs"))
    ap.add_argument("--steps", type=int, default=1000000)
    a = ap.parse_args()
    S = a.steps
    rng = random.Random(1)
    sim = []
    for _ in range(20000):
        ev = [rng.gauss(0, 1) for _ in range(10)]
        cand = [rng.gauss(0, 1) for _ in range(10)]
        sim.append(statistics.pstdev(ev) / (max(cand) - min(cand)))
    print(f"R1-ES alone, seeds 0-4, to {S} steps (`results/paper_grid/r1es_stagnation.py`). "
          f"noise / spread if the candidates differed by Gaussian noise alone: {statistics.median(sim):.2f} "
          f"(simulated).\n")
    print("| task | noise / spread (until sigma < 1e-4) | sigma < 1e-4 from | return then | return at S | spread / |median| at S |")
    print("|---|---:|---:|---:|---:|---:|")
    for task in TASKS:
        ratios, cross, r_then, r_end, spread_end = [], [], [], [], []
        for k in SEEDS:
            d = os.path.join(a.runs, task, "r1es", f"seed{k}")
            if not os.path.isdir(d):
                continue
            m = [r for r in load(os.path.join(d, "metrics.jsonl")) if r["step"] <= S and r.get("es/sigma") is not None]
            e = [r for r in load(os.path.join(d, "eval.jsonl")) if r["grid_step"] <= S]
            if not m or not e or e[-1]["grid_step"] != S:
                continue
            c = next((r["step"] for r in m if r["es/sigma"] < 1e-4), S)
            rs = []
            for ev in e:
                s = ev["grid_step"]
                if s == 0 or s > c:
                    continue
                g = [r for r in m if r["step"] <= s]
                if not g:
                    continue
                spread = g[-1]["es/best_f"] - g[-1]["es/worst_f"]
                if spread > 0:
                    rs.append(ev["eval/es_mean_std"] / spread)
            ratios.append(statistics.median(rs))
            if c < S:
                cross.append(c)
                then = next(ev for ev in e if ev["grid_step"] >= c)
                r_then.append(then["eval/es_mean"])
            r_end.append(e[-1]["eval/es_mean"])
            last = m[-1]
            spread_end.append((last["es/best_f"] - last["es/worst_f"]) / abs(last["es/median_f"]))
        if not r_end:
            print(f"| {task} | – | – | – | – | – |")
            continue
        fm = statistics.fmean
        rat = f"{statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f})"
        print(f"| {task} | {rat} "
              f"| {statistics.median(cross) / 1000:.0f}k ({len(cross)} of {len(r_end)}) " if cross else f"| {task} | {rat} | never ",
              end="")
        print(f"| {fm(r_then):.4g} | {fm(r_end):.4g} | {100 * statistics.median(spread_end):.1f}% |" if r_then
              else f"| – | {fm(r_end):.4g} | {100 * statistics.median(spread_end):.1f}% |")


if __name__ == "__main__":
    main()
