#!/usr/bin/env python3
"""Losses and gradients of one TD3 step, computed by Stable-Baselines3's own
TD3 modules and the loss lines of `TD3.train`, for
`crates/rl/tests/td3_torch_reference.rs` to check the TD3 engine against.

Builds `stable_baselines3.td3.policies.TD3Policy` (its deterministic tanh
Actor, the ContinuousCritic pair, the target actor and target critic) at a
small shape with PyTorch's default initialisation from a fixed seed, a fixed
batch (s, a, r, s', done) and fixed target policy smoothing noise, and
computes the critic and actor losses with the lines of `TD3.train`
(stable_baselines3/td3/td3.py, copied below), then the gradient of each with
respect to every parameter.

The targets are SB3's copies, then moved off the online networks
(`target = online + 0.05 * N(0, 1)` per weight, a stand-in for some Polyak
steps), so that a check can tell them apart. The target actor's first action is moved near saturation (its last bias
+2). The smoothing noise is SB3's
`normal_(0, target_policy_noise).clamp(-target_noise_clip, target_noise_clip)`
of given standard-normal draws, some of them large, so that the clip is in the
check; some next actions leave [-1, 1] before their clamp too (asserted).
The actor loss is taken against the unstepped critic (`TD3.train` steps the
critic first; the check is of one batch's gradients of one set of weights).

Run from the repository root (the venv of scripts/reference/torch_sac):
    python3 -m venv /work/.venvs/torch_sac
    /work/.venvs/torch_sac/bin/pip install -r scripts/reference/torch_sac/requirements.txt
    /work/.venvs/torch_sac/bin/python scripts/reference/torch_td3/gen_reference.py
It writes crates/rl/tests/data/td3_torch_reference.json (weights in PyTorch's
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
import torch.nn.functional as F
from stable_baselines3.td3.policies import TD3Policy

OBS_DIM, ACT_DIM, HIDDEN, BATCH = 3, 2, [16, 16], 8
GAMMA = 0.99
TARGET_POLICY_NOISE = 0.2
TARGET_NOISE_CLIP = 0.5
SEED = 20261221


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


def td3_losses(policy, batch, noise):
    """The loss lines of SB3 2.9.2's `TD3.train`, one gradient step, with the
    smoothing noise given and the critic not stepped before the actor loss."""
    actor, actor_target = policy.actor, policy.actor_target
    critic, critic_target = policy.critic, policy.critic_target
    obs, actions, rewards, next_obs, dones = batch
    discounts = GAMMA
    # --- td3.py: TD3.train ---
    with th.no_grad():
        # Select action according to policy and add clipped noise
        # (here: `noise` is normal_(0, target_policy_noise).clamp(...) of given draws)
        next_actions = (actor_target(next_obs) + noise).clamp(-1, 1)

        # Compute the next Q-values: min over all critics targets
        next_q_values = th.cat(critic_target(next_obs, next_actions), dim=1)
        next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
        target_q_values = rewards + (1 - dones) * discounts * next_q_values

    # Get current Q-values estimates for each critic network
    current_q_values = critic(obs, actions)

    # Compute critic loss
    critic_loss = sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)

    # Compute actor loss
    actor_loss = -critic.q1_forward(obs, actor(obs)).mean()
    # --- end of the copied lines ---
    q_mean = th.cat(current_q_values, dim=1).mean()
    return critic_loss, actor_loss, q_mean


def grads(loss, named):
    names = [n for n, _ in named]
    ps = [p for _, p in named]
    gs = th.autograd.grad(loss, ps, retain_graph=True, allow_unused=True)
    return {n: flat(th.zeros_like(p) if g is None else g) for n, p, g in zip(names, ps, gs)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    ap.add_argument("--out", default=os.path.join(root, "crates/rl/tests/data/td3_torch_reference.json"))
    args = ap.parse_args()

    th.manual_seed(SEED)
    th.set_num_threads(1)
    obs_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)
    policy = TD3Policy(obs_space, act_space, lr_schedule=lambda _: 1e-3, net_arch=list(HIDDEN))
    with th.no_grad():
        for net in (policy.actor_target, policy.critic_target):
            for p in net.parameters():
                p.add_(0.05 * th.randn_like(p))
        # Larger critic weights, so that the actor's gradient is well above
        # f32 rounding (PyTorch's initialisation gives a small one at 16-16).
        for p in list(policy.critic.parameters()) + list(policy.critic_target.parameters()):
            p.mul_(4.0)
        # The target actor's first action near saturation, so that the clamp
        # of the smoothed next action to [-1, 1] is in the check.
        policy.actor_target.mu[-2].bias[0] += 2.0

    gen = th.Generator().manual_seed(SEED + 1)
    obs = th.randn(BATCH, OBS_DIM, generator=gen)
    next_obs = 2.0 * th.randn(BATCH, OBS_DIM, generator=gen)
    actions = th.rand(BATCH, ACT_DIM, generator=gen) * 1.8 - 0.9
    rewards = th.randn(BATCH, 1, generator=gen)
    dones = th.tensor([[0.0], [0.0], [1.0], [0.0], [0.0], [0.0], [1.0], [0.0]])
    draws = th.randn(BATCH, ACT_DIM, generator=gen)
    draws[0, 0], draws[3, 1], draws[5, 0] = 3.5, -4.0, 2.9
    # SB3: noise = actions.clone().normal_(0, target_policy_noise).clamp(-clip, clip)
    noise = (draws * TARGET_POLICY_NOISE).clamp(-TARGET_NOISE_CLIP, TARGET_NOISE_CLIP)
    for t in (obs, next_obs, actions, rewards, noise):
        t.copy_(th.tensor([f32(x) for x in t.reshape(-1).tolist()]).reshape(t.shape))
    clipped = int(((draws * TARGET_POLICY_NOISE).abs() > TARGET_NOISE_CLIP).sum())
    with th.no_grad():
        pre = policy.actor_target(next_obs) + noise
    outside = int((pre.abs() > 1).sum())
    print(f"noise clipped at {clipped} of {noise.numel()}; next actions outside [-1, 1] before the clamp: {outside}")
    assert clipped >= 2 and outside >= 1, (clipped, outside)
    batch = (obs, actions, rewards, next_obs, dones)

    actor_named = list(policy.actor.named_parameters())
    critic_named = list(policy.critic.named_parameters())
    critic_loss, actor_loss, q_mean = td3_losses(policy, batch, noise)
    print(f"critic {critic_loss.item():.6f} actor {actor_loss.item():.6f} q_mean {q_mean.item():.6f}")
    out = {
        "about": "Losses and gradients of one TD3 step by Stable-Baselines3's modules and TD3.train loss lines "
        "(scripts/reference/torch_td3/gen_reference.py). Linear weights are [out, in] (PyTorch).",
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
        "target_policy_noise": TARGET_POLICY_NOISE,
        "target_noise_clip": TARGET_NOISE_CLIP,
        "actor": tensors(actor_named),
        "actor_target": tensors(list(policy.actor_target.named_parameters())),
        "critic": tensors(critic_named),
        "critic_target": tensors(list(policy.critic_target.named_parameters())),
        "obs": flat(obs),
        "actions": flat(actions),
        "rewards": flat(rewards),
        "next_obs": flat(next_obs),
        "dones": flat(dones),
        "noise": flat(noise),
        "critic_loss": f32(critic_loss.item()),
        "actor_loss": f32(actor_loss.item()),
        "q_mean": f32(q_mean.item()),
        "critic_grad": grads(critic_loss, critic_named),
        "actor_grad": grads(actor_loss, actor_named),
    }
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    os.replace(tmp, args.out)
    print(f"wrote {args.out} ({os.path.getsize(args.out)} bytes)")


if __name__ == "__main__":
    main()
