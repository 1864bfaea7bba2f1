"""rpsa: R1-ES / RPSA evolution strategies, Gymnasium's MuJoCo tasks and the
RPSA-RL trainer, in Rust, from Python.

- ``R1ES`` and ``fmin``: ask/tell from NumPy, pycma-style (``rpsa.es``);
  ``ES(kind, ...)`` any registered ES the same way, and a class per kind
  (``SepCMAES``, ``LMMAES``, ``RmES``, ``OpenAIES``, ``CEM``).
- ``make``: a built-in task as a ``gymnasium.Env`` (``rpsa.envs``).
- ``train``, ``resume``, ``load_run``: the trainer of ``rpsa train``, on a
  built-in task or on any ``gymnasium.Env`` (``rpsa.train``).
- ``load_run(dir).policy(name)``, ``load_policy(path)``: a trained policy,
  with SB3's ``predict``, ``state_dict``, ``to_torch`` and safetensors/ONNX
  files (``rpsa.policy``).

Importing rpsa checks that ``mujoco==3.17.0`` and ``gymnasium==1.4.0`` are
installed (their ``libmujoco.so`` and MJCF models are the ones rpsa uses).
"""

from . import _install

_install.prepare()

from . import _core  # noqa: E402

_install.check(_core)

from .envs import RustEnv, env_ids, make  # noqa: E402
from .es import CEM, ES, LMMAES, R1ES, OpenAIES, RmES, SepCMAES, es_kinds, fmin, test_function  # noqa: E402
from .policy import Policy, load_policy  # noqa: E402
from .train import load_run, resume, train  # noqa: E402

__version__ = _core.__version__

__all__ = [
    "R1ES",
    "ES",
    "SepCMAES",
    "LMMAES",
    "RmES",
    "OpenAIES",
    "CEM",
    "es_kinds",
    "fmin",
    "test_function",
    "make",
    "RustEnv",
    "env_ids",
    "train",
    "resume",
    "load_run",
    "Policy",
    "load_policy",
]
