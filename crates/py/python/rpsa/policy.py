"""A trained policy out of a run: actions from NumPy (SB3's ``predict``), its
tensors (``state_dict``), a ``torch.nn.Module`` (``to_torch``, torch optional),
and files in safetensors or ONNX (``save``, as ``rpsa export`` writes them).

The policy is deterministic: ``a = low + (tanh(mean(obs)) + 1) / 2 * (high -
low)``, with ``mean`` an MLP of ReLU hidden layers (the ES's search space;
the learner's actor without its log-std head). ``predict`` runs the same code
as ``rpsa eval``.
"""

from __future__ import annotations

import os
from typing import Any, Callable

import numpy as np

from . import _core
from ._foreign import EnvFactory

#: The policy names a run may hold: the ES mean and the learners' actors.
POLICY_NAMES = ("reported", "es_mean", "sac", "td3")


class Policy:
    """A deterministic policy of ``obs_dim`` inputs and ``act_dim`` actions.

    Made by ``rpsa.load_run(dir).policy(name)`` or ``rpsa.load_policy(path)``.
    """

    def __init__(self, core: Any):
        self._core = core

    # -- what it is -----------------------------------------------------
    @property
    def obs_dim(self) -> int:
        return self._core.obs_dim

    @property
    def act_dim(self) -> int:
        return self._core.act_dim

    @property
    def hidden(self) -> list[int]:
        """The hidden layers' widths."""
        return list(self._core.hidden)

    @property
    def action_low(self) -> np.ndarray:
        return self._core.act_low

    @property
    def action_high(self) -> np.ndarray:
        return self._core.act_high

    @property
    def metadata(self) -> dict[str, str]:
        """Its name (``policy``: es_mean, sac, td3), the run's ``algo``,
        ``env``, ``seed`` and ``steps``."""
        return dict(self._core.metadata)

    @property
    def name(self) -> str | None:
        return self._core.metadata.get("policy")

    def __repr__(self) -> str:
        m = self.metadata
        what = " ".join(f"{k}={m[k]}" for k in ("policy", "algo", "env", "steps") if k in m)
        return f"Policy({what}, obs {self.obs_dim} -> {self.hidden} -> action {self.act_dim})"

    # -- acting ---------------------------------------------------------
    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3's ``predict``: the action for one observation ``(obs_dim,)``,
        or actions for a batch ``(n, obs_dim)``, and ``None`` for the state
        (the policy has none). Actions are float64, in the environment's
        scale. ``deterministic=False`` is refused: there is no stochastic
        head to sample from."""
        if not deterministic:
            raise ValueError(
                "this policy is deterministic (the ES's search space); "
                "call predict(obs, deterministic=True)"
            )
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim == 1:
            return self._core.act_batch(obs[None, :])[0], None
        if obs.ndim == 2:
            return self._core.act_batch(np.ascontiguousarray(obs)), None
        raise ValueError(
            f"observation of shape {obs.shape}; expected ({self.obs_dim},) or (n, {self.obs_dim})"
        )

    def __call__(self, observation: Any) -> np.ndarray:
        """The action(s) for ``observation`` (``predict``'s first value)."""
        return self.predict(observation)[0]

    # -- tensors and files ----------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        """The tensors as ``torch.nn.Linear`` holds them (weights ``[out,
        in]``), float32: ``trunk.{k}.weight``, ``trunk.{k}.bias``,
        ``mean.weight``, ``mean.bias``. ``to_torch()`` loads them."""
        return dict(self._core.state_dict())

    def to_torch(self) -> Any:
        """The policy as a ``torch.nn.Module`` (float32): ``module(obs)`` maps
        ``[batch, obs_dim]`` to ``[batch, act_dim]`` actions. Needs torch."""
        try:
            import torch
        except ImportError as e:
            raise ImportError(
                "Policy.to_torch needs PyTorch (pip install torch); "
                "state_dict() gives the same tensors as NumPy arrays"
            ) from e
        module = _torch_module(torch, self.obs_dim, self.hidden, self.action_low, self.action_high)
        module.load_state_dict({k: torch.from_numpy(v) for k, v in self.state_dict().items()})
        module.eval()
        return module

    def save(self, path: str | os.PathLike, format: str | None = None) -> None:
        """Writes the policy to ``path`` as ``format`` (``safetensors`` or
        ``onnx``; default from the file's extension, else safetensors),
        atomically: the files of ``rpsa export``."""
        path = os.fspath(path)
        if format is None:
            format = "onnx" if path.endswith(".onnx") else "safetensors"
        self._core.save(path, format)


def _torch_module(torch: Any, obs_dim: int, hidden: list[int], low: np.ndarray, high: np.ndarray):
    nn = torch.nn
    module: Any = nn.Module

    class RpsaPolicy(module):
        """low + (tanh(mean(obs)) + 1) / 2 * (high - low), mean a ReLU MLP."""

        def __init__(self) -> None:
            super().__init__()
            widths = [obs_dim, *hidden]
            self.trunk = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths, widths[1:]))
            self.mean = nn.Linear(widths[-1], len(low))
            lo = torch.as_tensor(low, dtype=torch.float32)
            hi = torch.as_tensor(high, dtype=torch.float32)
            self.register_buffer("action_mid", (hi + lo) / 2, persistent=False)
            self.register_buffer("action_half_range", (hi - lo) / 2, persistent=False)

        def forward(self, obs):  # [batch, obs_dim] -> [batch, act_dim]
            x = obs
            for layer in self.trunk:
                x = torch.relu(layer(x))
            return self.action_mid + torch.tanh(self.mean(x)) * self.action_half_range

    return RpsaPolicy()


def load_policy(path: str | os.PathLike) -> Policy:
    """A policy file written by ``rpsa export`` or ``Policy.save``
    (safetensors)."""
    return Policy(_core.Policy.from_file(os.fspath(path)))


def run_policy(dir: str, name: str = "reported", env: Callable | None = None) -> Policy:
    """The policy ``name`` of the run in ``dir``: ``reported`` (the one its
    last evaluation chose), ``es_mean``, or the learner's actor (``sac``,
    ``td3``). A run on your own environment needs its env callable
    (``env=``), as ``rpsa.resume`` does."""
    if name not in POLICY_NAMES:
        raise ValueError(f"unknown policy {name!r}; expected one of {', '.join(POLICY_NAMES)}")
    factory = EnvFactory(env) if env is not None else None
    wanted = None if name == "reported" else name
    return Policy(_core.Policy.from_run(dir, wanted, factory))
