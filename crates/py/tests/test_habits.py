"""What users of pycma, PyPop7, Stable-Baselines3 and Gymnasium take for
granted: pickling in every state, seed=None, pycma's positional inopts,
messages in Python's terms, overwrite=, a per-episode callback that stops."""

from __future__ import annotations

import json
import os
import pickle
import signal

import numpy as np
import pytest

import rpsa
from test_train import QUICK, SMALL_SAC, same_files

CLI_WORDS = ("--out", "--set", "--config", "--steps", "rpsa resume", "rpsa train",
             "config file")
# Small populations: a generation of a few episodes.
R1ES_QUICK = {**QUICK, "es.r1es.lambda": 2}
HYBRID_QUICK = {**SMALL_SAC, "es.r1es.lambda": 4}


def sphere(x):
    return float(np.sum(x * x))


def run(es, f, generations):
    for _ in range(generations):
        X = es.ask()
        es.tell(X, [f(x) for x in X])
    return es


def same_state(a, b):
    """Bit for bit (NaN equals NaN here: the bytes are compared)."""
    assert a.countiter == b.countiter and a.countevals == b.countevals
    assert a.mean.tobytes() == b.mean.tobytes()
    assert a.path.tobytes() == b.path.tobytes()
    assert np.float64(a.sigma).tobytes() == np.float64(b.sigma).tobytes()
    assert a.popsize == b.popsize and a.seed == b.seed
    fa, fb = a.result.fbest, b.result.fbest
    assert (fa is None and fb is None) or np.float64(fa).tobytes() == np.float64(fb).tobytes()


# 1. pickle in every state ---------------------------------------------------


@pytest.mark.parametrize("rpsa_on", [False, True])
def test_pickle_a_fresh_es_without_f0(rpsa_on):
    x0 = np.linspace(-1, 1, 7)
    es = rpsa.R1ES(x0, 0.3, rpsa=rpsa_on, seed=4)
    back = pickle.loads(pickle.dumps(es))
    assert back.result.fbest is None and back.result.xbest is None
    assert back.countevals == 0 and back.countiter == 0
    same_state(run(back, sphere, 6), run(rpsa.R1ES(x0, 0.3, rpsa=rpsa_on, seed=4), sphere, 6))


@pytest.mark.parametrize("rpsa_on", [False, True])
def test_pickle_after_a_tell_of_all_inf_keeps_inf(rpsa_on):
    x0 = np.linspace(-1, 1, 7)

    def start():
        es = rpsa.R1ES(x0, 0.3, rpsa=rpsa_on, seed=4, f0=np.inf)
        X = es.ask()
        es.tell(X, np.full(len(X), np.inf))
        return es

    es = start()
    assert es.result.fbest == np.inf
    state = json.loads(es._to_json())
    # inf is written as a string JSON can hold, not as null.
    assert state["best_f"] == "inf"
    inner = state["state"].get("inner", state["state"])
    assert inner["prev_fitness"] and set(inner["prev_fitness"]) == {"inf"}
    back = pickle.loads(pickle.dumps(es))
    same_state(back, es)
    assert back.result.fbest == np.inf
    # Continued, also through another inf generation, the same bits.
    for e in (es, back):
        X = e.ask()
        e.tell(X, np.full(len(X), np.inf))
        run(e, sphere, 8)
    same_state(back, es)
    straight = run(start(), lambda x: np.inf, 1)
    run(straight, sphere, 8)
    same_state(straight, es)


def test_pickle_keeps_nan_and_inf_in_the_state():
    """A state holding NaN and ±inf (σ overflowed) comes back as it was."""
    es = rpsa.R1ES(np.zeros(4), 1.0, seed=1)
    state = json.loads(es._to_json())
    st = state["state"]
    st["sigma"], st["s"], st["prev_fitness"] = "inf", "NaN", ["-inf", 1.5, "inf"]
    state["stop"]["ftarget"] = "-inf"
    es.__setstate__(json.dumps(state).encode())
    assert isinstance(es, rpsa.R1ES) and es.sigma == np.inf
    back = pickle.loads(pickle.dumps(es))
    assert back.sigma == np.inf
    again = json.loads(back._to_json())
    assert again["state"]["s"] == "NaN"
    assert again["state"]["prev_fitness"] == ["-inf", 1.5, "inf"]
    assert again["stop"]["ftarget"] == "-inf"
    assert "sigma_not_finite" in back.stop()


def test_pickle_mid_run_gives_the_same_bits_as_no_pickle():
    x0 = np.full(9, 0.5)
    straight = run(rpsa.R1ES(x0, 0.2, rpsa=True, seed=7), sphere, 20)
    es = rpsa.R1ES(x0, 0.2, rpsa=True, seed=7)
    for g in range(20):
        es = pickle.loads(pickle.dumps(es))
        X = es.ask()
        es = pickle.loads(pickle.dumps(es))
        assert np.array_equal(es.ask(), X)
        es.tell(X, [sphere(x) for x in X])
    same_state(es, straight)


# 2. seed=None ---------------------------------------------------------------


def test_r1es_seed_none_draws_and_records_a_seed():
    x0 = np.zeros(6)
    a = rpsa.R1ES(x0, 1.0, seed=None)
    b = rpsa.R1ES(x0, 1.0, seed=None)
    assert isinstance(a.seed, int) and 0 <= a.seed < 2**63
    assert a.seed != b.seed  # 63 bits from OS entropy
    assert a.result.seed == a.seed
    # The recorded seed repeats the run.
    assert rpsa.R1ES(x0, 1.0, seed=a.seed).ask().tobytes() == a.ask().tobytes()
    assert pickle.loads(pickle.dumps(a)).seed == a.seed
    assert rpsa.R1ES(x0, 1.0).seed == 0  # the default is still 0
    res = rpsa.fmin(sphere, x0 + 1, 0.5, seed=None, options={"maxiter": 3})
    assert res.seed != 0 and res.iterations == 3


def test_train_seed_none_draws_writes_and_returns_the_seed(tmp_path):
    kw = dict(algo="r1es", env="Pendulum-v1", steps=600, config=R1ES_QUICK, verbose=False)
    r = rpsa.train(seed=None, out=tmp_path / "a", **kw)
    assert isinstance(r.seed, int) and 0 < r.seed < 2**63
    assert rpsa.load_run(r.dir, as_frame=False).config["seed"] == r.seed
    again = rpsa.train(seed=r.seed, out=tmp_path / "b", **kw)
    assert again.seed == r.seed
    same_files(r.dir, again.dir)
    d = rpsa.train(out=tmp_path / "c", **kw)
    assert d.seed == 0  # left out: the config's, else 0
    assert rpsa.train(out=tmp_path / "e", **{**kw, "config": {**R1ES_QUICK, "seed": 5}}).seed == 5


# 3. pycma's positional inopts -----------------------------------------------


def test_inopts_as_the_third_positional_argument():
    x0 = np.full(8, 2.0)
    a = rpsa.R1ES(x0, 0.5, {"popsize": 12, "seed": 3, "maxiter": 6, "ftarget": 1e-30,
                           "maxfevals": 1e5, "verbose": -9, "tolsigma": 1e-20})
    b = rpsa.R1ES(x0, 0.5, popsize=12, seed=3,
                  options={"maxiter": 6, "ftarget": 1e-30, "maxfevals": 100000,
                           "tolsigma": 1e-20})
    assert (a.popsize, a.seed) == (12, 3)
    assert a.ask().tobytes() == b.ask().tobytes()
    run(a, sphere, 6)
    assert "maxiter" in a.stop() and "maxfevals" not in a.stop()
    # pycma's names are matched ignoring case; inf is no limit.
    c = rpsa.R1ES(x0, 0.5, {"PopSize": 9, "maxfevals": float("inf"), "maxiter": 2})
    assert c.popsize == 9
    run(c, sphere, 2)
    assert list(c.stop()) == ["maxiter"]
    assert rpsa.R1ES(x0, 0.5, {"seed": None}).seed != rpsa.R1ES(x0, 0.5, {"seed": "time"}).seed
    # pycma's own expression strings are refused, not evaluated.
    with pytest.raises(ValueError, match="maxfevals"):
        rpsa.R1ES(x0, 0.5, {"maxfevals": "1e3 * N**2"})


def test_inopts_errors_name_the_option():
    x0 = np.zeros(3)
    with pytest.raises(ValueError, match=r"unknown option 'bounds'.*popsize, seed"):
        rpsa.R1ES(x0, 1.0, {"bounds": [-1, 1]})
    with pytest.raises(ValueError, match="unknown option 'tolfun'"):
        rpsa.R1ES(x0, 1.0, {"popsize": 6, "tolfun": 1e-11})
    with pytest.raises(ValueError, match="seed is given both"):
        rpsa.R1ES(x0, 1.0, {"seed": 1}, seed=2)
    with pytest.raises(ValueError, match="popsize is given both"):
        rpsa.R1ES(x0, 1.0, {"popsize": 6}, popsize=8)
    with pytest.raises(ValueError, match="maxiter: given both"):
        rpsa.R1ES(x0, 1.0, {"maxiter": 6}, options={"maxiter": 8})
    with pytest.raises(ValueError, match="verbose"):
        rpsa.R1ES(x0, 1.0, {"verbose": 3})
    with pytest.raises(ValueError, match=r"inopts = 12.*popsize="):
        rpsa.R1ES(x0, 1.0, 12)


# 4. messages in Python's terms, overwrite= ----------------------------------


def test_config_errors_name_the_dotted_key_not_a_line(tmp_path):
    out = tmp_path / "x"
    for config in ({"sac.batchsize": 3}, {"sac": {"batchsize": 3}}):
        with pytest.raises(ValueError) as e:
            rpsa.train(algo="sac", steps=100, out=out, config=config, verbose=False)
        msg = str(e.value)
        assert msg.startswith("config: sac.batchsize: unknown field `batchsize`"), msg
        assert "batch_size" in msg and "line" not in msg, msg
    with pytest.raises(ValueError, match=r"^config: eval\.episodes: invalid type: string"):
        rpsa.train(algo="sac", steps=100, out=out, config={"eval.episodes": "many"},
                   verbose=False)
    assert not out.exists() or not (out / "config.toml").exists()


def test_overwrite_replaces_a_run_and_its_absence_says_how(tmp_path):
    kw = dict(algo="r1es", env="Pendulum-v1", steps=600, seed=2, config=R1ES_QUICK,
              verbose=False)
    d = tmp_path / "run"
    rpsa.train(out=d, **{**kw, "steps": 1200, "seed": 9})
    (d / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError) as e:
        rpsa.train(out=d, **kw)
    msg = str(e.value)
    assert "overwrite=True" in msg and "rpsa.resume(" in msg and str(d) in msg, msg
    assert not any(w in msg for w in CLI_WORDS), msg
    r = rpsa.train(out=d, overwrite=True, **kw)
    fresh = rpsa.train(out=tmp_path / "fresh", **kw)
    assert r.total_steps == fresh.total_steps
    same_files(d, fresh.dir, ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv",
                              "config.toml"])
    assert (d / "notes.txt").read_text() == "mine"  # only the run's files go


def test_overwrite_also_replaces_the_tensorboard_event_files(tmp_path):
    kw = dict(algo="r1es", env="Pendulum-v1", steps=600, seed=2, config=R1ES_QUICK,
              verbose=False, tensorboard_log=True)
    d = tmp_path / "run"
    rpsa.train(out=d, **{**kw, "seed": 9})
    (d / "tensorboard" / "mine.txt").write_text("mine")
    rpsa.train(out=d, overwrite=True, **kw)
    events = [f for f in os.listdir(d / "tensorboard") if f.startswith("events.out.tfevents")]
    assert len(events) == 1, events  # the old run's file is gone, the new one written
    assert (d / "tensorboard" / "mine.txt").read_text() == "mine"


def test_no_cli_wording_reaches_python(tmp_path):
    messages = []

    def expect(exc, f, *a, **k):
        with pytest.raises(exc) as e:
            f(*a, **k)
        messages.append(str(e.value))

    kw = dict(algo="r1es", env="Pendulum-v1", steps=400, config=R1ES_QUICK, verbose=False)
    expect(ValueError, rpsa.train, out=tmp_path / "a", **{**kw, "config": {"nope.x": 1}})
    expect(ValueError, rpsa.train, out=tmp_path / "a", **{**kw, "config": {"algo": 3}})
    expect(ValueError, rpsa.train, out=tmp_path / "a", **{**kw, "config": {"es.sigma0": -1}})
    # A directory with a config but no checkpoint.
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "config.toml").write_text(
        open(os.path.join(rpsa.train(out=tmp_path / "c", **kw).dir, "config.toml")).read())
    expect(ValueError, rpsa.resume, tmp_path / "b", verbose=False)
    expect(FileExistsError, rpsa.train, out=tmp_path / "c", **kw)
    f = rpsa.train(out=tmp_path / "f", **{**kw, "env": lambda: rpsa.make("Pendulum-v1")})
    expect(ValueError, rpsa.resume, f.dir, steps=800, verbose=False)
    for m in messages:
        assert not any(w in m for w in CLI_WORDS), m
    assert "overwrite=True" in messages[3]
    assert "env=" in messages[5]


def test_ctrl_c_with_an_env_callable_names_env_in_the_resume_hint(tmp_path):
    def interrupt(report):
        if report["generation"] == 2:
            os.kill(os.getpid(), signal.SIGINT)

    kw = dict(algo="r1es", steps=2000, seed=1, config=R1ES_QUICK, verbose=False)
    with pytest.raises(KeyboardInterrupt) as e:
        rpsa.train(env=lambda: rpsa.make("Pendulum-v1"), out=tmp_path / "f", progress=interrupt,
                   **kw)
    assert "env=<the same env callable>" in str(e.value), str(e.value)
    with pytest.raises(KeyboardInterrupt) as e:
        rpsa.train(env="Pendulum-v1", out=tmp_path / "b", progress=interrupt, **kw)
    assert str(e.value).endswith(f"rpsa.resume({str(tmp_path / 'b')!r})"), str(e.value)


# 5. the per-episode callback ------------------------------------------------


def test_callback_sees_every_training_episode(tmp_path):
    seen = []
    r = rpsa.train(algo="rpsa-rl", env="Pendulum-v1", steps=2500, seed=3, out=tmp_path / "h",
                   config=HYBRID_QUICK, verbose=False, callback=seen.append)
    assert not r.stopped
    assert set(seen[0]) == {"return", "length", "step", "generation", "source", "index",
                            "total_steps", "target_steps"}
    # Every training step is in exactly one episode, in counting order.
    step = 0
    for ep in seen:
        step += ep["length"]
        assert ep["step"] == step
    assert step == r.total_steps
    metrics = rpsa.load_run(r.dir, as_frame=False).metrics
    gens = metrics["generation"]
    assert sorted({ep["generation"] for ep in seen}) == list(gens)
    for i, g in enumerate(gens):
        eps = [ep for ep in seen if ep["generation"] == g]
        es = [ep for ep in eps if ep["source"] == "es"]
        assert [ep["index"] for ep in es] == list(range(len(es))) and len(es) >= 2
        assert max(ep["return"] for ep in es) == metrics["charts/best_return"][i]
        (sac,) = [ep for ep in eps if ep["source"] == "sac"]
        assert sac["return"] == metrics["charts/sac_return"][i]
        assert sac["index"] is None and sac["step"] == metrics["step"][i]
        inj = [ep for ep in eps if ep["source"] == "injected"]
        assert [ep["return"] for ep in inj] == [metrics["charts/injected_return"][i]]


@pytest.mark.parametrize("algo", ["sac", "rpsa-rl"])
def test_callback_false_stops_with_a_checkpoint_and_resume_is_exact(tmp_path, algo):
    kw = dict(algo=algo, env="Pendulum-v1", steps=3000, seed=4, config=HYBRID_QUICK,
              verbose=False)
    straight = rpsa.train(out=tmp_path / "straight", **kw)
    calls = []

    def stop_after_600(info):
        calls.append(info)
        return info["step"] < 600

    d = tmp_path / "stopped"
    r = rpsa.train(out=d, callback=stop_after_600, **kw)
    assert r.stopped and 600 <= r.total_steps < 3000
    # Not called for the generation's episodes after the one that said stop.
    assert calls[-1]["step"] >= 600 and all(c["step"] < 600 for c in calls[:-1])
    assert r.total_steps == calls[-1]["total_steps"]
    assert (d / "checkpoint.bin").is_file()
    lines = (d / "metrics.jsonl").read_text().splitlines()
    assert json.loads(lines[-1])["step"] == r.total_steps
    # None (no return value) goes on.
    resumed = rpsa.resume(d, verbose=False, callback=lambda info: None)
    assert not resumed.stopped and resumed.total_steps == straight.total_steps
    same_files(straight.dir, resumed.dir)


def test_a_raising_callback_stops_and_reraises(tmp_path):
    def boom(info):
        raise RuntimeError("callback says no")

    with pytest.raises(RuntimeError, match="callback says no"):
        rpsa.train(algo="sac", env="Pendulum-v1", steps=1000, out=tmp_path / "x",
                   config=SMALL_SAC, verbose=False, callback=boom)
