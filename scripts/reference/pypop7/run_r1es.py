#!/usr/bin/env python3
"""PyPop7 0.0.82 R1ES reference data for rpsa-es.

Runs `pypop7.optimizers.es.r1es.R1ES` on `pypop7.benchmarks.base_functions`
(sphere, ellipsoid, rosenbrock, cigar, discus) at n = 10, 100, 1000, bounds
[-10, 10]^n (the initial mean is drawn uniformly inside them by PyPop7),
sigma = 20/3, fitness_threshold = 1e-8, seeds 0..4, other options default.
Evaluations to f <= 1e-8 are PyPop7's `n_function_evaluations` at its
FITNESS_THRESHOLD stop (the initial mean's evaluation included).

Also times one generation (lambda = 10) at n = 1e4, 1e5, 1e6 the way R1ES runs
it (`iterate` + `_update_distribution`, sphere evaluations included).

Usage: run_r1es.py [--out PATH] [--functions a,b] [--dims 10,100] [--seeds N]
                   [--timing-only] [--no-timing] [--merge OLD.json]
(the committed file: a full run, then `--dims 10 --no-timing --merge` of it)
Writes JSON (see `crates/es/tests/data/pypop7_r1es.json`).
"""
import argparse
import json
import platform
import time

import numpy as np
from importlib.metadata import version
from pypop7.benchmarks import base_functions
from pypop7.optimizers.es.r1es import R1ES

BUDGET = {10: 100_000, 100: 400_000, 1000: 500_000}
# n = 10 is cheap and its medians are noisy (rosenbrock: 27k-48k over 5 seeds): 15 seeds there.
SEEDS = {10: 15, 100: 5, 1000: 5}


def run_one(name, dim, seed):
    func = getattr(base_functions, name)
    problem = {
        "fitness_function": func,
        "ndim_problem": dim,
        "lower_boundary": -10.0 * np.ones((dim,)),
        "upper_boundary": 10.0 * np.ones((dim,)),
    }
    options = {
        "max_function_evaluations": BUDGET[dim],
        "fitness_threshold": 1e-8,
        "seed_rng": seed,
        "sigma": 20.0 / 3.0,
        "verbose": False,
    }
    t0 = time.perf_counter()
    res = R1ES(problem, options).optimize()
    dt = time.perf_counter() - t0
    reached = res["best_so_far_y"] <= 1e-8
    return {
        "seed": seed,
        "evaluations": int(res["n_function_evaluations"]) if reached else None,
        "best_f": float(res["best_so_far_y"]),
        "restarts": int(res["_n_restart"]),
        "seconds": dt,
    }


def time_generation(dim, lam=10, repeats=3):
    """Seconds per R1ES generation at dimension dim, lambda = lam."""
    problem = {
        "fitness_function": base_functions.sphere,
        "ndim_problem": dim,
        "lower_boundary": -10.0 * np.ones((dim,)),
        "upper_boundary": 10.0 * np.ones((dim,)),
    }
    options = {"max_function_evaluations": np.inf, "seed_rng": 0, "sigma": 20.0 / 3.0,
               "n_individuals": lam, "verbose": False}
    es = R1ES(problem, options)
    es.start_time = time.time()
    x, mean, p, s, y = es.initialize()
    gens = max(2, int(2e6 // dim))  # about 2e6 coordinates per sample set... at least 2 generations
    best = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(gens):
            y_bak = np.copy(y)
            x, y = es.iterate(x, mean, p, y)
            mean, p, s = es._update_distribution(x, mean, p, s, y, y_bak)
        best.append((time.perf_counter() - t0) / gens)
    return {"dim": dim, "lambda": lam, "generations": gens, "seconds_per_generation": min(best),
            "all": best}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="crates/es/tests/data/pypop7_r1es.json")
    ap.add_argument("--functions", default="sphere,ellipsoid,rosenbrock,cigar,discus")
    ap.add_argument("--dims", default="10,100,1000")
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: 15 at n=10, else 5)")
    ap.add_argument("--timing-only", action="store_true")
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--merge", help="replace the matching rows of this JSON file and write the result to --out")
    args = ap.parse_args()
    out = {
        "pypop7": version("pypop7"),
        "numpy": np.__version__,
        "python": platform.python_version(),
        "setting": {"bounds": [-10.0, 10.0], "sigma": 20.0 / 3.0, "fitness_threshold": 1e-8,
                    "budget": {str(k): v for k, v in BUDGET.items()}},
        "convergence": [],
        "timing": [],
    }
    if not args.timing_only:
        for name in args.functions.split(","):
            for dim in [int(d) for d in args.dims.split(",")]:
                runs = [run_one(name, dim, seed) for seed in range(args.seeds or SEEDS[dim])]
                ev = [r["evaluations"] for r in runs]
                med = float(np.median(ev)) if all(e is not None for e in ev) else None
                row = {"function": name, "dim": dim, "runs": runs, "median_evaluations": med,
                       "median_best_f": float(np.median([r["best_f"] for r in runs]))}
                out["convergence"].append(row)
                print(json.dumps({k: row[k] for k in ("function", "dim", "median_evaluations", "median_best_f")}),
                      flush=True)
    if not args.no_timing:
        for dim in (10_000, 100_000, 1_000_000):
            t = time_generation(dim)
            out["timing"].append(t)
            print(json.dumps(t), flush=True)
    if args.merge:
        with open(args.merge) as f:
            old = json.load(f)
        new_keys = {(r["function"], r["dim"]) for r in out["convergence"]}
        out["convergence"] = [r for r in old["convergence"] if (r["function"], r["dim"]) not in new_keys] + out["convergence"]
        out["convergence"].sort(key=lambda r: (["sphere", "ellipsoid", "rosenbrock", "cigar", "discus"].index(r["function"]), r["dim"]))
        out["timing"] = out["timing"] or old.get("timing", [])
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
