#!/usr/bin/env python3
"""How far the clipped injection shortens the SAC actor's step (REPORT.md, departures from
Algorithm 1). es/inject_clip is the factor the injected solution's search step (x - m)/sigma was
multiplied by to bring its Mahalanobis norm down to sqrt(n) + 2n/(n + 2) (Hansen 2011): 1 = put in
as it is, 1e-4 = moved 1e-4 of the way from the ES mean to the SAC actor. Per task and hybrid: the
median over each run's first 3 and last 5 generations at or before S, then min-max over seeds 0-4.
  python3 results/paper_grid/inject_clip.py [--steps 100000] [RUNS] > results/paper_grid/inject_clip.md
Standard library only."""
import argparse
import json
import os
import statistics

TASKS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Swimmer-v5", "Reacher-v5"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="?", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "runs"))
    ap.add_argument("--steps", type=int, default=100000)
    a = ap.parse_args()
    print(f"es/inject_clip by step {a.steps} (`results/paper_grid/inject_clip.py`): median over a run's first 3 / "
          f"last 5 generations, min-max over seeds 0-4.\n")
    print("| task | algorithm | first 3 generations | last 5 generations |")
    print("|---|---|---|---|")
    for task in TASKS:
        for algo in ("rpsa-rl", "r1es-rl"):
            first, last = [], []
            for k in range(5):
                p = os.path.join(a.runs, task, algo, f"seed{k}", "metrics.jsonl")
                if not os.path.exists(p):
                    continue
                m = [json.loads(l) for l in open(p) if l.endswith("\n") and l.strip()]
                c = [r["es/inject_clip"] for r in m if r["step"] <= a.steps and r.get("es/inject_clip") is not None]
                if c:
                    first.append(statistics.median(c[:3]))
                    last.append(statistics.median(c[-5:]))
            if first:
                print(f"| {task} | {algo} | {min(first):.2g}-{max(first):.2g} | {min(last):.2g}-{max(last):.2g} |")


if __name__ == "__main__":
    main()
