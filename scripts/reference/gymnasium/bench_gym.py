#!/usr/bin/env python3
"""Gymnasium's env.step throughput, measured as /work/shared/PEERS.md describes.

    .deps/venv-gym/bin/python scripts/reference/gymnasium/bench_gym.py [--steps 20000] [--repeats 3] [ID ...]

gym.make(ID) with its default wrappers, pre-drawn uniform random actions
(float32, from the action space), reset on terminated or truncated; the median
steps/s over the repeats. Also a bare `mujoco.mj_step(m, d, nstep=frame_skip)`
loop in Python (env steps/s). One JSON line per task, then a table. Run it in
the same session as `rpsa bench env` so the two are comparable.
"""

import argparse
import json
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np


def bench(env_id, steps, repeats):
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, size=(steps, low.size)).astype(np.float32)
    rates = []
    for r in range(repeats):
        env.reset(seed=r)
        t0 = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    u = env.unwrapped
    m, d, fs = u.model, u.data, u.frame_skip
    raw = []
    for r in range(repeats):
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        for a in actions:
            d.ctrl[:] = a
            mujoco.mj_step(m, d, nstep=fs)
        raw.append(steps / (time.perf_counter() - t0))
    return {"env": env_id, "steps": steps, "repeats": repeats, "gym_steps_per_s": statistics.median(rates),
            "python_raw_env_steps_per_s": statistics.median(raw), "frame_skip": fs}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("envs", nargs="*", default=["Hopper-v5", "HalfCheetah-v5", "Ant-v5", "Humanoid-v5"])
    args = ap.parse_args()
    rows = []
    for env_id in args.envs:
        row = bench(env_id, args.steps, args.repeats)
        print(json.dumps(row), flush=True)
        rows.append(row)
    print(f"{'env':<16} {'gym env.step/s':>15} {'python mj_step loop (env steps/s)':>34}")
    for r in rows:
        print(f"{r['env']:<16} {r['gym_steps_per_s']:>15.0f} {r['python_raw_env_steps_per_s']:>34.0f}")


if __name__ == "__main__":
    main()
