#!/usr/bin/env python3
"""Losses and gradients of one SAC step, computed by Stable-Baselines3's own
SAC modules and loss lines, for `crates/rl/tests/torch_reference.rs` to check
the fused engine against.

Builds `stable_baselines3.sac.policies.SACPolicy` (its Actor with the squashed
diagonal Gaussian, its ContinuousCritic pair, the target critic a copy) at a
small shape with PyTorch's default initialisation from a fixed seed, a fixed
batch (s, a, r, s', done), fixed reparameterisation noise for the actor on s
and on s' (injected by replacing `torch.distributions.Normal.rsample` with the
same formula, `loc + eps * scale`, reading the given eps), a given log alpha,
and computes the critic, actor and entropy-coefficient losses with the lines
of `SAC.train` (stable_baselines3/sac/sac.py, copied below), then the gradient
of each loss with respect to every parameter.

Two cases are written:
- `sb3`: SB3 as it ships; its tanh correction is `log(1 - tanh(u)^2 + 1e-6)`.
- `sb3_epsilon0`: the same code with the distribution's `epsilon` set to 0,
  i.e. the exact `log(1 - tanh(u)^2)` that the fused engine computes (in the
  stable form `2 (ln 2 - u - softplus(-2u))`).
The batch keeps |u| moderate (max printed), where the 1e-6 moves the losses
and gradients by about 1e-6 / (1 - tanh(u)^2), so both cases are compared.

The target critic is SB3's copy of the critic, then moved off it
(`target = critic + 0.05 * N(0, 1)` per weight, a stand-in for some Polyak
steps), so that a check can tell the target from the critic. The log-std
bias of action 1 is set so that its raw value straddles SB3's upper clamp
(LOG_STD_MAX = 2) over the batch, putting the clamp's zero gradient in the
check, and that action's noise is scaled by 0.15 to keep |u| moderate.
The actor loss is taken against the unstepped critic (`SAC.train` steps the
critic with Adam first; the check is of one batch's gradients of one set of
weights, which the loss lines define).

It writes crates/rl/tests/data/sac_torch_reference.json; how to run it:
scripts/reference/torch_common.py.
"""

import copy
import os
import sys

import torch as th
import torch.nn.functional as F
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, SACPolicy

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from torch_common import ACT_DIM, BATCH, GAMMA, HIDDEN, batch_json, f32, flat, grads, header  # noqa: E402
from torch_common import out_arg, random_batch, round_to_json, setup, tensors, write_json  # noqa: E402

LOG_ALPHA = -0.7
SEED = 20260514


class Noise:
    """`Normal.rsample` with given standard-normal draws, in call order."""

    def __init__(self, draws):
        self.draws = list(draws)
        self.orig = th.distributions.Normal.rsample

    def __enter__(self):
        draws = self.draws

        def rsample(dist, sample_shape=th.Size()):
            eps = draws.pop(0)
            shape = dist._extended_shape(sample_shape)
            assert tuple(eps.shape) == tuple(shape), (eps.shape, shape)
            # torch.distributions.Normal.rsample: loc + eps * scale.
            return dist.loc + eps * dist.scale

        th.distributions.Normal.rsample = rsample
        return self

    def __exit__(self, *exc):
        th.distributions.Normal.rsample = self.orig
        assert not self.draws, "unused noise"


def sac_losses(policy, target, batch, eps_pi, eps_next, log_ent_coef, target_entropy):
    """The loss lines of SB3 2.9.2's `SAC.train`, one gradient step, with the
    critic not stepped before the actor loss (one batch's gradients of the
    same weights). Returns the losses and what the engine also reports."""
    actor, critic, critic_target = policy.actor, policy.critic, target
    obs, actions, rewards, next_obs, dones = batch
    discounts = GAMMA
    with Noise([eps_pi, eps_next]):
        # --- sac.py: SAC.train ---
        actions_pi, log_prob = actor.action_log_prob(obs)
        log_prob = log_prob.reshape(-1, 1)

        ent_coef = th.exp(log_ent_coef.detach())
        ent_coef_loss = -(log_ent_coef * (log_prob + target_entropy).detach()).mean()

        with th.no_grad():
            next_actions, next_log_prob = actor.action_log_prob(next_obs)
            next_q_values = th.cat(critic_target(next_obs, next_actions), dim=1)
            next_q_values, _ = th.min(next_q_values, dim=1, keepdim=True)
            next_q_values = next_q_values - ent_coef * next_log_prob.reshape(-1, 1)
            target_q_values = rewards + (1 - dones) * discounts * next_q_values

        current_q_values = critic(obs, actions)
        critic_loss = 0.5 * sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)

        q_values_pi = th.cat(critic(obs, actions_pi), dim=1)
        min_qf_pi, _ = th.min(q_values_pi, dim=1, keepdim=True)
        actor_loss = (ent_coef * log_prob - min_qf_pi).mean()
        # --- end of the copied lines ---
    q_mean = th.cat(current_q_values, dim=1).mean()
    return critic_loss, actor_loss, ent_coef_loss, log_prob.mean(), q_mean


def main():
    out_path = out_arg(__doc__.split("\n")[0], "sac_torch_reference.json")

    obs_space, act_space = setup(SEED)
    policy = SACPolicy(obs_space, act_space, lr_schedule=lambda _: 3e-4, net_arch=list(HIDDEN))
    # The target critic: SB3's copy, moved off the critic.
    target = copy.deepcopy(policy.critic_target)
    with th.no_grad():
        for p in target.parameters():
            p.add_(0.05 * th.randn_like(p))

    gen, batch = random_batch(SEED + 1)
    obs, actions, rewards, next_obs, _ = batch
    eps_pi = th.randn(BATCH, ACT_DIM, generator=gen)
    eps_next = th.randn(BATCH, ACT_DIM, generator=gen)
    # The upper log-std clamp active on about half of the rows of action 1:
    # its bias moved so the raw values straddle LOG_STD_MAX, none within 1e-3
    # of it (where f32 rounding could put a value on either side). That
    # action's noise is scaled down so that |u| stays moderate at std e^2.
    with th.no_grad():
        for x in (obs, next_obs):
            raw = policy.actor.log_std(policy.actor.latent_pi(x))[:, 1]
            assert raw.max() - raw.min() > 0.01
        raw = policy.actor.log_std(policy.actor.latent_pi(obs))[:, 1]
        policy.actor.log_std.bias[1] += LOG_STD_MAX - raw.median() - 1e-3
        for x in (obs, next_obs):
            raw = policy.actor.log_std(policy.actor.latent_pi(x))[:, 1]
            assert (raw - LOG_STD_MAX).abs().min() > 1e-3, raw
    eps_pi[:, 1] *= 0.15
    eps_next[:, 1] *= 0.15
    # Round the inputs to what the JSON holds.
    round_to_json(obs, next_obs, actions, rewards, eps_pi, eps_next)
    log_ent_coef = th.tensor([LOG_ALPHA], dtype=th.float32, requires_grad=True)
    target_entropy = float(-ACT_DIM)

    actor_named = list(policy.actor.named_parameters())
    critic_named = list(policy.critic.named_parameters())

    # How far the clamp and the tanh correction are exercised.
    with th.no_grad():
        latent = policy.actor.latent_pi(obs)
        ls_raw = policy.actor.log_std(latent)
        mean = policy.actor.mu(latent)
        u = mean + th.exp(th.clamp(ls_raw, LOG_STD_MIN, LOG_STD_MAX)) * eps_pi
    clamped = int((ls_raw > LOG_STD_MAX).sum())
    assert 0 < clamped < ls_raw.numel()
    print(f"raw log std in [{ls_raw.min():.3f}, {ls_raw.max():.3f}] (clamp [{LOG_STD_MIN}, {LOG_STD_MAX}], "
          f"{clamped} of {ls_raw.numel()} above); "
          f"max |u| {u.abs().max():.3f}; min 1 - tanh(u)^2 {(1 - th.tanh(u) ** 2).min():.3e}")

    cases = {}
    for name, epsilon in [("sb3", policy.actor.action_dist.epsilon), ("sb3_epsilon0", 0.0)]:
        saved = policy.actor.action_dist.epsilon
        policy.actor.action_dist.epsilon = epsilon
        critic_loss, actor_loss, ent_coef_loss, logp_mean, q_mean = sac_losses(
            policy, target, batch, eps_pi, eps_next, log_ent_coef, target_entropy
        )
        policy.actor.action_dist.epsilon = saved
        cases[name] = {
            "squash_epsilon": epsilon,
            "critic_loss": f32(critic_loss.item()),
            "actor_loss": f32(actor_loss.item()),
            "alpha_loss": f32(ent_coef_loss.item()),
            "logp_mean": f32(logp_mean.item()),
            "q_mean": f32(q_mean.item()),
            "critic_grad": grads(critic_loss, critic_named),
            "actor_grad": grads(actor_loss, actor_named),
            "log_alpha_grad": flat(th.autograd.grad(ent_coef_loss, [log_ent_coef])[0])[0],
        }
        print(f"{name}: critic {critic_loss.item():.6f} actor {actor_loss.item():.6f} "
              f"alpha {ent_coef_loss.item():.6f} logp {logp_mean.item():.6f}")

    out = {
        **header(
            "Losses and gradients of one SAC step by Stable-Baselines3's modules and SAC.train loss lines "
            "(scripts/reference/torch_sac/gen_reference.py). Linear weights are [out, in] (PyTorch)."
        ),
        "log_alpha": f32(LOG_ALPHA),
        "target_entropy": target_entropy,
        "log_std_min": LOG_STD_MIN,
        "log_std_max": LOG_STD_MAX,
        "actor": tensors(actor_named),
        "critic": tensors(critic_named),
        "critic_target": tensors(list(target.named_parameters())),
        **batch_json(batch),
        "eps_pi": flat(eps_pi),
        "eps_next": flat(eps_next),
        "cases": cases,
    }
    write_json(out, out_path)


if __name__ == "__main__":
    main()
