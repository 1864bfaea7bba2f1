#!/usr/bin/env python3
"""Training throughput on a Python gymnasium.Env through the env callable
(`env=lambda: gymnasium.make(ID)`) against the built-in task (`env=ID`), in one
process, alternated: environment steps per wall second of `rpsa.train` (the
whole run: rollouts, updates, the two evaluations of the grid).

Two algorithms: `r1es` (no gradient steps: the environment is the cost, so this
shows what stepping a Python env costs) and `sac` (one gradient step per env
step: the usual case). The built-in task runs `threads` rollout workers, the
callable one (a Python env is stepped one call at a time under the GIL).

Usage: bench_train.py [--env Hopper-v5] [--repeats 3] [--r1es-steps 30000] [--sac-steps 3000] [--threads 2]
"""
import argparse
import json
import statistics
import tempfile
import time

import gymnasium

import rpsa


def one(algo, env, steps, threads, seed, out):
    cfg = {"eval": {"every_steps": steps, "episodes": 2, "select_episodes": 1}, "threads": threads}
    t0 = time.perf_counter()
    r = rpsa.train(algo=algo, env=env, steps=steps, seed=seed, out=out, config=cfg, verbose=False)
    return r.total_steps / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--r1es-steps", type=int, default=30_000)
    ap.add_argument("--sac-steps", type=int, default=3_000)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    env_id = args.env
    kinds = {"builtin": env_id, "callable": lambda: gymnasium.make(env_id)}
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for algo, steps in (("r1es", args.r1es_steps), ("sac", args.sac_steps)):
            rates = {k: [] for k in kinds}
            for r in range(args.repeats):
                for name in (list(kinds) if r % 2 == 0 else list(kinds)[::-1]):
                    rate = one(algo, kinds[name], steps, args.threads, r, f"{tmp}/{algo}-{name}-{r}")
                    rates[name].append(rate)
                    print(json.dumps({"algo": algo, "env": name, "repeat": r, "steps_per_s": rate}),
                          flush=True)
            ratios = [b / c for b, c in zip(rates["builtin"], rates["callable"])]
            out.append({"algo": algo, "steps": steps, "threads_builtin": args.threads,
                        "median_steps_per_s": {k: statistics.median(v) for k, v in rates.items()},
                        "ratio_builtin_over_callable": {"median": statistics.median(ratios),
                                                        "min": min(ratios), "max": max(ratios)}})
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
