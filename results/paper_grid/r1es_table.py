#!/usr/bin/env python3
"""R1-ES alone to 1M: its test return at a few marks and what its step size
did, per task, from the runs' logs.

    python3 results/paper_grid/r1es_table.py [--marks 100000,200000,500000,1000000]
        [--envs Hopper-v5,...] RUNS > results/paper_grid/r1es_1m/r1es.md

(`scripts/grid/paper_figures.sh` runs it.) Only runs whose `eval.jsonl`
reaches the last mark are used. For each mark: mean ± sample std over seeds
of the test return of the evaluation labelled with that step. For σ (the
`es/sigma` of `metrics.jsonl`, one line per generation): its median over
seeds after the last generation that ended at or before 100k and at the
last mark, and the median over seeds of the step of the first generation
whose σ is below 1e-4 (σ0 is 0.05), with how many seeds got there. The
last column is the median generation count to the last mark: R1-ES's
rank-based success rule multiplies σ by exp(s / d_σ) every generation, so
the more generations, the further σ can fall.
"""

import argparse
import statistics
import sys
from pathlib import Path

from lambda_table import at, eval_at, load


def fmt(x):
    if x == 0:
        return "0"
    if abs(x) >= 1000:
        return f"{x:.0f}"
    if abs(x) >= 0.01:
        return f"{x:.3g}"
    return f"{x:.1e}"


def mean_std(xs):
    return f"{fmt(statistics.fmean(xs))} ± {fmt(statistics.stdev(xs))}" if len(xs) > 1 else fmt(xs[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--marks", default="100000,200000,500000,1000000")
    ap.add_argument("--envs", default=None)
    a = ap.parse_args()
    marks = [int(m) for m in a.marks.split(",")]
    last = marks[-1]
    envs = a.envs.split(",") if a.envs else sorted(p.name for p in a.runs.iterdir() if (p / "r1es").is_dir())
    print(f"R1-ES alone to {last:,} steps (`results/paper_grid/r1es_table.py`). Test return: mean ± "
          "sample std over seeds of the evaluation labelled with the step (10 test episodes). σ: "
          "median over seeds.\n")
    head = " | ".join(f"return at {m // 1000}k" for m in marks)
    print(f"| task | seeds | {head} | σ at 100k | σ at {last // 1000}k | σ < 1e-4 from (seeds) | generations |")
    print("|---|---:|" + "---:|" * len(marks) + "---:|---:|---:|---:|")
    for env in envs:
        seeds = []
        for d in sorted((a.runs / env / "r1es").glob("seed*")):
            ev = load(d / "eval.jsonl")
            if ev and ev[-1]["step"] >= last:
                seeds.append((ev, load(d / "metrics.jsonl")))
        if not seeds:
            continue
        cells = []
        for m in marks:
            vals = [eval_at(ev, m, "eval/return") for ev, _ in seeds]
            cells.append(mean_std(vals) if None not in vals else "-")
        s100 = statistics.median(at(m, 100000, "es/sigma") for _, m in seeds)
        s_last = statistics.median(at(m, last, "es/sigma") for _, m in seeds)
        first = [next((g["step"] for g in m if g["es/sigma"] < 1e-4), None) for _, m in seeds]
        reached = [f for f in first if f is not None]
        below = f"{statistics.median(reached) / 1000:.0f}k ({len(reached)})" if reached else "never (0)"
        gens = statistics.median(len([g for g in m if g["step"] <= last]) for _, m in seeds)
        print(f"| {env} | {len(seeds)} | " + " | ".join(cells) + f" | {fmt(s100)} | {fmt(s_last)} | {below} | {gens:.0f} |")
    print()


if __name__ == "__main__":
    sys.exit(main())
