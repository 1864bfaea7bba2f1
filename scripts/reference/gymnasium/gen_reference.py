#!/usr/bin/env python3
"""Generates Gymnasium reference trajectories for crates/envs/tests/conformance.rs.

Run with the pinned stack (gymnasium 1.4.0, mujoco 3.17.0, numpy 2.4.6):

    scripts/reference/gymnasium/setup.sh
    .deps/venv-gym/bin/python scripts/reference/gymnasium/gen_reference.py [--out DIR] [ENV_ID ...]

Each scenario becomes one file DIR/<env>_<scenario>.json holding
  - the replay input `rpsa env replay` reads: env, kwargs, max_episode_steps
    (null: the registered limit), ignore_termination, qpos/qvel (MuJoCo) or
    state (classic control), actions;
  - the expected outputs under "expected": reset_obs, reset_info and per step
    {t, obs, reward, terminated, truncated, info}.
Floats are written with repr() (json's default), which reads back exactly.

The initial state comes from env.reset(seed) followed by set_state() with a
perturbed qpos/qvel (Gymnasium's own reset noise is not reproduced: the Rust
side has its own random stream); the observation after set_state is
env.unwrapped._get_obs(). Actions are seeded uniform draws, partly outside the
action space (Gymnasium does not clip them; MuJoCo clamps ctrl internally).
Stepping stops after the first terminated or truncated step unless the scenario
sets ignore_termination, exactly as the replay does.
"""

import argparse
import json
import os
import sys
import warnings

import gymnasium as gym
import mujoco
import numpy as np

assert gym.__version__ == "1.4.0", gym.__version__
assert mujoco.__version__ == "3.17.0", mujoco.__version__
assert np.__version__ == "2.4.6", np.__version__

warnings.filterwarnings("ignore")

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_OUT = os.path.normpath(os.path.join(HERE, "../../../crates/envs/tests/data"))

# Scenario: (name, kwargs, max_episode_steps, ignore_termination, n_steps,
#            action_scale (× the action bound; > 1 goes out of range),
#            state perturbation (qpos, qvel), expect)
# expect: "terminated" (must end by termination), "truncated", or None.
HEALTHY_OFF = {"terminate_when_unhealthy": False}

MUJOCO = {
    "Hopper-v5": [
        ("long", HEALTHY_OFF, None, False, 300, 1.2, (0.02, 0.2), None),
        ("terminate", {}, None, False, 1000, 1.3, (0.02, 0.2), "terminated"),
        ("truncate", {}, 15, False, 15, 0.3, (0.005, 0.05), "truncated"),
        ("kwargs", {"ctrl_cost_weight": 0.01, "forward_reward_weight": 2.0, "healthy_reward": 0.5,
                    "healthy_angle_range": [-0.5, 0.5], "exclude_current_positions_from_observation": False,
                    "reset_noise_scale": 0.01}, None, False, 60, 1.0, (0.01, 0.1), None),
    ],
    "Walker2d-v5": [
        ("long", HEALTHY_OFF, None, False, 300, 1.2, (0.02, 0.2), None),
        ("terminate", {}, None, False, 1000, 1.3, (0.02, 0.2), "terminated"),
        ("truncate", {}, 15, False, 15, 0.3, (0.005, 0.05), "truncated"),
        ("kwargs", {"ctrl_cost_weight": 0.01, "healthy_z_range": [0.5, 2.5],
                    "exclude_current_positions_from_observation": False}, None, False, 60, 1.0, (0.01, 0.1), None),
    ],
    "HalfCheetah-v5": [
        ("long", {}, None, False, 300, 1.2, (0.1, 0.5), None),
        ("truncate", {}, 20, False, 20, 1.0, (0.1, 0.5), "truncated"),
        ("kwargs", {"ctrl_cost_weight": 0.2, "forward_reward_weight": 0.5,
                    "exclude_current_positions_from_observation": False}, None, False, 60, 1.0, (0.1, 0.5), None),
    ],
    "Swimmer-v5": [
        ("long", {}, None, False, 300, 1.2, (0.1, 0.3), None),
        ("truncate", {}, 20, False, 20, 1.0, (0.1, 0.3), "truncated"),
        ("kwargs", {"ctrl_cost_weight": 0.01, "exclude_current_positions_from_observation": False,
                    "frame_skip": 3}, None, False, 60, 1.0, (0.1, 0.3), None),
    ],
    "Reacher-v5": [
        ("long", {}, 400, False, 300, 1.2, (0.1, 0.5), None),
        ("truncate", {}, None, False, 50, 1.0, (0.1, 0.5), "truncated"),
        ("kwargs", {"reward_dist_weight": 2.0, "reward_control_weight": 0.5}, None, False, 40, 1.0, (0.1, 0.5), None),
    ],
    "InvertedPendulum-v5": [
        ("long", {}, None, True, 300, 1.2, (0.05, 0.2), None),
        ("terminate", {}, None, False, 1000, 1.0, (0.02, 0.1), "terminated"),
        ("truncate", {}, 5, False, 5, 0.1, (0.0, 0.0), "truncated"),
    ],
    "InvertedDoublePendulum-v5": [
        ("long", {}, None, True, 300, 1.2, (0.05, 0.2), None),
        ("terminate", {}, None, False, 1000, 1.0, (0.02, 0.1), "terminated"),
        ("truncate", {}, 3, False, 3, 0.1, (0.0, 0.0), "truncated"),
        ("kwargs", {"healthy_reward": 5.0}, None, True, 40, 1.0, (0.02, 0.1), None),
    ],
    "Ant-v5": [
        ("long", HEALTHY_OFF, None, False, 300, 1.2, (0.05, 0.3), None),
        ("terminate", {}, None, False, 1000, 1.3, (0.05, 0.3), "terminated"),
        ("truncate", {}, 15, False, 15, 0.5, (0.02, 0.1), "truncated"),
        ("kwargs", {"include_cfrc_ext_in_observation": False, "contact_force_range": [-0.5, 0.5],
                    "contact_cost_weight": 1e-3, "main_body": "torso", "healthy_z_range": [0.1, 1.5],
                    "exclude_current_positions_from_observation": False}, None, False, 40, 1.0, (0.05, 0.3), None),
    ],
    "Humanoid-v5": [
        ("long", HEALTHY_OFF, None, False, 300, 1.2, (0.02, 0.2), None),
        ("terminate", {}, None, False, 1000, 1.3, (0.02, 0.2), "terminated"),
        ("truncate", {}, 10, False, 10, 0.2, (0.005, 0.05), "truncated"),
        ("kwargs", {"include_cinert_in_observation": False, "include_cvel_in_observation": False,
                    "include_qfrc_actuator_in_observation": False, "contact_cost_weight": 1e-5,
                    "contact_cost_range": [-1.0, 0.05], "exclude_current_positions_from_observation": False,
                    "healthy_z_range": [0.5, 2.5]}, None, False, 40, 1.0, (0.02, 0.2), None),
    ],
}

CLASSIC = {
    "Pendulum-v1": [
        ("long", {}, 400, False, 300, 1.3, None),
        ("truncate", {}, None, False, 200, 1.0, "truncated"),
        ("kwargs", {"g": 9.81}, 60, False, 60, 1.0, "truncated"),
    ],
    "MountainCarContinuous-v0": [
        ("long", {}, None, False, 300, 1.3, None),
        ("terminate", {}, None, False, 999, "bang-bang", "terminated"),
        ("truncate", {}, 20, False, 20, 1.0, "truncated"),
        ("kwargs", {"goal_velocity": 0.01}, None, False, 999, "bang-bang", "terminated"),
    ],
}


def to_json(x):
    """numpy scalars/arrays and Python numbers to JSON values (floats exact via repr)."""
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, np.ndarray):
        return [float(v) for v in x.ravel()]
    return float(x)


def info_json(info):
    return {k: to_json(v) for k, v in info.items()}


def rollout(env, obs0, reset_info, actions, ignore_termination):
    steps = []
    used = []
    for t, a in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(a)
        used.append([float(v) for v in a])
        steps.append({
            "t": t,
            "obs": to_json(np.asarray(obs, dtype=np.float64)),
            "reward": float(reward),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
            "info": info_json(info),
        })
        if (terminated or truncated) and not ignore_termination:
            break
    return used, {"reset_obs": to_json(np.asarray(obs0, dtype=np.float64)), "reset_info": info_json(reset_info),
                  "steps": steps}


def check_expect(name, expected, expect):
    last = expected["steps"][-1]
    if expect == "terminated":
        assert last["terminated"], f"{name}: expected early termination"
    elif expect == "truncated":
        assert last["truncated"] and not last["terminated"], f"{name}: expected truncation"


def gen_mujoco(env_id, scenario, seed):
    name, kwargs, max_steps, ignore, n, scale, (dq, dv), expect = scenario
    env = gym.make(env_id, max_episode_steps=max_steps, **kwargs)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    qpos = u.data.qpos.copy()
    qvel = u.data.qvel.copy()
    if env_id == "Reacher-v5":
        # Perturb the arm, keep Gymnasium's goal (last two qpos) and zero goal velocity.
        qpos[:-2] += rng.normal(0.0, dq, size=qpos.size - 2)
        qvel[:-2] += rng.normal(0.0, dv, size=qvel.size - 2)
    else:
        qpos += rng.normal(0.0, dq, size=qpos.size)
        qvel += rng.normal(0.0, dv, size=qvel.size)
    u.set_state(qpos, qvel)
    obs0 = u._get_obs()
    reset_info = u._get_reset_info()
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    actions = rng.uniform(low * scale, high * scale, size=(n, low.size))
    used, expected = rollout(env, obs0, reset_info, actions, ignore)
    check_expect(f"{env_id}/{name}", expected, expect)
    return {
        "env": env_id,
        "scenario": name,
        "kwargs": kwargs,
        "max_episode_steps": max_steps,
        "ignore_termination": ignore,
        "qpos": [float(v) for v in qpos],
        "qvel": [float(v) for v in qvel],
        "actions": used,
        "expected": expected,
    }


def gen_classic(env_id, scenario, seed):
    name, kwargs, max_steps, ignore, n, scale, expect = scenario
    env = gym.make(env_id, max_episode_steps=max_steps, **kwargs)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    state = np.array(u.state, dtype=np.float64)
    u.state = state.copy()
    if env_id == "Pendulum-v1":
        obs0 = u._get_obs()
    else:
        obs0 = np.array(u.state, dtype=np.float32)
    if scale == "bang-bang":
        # Push along the velocity (reaches the goal): actions depend on the state,
        # so they are drawn while stepping.
        actions = None
    else:
        actions = rng.uniform(-scale, scale, size=(n, 1))
    steps, used = [], []
    for t in range(n):
        if actions is None:
            v = float(u.state[1])
            a = np.array([1.0 if v >= 0 else -1.0]) * rng.uniform(0.8, 1.0)
        else:
            a = actions[t].astype(np.float64)
        obs, reward, terminated, truncated, info = env.step(a)
        used.append([float(x) for x in a])
        steps.append({"t": t, "obs": to_json(np.asarray(obs, dtype=np.float64)), "reward": float(reward),
                      "terminated": bool(terminated), "truncated": bool(truncated), "info": info_json(info)})
        if (terminated or truncated) and not ignore:
            break
    expected = {"reset_obs": to_json(np.asarray(obs0, dtype=np.float64)), "reset_info": {}, "steps": steps}
    check_expect(f"{env_id}/{name}", expected, expect)
    return {
        "env": env_id,
        "scenario": name,
        "kwargs": kwargs,
        "max_episode_steps": max_steps,
        "ignore_termination": ignore,
        "state": [float(v) for v in state],
        "actions": used,
        "expected": expected,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("envs", nargs="*", help="environment IDs (default: all)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    jobs = [(e, s, gen_mujoco) for e, ss in MUJOCO.items() for s in ss]
    jobs += [(e, s, gen_classic) for e, ss in CLASSIC.items() for s in ss]
    total = 0
    for i, (env_id, scenario, gen) in enumerate(jobs):
        if args.envs and env_id not in args.envs:
            continue
        rec = gen(env_id, scenario, seed=1000 + i)
        path = os.path.join(args.out, f"{env_id}_{scenario[0]}.json")
        text = json.dumps(rec, separators=(",", ":"), allow_nan=False)
        with open(path + ".tmp", "w") as f:
            f.write(text + "\n")
        os.replace(path + ".tmp", path)
        total += len(text)
        last = rec["expected"]["steps"][-1]
        print(f"{path}: {len(rec['actions'])} steps, terminated={last['terminated']} "
              f"truncated={last['truncated']}, {len(text) / 1e3:.0f} kB", file=sys.stderr)
    print(f"total {total / 1e6:.2f} MB", file=sys.stderr)


if __name__ == "__main__":
    main()
