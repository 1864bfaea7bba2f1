#!/usr/bin/env python3
"""Mean evaluation return of each run over a later part of training: the
trapezoid integral of its evaluation curve (linear between evaluations, as
`rpsa report`'s AUC) from FROM to TO steps, divided by TO - FROM; mean and
sample sd over seeds per algorithm.

    python3 results/learners_grid/auc_from.py Hopper-v5 20000 100000

A description of the curves over a range chosen after looking at them
(TD3's 10,000 random steps first), not a test.
"""
import glob
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent / "runs"


def curve(path):
    pts = [(r["step"], r["eval/return"]) for r in map(json.loads, open(path))]
    return sorted(pts)


def value_at(pts, x):
    if x <= pts[0][0]:
        return pts[0][1]
    for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
        if x0 <= x <= x1:
            return y0 if x1 == x0 else y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return pts[-1][1]


def mean_over(pts, lo, hi):
    xs = [lo] + [x for x, _ in pts if lo < x < hi] + [hi]
    area = sum((b - a) * (value_at(pts, a) + value_at(pts, b)) / 2 for a, b in zip(xs, xs[1:]))
    return area / (hi - lo)


def main():
    env, lo, hi = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    for algo in ["td3", "rpsa-td3", "cem-rl"]:
        files = sorted(glob.glob(str(ROOT / env / algo / "seed*" / "eval.jsonl")))
        vals = [mean_over(curve(f), lo, hi) for f in files]
        if len(vals) >= 2:
            print(f"{env} {algo}: {statistics.mean(vals):.0f} ± {statistics.stdev(vals):.0f} "
                  f"(n={len(vals)}) {[round(v) for v in vals]}")


if __name__ == "__main__":
    main()
