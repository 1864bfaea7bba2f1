"""rpsa.train / resume / load_run: the CLI's run directory, the env callable,
Ctrl-C, bad input."""

from __future__ import annotations

import filecmp
import os
import signal
import subprocess

import gymnasium
import numpy as np
import pytest

import rpsa
from conftest import rpsa_bin

# Small and quick: evaluations every 1000 steps, few episodes, one thread.
QUICK = {"eval": {"every_steps": 1000, "episodes": 2, "select_episodes": 1}, "threads": 1}
SMALL_SAC = {**QUICK, "sac": {"hidden": [32, 32], "batch_size": 32}}
RUN_FILES = ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"]


def same_files(a, b, names=RUN_FILES):
    for name in names:
        assert filecmp.cmp(os.path.join(a, name), os.path.join(b, name), shallow=False), name


@pytest.mark.parametrize("algo", ["sac", "rpsa-rl"])
def test_the_env_callable_changes_nothing(tmp_path, algo):
    """The Rust task, wrapped as a Python gymnasium.Env and stepped through the
    callable, gives byte-identical metrics and evaluations."""
    a = rpsa.train(algo=algo, env="Pendulum-v1", steps=2000, seed=3, out=tmp_path / "builtin",
                   config=SMALL_SAC, verbose=False)
    b = rpsa.train(algo=algo, env=lambda: rpsa.make("Pendulum-v1"), steps=2000, seed=3,
                   out=tmp_path / "callable", config=SMALL_SAC, verbose=False)
    assert a.total_steps == b.total_steps >= 2000
    assert a.eval_return == b.eval_return is not None
    same_files(a.dir, b.dir)
    run = rpsa.load_run(b.dir, as_frame=False)
    assert run.config["foreign_env"] is True and run.config["env"] == "py:Pendulum-v1"
    assert run.meta["env_source"] == "factory"


def test_python_writes_the_cli_run_directory(tmp_path):
    cli = tmp_path / "cli"
    subprocess.run(
        [rpsa_bin(), "train", "--algo", "r1es", "--env", "Pendulum-v1", "--steps", "3000",
         "--seed", "2", "--threads", "1", "--set", "eval.every_steps=1000",
         "--set", "eval.episodes=2", "--set", "es.sigma0=0.1", "--out", str(cli), "--quiet"],
        check=True, capture_output=True,
    )
    py = rpsa.train(algo="r1es", env="Pendulum-v1", steps=3000, seed=2, threads=1,
                    config={"eval.every_steps": 1000, "eval": {"episodes": 2}, "es.sigma0": 0.1},
                    out=tmp_path / "py", verbose=False)
    same_files(cli, py.dir, RUN_FILES + ["config.toml", "meta.json"])


def test_load_run_returns_arrays(tmp_path):
    r = rpsa.train(algo="r1es", env="Pendulum-v1", steps=6000, seed=0, out=tmp_path / "r",
                   config=QUICK, verbose=False)
    run = rpsa.load_run(r.dir, as_frame=False)
    lines = open(os.path.join(r.dir, "metrics.jsonl")).read().splitlines()
    assert len(run.metrics["step"]) == len(lines) > 1
    assert np.all(np.diff(run.metrics["step"]) > 0)
    assert run.metrics["es/sigma"].dtype == np.float64
    assert list(run.evals["grid_step"]) == [0, 1000, 2000, 3000, 4000, 5000, 6000]
    assert run.evals["eval/return"][-1] == r.eval_return
    assert run.config["algo"] == "r1es" and run.config["steps"] == 6000


def test_ctrl_c_stops_with_a_resumable_checkpoint(tmp_path):
    """SIGINT mid-run: the trainer checkpoints after the generation and raises
    KeyboardInterrupt; resume() then ends exactly as an uninterrupted run."""
    kw = dict(algo="sac", env="Pendulum-v1", steps=1600, seed=4, config=SMALL_SAC, verbose=False)
    straight = rpsa.train(out=tmp_path / "straight", **kw)

    def interrupt(report):
        if report["generation"] == 3:
            os.kill(os.getpid(), signal.SIGINT)

    d = tmp_path / "stopped"
    with pytest.raises(KeyboardInterrupt, match=r"stopped at step 600 of 1600.*rpsa.resume"):
        rpsa.train(out=d, progress=interrupt, **kw)
    assert (d / "checkpoint.bin").is_file()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    resumed = rpsa.resume(d, verbose=False)
    assert resumed.total_steps == straight.total_steps
    same_files(straight.dir, resumed.dir)


class Broken(gymnasium.Env):
    """Pendulum whose step raises after a while."""

    def __init__(self, fail_at=50, limit=True):
        self.inner = gymnasium.make("Pendulum-v1") if limit else gymnasium.make("Pendulum-v1").unwrapped
        self.observation_space, self.action_space = self.inner.observation_space, self.inner.action_space
        self.spec = self.inner.spec if limit else None
        self.t, self.fail_at = 0, fail_at

    def reset(self, *, seed=None, options=None):
        return self.inner.reset(seed=seed)

    def step(self, a):
        self.t += 1
        if self.t == self.fail_at:
            raise ZeroDivisionError("boom at step 50")
        return self.inner.step(a)


def test_a_failing_env_raises_its_own_exception(tmp_path):
    with pytest.raises(ZeroDivisionError, match="boom at step 50"):
        rpsa.train(algo="sac", env=Broken, steps=1000, out=tmp_path / "b", config=SMALL_SAC,
                   verbose=False)
    # The interpreter is fine and the next run works.
    r = rpsa.train(algo="r1es", env=lambda: Broken(fail_at=10**9), steps=400, out=tmp_path / "ok",
                   config=QUICK, verbose=False)
    assert r.total_steps >= 400


def test_env_callable_checks(tmp_path):
    with pytest.raises(ValueError, match="no time limit"):
        rpsa.train(algo="sac", env=lambda: Broken(limit=False), steps=100, out=tmp_path / "a",
                   verbose=False)
    with pytest.raises(TypeError, match="Box spaces"):
        rpsa.train(algo="sac", env=lambda: gymnasium.make("CartPole-v1"), steps=100,
                   out=tmp_path / "b", verbose=False)
    with pytest.raises(TypeError, match="not a gymnasium.Env"):
        rpsa.train(algo="sac", env=lambda: 42, steps=100, out=tmp_path / "c", verbose=False)


def test_a_foreign_run_resumes_only_with_its_env(tmp_path):
    d = tmp_path / "f"
    rpsa.train(algo="r1es", env=lambda: rpsa.make("Pendulum-v1"), steps=600, seed=1, out=d,
               config=QUICK, verbose=False)
    with pytest.raises(ValueError, match=r"foreign_env = true.*env=<the same env callable>"):
        rpsa.resume(d, steps=4000, verbose=False)
    p = subprocess.run([rpsa_bin(), "resume", str(d), "--steps", "4000", "--quiet"],
                       capture_output=True, text=True)
    assert p.returncode != 0 and "foreign_env = true" in p.stderr
    r = rpsa.resume(d, steps=4000, env=lambda: rpsa.make("Pendulum-v1"), verbose=False)
    assert r.total_steps >= 4000
    with pytest.raises(ValueError, match="built-in environment"):
        rpsa.train(algo="r1es", env="Pendulum-v1", steps=200, out=tmp_path / "g", config=QUICK,
                   verbose=False)
        rpsa.resume(tmp_path / "g", env=lambda: rpsa.make("Pendulum-v1"), verbose=False)


def test_config_errors_name_the_key(tmp_path):
    out = tmp_path / "x"
    with pytest.raises(ValueError, match="batchsize"):
        rpsa.train(algo="sac", steps=100, out=out, config={"sac": {"batchsize": 3}})
    with pytest.raises(ValueError, match="batchsize"):
        rpsa.train(algo="sac", steps=100, out=out, config={"sac.batchsize": 3})
    with pytest.raises(ValueError, match=r"eval.episodes = 0; allowed: >= 1"):
        rpsa.train(algo="sac", steps=100, out=out, config={"eval.episodes": 0})
    with pytest.raises(ValueError, match="algo"):
        rpsa.train(algo="ppo", steps=100, out=out)
    with pytest.raises(ValueError, match="Nope-v0"):
        rpsa.train(algo="sac", env="Nope-v0", steps=100, out=out)
    with pytest.raises(ValueError, match="None"):
        rpsa.train(algo="sac", steps=100, out=out, config={"sac.target_entropy": None})
    assert not (out / "metrics.jsonl").exists()


@pytest.mark.parametrize("algo", ["sac", "r1es"])
def test_an_exact_budget_reports_the_steps_taken(tmp_path, algo):
    """budget="exact" ends at exactly ``steps`` (1537: no multiple of an
    episode or a generation) and TrainResult says so; the default passes it."""
    lengths = []
    kw = dict(algo=algo, env="Pendulum-v1", steps=1537, seed=1, config=SMALL_SAC, verbose=False)
    r = rpsa.train(out=tmp_path / "exact", budget="exact",
                   callback=lambda ep: lengths.append(ep["length"]), **kw)
    assert (r.total_steps, r.steps) == (1537, 1537)
    assert sum(lengths) == 1537
    run = rpsa.load_run(r.dir, as_frame=False)
    assert run.config["budget"] == "exact"
    assert run.metrics["step"][-1] == 1537 and run.evals["step"][-1] == 1537
    more = rpsa.resume(r.dir, steps=2001, verbose=False)
    assert more.total_steps == more.steps == 2001
    default = rpsa.train(out=tmp_path / "default", **kw)
    assert default.total_steps > default.steps == 1537
    assert "budget" not in rpsa.load_run(default.dir, as_frame=False).config
    with pytest.raises(ValueError, match="budget.*exact"):
        rpsa.train(out=tmp_path / "bad", budget="sharp", **kw)
    with pytest.raises(TypeError, match="budget"):
        rpsa.train(out=tmp_path / "bad", budget=1, **kw)


class Interrupting(gymnasium.Wrapper):
    """rpsa.make("Pendulum-v1") that sends this process SIGINT at one step."""

    steps = 0

    def __init__(self, at):
        super().__init__(rpsa.make("Pendulum-v1"))
        self.at = at

    def step(self, a):
        Interrupting.steps += 1
        if Interrupting.steps == self.at:
            os.kill(os.getpid(), signal.SIGINT)
        return self.env.step(a)


def test_ctrl_c_inside_a_python_env_step(tmp_path):
    """SIGINT while the trainer is in the env callable's step: the handler runs
    there, the generation finishes, the checkpoint is written; resume(env=)
    ends as the uninterrupted run."""
    kw = dict(algo="sac", steps=1600, seed=5, config=SMALL_SAC, verbose=False)
    straight = rpsa.train(env=lambda: Interrupting(at=-1), out=tmp_path / "straight", **kw)
    Interrupting.steps = 0
    d = tmp_path / "stopped"
    with pytest.raises(KeyboardInterrupt, match=r"stopped at step [1-9][0-9]* of 1600"):
        rpsa.train(env=lambda: Interrupting(at=750), out=d, **kw)
    resumed = rpsa.resume(d, env=lambda: Interrupting(at=-1), verbose=False)
    assert resumed.total_steps == straight.total_steps
    same_files(straight.dir, resumed.dir)
