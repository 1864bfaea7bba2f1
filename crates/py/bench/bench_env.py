#!/usr/bin/env python3
"""Env steps/s from Python: rpsa.make(ID) against gymnasium.make(ID), in one
process, alternated in blocks: the same 20,000 uniform random actions (seeded),
`reset` on terminated or truncated, the full gymnasium.Env API each step
(obs, reward, terminated, truncated, info), as scripts/reference/gymnasium/bench_gym.py.

Usage: bench_env.py [--env Hopper-v5] [--steps 20000] [--repeats 5]
"""
import argparse
import json
import statistics
import time

import gymnasium
import numpy as np

import rpsa


def run(env, actions, seed):
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return len(actions) / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    envs = {"rpsa": rpsa.make(args.env), "gymnasium": gymnasium.make(args.env)}
    space = envs["gymnasium"].action_space
    actions = np.random.default_rng(0).uniform(space.low, space.high,
                                               (args.steps, space.shape[0]))
    rates = {k: [] for k in envs}
    for r in range(args.repeats):
        for name in (list(envs) if r % 2 == 0 else list(envs)[::-1]):
            rates[name].append(run(envs[name], actions, seed=r))
            print(json.dumps({"env": args.env, "lib": name, "repeat": r,
                              "steps_per_s": rates[name][-1]}), flush=True)
    ratios = [a / b for a, b in zip(rates["rpsa"], rates["gymnasium"])]
    print(json.dumps({"env": args.env, "median_steps_per_s": {k: statistics.median(v) for k, v in rates.items()},
                      "ratio_rpsa_over_gymnasium": {"median": statistics.median(ratios),
                                                    "min": min(ratios), "max": max(ratios)}}, indent=1))


if __name__ == "__main__":
    main()
