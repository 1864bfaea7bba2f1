#!/usr/bin/env python3
"""One R1-ES generation from Python (ask, f on each row, tell) at n = 1e4 and
1e5, lambda = 10: rpsa.R1ES against PyPop7 0.0.82's R1ES (its own generation:
`iterate` + `_update_distribution`, as scripts/reference/pypop7/run_r1es.py
times it) and pycma's CMAEvolutionStrategy with CMA_diagonal, in one process,
alternated. Every candidate is evaluated with PyPop7's `base_functions.sphere`
in all three, so the NumPy crossing (arrays in and out) is included.

The same λ sphere evaluations are also timed alone (`fitness_only`, on a fixed
(λ, n) array, alternated with the rest), so that the summary gives both the
whole generation and the generation less its evaluations (`net_*`: what ask and
tell, with the NumPy crossing, cost).

Usage: bench_es.py [--dims 10000,100000] [--repeats 5] [--seconds 2]
Prints one JSON line per (dim, library, repeat), then a summary with the
median seconds per generation and the ratios to rpsa.
"""
import argparse
import json
import statistics
import sys
from pathlib import Path

import cma
import numpy as np
from pypop7.benchmarks.base_functions import sphere

import rpsa

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "scripts" / "reference" / "pypop7"))
from generations import pypop7_generation, time_block  # noqa: E402  (shared with scripts/bench/es_vs_pypop7.py)

LAM = 10


def make_rpsa(n):
    es = rpsa.R1ES(np.full(n, 1.0), 0.5, popsize=LAM, seed=0)

    def gen():
        X = es.ask()
        es.tell(X, [sphere(x) for x in X])

    return gen


def make_pypop7(n):
    return pypop7_generation("r1es", n, sigma=0.5, lam=LAM)


def make_pycma(n):
    es = cma.CMAEvolutionStrategy(np.full(n, 1.0), 0.5, {
        "CMA_diagonal": True, "popsize": LAM, "seed": 1, "verbose": -9})

    def gen():
        X = es.ask()
        es.tell(X, [sphere(x) for x in X])

    return gen


def make_fitness_only(n):
    X = np.random.default_rng(0).standard_normal((LAM, n))

    def gen():
        [sphere(x) for x in X]

    return gen


MAKERS = {"rpsa": make_rpsa, "pypop7": make_pypop7, "pycma_diagonal": make_pycma,
          "fitness_only": make_fitness_only}
LIBS = ["rpsa", "pypop7", "pycma_diagonal"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dims", default="10000,100000")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=2.0)
    args = ap.parse_args()
    summary = []
    for n in [int(d) for d in args.dims.split(",")]:
        gens = {name: make(n) for name, make in MAKERS.items()}
        times = {name: [] for name in MAKERS}
        names = list(MAKERS)
        for r in range(args.repeats):
            order = names[r % len(names):] + names[:r % len(names)]  # rotate the order
            for name in order:
                s, k = time_block(gens[name], args.seconds)
                times[name].append(s)
                print(json.dumps({"dim": n, "lib": name, "repeat": r, "s_per_gen": s,
                                  "generations": k}), flush=True)
        med = {name: statistics.median(v) for name, v in times.items()}
        net = {name: [t - e for t, e in zip(times[name], times["fitness_only"])] for name in LIBS}
        net_med = {name: statistics.median(v) for name, v in net.items()}
        row = {"dim": n, "lambda": LAM, "median_s_per_gen": med,
               "ratio_to_rpsa": {name: med[name] / med["rpsa"] for name in LIBS},
               "ratio_min_max": {name: [min(a / b for a, b in zip(times[name], times["rpsa"])),
                                        max(a / b for a, b in zip(times[name], times["rpsa"]))]
                                 for name in LIBS},
               "net_median_s_per_gen": net_med,
               "net_ratio_to_rpsa": {name: net_med[name] / net_med["rpsa"] for name in LIBS}}
        summary.append(row)
    print(json.dumps({"summary": summary, "rpsa": rpsa.__version__, "cma": cma.__version__,
                      "numpy": np.__version__}, indent=1))


if __name__ == "__main__":
    main()
