#!/usr/bin/env python3
"""Stable-Baselines3's own TD3 with the settings of the `td3` preset, as a
peer of `rpsa train --algo td3`: 256-256 networks, lr 1e-3, batch 256,
tau 0.005, gamma 0.99, learning_starts 100, train_freq 1, gradient_steps 1,
policy delay 2, target noise 0.2 clipped at 0.5, NormalActionNoise(0, 0.1)
(the RL Zoo's). Evaluations as the learners grid makes them: every
`--every` steps (and at 0), 10 deterministic episodes of the actor, written
as eval.jsonl lines ({"step", "grid_step", "eval/return", "eval/return_std"}),
and a config.toml naming the run (algo, env, seed, steps, learning_starts), so
that `rpsa report --reference sb3-td3=DIR` reads the run directories under DIR
beside the grid's runs. `--config-only` writes just config.toml (for a run
directory without one) and exits.

Usage (a venv of scripts/reference/sb3/requirements-sb3.txt):
  /work/.venvs/torch_sac/bin/python scripts/reference/sb3/td3_sb3.py \
      --env HalfCheetah-v5 --seed 0 --steps 100000 \
      --out results/td3_learning_starts/sb3_ls100/HalfCheetah-v5/seed0
"""
import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise


def evaluate(model, env_id, seed, step, episodes):
    env = gym.make(env_id)
    rets = []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed * 1_000_003 + step + e)
        done, ret = False, 0.0
        while not done:
            a, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(a)
            ret += float(r)
            done = term or trunc
        rets.append(ret)
    return float(np.mean(rets)), float(np.std(rets))


class Evals(BaseCallback):
    def __init__(self, a, path):
        super().__init__()
        self.a, self.path, self.next = a, path, a.every

    def _on_step(self):
        if self.num_timesteps >= self.next:
            self.write(self.next)
            self.next += self.a.every
        return True

    def write(self, step):
        m, s = evaluate(self.model, self.a.env, self.a.seed, step, self.a.episodes)
        rec = {"step": float(step), "grid_step": float(step), "eval/return": m, "eval/return_std": s,
               "time/wall_s": time.time() - T0}
        with open(self.path, "a") as f:
            f.write(json.dumps(rec) + "\n")
        print(json.dumps(rec), flush=True)


def write_config(a):
    """The keys `rpsa report` identifies a run by, written atomically."""
    path = os.path.join(a.out, "config.toml")
    with open(path + ".tmp", "w") as f:
        f.write(f'algo = "td3"\nenv = "{a.env}"\nseed = {a.seed}\nsteps = {a.steps}\n'
                f'# Stable-Baselines3 TD3 (scripts/reference/sb3/td3_sb3.py)\n'
                f'[td3]\nlearning_starts = {a.learning_starts}\n')
    os.replace(path + ".tmp", path)


def main():
    global T0
    p = argparse.ArgumentParser()
    p.add_argument("--env", default="HalfCheetah-v5")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--every", type=int, default=5000)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--learning-starts", type=int, default=100)
    p.add_argument("--out", required=True)
    p.add_argument("--config-only", action="store_true")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    write_config(a)
    if a.config_only:
        return
    torch.set_num_threads(1)
    path = os.path.join(a.out, "eval.jsonl")
    if os.path.exists(path):
        os.remove(path)
    env = gym.make(a.env)
    n = env.action_space.shape[0]
    model = TD3("MlpPolicy", env, learning_rate=1e-3, buffer_size=1_000_000,
                learning_starts=a.learning_starts, batch_size=256, tau=0.005, gamma=0.99,
                train_freq=1, gradient_steps=1, policy_delay=2, target_policy_noise=0.2,
                target_noise_clip=0.5, action_noise=NormalActionNoise(np.zeros(n), 0.1 * np.ones(n)),
                policy_kwargs=dict(net_arch=[256, 256]), seed=a.seed, device="cpu", verbose=0)
    cb = Evals(a, path)
    T0 = time.time()
    cb.model = model
    cb.write(0)
    model.learn(total_timesteps=a.steps, callback=cb)
    with open(os.path.join(a.out, "meta.json"), "w") as f:
        json.dump({"peer": "stable-baselines3 TD3", "sb3": __import__("stable_baselines3").__version__,
                   "torch": torch.__version__, "env": a.env, "seed": a.seed,
                   "learning_starts": a.learning_starts}, f)
        f.write("\n")


if __name__ == "__main__":
    main()
