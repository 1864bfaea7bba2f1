"""The user's own environment: a callable that returns a ``gymnasium.Env`` with
Box spaces, checked here and stepped by the Rust trainer (``_core``'s
``ForeignEnv``) one call at a time under the GIL."""

from __future__ import annotations

from typing import Callable

import gymnasium as gym
import numpy as np


def _label(env: gym.Env) -> str:
    spec = getattr(env, "spec", None)
    name = getattr(spec, "id", None) or type(env.unwrapped).__name__
    return f"py:{name}"


def inspect_env(env) -> tuple:
    """(env, label, obs_low, obs_high, act_low, act_high, max_episode_steps) of a
    ``gymnasium.Env``; a TypeError or ValueError says what does not fit."""
    if not isinstance(env, gym.Env):
        raise TypeError(
            f"the env callable returned a {type(env).__name__}, not a gymnasium.Env"
        )
    obs, act = env.observation_space, env.action_space
    for what, space in (("observation_space", obs), ("action_space", act)):
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise TypeError(
                f"{_label(env)}: {what} is {space!r}; rpsa trains on Box spaces of shape (n,)"
            )
    assert isinstance(obs, gym.spaces.Box) and isinstance(act, gym.spaces.Box)
    act_low = np.asarray(act.low, dtype=np.float64)
    act_high = np.asarray(act.high, dtype=np.float64)
    if not (np.all(np.isfinite(act_low)) and np.all(np.isfinite(act_high))):
        raise ValueError(
            f"{_label(env)}: the action space {act!r} has infinite bounds; SAC's squashed "
            "actions need a finite box"
        )
    spec = getattr(env, "spec", None)
    limit = getattr(spec, "max_episode_steps", None)
    return (
        env,
        _label(env),
        np.asarray(obs.low, dtype=np.float64),
        np.asarray(obs.high, dtype=np.float64),
        act_low,
        act_high,
        None if limit is None else int(limit),
    )


class EnvFactory:
    """Calls the user's callable for each environment the trainer builds (one
    for the rollouts and evaluations, one for SAC's episodes); the first env,
    made to read the label and spaces, is handed to the trainer first."""

    def __init__(self, make_env: Callable[[], gym.Env]):
        if not callable(make_env):
            raise TypeError(f"env must be an environment ID or a callable, not {make_env!r}")
        self._make = make_env
        self.first = inspect_env(make_env())
        self._pending: tuple | None = self.first

    @property
    def label(self) -> str:
        return self.first[1]

    @property
    def max_episode_steps(self) -> int | None:
        return self.first[6]

    def __call__(self) -> tuple:
        if self._pending is not None:
            spec, self._pending = self._pending, None
            return spec
        spec = inspect_env(self._make())
        if spec[1] != self.first[1] or any(
            not np.array_equal(a, b) for a, b in zip(spec[2:6], self.first[2:6])
        ):
            raise ValueError(
                f"the env callable made {spec[1]} with other spaces than its first env "
                f"{self.first[1]}; it must make the same environment every time"
            )
        return spec
