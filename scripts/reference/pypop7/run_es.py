#!/usr/bin/env python3
"""PyPop7 0.0.82 reference data for rpsa-es's large-scale strategies.

Runs PyPop7's class for --class sepcmaes (`es.sepcmaes.SEPCMAES`), lmmaes
(`es.lmmaes.LMMAES`) or rmes (`es.rmes.RMES`) on `pypop7.benchmarks.base_functions`
(sphere and cigar at n = 100, sphere at n = 1000, rosenbrock at n = 100), bounds
[-10, 10]^n (the initial mean is drawn uniformly inside them by PyPop7),
sigma = 20/3, fitness_threshold = 1e-8, seeds 0..SEEDS-1, every other option
PyPop7's default (restarts included). Evaluations to f <= 1e-8 are PyPop7's
`n_function_evaluations` at its FITNESS_THRESHOLD stop; a run that does not
get there within the budget records its best f.

Usage (from the repository root, in the venv of setup.sh):
  .deps/venv-pypop7/bin/python scripts/reference/pypop7/run_es.py --class KIND [--out PATH] [--seeds N]
Writes JSON (the committed files: crates/es/tests/data/pypop7_<KIND>.json).
"""
import argparse
import json
import platform
import time

import numpy as np
from importlib.metadata import version
from pypop7.benchmarks import base_functions
from pypop7.optimizers.es.lmmaes import LMMAES
from pypop7.optimizers.es.rmes import RMES
from pypop7.optimizers.es.sepcmaes import SEPCMAES

CLASSES = {"sepcmaes": SEPCMAES, "lmmaes": LMMAES, "rmes": RMES}
# (function, n, evaluation budget) per class.
CASES = {
    "sepcmaes": [("sphere", 100, 200_000), ("cigar", 100, 400_000), ("sphere", 1000, 1_000_000),
                 ("rosenbrock", 100, 2_000_000)],
    "lmmaes": [("sphere", 100, 200_000), ("cigar", 100, 1_000_000), ("sphere", 1000, 1_000_000),
               ("rosenbrock", 100, 1_000_000)],
    "rmes": [("sphere", 100, 200_000), ("cigar", 100, 400_000), ("sphere", 1000, 1_000_000),
             ("rosenbrock", 100, 2_000_000)],
}


def run_one(cls, name, dim, budget, seed):
    problem = {
        "fitness_function": getattr(base_functions, name),
        "ndim_problem": dim,
        "lower_boundary": -10.0 * np.ones((dim,)),
        "upper_boundary": 10.0 * np.ones((dim,)),
    }
    options = {
        "max_function_evaluations": budget,
        "fitness_threshold": 1e-8,
        "seed_rng": seed,
        "sigma": 20.0 / 3.0,
        "verbose": False,
    }
    t0 = time.perf_counter()
    res = cls(problem, options).optimize()
    reached = res["best_so_far_y"] <= 1e-8
    return {
        "seed": seed,
        "evaluations": int(res["n_function_evaluations"]) if reached else None,
        "best_f": float(res["best_so_far_y"]),
        "restarts": int(res["_n_restart"]),
        "seconds": time.perf_counter() - t0,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--class", dest="kind", choices=sorted(CLASSES), required=True)
    ap.add_argument("--out", default=None)
    ap.add_argument("--seeds", type=int, default=11)
    args = ap.parse_args()
    cls = CLASSES[args.kind]
    out_path = args.out or f"crates/es/tests/data/pypop7_{args.kind}.json"
    out = {
        "class": cls.__name__,
        "pypop7": version("pypop7"),
        "numpy": np.__version__,
        "python": platform.python_version(),
        "setting": {"bounds": [-10.0, 10.0], "sigma": 20.0 / 3.0, "fitness_threshold": 1e-8},
        "convergence": [],
    }
    for name, dim, budget in CASES[args.kind]:
        runs = [run_one(cls, name, dim, budget, seed) for seed in range(args.seeds)]
        ev = [r["evaluations"] for r in runs]
        med = float(np.median(ev)) if all(e is not None for e in ev) else None
        row = {"function": name, "dim": dim, "budget": budget, "runs": runs,
               "median_evaluations": med,
               "median_log10_best_f": float(np.median([np.log10(max(r["best_f"], 1e-300)) for r in runs]))}
        out["convergence"].append(row)
        print(json.dumps({k: row[k] for k in ("function", "dim", "median_evaluations", "median_log10_best_f")}),
              flush=True)
    with open(out_path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
