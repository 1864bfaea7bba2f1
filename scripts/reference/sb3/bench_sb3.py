#!/usr/bin/env python3
"""SAC training throughput of Stable-Baselines3 (torch) or sbx (JAX), measured
as in shared/PEERS.md: Hopper-v5, batch 256, lr 3e-4, learning_starts 1000,
one gradient step per env step, 6000 timesteps, CPU; steps/s counted after
learning starts: (total - learning_starts) / (t_end - t_at_learning_starts),
and for sbx also from step 1500 to leave its JIT compilation out.

Usage (from the repository root, in the matching venv):
  .deps/venv-sb3/bin/python scripts/reference/sb3/bench_sb3.py --lib sb3 --threads 1
  taskset -c 0 .deps/venv-sbx/bin/python scripts/reference/sb3/bench_sb3.py --lib sbx
Prints one JSON line.
"""
import argparse
import json
import time


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--lib", choices=["sb3", "sbx"], default="sb3")
    p.add_argument("--env", default="Hopper-v5")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (sb3)")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    import gymnasium as gym
    from stable_baselines3.common.callbacks import BaseCallback

    if a.lib == "sb3":
        import torch

        torch.set_num_threads(a.threads)
        from stable_baselines3 import SAC
    else:
        from sbx import SAC

    marks = {}

    class Clock(BaseCallback):
        def _on_step(self):
            n = self.num_timesteps
            if n in (a.learning_starts, 1500, a.steps):
                marks[n] = time.perf_counter()
            return True

    env = gym.make(a.env)
    model = SAC("MlpPolicy", env, batch_size=a.batch_size, learning_rate=a.lr,
                learning_starts=a.learning_starts, train_freq=1, gradient_steps=1,
                seed=a.seed, device="cpu") if a.lib == "sb3" else \
        SAC("MlpPolicy", env, batch_size=a.batch_size, learning_rate=a.lr,
            learning_starts=a.learning_starts, train_freq=1, gradient_steps=1, seed=a.seed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=a.steps, callback=Clock())
    t1 = time.perf_counter()
    end = marks.get(a.steps, t1)
    out = {
        "lib": a.lib, "env": a.env, "threads": a.threads, "batch_size": a.batch_size,
        "steps": a.steps, "learning_starts": a.learning_starts, "seconds": t1 - t0,
        "steps_per_s_after_learning_starts": (a.steps - a.learning_starts) / (end - marks[a.learning_starts]),
    }
    if 1500 in marks and a.steps > 1500:
        out["steps_per_s_after_1500"] = (a.steps - 1500) / (end - marks[1500])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
