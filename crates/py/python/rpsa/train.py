"""Training from Python: the trainer of ``rpsa train`` / ``rpsa resume``."""

from __future__ import annotations

import json
import math
import os
import signal
import threading
from typing import Any, Callable, NamedTuple

import numpy as np

from . import _core
from ._foreign import EnvFactory
from .policy import Policy, run_policy
from .es import _Default, entropy_seed

# Left out: the config's seed, else 0 (None draws one).
_SEED_DEFAULT = _Default(None, "<the config's, else 0>")


class TrainResult(NamedTuple):
    """What ``train`` and ``resume`` return."""

    dir: str
    total_steps: int
    """The environment steps the run has taken. Under the default budget rule
    (``budget="generation"``) a generation is never cut, so a finished run may
    pass its budget (``total_steps >= steps``); under ``budget="exact"`` a
    finished run took exactly ``steps``."""
    steps: int
    """The run's budget, ``config.toml``'s ``steps``."""
    eval_return: float | None
    """``eval/return`` of the last evaluation in ``eval.jsonl`` (None: none yet)."""
    seed: int
    """The run's seed (``config.toml``'s; the one drawn for ``seed=None``)."""
    stopped: bool = False
    """The ``callback`` returned False: the run stopped after that generation,
    short of ``steps``, with a checkpoint that ``resume`` continues."""


class Run(NamedTuple):
    """A run directory read back by ``load_run``."""

    metrics: Any
    """``metrics.jsonl``: one row per generation (dict of arrays or a DataFrame)."""
    evals: Any
    """``eval.jsonl``: one row per evaluation (dict of arrays or a DataFrame)."""
    config: dict
    """The resolved config (``config.toml``)."""
    meta: dict
    """``meta.json``."""
    dir: str = ""
    """The run directory."""

    def policy(self, name: str = "reported", env: Callable | None = None) -> Policy:
        """The run's policy ``name``: ``reported`` (the one its last
        evaluation chose), ``es_mean`` (the ES mean) or the learner's actor
        (``sac``, ``td3``), from its checkpoint, as ``rpsa eval`` and ``rpsa
        export`` take it. A run on your own environment needs its env
        callable again (``env=``)."""
        if env is None and self.config.get("foreign_env"):
            raise ValueError(
                f"{self.dir} was trained on an environment of yours "
                f"({self.config.get('env')!r}); pass it again: run.policy({name!r}, env=...)"
            )
        return run_policy(self.dir, name, env)


def _last_eval(dir: str) -> float | None:
    path = os.path.join(dir, "eval.jsonl")
    try:
        with open(path) as f:
            lines = [line for line in f if line.strip()]
    except FileNotFoundError:
        return None
    return json.loads(lines[-1]).get("eval/return") if lines else None


def _config_seed(dir: str) -> int:
    with open(os.path.join(dir, "config.toml")) as f:
        return int(json.loads(_core.config_to_json(f.read()))["seed"])


def _printer(verbose: bool, user: Callable | None, callback: Callable | None, stop: Callable):
    """The trainer's after-generation hook: the verbose line, ``progress``,
    and ``callback`` once per training episode of the generation; a
    ``callback`` that returns False calls ``stop()`` and is not called for
    the generation's remaining episodes."""

    def progress(report: dict) -> None:
        if verbose and report["eval"] is not None:
            print(
                f"step {report['total_steps']:>9}  eval/return "
                f"{report['eval'].get('eval/return', math.nan):>10.2f}  "
                f"{report['steps_per_s']:>7.0f} steps/s",
                flush=True,
            )
        if user is not None:
            user(report)
        if callback is not None:
            for ep in report["episodes"]:
                ep["total_steps"] = report["total_steps"]
                ep["target_steps"] = report["target_steps"]
                go_on = callback(ep)
                if go_on is not None and not go_on:
                    stop()
                    break

    return progress if (verbose or user is not None or callback is not None) else None


def _run_interruptibly(
    dir: str,
    call: Callable[[Any, Callable | None], tuple],
    verbose: bool,
    progress: Callable | None,
    callback: Callable | None,
    foreign: bool,
) -> TrainResult:
    """Runs ``call(stop_flag, hook)`` with SIGINT setting the flag (in the main
    thread): the trainer writes a checkpoint after the current generation and
    returns, and this raises KeyboardInterrupt saying how to resume. A stop
    that ``callback`` asked for returns ``TrainResult(stopped=True)``."""
    flag = _core.StopFlag()
    asked = []

    def stop() -> None:
        asked.append(True)
        flag.set()

    hook = _printer(verbose, progress, callback, stop)
    if threading.current_thread() is threading.main_thread():
        old = signal.getsignal(signal.SIGINT)

        def on_sigint(signum, frame):
            if flag.is_set():  # a second Ctrl-C: stop without waiting
                raise KeyboardInterrupt
            flag.set()

        signal.signal(signal.SIGINT, on_sigint)
        try:
            done, target, stopped = call(flag, hook)
        finally:
            signal.signal(signal.SIGINT, old)
    else:
        done, target, stopped = call(flag, hook)
    if stopped and not asked:
        how = f"rpsa.resume({dir!r}, env=<the same env callable>)" if foreign else (
            f"rpsa.resume({dir!r})"
        )
        raise KeyboardInterrupt(
            f"training stopped at step {done} of {target}; its checkpoint in {dir} is intact: "
            f"continue with {how}"
        )
    return TrainResult(dir, done, target, _last_eval(dir), _config_seed(dir), stopped)


def train(
    algo: str | None = None,
    env: str | Callable | None = None,
    steps: int | None = None,
    seed: int | None | _Default = _SEED_DEFAULT,
    out: str | os.PathLike | None = None,
    config: dict | None = None,
    threads: int | None = None,
    verbose: bool = True,
    progress: Callable[[dict], None] | None = None,
    callback: Callable[[dict], bool | None] | None = None,
    overwrite: bool = False,
    tensorboard_log: bool | None = None,
    budget: str | None = None,
) -> TrainResult:
    """Trains ``algo`` ("rpsa-rl", "r1es-rl", "r1es", "sac", "td3", "rpsa-td3",
    "cem-rl") on ``env`` for
    ``steps`` environment steps, writing the run directory ``out`` exactly as
    ``rpsa train --out`` does (config.toml, meta.json, metrics.jsonl/.csv,
    eval.jsonl/.csv, timing.jsonl, checkpoint.bin).

    - ``env``: a built-in task ID (``rpsa.env_ids()``), or a callable returning a
      ``gymnasium.Env`` with Box spaces of shape (n,) (e.g.
      ``lambda: gymnasium.make("Hopper-v5")``). The trainer then steps that
      Python object, one call at a time under the GIL, with one rollout worker;
      its episodes must end (a TimeLimit, as ``gymnasium.make`` adds, or
      ``config={"max_episode_steps": N}``). See crates/py/README.md for what
      that costs against a built-in task.
    - ``config``: the keys of a run's ``config.toml``, nested
      (``{"sac": {"batch_size": 256}}``) or dotted (``{"sac.batch_size": 256}``),
      like ``rpsa train --config``: explicit arguments override it, it overrides
      the algorithm's preset. Unknown keys and out-of-range values raise
      ValueError naming the dotted key (``sac.batchsize: unknown field ...``).
    - ``algo``, ``env``, ``steps``, ``seed`` default to the config's, else to
      ``rpsa train``'s defaults (rpsa-rl, Pendulum-v1, 30000, 0); ``out`` to
      ``runs/<algo>/<env>/seed<seed>``. ``seed=None`` draws a seed from the
      operating system's entropy; ``config.toml`` and ``TrainResult.seed`` say
      which, so the run can be repeated.
    - ``out`` must not hold a run already (FileExistsError); ``overwrite=True``
      removes that run's files (config.toml, meta.json, the logs, checkpoint.bin;
      nothing else in the directory) and starts the new one there.
    - ``verbose``: a line per evaluation; ``progress``: called with a dict after
      every generation (``total_steps``, ``generation``, ``metrics``, ``eval``,
      ``episodes``...).
    - ``callback``: ``callback(info: dict) -> bool | None``, called once per
      training episode (the ES candidates', the injected actor's, the
      learner's own; not evaluation episodes), in the order their steps are
      counted, when the generation that played them is complete. ``info``:
      ``return`` (the return the trainer used, reward noise included),
      ``length``, ``step`` (the run's environment steps at the episode's end),
      ``generation`` (its index, as in metrics.jsonl), ``source`` ("es",
      "injected", or the learner's kind, "sac"/"td3"), ``index`` (the
      candidate's place in the population, or None), ``total_steps`` and
      ``target_steps``. Returning False (None, or no return, goes on) stops the
      run at this generation's end: it is not called for the generation's other
      episodes, a checkpoint is written, and ``train`` returns with
      ``stopped=True``; ``resume(out)`` continues bit for bit, as if it had not
      stopped.
    - ``tensorboard_log``: ``True`` also writes every record of the logs as
      TensorBoard scalars to ``out/tensorboard/events.out.tfevents.*`` (the
      config key ``log.tensorboard``; ``None`` leaves the config's, off by
      default). The files go into the run directory, so ``tensorboard --logdir``
      on a folder of runs (e.g. ``runs/``) shows each run by its path, as SB3's
      ``tensorboard_log`` folder does.
    - ``budget``: how ``steps`` is met (the config key ``budget``; ``None``
      leaves the config's). ``"generation"`` (the default): the run stops at the
      end of the first generation that reaches ``steps``, so it may pass it by
      up to one generation. ``"exact"``: it stops at exactly ``steps``; the last
      generation's episodes are cut in the order their steps are counted, and
      the ES is not told a generation whose ES episodes were cut (not for
      ``cem-rl``). ``TrainResult.total_steps`` is the steps taken either way.

    The trainer runs with the GIL released. Ctrl-C stops it after the current
    generation with a checkpoint (then KeyboardInterrupt); ``resume(out)``
    continues it bit for bit. The same seed and config give the same files.
    """
    if tensorboard_log is not None:
        if not isinstance(tensorboard_log, bool):
            raise TypeError(
                f"tensorboard_log={tensorboard_log!r}: expected True or False; the event "
                "files go into the run directory (out/tensorboard), so run "
                "`tensorboard --logdir` on out or on a folder of runs"
            )
        config = {**(config or {}), "log.tensorboard": tensorboard_log}
    if budget is not None:
        if not isinstance(budget, str):
            raise TypeError(f"budget={budget!r}: expected \"generation\" or \"exact\"")
        config = {**(config or {}), "budget": budget}
    factory = None
    env_id: str | None = env if env is None or isinstance(env, str) else None
    if env is not None and not isinstance(env, str):
        factory = EnvFactory(env)
        env_id = factory.label
        if config and (config.get("env_kwargs") or config.get("env")):
            raise ValueError(
                "config: env and env_kwargs belong to built-in tasks; with an env callable, "
                "pass the keyword arguments to the callable's own constructor"
            )
    if isinstance(seed, _Default):
        seed = None  # the config's, else 0
    elif seed is None:
        seed = entropy_seed()
    text = _core.resolve_config(algo, env_id, steps, seed, threads, config)
    cfg = json.loads(_core.config_to_json(text))
    if factory is not None and factory.max_episode_steps is None and cfg["max_episode_steps"] == 0:
        raise ValueError(
            f"{factory.label}: the env has no time limit (env.spec.max_episode_steps is None); "
            "wrap it in gymnasium.wrappers.TimeLimit or pass config={'max_episode_steps': N}"
        )
    if out is None:
        out = os.path.join("runs", cfg["algo"], cfg["env"], f"seed{cfg['seed']}")
    out = os.fspath(out)
    return _run_interruptibly(
        out,
        lambda flag, hook: _core.train(text, out, factory, flag, hook, overwrite),
        verbose,
        progress,
        callback,
        factory is not None,
    )


def resume(
    dir: str | os.PathLike,
    steps: int | None = None,
    env: Callable | None = None,
    verbose: bool = True,
    progress: Callable[[dict], None] | None = None,
    callback: Callable[[dict], bool | None] | None = None,
) -> TrainResult:
    """Continues the run in ``dir`` from its checkpoint, as ``rpsa resume`` does
    (``steps``: the new total budget). A run trained on an env callable needs
    that callable again (``env=``): its checkpoint holds what the trainer owns
    (networks, optimiser moments, ES state, RNG streams, replay buffer,
    counters), not the Python environment. ``verbose``, ``progress`` and
    ``callback`` are ``train``'s."""
    dir = os.fspath(dir)
    factory = EnvFactory(env) if env is not None else None
    return _run_interruptibly(
        dir,
        lambda flag, hook: _core.resume(dir, steps, factory, flag, hook),
        verbose,
        progress,
        callback,
        factory is not None,
    )


def _columns(rows: list[dict]) -> dict[str, np.ndarray]:
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    out = {}
    for k in keys:
        vals = [r.get(k) for r in rows]
        if all(isinstance(v, (int, float)) or v is None for v in vals):
            ints = all(isinstance(v, int) and not isinstance(v, bool) for v in vals)
            out[k] = (
                np.array(vals, dtype=np.int64)
                if ints
                else np.array([math.nan if v is None else v for v in vals], dtype=np.float64)
            )
        else:
            out[k] = np.array(vals, dtype=object)
    return out


def _read_jsonl(path: str) -> list[dict]:
    try:
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]
    except FileNotFoundError:
        return []


def load_run(dir: str | os.PathLike, as_frame: bool | None = None) -> Run:
    """Reads a run directory (``rpsa train`` or ``rpsa.train``): metrics and
    evaluations as dicts of NumPy arrays (one entry per key, a row per record;
    NaN where a record lacks a key), or as pandas DataFrames when pandas is
    installed (``as_frame=None``) or asked for (``as_frame=True``)."""
    dir = os.fspath(dir)
    if not os.path.isfile(os.path.join(dir, "config.toml")):
        raise FileNotFoundError(f"{dir} holds no run (no config.toml)")
    with open(os.path.join(dir, "config.toml")) as f:
        config = json.loads(_core.config_to_json(f.read()))
    try:
        with open(os.path.join(dir, "meta.json")) as f:
            meta = json.load(f)
    except FileNotFoundError:
        meta = {}
    metrics = _columns(_read_jsonl(os.path.join(dir, "metrics.jsonl")))
    evals = _columns(_read_jsonl(os.path.join(dir, "eval.jsonl")))
    if as_frame is None:
        try:
            import pandas  # noqa: F401

            as_frame = True
        except ImportError:
            as_frame = False
    if as_frame:
        import pandas as pd

        metrics, evals = pd.DataFrame(metrics), pd.DataFrame(evals)
    return Run(metrics, evals, config, meta, dir)
