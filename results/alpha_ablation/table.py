#!/usr/bin/env python3
"""The alpha ablation's table (issue #13): SAC alone, paper preset, alpha_lr 5e-5 vs 5e-4,
on HalfCheetah-v5 and Hopper-v5, 3 seeds. Per arm and task: the mean test return (10 deterministic
episodes) at the last evaluation step that every run of the task (both arms) has reached, its mean over the last 5 evaluations (<= that step),
the area under the curve (trapezoid over the evaluation grid, divided by the steps), each as the
mean over seeds with the seeds' values, and the final entropy temperature alpha.
  python3 results/alpha_ablation/table.py [results/alpha_ablation] > results/alpha_ablation/table.md"""
import json, os, sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
TASKS = ["HalfCheetah-v5", "Hopper-v5"]


def load(path):
    rows = []
    if os.path.exists(path):
        for line in open(path):
            if line.endswith("\n") and line.strip():
                rows.append(json.loads(line))
    return rows


arms = sorted(d for d in os.listdir(root) if d.startswith("alpha_lr_"))


def runs_of(arm, task):
    out = []
    for seed in range(3):
        d = os.path.join(root, arm, task, "sac", f"seed{seed}")
        ev = load(os.path.join(d, "eval.jsonl"))
        if ev:
            out.append((seed, ev, load(os.path.join(d, "metrics.jsonl"))))
    return out


# Every arm of a task is read at the same step: the last evaluation step all
# its runs (of every arm) have reached.
common = {}
for task in TASKS:
    tops = [max(r["grid_step"] for r in ev) for arm in arms for _, ev, _ in runs_of(arm, task)]
    if tops:
        common[task] = min(tops)
print("| task | alpha_lr | seeds | step | return at step (seeds) | mean of last 5 evals | AUC / steps | final alpha |")
print("|---|---|---:|---:|---|---:|---:|---:|")
for task in TASKS:
    for arm in arms:
        runs = runs_of(arm, task)
        if not runs:
            continue
        top = common[task]
        finals, last5, aucs, alphas = [], [], [], []
        for seed, ev, me in runs:
            pts = [(r["grid_step"], r["eval/return"]) for r in ev if r["grid_step"] <= top]
            finals.append(pts[-1][1])
            last5.append(sum(v for _, v in pts[-5:]) / len(pts[-5:]))
            auc = sum((s1 - s0) * (v0 + v1) / 2 for (s0, v0), (s1, v1) in zip(pts, pts[1:]))
            aucs.append(auc / max(top, 1))
            a = [m.get("charts/alpha") for m in me if m.get("step", 0) <= top and "charts/alpha" in m]
            alphas.append(a[-1] if a else float("nan"))
        mean = lambda xs: sum(xs) / len(xs)
        print(f"| {task} | {arm[len('alpha_lr_'):]} | {len(runs)} | {int(top)} | {mean(finals):.0f} "
              f"({', '.join(f'{v:.0f}' for v in finals)}) | {mean(last5):.0f} | {mean(aucs):.0f} | "
              f"{mean(alphas):.3f} |")
