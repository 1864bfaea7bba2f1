"""rpsa.make: gymnasium.Env semantics, Gymnasium's trajectories, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rpsa
from conftest import REFERENCE

CLASSIC = {"Pendulum-v1", "MountainCarContinuous-v0"}


@pytest.mark.parametrize("env_id", rpsa.env_ids())
def test_check_env_passes(env_id):
    def warnings_of(env) -> set[str]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, skip_render_check=True)
        return {str(w.message) for w in caught}

    env = rpsa.make(env_id)
    ref = gymnasium.make(env_id)
    # No checker warning that Gymnasium's own task does not draw as well
    # (Pendulum's asymmetric action box, for one).
    assert warnings_of(env) <= warnings_of(ref.unwrapped)
    assert env.observation_space == ref.observation_space
    assert env.action_space == ref.action_space
    assert env.spec.max_episode_steps == ref.spec.max_episode_steps


def close(ours, theirs, classic: bool, what: str, obs: bool):
    ours, theirs = np.asarray(ours, dtype=np.float64), np.asarray(theirs, dtype=np.float64)
    assert ours.shape == theirs.shape, what
    if classic and obs:  # float32 in Gymnasium
        tol = 1e-6 + 1e-6 * np.abs(theirs)
    elif classic:
        tol = 1e-12 + 1e-9 * np.abs(theirs)
    else:  # crates/envs/tests/conformance.rs's tolerances
        tol = 1e-12 + 1e-9 * np.abs(theirs)
    bad = np.abs(ours - theirs) > tol
    assert not bad.any(), f"{what}: max |diff| {np.max(np.abs(ours - theirs))}"


@pytest.mark.parametrize("path", sorted(REFERENCE.glob("*.json")), ids=lambda p: p.stem)
def test_reference_episodes_through_the_binding(path):
    """The committed Gymnasium episodes (scripts/reference/gymnasium/gen_reference.py),
    replayed through rpsa.make: same initial state, same actions, same outputs."""
    d = json.loads(path.read_text())
    exp = d["expected"]
    env = rpsa.make(d["env"], max_episode_steps=d.get("max_episode_steps"), **d["kwargs"])
    env.reset(seed=0)
    classic = d["env"] in CLASSIC
    obs = env.set_state(d["state"]) if classic else env.set_state(d["qpos"], d["qvel"])
    close(obs, exp["reset_obs"], classic, "reset obs", True)
    assert len(exp["steps"]) <= len(d["actions"])
    for t, (a, want) in enumerate(zip(d["actions"], exp["steps"])):
        obs, r, term, trunc, info = env.step(np.asarray(a))
        close(obs, want["obs"], classic, f"t={t} obs", True)
        close([r], [want["reward"]], classic, f"t={t} reward", False)
        assert (term, trunc) == (want["terminated"], want["truncated"]), f"t={t}"
        assert list(info) == list(want["info"]), f"t={t} info keys"
        for k, v in want["info"].items():
            close(np.ravel(info[k]), np.ravel(v), classic, f"t={t} info {k}", False)


@pytest.mark.parametrize("env_id", ["Hopper-v5", "HalfCheetah-v5", "Walker2d-v5", "InvertedDoublePendulum-v5"])
def test_same_state_same_actions_same_trajectory_as_gymnasium(env_id):
    """Live, against gymnasium.make: these tasks agree bit for bit (same libmujoco)."""
    ours, theirs = rpsa.make(env_id), gymnasium.make(env_id)
    o1, _ = ours.reset(seed=1)
    theirs.reset(seed=1)
    qpos, qvel = theirs.unwrapped.data.qpos.copy(), theirs.unwrapped.data.qvel.copy()
    ours.set_state(qpos, qvel)
    theirs.unwrapped.set_state(qpos, qvel)
    rng = np.random.default_rng(7)
    for t in range(200):
        a = rng.uniform(-1, 1, ours.action_space.shape)
        s1, s2 = ours.step(a), theirs.step(a)
        assert s1[0].tobytes() == s2[0].tobytes(), f"t={t}"
        assert (s1[1], s1[2], s1[3]) == (s2[1], s2[2], s2[3]), f"t={t}"
        if s1[2] or s1[3]:
            break


def _sync_state(ours, theirs, env_id):
    """Puts rpsa's env in the state Gymnasium's env is in (reset noise differs)."""
    u = theirs.unwrapped
    if env_id in CLASSIC:
        return ours.set_state(np.array(u.state, dtype=np.float64))
    return ours.set_state(u.data.qpos.copy(), u.data.qvel.copy())


@pytest.mark.parametrize("env_id", rpsa.env_ids())
def test_float32_actions_same_bits_as_gymnasium(env_id):
    """action_space.sample() gives float32 actions, whose terms (control costs,
    Pendulum's torque) Gymnasium computes in float32 (NEP 50) with np.sum's
    pairwise order: rewards, observations and flags equal gymnasium.make's bit
    for bit over several episodes, for every task."""
    ours, theirs = rpsa.make(env_id), gymnasium.make(env_id)
    theirs.reset(seed=3)
    ours.reset(seed=3)
    obs = _sync_state(ours, theirs, env_id)
    u = theirs.unwrapped
    want = u._get_obs() if hasattr(u, "_get_obs") else np.asarray(u.state, np.float32)
    assert obs.astype(want.dtype).tobytes() == want.tobytes()
    theirs.action_space.seed(11)
    episodes = 1
    for t in range(300):
        a = theirs.action_space.sample()
        assert a.dtype == np.float32
        s1, s2 = ours.step(a), theirs.step(a)
        assert s1[0].dtype == s2[0].dtype, f"t={t}"
        assert s1[0].tobytes() == s2[0].tobytes(), f"t={t} obs"
        assert float(s1[1]).hex() == float(s2[1]).hex(), f"t={t} reward {s1[1]!r} != {s2[1]!r}"
        assert (s1[2], s1[3]) == (s2[2], s2[3]), f"t={t}"
        for k, v in s2[4].items():
            got = np.ravel(s1[4][k]).astype(np.float64)
            assert got.tobytes() == np.ravel(v).astype(np.float64).tobytes(), f"t={t} info {k}"
        if s2[2] or s2[3]:
            theirs.reset()
            ours.reset(seed=0)
            _sync_state(ours, theirs, env_id)
            episodes += 1
    if env_id == "Reacher-v5":  # 50-step episodes: the resets were exercised
        assert episodes >= 6


def test_float32_and_float64_actions_differ_where_gymnasium_does():
    """The dtype matters (so the float32 test above is not vacuous): Hopper's
    control cost of a float32 action is a float32 in Gymnasium, and rpsa's
    float64 path keeps float64 (the trainer's numerics)."""
    a32 = np.array([0.3, -0.7, 0.11], dtype=np.float32)
    rewards = {}
    for dtype in (np.float32, np.float64):
        env = rpsa.make("Hopper-v5")
        env.reset(seed=0)
        _, _, _, _, info = env.step(a32.astype(dtype))
        rewards[dtype] = info["reward_ctrl"]
    w = 1e-3
    assert rewards[np.float32] == float(-(np.float32(w) * np.sum(np.square(a32))))
    assert rewards[np.float64] == -(w * float(np.sum(np.square(a32.astype(np.float64)))))
    assert rewards[np.float32] != rewards[np.float64]


def test_bad_input_raises_named_errors():
    with pytest.raises(ValueError, match="unknown environment \"Nope-v0\"; available: Pendulum-v1"):
        rpsa.make("Nope-v0")
    with pytest.raises(ValueError, match="unknown keyword argument \"gravity\"; accepted: g"):
        rpsa.make("Pendulum-v1", gravity=9.8)
    with pytest.raises(ValueError, match="max_episode_steps"):
        rpsa.make("Pendulum-v1", max_episode_steps=0)
    env = rpsa.make("Hopper-v5")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action has 2 entries, the action space has 3"):
        env.step([0.0, 0.0])
    with pytest.raises(ValueError, match="action entry 1 is NaN"):
        env.step([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="qpos"):
        env.set_state(np.zeros(3), np.zeros(6))
    obs, *_ = env.step(np.zeros(3))  # still usable
    assert obs.shape == (11,)


def test_reset_seeds():
    env = rpsa.make("Hopper-v5", reset_noise_scale=0.1)
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    assert a.tobytes() == b.tobytes() and not np.array_equal(a, c)
    # Unseeded resets continue the generator seeded last: reproducible too.
    env.reset(seed=1)
    x = [env.reset()[0] for _ in range(3)]
    env.reset(seed=1)
    y = [env.reset()[0] for _ in range(3)]
    assert all(np.array_equal(p, q) for p, q in zip(x, y))
    assert not np.array_equal(x[0], x[1])


# --- render_mode="rgb_array" ---------------------------------------------------
# These tests need an OpenGL context for MuJoCo's offscreen renderer, chosen by
# MUJOCO_GL before mujoco is imported: scripts/test_py.sh sets MUJOCO_GL=egl
# (Mesa's software EGL; scripts/setup.sh installs libegl1, libegl-mesa0 and
# libgl1-mesa-dri where apt-get exists). Without one they fail, saying so.


def _require_gl():
    backend = os.environ.get("MUJOCO_GL")
    assert backend in ("egl", "osmesa"), (
        f"MUJOCO_GL={backend!r}: the render tests need MUJOCO_GL=egl (libegl1, libegl-mesa0, "
        "libgl1-mesa-dri) or MUJOCO_GL=osmesa (libosmesa6); scripts/test_py.sh sets egl"
    )


def _differing_pixels(a, b) -> float:
    return float(np.mean(np.any(a != b, axis=-1)))


# The share of pixels allowed to differ after 30 steps (measured: Hopper 0.007%,
# HalfCheetah 3.6%), from the substep Gymnasium's image lags behind (below).
RENDER_STEP_TOLERANCE = {"Hopper-v5": 0.001, "HalfCheetah-v5": 0.05}


@pytest.mark.parametrize("env_id", sorted(RENDER_STEP_TOLERANCE))
def test_rgb_array_render_matches_gymnasium(env_id):
    _require_gl()
    ours = rpsa.make(env_id, render_mode="rgb_array")
    theirs = gymnasium.make(env_id, render_mode="rgb_array")
    try:
        assert ours.render_mode == "rgb_array"
        assert ours.metadata["render_fps"] == theirs.unwrapped.metadata["render_fps"]
        theirs.reset(seed=0)
        ours.reset(seed=0)
        _sync_state(ours, theirs, env_id)
        a, b = ours.render(), theirs.render()
        assert a.shape == (480, 480, 3) and a.dtype == np.uint8
        assert a.shape == b.shape and a.dtype == b.dtype
        assert a.std() > 10, "a blank image"
        assert np.array_equal(a, b), f"after reset: {_differing_pixels(a, b):.2%} of pixels differ"
        theirs.action_space.seed(5)
        for _ in range(30):
            act = theirs.action_space.sample()
            ours.step(act)
            theirs.step(act)
        a, b = ours.render(), theirs.render()
        # Gymnasium draws the kinematics mj_step computed before its last
        # integration (HalfCheetah's Euler: one 0.01 s substep behind the
        # state; Hopper's RK4: within 1e-7 m), rpsa those of the state itself.
        tol = RENDER_STEP_TOLERANCE[env_id]
        assert _differing_pixels(a, b) < tol, f"{_differing_pixels(a, b):.3%} of pixels differ"
        assert a.std() > 10, "a blank image"
        # Forwarded at the same state, Gymnasium's image is rpsa's, pixel for pixel.
        u = theirs.unwrapped
        qpos, qvel = ours.get_state()
        assert qpos.tobytes() == u.data.qpos.tobytes() and qvel.tobytes() == u.data.qvel.tobytes()
        u.set_state(u.data.qpos.copy(), u.data.qvel.copy())
        b = theirs.render()
        assert np.array_equal(a, b), f"same state: {_differing_pixels(a, b):.2%} of pixels differ"
    finally:
        ours.close()
        theirs.close()


def test_render_modes_refused_and_none():
    with pytest.raises(ValueError, match="render_mode='human'.*not supported.*rgb_array"):
        rpsa.make("Hopper-v5", render_mode="human")
    with pytest.raises(ValueError, match="render_mode='rgb_array' is not supported"):
        rpsa.make("Pendulum-v1", render_mode="rgb_array")
    env = rpsa.make("Hopper-v5")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        assert env.render() is None
    assert env.metadata["render_modes"] == ["rgb_array"]


def test_render_without_gl_says_what_to_install(tmp_path):
    """MUJOCO_GL=glfw without a display: no context, and the error names the fix."""
    code = (
        "import rpsa\n"
        "env = rpsa.make('Hopper-v5', render_mode='rgb_array')\n"
        "env.reset(seed=0)\n"
        "env.render()\n"
    )
    envvars = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    envvars["MUJOCO_GL"] = "glfw"
    r = subprocess.run([sys.executable, "-c", code], env=envvars, capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert r.returncode != 0
    assert "MUJOCO_GL=egl" in r.stderr and "libosmesa6" in r.stderr, r.stderr[-2000:]
