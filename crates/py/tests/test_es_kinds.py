"""rpsa.ES and the class per kind: the numbers of `rpsa es --es KIND`, pickling,
bad input."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import rpsa
from conftest import cli_es_checkpoint

KINDS = ["r1es", "sepcmaes", "lmmaes", "rmes", "openai-es", "cem"]
CLASSES = {"sepcmaes": rpsa.SepCMAES, "lmmaes": rpsa.LMMAES, "rmes": rpsa.RmES,
           "openai-es": rpsa.OpenAIES, "cem": rpsa.CEM}


def test_the_registered_kinds_are_listed():
    assert set(KINDS) <= set(rpsa.es_kinds())
    assert rpsa.es_kinds() == sorted(rpsa.es_kinds())


@pytest.mark.parametrize("rpsa_on", [False, True])
@pytest.mark.parametrize("kind", KINDS)
def test_ask_tell_gives_the_cli_numbers_bit_for_bit(tmp_path, kind, rpsa_on):
    n, fn = 10, "rosenbrock"
    args = ["--es", kind, "--fn", fn, "--dim", str(n), "--seed", "5", "--x0=0.7",
            "--sigma0", "0.3"] + (["--rpsa"] if rpsa_on else [])
    checkpoints = [1, 3, 8]
    want = {g: cli_es_checkpoint(tmp_path, g, args) for g in checkpoints}
    x0 = np.full(n, 0.7)
    es = rpsa.ES(kind, x0, 0.3, rpsa=rpsa_on, seed=5, f0=rpsa.test_function(fn, x0))
    assert (es.kind, es.rpsa) == (kind, rpsa_on)
    for g in range(1, checkpoints[-1] + 1):
        X = es.ask()
        assert X.shape == (es.popsize, n) and X.dtype == np.float64
        es.tell(X, rpsa.test_function(fn, X))
        if g in want:
            # The same floats, not close ones: the whole state of the strategy.
            assert es.state() == want[g]["strategy"], f"{kind}: state differs at generation {g}"
            assert es.countiter == g
            assert es.countevals == want[g]["evaluations"]
            assert es.result.fbest == want[g]["best_f"]


def run(es, generations):
    for _ in range(generations):
        X = es.ask()
        es.tell(X, rpsa.test_function("sphere", X))
    return es


@pytest.mark.parametrize("kind", sorted(CLASSES))
def test_a_kind_class_pickles_mid_run_and_continues_identically(kind):
    cls = CLASSES[kind]
    x0 = np.linspace(-1, 1, 20)
    straight = run(cls(x0, 0.4, rpsa=True, seed=9), 20)
    es = run(cls(x0, 0.4, rpsa=True, seed=9), 8)
    es = pickle.loads(pickle.dumps(es))  # between generations
    X = es.ask()
    es = pickle.loads(pickle.dumps(es))  # between ask and tell
    assert np.array_equal(es.ask(), X)
    es.tell(X, rpsa.test_function("sphere", X))
    run(es, 11)
    assert type(es) is cls and es.kind == kind
    assert es.countiter == straight.countiter == 20
    assert es.state() == straight.state()
    assert es.result.fbest == straight.result.fbest
    assert es.countevals == straight.countevals


def test_a_kind_class_is_es_of_that_kind():
    a = rpsa.LMMAES(np.zeros(6), 0.5, seed=2)
    b = rpsa.ES("lmmaes", np.zeros(6), 0.5, seed=2)
    assert isinstance(a, rpsa.ES) and a.ask().tobytes() == b.ask().tobytes()


def test_options_reach_the_strategy_and_seed_none_is_recorded():
    es = rpsa.ES("sepcmaes", np.zeros(8), 1.0, popsize=14, options={"maxiter": 3})
    assert es.popsize == 14
    run(es, 3)
    assert es.stop() == {"maxiter": 3}
    es = rpsa.ES("rmes", np.zeros(4), 1.0, seed=None)
    again = rpsa.ES("rmes", np.zeros(4), 1.0, seed=es.seed)
    assert es.ask().tobytes() == again.ask().tobytes()


def test_bad_input_raises_named_errors():
    with pytest.raises(ValueError, match='unknown ES kind "nope".*lmmaes'):
        rpsa.ES("nope", np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="bogus"):
        rpsa.ES("lmmaes", np.zeros(3), 1.0, options={"bogus": 1})
    with pytest.raises(ValueError, match="popsize"):
        rpsa.ES("lmmaes", np.zeros(3), 1.0, popsize=6, options={"lambda": 8})
    with pytest.raises(ValueError, match="seed"):
        rpsa.ES("lmmaes", np.zeros(3), 1.0, options={"seed": 8})
    es = rpsa.ES("lmmaes", np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="without a preceding ask"):
        es.tell(np.zeros((es.popsize, 3)), np.zeros(es.popsize))
    X = es.ask()
    X[2, 1] += 1.0
    with pytest.raises(ValueError, match="row 2"):
        es.tell(X, np.zeros(len(X)))
    with pytest.raises(ValueError, match="NaN"):
        es.tell(es.ask(), np.full(es.popsize, np.nan))
