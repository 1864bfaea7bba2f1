#!/usr/bin/env python3
"""What the grid's policies do: `rpsa eval --breakdown` on every run that has
a checkpoint, summarised per task, algorithm and policy.

    python3 results/paper_grid/behaviour.py [--bin target/release/rpsa]
        [--episodes 10] [--steps 100000] [--tasks Hopper-v5,Walker2d-v5]
        [--reference sac-sb3=results/paper_grid/sac_sb3_runs] RUNS > behaviour.md

(`scripts/grid/paper_figures.sh` runs it when BEHAVIOUR=1.) With
`--reference`, a second set of tables follows for those runs (the grid's
reference row), under its own heading.

A return says how much reward a policy got, not how: on Hopper, Walker2d and
Ant the healthy reward (1 per step) alone gives about 1000 to a policy that
stands still for the 1000 steps of an episode. This table splits each
return into the task's reward terms (Gymnasium's info: reward_forward,
reward_survive, reward_ctrl, ...) with the episode length and the mean x
velocity, for the policy the run's last evaluation chose and, for the
hybrids, for each of its two policies (ES mean, SAC actor).

Each run is evaluated at its checkpoint, which is the first one at or after
the grid's `--until` (an ES generation can end past it: the step column);
a run whose logs show a later checkpoint (R1-ES alone to 1M) is left out.
The episodes are `rpsa eval`'s (seed 12345, not the training evaluations'),
deterministic; the numbers are means over seeds of each run's mean over
episodes. Needs checkpoints, which are not committed: it runs on the machine
that trained the runs.
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

POLICIES = {"rpsa-rl": ["deployed", "es_mean", "sac"], "r1es-rl": ["deployed", "es_mean", "sac"],
            "r1es": ["deployed"], "sac": ["deployed"]}


def evaluate(binary, run, policy, episodes):
    cmd = [binary, "eval", str(run), "--episodes", str(episodes), "--breakdown"]
    if policy != "deployed":
        cmd += ["--policy", policy]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    lines = out.strip().splitlines()
    steps = int(lines[0].split(" policy, ")[1].split(" steps")[0])
    name = lines[0].split("(")[1].split(" policy")[0]
    return steps, name, json.loads(lines[-1])


def finished(run, steps):
    """Whether the run's logs reach `steps` and no live process holds it."""
    lock = run / "run.lock"
    if lock.exists():
        try:
            os.kill(int(lock.read_text().split()[0]), 0)
            return False
        except (ValueError, IndexError, ProcessLookupError, PermissionError):
            pass
    lines = (run / "eval.jsonl").read_text().splitlines() if (run / "eval.jsonl").exists() else []
    return bool(lines) and json.loads(lines[-1])["step"] >= steps


def checkpoints(run):
    """The steps of the run's checkpoints, from its logs: the trainer writes
    one at the end of the first generation (or SAC episode) that reaches
    each multiple of `checkpoint_every_steps` (timing.jsonl has a line per
    generation)."""
    every = re.search(r"^checkpoint_every_steps *= *(\d+)", (run / "config.toml").read_text(), re.M)
    every = int(every.group(1)) if every else 0
    out, next_ = [], 1
    for line in (run / "timing.jsonl").read_text().splitlines():
        step = int(json.loads(line)["step"])
        if every and step >= next_ * every:
            out.append(step)
            next_ = step // every + 1
    return out


def at_mark(run, steps):
    """Whether the run's checkpoint is the first one at or after `steps`. A
    run trained on past it (R1-ES alone to 1M, say) holds a later policy than
    the one at the mark, and is left out."""
    later = [c for c in checkpoints(run) if c >= steps]
    return len(later) == 1


def summarise(doc):
    eps = doc["breakdown"]
    row = {
        "return": statistics.fmean(e["ret"] for e in eps),
        "len": statistics.fmean(e["len"] for e in eps),
        "terminated": sum(e["terminated"] for e in eps) / len(eps),
    }
    for key in [k for k, _ in eps[0]["terms"]]:
        row[key] = statistics.fmean(dict(e["terms"])[key] for e in eps)
    if eps[0]["mean_x_velocity"] is not None:
        row["x_velocity"] = statistics.fmean(e["mean_x_velocity"] for e in eps)
    return row


def fmt(x):
    return "-" if x is None else f"{x:.3g}" if abs(x) < 10 else f"{x:.0f}"


def tables(a, runs, tasks, heading="###"):
    """One table per task of `runs` that has finished runs with checkpoints."""
    for task in tasks:
        rows = []
        keys = []
        if not (runs / task).is_dir():
            continue
        for algo_dir in sorted((runs / task).iterdir()):
            algo = algo_dir.name
            seeds = sorted(d for d in algo_dir.iterdir()
                           if (d / "checkpoint.bin").exists() and finished(d, a.steps) and at_mark(d, a.steps))
            if not seeds:
                continue
            for policy in POLICIES.get(algo, ["deployed"]):
                per_seed, steps, chosen = [], [], []
                for d in seeds:
                    s, name, doc = evaluate(a.bin, d, policy, a.episodes)
                    per_seed.append(summarise(doc))
                    steps.append(s)
                    chosen.append(name)
                for k in per_seed[0]:
                    if k not in keys:
                        keys.append(k)
                mean = {k: statistics.fmean(r[k] for r in per_seed) for k in per_seed[0]}
                label = policy if policy != "deployed" else "chosen: " + ",".join(
                    {"es_mean": "E", "sac": "S"}.get(c, c) for c in chosen)
                rows.append((algo, label, len(seeds), f"{min(steps)}-{max(steps)}", mean))
        if not rows:
            continue
        print(f"{heading} {task}\n")
        print("| algorithm | policy | seeds | step | " + " | ".join(keys) + " |")
        print("|---|---|---:|---|" + "---:|" * len(keys))
        for algo, label, n, steps, mean in rows:
            print(f"| {algo} | {label} | {n} | {steps} | " + " | ".join(fmt(mean.get(k)) for k in keys) + " |")
        print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--bin", default="target/release/rpsa")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--steps", type=int, default=100000,
                    help="only runs whose logs reach this step (and that no process is training)")
    ap.add_argument("--tasks", default=None, help="comma-separated; default: every task with checkpoints")
    ap.add_argument("--reference", action="append", default=[], metavar="NAME=DIR",
                    help="a reference row's runs, tabulated after the grid's (repeatable)")
    a = ap.parse_args()
    references = [r.partition("=")[::2] for r in a.reference]
    for r, (_, path) in zip(a.reference, references):
        if not path:
            ap.error(f"--reference {r!r}: expected NAME=DIR")
    tasks = a.tasks.split(",") if a.tasks else sorted(p.name for p in a.runs.iterdir() if p.is_dir())
    print("What the policies do, at each run's checkpoint (`results/paper_grid/behaviour.py`). "
          f"Mean over seeds of each run's mean over {a.episodes} deterministic episodes of `rpsa eval --breakdown` "
          "(seed 12345). *terminated*: share of episodes that ended by falling (unhealthy), the others ran to the "
          "1000-step limit. The reward terms add up to the return. *chosen*: which policy the last evaluation chose, "
          "per seed.\n")
    tables(a, a.runs, tasks)
    for name, path in references:
        print(f"### The {name} reference row (`{path}`)\n")
        tables(a, Path(path), tasks, heading="####")
    print("*chosen* lists the policy of each seed (E: ES mean, S: SAC actor).")


if __name__ == "__main__":
    sys.exit(main())
