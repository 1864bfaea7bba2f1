#!/usr/bin/env python3
"""The first look at RPSA over each ES in the hybrid: RPSA-RL with R1-ES (the
paper grid's rpsa-rl runs, cut at 100k) and with Rm-ES, LM-MA-ES, sep-CMA-ES
and OpenAI-ES (results/es_first_look/<kind>/runs), on each task, seeds 0-2.

For every run with an evaluation labelled 100000 (`grid_step`): the reported
return there (the policy chosen on held-out episodes), the ES mean's and the
SAC actor's returns on the same test episodes, the mean reported return over
all evaluations from 0 to 100k (the area under the curve, per evaluation), and
lambda at the last generation told by 100k. Each cell is the mean +- sd over
the seeds that have it, with n; a run short of 100k is left out and counted.
Descriptive only: three seeds detect only large differences.

    python3 results/es_first_look/table.py [--steps 100000] [--out results/es_first_look/table.md]
"""
import argparse
import json
import statistics
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
KINDS = [("r1es", ROOT / "results/paper_grid/runs")] + [
    (k, ROOT / f"results/es_first_look/{k}/runs") for k in ("rmes", "lmmaes", "sepcmaes", "openai-es")]
ENVS = ["Hopper-v5", "HalfCheetah-v5"]
SEEDS = [0, 1, 2]


def read_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def run_figures(run, steps):
    """The figures of one run at `steps`, or None if it has no evaluation there."""
    try:
        evals = read_jsonl(run / "eval.jsonl")
    except FileNotFoundError:
        return None
    at = [e for e in evals if e.get("grid_step", e["step"]) == steps]
    if not at:
        return None
    e = at[-1]
    curve = [x["eval/return"] for x in evals if x.get("grid_step", x["step"]) <= steps]
    lam = None
    try:
        told = [m for m in read_jsonl(run / "metrics.jsonl") if m["step"] <= steps and "es/lambda" in m]
        lam = told[-1]["es/lambda"] if told else None
    except FileNotFoundError:
        pass
    return {"reported": e["eval/return"], "es_mean": e.get("eval/es_mean"),
            "sac": e.get("eval/sac"), "auc": statistics.fmean(curve), "lambda": lam}


def cell(values):
    v = [x for x in values if x is not None]
    if not v:
        return "–"
    if len(v) == 1:
        return f"{v[0]:.0f} (n=1)"
    return f"{statistics.fmean(v):.0f} ± {statistics.stdev(v):.0f} (n={len(v)})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--out", default=str(ROOT / "results/es_first_look/table.md"))
    a = ap.parse_args()
    lines = [f"RPSA-RL (SAC) with each ES, evaluation at {a.steps} steps, seeds 0-2 "
             "(mean ± sd over the seeds that reached it).", "",
             "| task | ES | reported | ES mean | SAC actor | mean over evaluations | λ at the end | runs short of the budget |",
             "|---|---|---:|---:|---:|---:|---:|---|"]
    for env in ENVS:
        for kind, root in KINDS:
            figs, short = [], []
            for s in SEEDS:
                f = run_figures(root / env / "rpsa-rl" / f"seed{s}", a.steps)
                (figs.append(f) if f else short.append(str(s)))
            col = lambda k: cell([f[k] for f in figs])  # noqa: E731
            lines.append(f"| {env} | {kind} | {col('reported')} | {col('es_mean')} | {col('sac')} | "
                         f"{col('auc')} | {col('lambda')} | {', '.join(short) or '–'} |")
    text = "\n".join(lines) + "\n"
    Path(a.out).write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
