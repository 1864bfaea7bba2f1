#!/usr/bin/env python3
"""One generation from Python (ask, f on each row, tell) of each large-scale ES
that PyPop7 0.0.82 also has, at n = 1e4 and 1e5, lambda = 10: rpsa.ES(kind)
against PyPop7's class (its own generation: `iterate` + `_update_distribution`,
with its generation counter advanced where its update reads it, as its
`optimize` does), in one process, alternated.

    kind       rpsa                 PyPop7 0.0.82
    r1es       rpsa.ES("r1es")      pypop7.optimizers.es.r1es.R1ES
    rmes       rpsa.RmES            pypop7.optimizers.es.rmes.RMES
    lmmaes     rpsa.LMMAES          pypop7.optimizers.es.lmmaes.LMMAES
    sepcmaes   rpsa.SepCMAES        pypop7.optimizers.es.sepcmaes.SEPCMAES

Every candidate is evaluated with PyPop7's `base_functions.sphere` on both
sides, so the NumPy crossing (arrays in and out) is included; the same λ
sphere evaluations are also timed alone (`fitness_only`), and the summary
gives the generation less them too (`net`). Each repeat rotates the order.

Usage: bench_es_kinds.py [--kinds r1es,rmes,lmmaes,sepcmaes] [--dims 10000,100000]
                         [--repeats 5] [--seconds 2]
Prints one JSON line per (kind, dim, side, repeat), then a summary: the median
seconds per generation and PyPop7's time over rpsa's (min-max over repeats).
Run in the venv of `scripts/setup_py.sh --bench` with the package installed
(`pip install .`, or `scripts/test_py.sh` with RPSA_PY_PROFILE=release).
"""
import argparse
import json
import statistics

import numpy as np
from pypop7.benchmarks.base_functions import sphere

import rpsa
from bench_es import time_block  # (importing bench_es puts scripts/reference/pypop7 on the path)
from generations import pypop7_generation  # noqa: E402

LAM = 10


def make_rpsa(kind, n):
    es = rpsa.ES(kind, np.full(n, 1.0), 0.5, popsize=LAM, seed=0)

    def gen():
        X = es.ask()
        es.tell(X, [sphere(x) for x in X])

    return gen


def make_pypop7(kind, n):
    return pypop7_generation(kind, n, sigma=0.5, lam=LAM)


def make_fitness_only(_kind, n):
    X = np.random.default_rng(0).standard_normal((LAM, n))

    def gen():
        [sphere(x) for x in X]

    return gen


MAKERS = {"rpsa": make_rpsa, "pypop7": make_pypop7, "fitness_only": make_fitness_only}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinds", default="r1es,rmes,lmmaes,sepcmaes")
    ap.add_argument("--dims", default="10000,100000")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=2.0)
    args = ap.parse_args()
    summary = []
    for kind in args.kinds.split(","):
        for n in [int(d) for d in args.dims.split(",")]:
            gens = {side: make(kind, n) for side, make in MAKERS.items()}
            times = {side: [] for side in MAKERS}
            sides = list(MAKERS)
            for r in range(args.repeats):
                order = sides[r % len(sides):] + sides[:r % len(sides)]
                for side in order:
                    s, k = time_block(gens[side], args.seconds)
                    times[side].append(s)
                    print(json.dumps({"kind": kind, "dim": n, "side": side, "repeat": r,
                                      "s_per_gen": s, "generations": k}), flush=True)
            med = {side: statistics.median(v) for side, v in times.items()}
            net = {side: statistics.median([t - e for t, e in zip(times[side],
                                                                    times["fitness_only"])])
                   for side in ("rpsa", "pypop7")}
            ratios = [a / b for a, b in zip(times["pypop7"], times["rpsa"])]
            summary.append({"kind": kind, "dim": n, "lambda": LAM, "median_s_per_gen": med,
                            "pypop7_over_rpsa": med["pypop7"] / med["rpsa"],
                            "min_max": [min(ratios), max(ratios)],
                            "net_pypop7_over_rpsa": net["pypop7"] / net["rpsa"]})
    print(json.dumps({"summary": summary, "rpsa": rpsa.__version__, "numpy": np.__version__},
                     indent=1))


if __name__ == "__main__":
    main()
