"""The built-in tasks of rpsa-envs as ``gymnasium.Env`` objects."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

from . import _core


def env_ids() -> list[str]:
    """The IDs ``make`` accepts (``rpsa env list``)."""
    return [i for i, _ in _core.env_ids()]


class RustEnv(gym.Env):
    """A task of rpsa-envs (Rust; MuJoCo 3.17.0 for the v5 tasks) behind
    Gymnasium's API: ``reset(seed=, options=)`` -> (obs, info), ``step(a)`` ->
    (obs, reward, terminated, truncated, info), with Gymnasium 1.4.0's spaces,
    dtypes, time limit and info keys.

    ``reset(seed=s)`` draws the reset noise from rpsa's stream of ``s`` (the same
    initial state as ``rpsa`` itself, not the same as Gymnasium's for that seed);
    ``reset()`` without a seed takes a seed from ``self.np_random``. From the same
    state (``set_state``) and actions, trajectories equal ``gymnasium.make``'s.
    Actions reach the simulator unclipped, as in Gymnasium; a float32 action
    (``action_space.sample()``) has its control cost computed in float32 with
    NumPy's summation order, as Gymnasium computes it: with float32 actions,
    observations and rewards agree bit for bit with ``gymnasium.make``'s on
    every task. Float64 actions keep rpsa's trainer numerics (sums left to
    right), which differ from NumPy's in the last bit on Ant, Humanoid and
    (rarely) Pendulum.
    """

    metadata = {"render_modes": []}

    def __init__(self, id: str, max_episode_steps: int | None = None, **kwargs: Any):
        self._env = _core.Env(id, kwargs, max_episode_steps)
        self._obs_dtype = np.dtype(self._env.obs_dtype)
        self.observation_space = gym.spaces.Box(
            self._env.obs_low.astype(self._obs_dtype),
            self._env.obs_high.astype(self._obs_dtype),
            dtype=self._obs_dtype,
        )
        self.action_space = gym.spaces.Box(
            self._env.act_low.astype(np.float32),
            self._env.act_high.astype(np.float32),
            dtype=np.float32,
        )
        self._float32 = self._obs_dtype == np.float32
        self.spec = EnvSpec(
            id=id,
            entry_point="rpsa.envs:RustEnv",
            max_episode_steps=self._env.max_episode_steps,
            # gymnasium.make(env.spec) makes this env again (check_env does).
            kwargs={"id": id, "max_episode_steps": max_episode_steps, **kwargs},
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63 - 1))
        obs, info = self._env.reset(seed)
        if self._float32:
            obs = obs.astype(np.float32)
        return obs, info

    def step(self, action):
        # Gymnasium computes the action's terms (control costs) in the
        # action's dtype: float32 ones, as action_space.sample() gives, in
        # float32 with NumPy's summation order.
        float32 = np.asarray(action).dtype == np.float32
        obs, reward, terminated, truncated, info = self._env.step(action, float32)
        if self._float32:
            obs = obs.astype(np.float32)
        return obs, reward, terminated, truncated, info

    def set_state(self, qpos, qvel=None):
        """MuJoCo tasks: Gymnasium's ``set_state(qpos, qvel)``. Classic control:
        ``set_state(state)`` with the state Gymnasium stores (Pendulum [θ, θ̇],
        MountainCar [position, velocity]). Call it after ``reset``; it also
        restarts the time limit's count. Returns the observation of that state."""
        obs = self._env.set_state(qpos, qvel)
        if self._float32:
            obs = obs.astype(np.float32)
        return obs

    def __repr__(self) -> str:
        return f"<RustEnv {self.spec.id}>"


def make(id: str, max_episode_steps: int | None = None, **kwargs: Any) -> RustEnv:
    """``gymnasium.make(id, max_episode_steps=..., **kwargs)`` on rpsa's Rust task:
    a ``gymnasium.Env`` with the time limit Gymnasium registers. Keyword arguments
    are the task's constructor arguments (an unknown one is a ValueError listing
    the accepted ones); ranges may use ``float('inf')``."""
    return RustEnv(id, max_episode_steps=max_episode_steps, **kwargs)
