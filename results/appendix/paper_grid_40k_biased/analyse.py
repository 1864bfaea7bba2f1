#!/usr/bin/env python3
"""Numbers REPORT.md quotes about the paper grid's runs, from their logs.

    python3 results/paper_grid/analyse.py [BUDGET] > results/paper_grid/analysis_BUDGET.md

For every task and algorithm, over the evaluations and generations up to
BUDGET environment steps (default 40000), seeds pooled:
- generations: ES generations (or SAC episodes) each seed ran;
- lambda: RPSA's population size per generation (min-max over seeds), last;
- ES better: in how many evaluations of a hybrid the ES mean's return was at
  least the SAC actor's (`eval/es_mean` >= `eval/sac`);
- sigma: R1-ES's step size at the last generation (median over seeds);
- same as r1es-rl: up to which step rpsa-rl's evaluations equal r1es-rl's
  (same seed: identical until RPSA first changes lambda).
Only the standard library; reads `metrics.jsonl` and `eval.jsonl`.
"""

import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent / "runs"
ENVS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Swimmer-v5", "Reacher-v5"]
ALGOS = ["rpsa-rl", "r1es-rl", "r1es", "sac"]


def jsonl(path):
    rows = []
    text = path.read_text()
    for line in text.splitlines(keepends=True):
        if line.endswith("\n"):
            rows.append(json.loads(line))
    return rows


def upto(rows, budget, key="step"):
    """Rows through the first one at or past the budget (the generation that crossed it)."""
    out = []
    for r in rows:
        out.append(r)
        if r[key] >= budget:
            break
    return out


def main():
    budget = int(sys.argv[1]) if len(sys.argv) > 1 else 40000
    print(f"# Paper grid: logs up to {budget} environment steps\n")
    print(f"Made by `python3 results/paper_grid/analyse.py {budget}`.\n")
    print("| task | algo | seeds | generations | lambda min-max (last) | ES better / evals | median sigma at the end | rpsa-rl = r1es-rl until step |")
    print("|---|---|---:|---|---|---|---:|---|")
    for env in ENVS:
        for algo in ALGOS:
            gens, lams, last_lams, sigmas, better, evals, same = [], [], [], [], 0, 0, []
            seeds = 0
            for seed in range(3):
                d = ROOT / env / algo / f"seed{seed}"
                if not (d / "metrics.jsonl").exists():
                    continue
                m = upto(jsonl(d / "metrics.jsonl"), budget)
                if not m or m[-1]["step"] < budget:
                    continue
                seeds += 1
                gens.append(len(m))
                lam = [r["es/lambda"] for r in m if "es/lambda" in r]
                if lam:
                    lams += lam
                    last_lams.append(lam[-1])
                sig = [r["es/sigma"] for r in m if "es/sigma" in r]
                if sig:
                    sigmas.append(sig[-1])
                e = upto(jsonl(d / "eval.jsonl"), budget)
                for r in e:
                    if "eval/es_mean" in r and "eval/sac" in r:
                        evals += 1
                        better += r["eval/es_mean"] >= r["eval/sac"]
                if algo == "rpsa-rl":
                    o = ROOT / env / "r1es-rl" / f"seed{seed}" / "eval.jsonl"
                    if o.exists():
                        a, b = e, upto(jsonl(o), budget)
                        k = 0
                        while k < min(len(a), len(b)) and a[k] == b[k]:
                            k += 1
                        same.append(str(int(a[k - 1]["step"])) if k else "-")
            if not seeds:
                continue
            lam_txt = f"{min(lams):.0f}-{max(lams):.0f} ({', '.join(f'{x:.0f}' for x in last_lams)})" if lams else "-"
            ev_txt = f"{better} / {evals}" if evals else "-"
            sig_txt = f"{statistics.median(sigmas):.3g}" if sigmas else "-"
            print(
                f"| {env} | {algo} | {seeds} | {', '.join(map(str, gens))} | {lam_txt} | {ev_txt} | {sig_txt} | {', '.join(same) if same else '-'} |"
            )


if __name__ == "__main__":
    main()
