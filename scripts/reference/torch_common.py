"""What the PyTorch reference scripts (torch_sac/, torch_td3/) share: the
shape of the reference problem, its seeded batch, float32 values written as
the shortest decimals that read back exactly, parameters and gradients as
JSON, and the atomic write of the JSON file. The scripts import it by putting
this folder on `sys.path`.

The scripts run from the repository root in one venv:
    python3 -m venv /work/.venvs/torch_sac
    /work/.venvs/torch_sac/bin/pip install -r scripts/reference/torch_sac/requirements.txt
    /work/.venvs/torch_sac/bin/python scripts/reference/torch_<sac|td3>/gen_reference.py
Each writes its JSON under crates/rl/tests/data/ (weights in PyTorch's
layout: a Linear's weight is [out, in]).
"""

import argparse
import json
import os
import sys

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch as th

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# The reference problem: observation and action widths, hidden layers,
# batch size, discount.
OBS_DIM, ACT_DIM, HIDDEN, BATCH = 3, 2, [16, 16], 8
GAMMA = 0.99


def f32(x: float) -> float:
    """The shortest decimal that reads back as the same float32 (checked)."""
    s = str(np.float32(x))
    v = float(s)
    assert np.float32(v) == np.float32(x), (x, s)
    return v


def flat(t: th.Tensor) -> list:
    return [f32(x) for x in t.detach().to(th.float32).reshape(-1).tolist()]


def tensors(named) -> dict:
    return {n: {"shape": list(p.shape), "data": flat(p)} for n, p in named}


def grads(loss, named) -> dict:
    """The gradient of `loss` with respect to each named parameter (zeros
    where it does not depend on one), flattened."""
    names = [n for n, _ in named]
    ps = [p for _, p in named]
    gs = th.autograd.grad(loss, ps, retain_graph=True, allow_unused=True)
    return {n: flat(th.zeros_like(p) if g is None else g) for n, p, g in zip(names, ps, gs)}


def round_to_json(*ts):
    """Rounds each tensor in place to the values its JSON holds."""
    for t in ts:
        t.copy_(th.tensor([f32(x) for x in t.reshape(-1).tolist()]).reshape(t.shape))


def setup(seed: int):
    """Seeds PyTorch's global generator with `seed` on one thread; returns an
    unbounded float32 observation space and the action space [-1, 1]."""
    th.manual_seed(seed)
    th.set_num_threads(1)
    obs_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)
    return obs_space, act_space


def random_batch(seed: int, next_obs_scale: float = 1.0):
    """A batch (s, a, r, s', done) drawn from a generator seeded `seed`:
    s and s' / `next_obs_scale` standard normal, a uniform in [-0.9, 0.9],
    r standard normal, two terminal rows. Returns the generator, for the
    script's further draws, and the batch."""
    gen = th.Generator().manual_seed(seed)
    obs = th.randn(BATCH, OBS_DIM, generator=gen)
    next_obs = next_obs_scale * th.randn(BATCH, OBS_DIM, generator=gen)
    actions = th.rand(BATCH, ACT_DIM, generator=gen) * 1.8 - 0.9
    rewards = th.randn(BATCH, 1, generator=gen)
    dones = th.tensor([[0.0], [0.0], [1.0], [0.0], [0.0], [0.0], [1.0], [0.0]])
    return gen, (obs, actions, rewards, next_obs, dones)


def header(about: str) -> dict:
    """The JSON's first keys: what it is, the versions, the problem's shape."""
    return {
        "about": about,
        "versions": {
            "python": sys.version.split()[0],
            "torch": th.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "numpy": np.__version__,
        },
        "obs_dim": OBS_DIM,
        "act_dim": ACT_DIM,
        "hidden": HIDDEN,
        "batch": BATCH,
        "gamma": GAMMA,
    }


def batch_json(batch) -> dict:
    """The batch (s, a, r, s', done) under the keys the tests read."""
    obs, actions, rewards, next_obs, dones = batch
    return {
        "obs": flat(obs),
        "actions": flat(actions),
        "rewards": flat(rewards),
        "next_obs": flat(next_obs),
        "dones": flat(dones),
    }


def out_arg(description: str, data_file: str) -> str:
    """`--out`, by default `crates/rl/tests/data/<data_file>`."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default=os.path.join(ROOT, "crates/rl/tests/data", data_file))
    return ap.parse_args().out


def write_json(out: dict, path: str):
    """Writes `out` compactly to `path` (through a temporary file)."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    os.replace(tmp, path)
    print(f"wrote {path} ({os.path.getsize(path)} bytes)")
