#!/usr/bin/env python3
"""The SAC issue's Hopper bar from eval.csv files: per seed the final and the
best evaluation by 200k steps, and the mean over seeds at each 10k grid point.
Usage: python3 bar.py RUNS_DIR [RUNS_DIR ...] (each .../Hopper-v5/sac)."""
import csv, glob, os, sys

for root in sys.argv[1:]:
    runs = sorted(glob.glob(os.path.join(root, "seed*", "eval.csv")))
    curves = {}
    for f in runs:
        rows = list(csv.DictReader(open(f)))
        curves[f.split(os.sep)[-2]] = {int(r["grid_step"]): float(r["eval/return"]) for r in rows}
    print(f"## {root}")
    for s, c in curves.items():
        last = max(k for k in c if k <= 200_000)
        best = max(c[k] for k in c if k <= 200_000)
        print(f"{s}: final (grid {last}) {c[last]:.0f}, best by 200k {best:.0f}")
    grid = sorted(set.intersection(*(set(c) for c in curves.values())))
    means = {g: sum(c[g] for c in curves.values()) / len(curves) for g in grid}
    line = " ".join(f"{g // 1000}k:{m:.0f}" for g, m in means.items())
    print(f"mean over {len(curves)} seeds: {line}")
    g_best = max(means, key=means.get)
    print(f"mean at 200k: {means.get(200_000, float('nan')):.0f}; best mean {means[g_best]:.0f} at {g_best}")
    print(f"mean of per-seed bests: {sum(max(c[k] for k in c if k <= 200_000) for c in curves.values()) / len(curves):.0f}")
