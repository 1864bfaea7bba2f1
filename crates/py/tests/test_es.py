"""rpsa.R1ES: the CLI's numbers from Python, pickling, bad input."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import rpsa
from conftest import cli_es_checkpoint

CASES = {
    "sphere": (["--fn", "sphere", "--dim", "12", "--seed", "5", "--x0=0.7", "--sigma0", "0.3"],
               dict(fn="sphere", x0=np.full(12, 0.7), sigma0=0.3, seed=5)),
    "rosenbrock-rpsa": (
        ["--fn", "rosenbrock", "--dim", "8", "--seed", "11", "--x0=-1.5", "--sigma0", "0.5",
         "--rpsa", "--lambda", "20", "--lambda-min", "6", "--weights", "pypop7"],
        dict(fn="rosenbrock", x0=np.full(8, -1.5), sigma0=0.5, seed=11, popsize=20,
             rpsa={"lambda_min": 6}, options={"weights": "pypop7"})),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_ask_tell_matches_the_cli(tmp_path, case):
    args, py = CASES[case]
    checkpoints = [1, 2, 3, 5, 12, 40]
    want = {g: cli_es_checkpoint(tmp_path, g, args) for g in checkpoints}
    fn = py["fn"]
    es = rpsa.R1ES(py["x0"], py["sigma0"], popsize=py.get("popsize"), rpsa=py.get("rpsa", False),
                   seed=py["seed"], f0=rpsa.test_function(fn, py["x0"]), options=py.get("options"))
    lambdas = []
    for g in range(1, checkpoints[-1] + 1):
        X = es.ask()
        assert X.shape == (es.popsize, len(py["x0"])) and X.dtype == np.float64
        lambdas.append(len(X))
        es.tell(X, rpsa.test_function(fn, X))
        if g in want:
            # With RPSA the checkpoint holds the layer's state: R1-ES's inside.
            st = want[g]["strategy"]
            st = st.get("inner", st)
            assert es.countiter == st["generation"] == g
            # Bit for bit: the same floats, not close ones.
            assert es.mean.tolist() == st["mean"], f"mean differs at generation {g}"
            assert es.sigma == st["sigma"], f"sigma differs at generation {g}"
            assert es.path.tolist() == st["path"]
            assert es.popsize == st["lambda"]
            assert es.countevals == want[g]["evaluations"]
            assert es.result.fbest == want[g]["best_f"]
    if "rpsa" in py:
        # RPSA moved λ: ask()'s row count changed between generations.
        assert len(set(lambdas)) > 1, lambdas


def run(es, f, generations):
    for _ in range(generations):
        X = es.ask()
        es.tell(X, [f(x) for x in X])
    return es


def sphere(x):
    return float(np.sum(x * x))


@pytest.mark.parametrize("rpsa_on", [False, True])
def test_pickle_mid_run_then_continue_is_identical(rpsa_on):
    x0 = np.linspace(-1, 1, 30)
    straight = run(rpsa.R1ES(x0, 0.4, rpsa=rpsa_on, seed=9), sphere, 25)

    es = run(rpsa.R1ES(x0, 0.4, rpsa=rpsa_on, seed=9), sphere, 10)
    es = pickle.loads(pickle.dumps(es))  # between generations
    run(es, sphere, 5)
    X = es.ask()
    es = pickle.loads(pickle.dumps(es))  # between ask and tell
    assert np.array_equal(es.ask(), X)
    es.tell(X, [sphere(x) for x in X])
    run(es, sphere, 9)

    assert isinstance(es, rpsa.R1ES)
    assert es.countiter == straight.countiter == 25
    assert es.mean.tobytes() == straight.mean.tobytes()
    assert es.sigma == straight.sigma
    assert es.popsize == straight.popsize
    assert es.result.fbest == straight.result.fbest
    assert es.countevals == straight.countevals


def test_same_seed_same_numbers_other_seed_others():
    a = rpsa.R1ES(np.zeros(5), 1.0, seed=3).ask()
    b = rpsa.R1ES(np.zeros(5), 1.0, seed=3).ask()
    c = rpsa.R1ES(np.zeros(5), 1.0, seed=4).ask()
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)


def test_fmin_solves_the_sphere_and_stops_with_a_reason():
    res = rpsa.fmin(sphere, np.full(10, 3.0), 1.0, seed=1, options={"ftarget": 1e-10})
    assert res.fbest <= 1e-10
    assert "ftarget" in res.stop
    assert res.evaluations > 1 and res.iterations > 10
    res = rpsa.fmin(sphere, np.full(10, 3.0), 1.0, seed=1, options={"maxiter": 7})
    assert res.iterations == 7 and "maxiter" in res.stop
    res = rpsa.fmin(sphere, np.full(10, 3.0), 1.0, seed=1, options={"maxfevals": 50})
    assert res.evaluations >= 50 and "maxfevals" in res.stop


def test_changed_rows_are_used_as_given():
    """As pycma's tell(solutions, f): rows the caller changed enter the update."""
    es = rpsa.R1ES(np.zeros(20), 0.1, seed=2)
    X = es.ask()
    y = np.linspace(0.5, 1.5, 20)
    X[:] = y  # every candidate replaced by y
    es.tell(X, np.arange(len(X), dtype=float))
    assert np.allclose(es.mean, y, rtol=1e-12, atol=0)
    # A non-contiguous or non-float64 array is accepted too.
    X = es.ask()
    es.tell(np.asfortranarray(X).astype(np.float32), np.zeros(len(X)))
    assert es.countiter == 2


def test_rpsa_grows_lambda_under_noise():
    rng = np.random.default_rng(0)
    es = rpsa.R1ES(np.zeros(10), 1.0, rpsa=True, seed=0)
    lam0 = es.popsize
    for _ in range(60):
        X = es.ask()
        es.tell(X, [sphere(x) + 100 * rng.standard_normal() for x in X])
    assert es.popsize > lam0


def test_bad_input_raises_named_errors():
    es = rpsa.R1ES(np.zeros(4), 0.5, seed=0)
    with pytest.raises(ValueError, match="without a preceding ask"):
        es.tell(np.zeros((es.popsize, 4)), np.zeros(es.popsize))
    X = es.ask()
    f = np.zeros(len(X))
    f[2] = np.nan
    with pytest.raises(ValueError, match=r"fitness\[2\] is NaN"):
        es.tell(X, f)
    with pytest.raises(ValueError, match="function_values has shape"):
        es.tell(X, np.zeros(len(X) + 1))
    with pytest.raises(ValueError, match="solutions has shape"):
        es.tell(X[:, :3], np.zeros(len(X)))
    with pytest.raises(ValueError, match="not finite"):
        Y = X.copy()
        Y[1, 1] = np.inf
        es.tell(Y, np.zeros(len(X)))
    es.tell(X, np.arange(len(X), dtype=float))  # still usable after the errors
    with pytest.raises(ValueError, match="sigma0"):
        rpsa.R1ES(np.zeros(4), -1.0)
    with pytest.raises(ValueError, match="x0"):
        rpsa.R1ES(np.zeros((2, 2)), 1.0)
    with pytest.raises(ValueError, match="x0"):
        rpsa.R1ES([0.0, np.nan], 1.0)
    with pytest.raises(ValueError, match="lambda"):
        rpsa.R1ES(np.zeros(4), 1.0, popsize=1)
    with pytest.raises(ValueError, match="unknown field `tolfun`"):
        rpsa.R1ES(np.zeros(4), 1.0, options={"tolfun": 1e-9})
    with pytest.raises(ValueError, match="unknown field `r_str`"):
        rpsa.R1ES(np.zeros(4), 1.0, rpsa={"r_str": 0.1})
    with pytest.raises(ValueError, match="ask"):
        rpsa.R1ES(np.zeros(4), 1.0).ask(number=3)
    with pytest.raises(ValueError, match="test function"):
        rpsa.test_function("spherical", np.zeros(3))
