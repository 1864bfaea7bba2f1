#!/usr/bin/env python3
"""The same run on two machines: the Xeon's (AVX-512) logs of a run, from git
history, against the EPYC's (AVX2) rerun of it in the working tree, at one
step. Same seed, config and trainer code; only the rounding of the SAC
engine's gemm kernels differs.

    python3 results/paper_grid/isa_pairs.py [--steps 100000] REV:TASK/ALGO/seedK ...
    python3 results/paper_grid/isa_pairs.py 4038722^:Hopper-v5/rpsa-rl/seed0

REV is a commit whose tree still holds the Xeon's logs of that run.
"""

import argparse
import json
import subprocess
from pathlib import Path

RUNS = "results/paper_grid/runs"
KEYS = [("reported", "eval/return"), ("ES mean", "eval/es_mean"), ("SAC actor", "eval/sac")]


def at(lines, steps):
    recs = [json.loads(l) for l in lines if l.strip()]
    recs = [r for r in recs if r["grid_step"] <= steps]
    if not recs or recs[-1]["grid_step"] != steps:
        raise SystemExit(f"no evaluation at {steps}")
    return recs[-1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("runs", nargs="+")
    a = ap.parse_args()
    print("| run | " + " | ".join(f"{k} (Xeon / EPYC)" for k, _ in KEYS) + " |")
    print("|---|" + "---:|" * len(KEYS))
    for spec in a.runs:
        rev, run = spec.split(":", 1)
        old = subprocess.run(["git", "show", f"{rev}:{RUNS}/{run}/eval.jsonl"],
                             check=True, capture_output=True, text=True).stdout.splitlines()
        new = (Path(RUNS) / run / "eval.jsonl").read_text().splitlines()
        x, y = at(old, a.steps), at(new, a.steps)
        cells = [f"{x[k]:.0f} / {y[k]:.0f}" if k in x and k in y else "-" for _, k in KEYS]
        print(f"| {run} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
