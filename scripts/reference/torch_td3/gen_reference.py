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

It writes crates/rl/tests/data/td3_torch_reference.json; how to run it:
scripts/reference/torch_common.py.
"""

import os
import sys

import torch as th
import torch.nn.functional as F
from stable_baselines3.td3.policies import TD3Policy

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from torch_common import ACT_DIM, BATCH, GAMMA, HIDDEN, batch_json, f32, flat, grads, header  # noqa: E402
from torch_common import out_arg, random_batch, round_to_json, setup, tensors, write_json  # noqa: E402

TARGET_POLICY_NOISE = 0.2
TARGET_NOISE_CLIP = 0.5
SEED = 20261221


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


def main():
    out_path = out_arg(__doc__.split("\n")[0], "td3_torch_reference.json")

    obs_space, act_space = setup(SEED)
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

    gen, batch = random_batch(SEED + 1, next_obs_scale=2.0)
    obs, actions, rewards, next_obs, _ = batch
    draws = th.randn(BATCH, ACT_DIM, generator=gen)
    draws[0, 0], draws[3, 1], draws[5, 0] = 3.5, -4.0, 2.9
    # SB3: noise = actions.clone().normal_(0, target_policy_noise).clamp(-clip, clip)
    noise = (draws * TARGET_POLICY_NOISE).clamp(-TARGET_NOISE_CLIP, TARGET_NOISE_CLIP)
    round_to_json(obs, next_obs, actions, rewards, noise)
    clipped = int(((draws * TARGET_POLICY_NOISE).abs() > TARGET_NOISE_CLIP).sum())
    with th.no_grad():
        pre = policy.actor_target(next_obs) + noise
    outside = int((pre.abs() > 1).sum())
    print(f"noise clipped at {clipped} of {noise.numel()}; next actions outside [-1, 1] before the clamp: {outside}")
    assert clipped >= 2 and outside >= 1, (clipped, outside)

    actor_named = list(policy.actor.named_parameters())
    critic_named = list(policy.critic.named_parameters())
    critic_loss, actor_loss, q_mean = td3_losses(policy, batch, noise)
    print(f"critic {critic_loss.item():.6f} actor {actor_loss.item():.6f} q_mean {q_mean.item():.6f}")
    out = {
        **header(
            "Losses and gradients of one TD3 step by Stable-Baselines3's modules and TD3.train loss lines "
            "(scripts/reference/torch_td3/gen_reference.py). Linear weights are [out, in] (PyTorch)."
        ),
        "target_policy_noise": TARGET_POLICY_NOISE,
        "target_noise_clip": TARGET_NOISE_CLIP,
        "actor": tensors(actor_named),
        "actor_target": tensors(list(policy.actor_target.named_parameters())),
        "critic": tensors(critic_named),
        "critic_target": tensors(list(policy.critic_target.named_parameters())),
        **batch_json(batch),
        "noise": flat(noise),
        "critic_loss": f32(critic_loss.item()),
        "actor_loss": f32(actor_loss.item()),
        "q_mean": f32(q_mean.item()),
        "critic_grad": grads(critic_loss, critic_named),
        "actor_grad": grads(actor_loss, actor_named),
    }
    write_json(out, out_path)


if __name__ == "__main__":
    main()
