"""R1-ES with optional RPSA population-size control, ask/tell from NumPy."""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from . import _core


class Result(NamedTuple):
    """What ``R1ES.result`` and ``fmin`` return (pycma's ``result`` fields first)."""

    xbest: np.ndarray | None
    fbest: float | None
    evaluations: int
    iterations: int
    xfavorite: np.ndarray
    sigma: float
    popsize: int
    stop: dict


class R1ES(_core.R1ES):
    """R1-ES (Li & Zhang 2018), optionally with RPSA population-size control,
    minimising, with pycma's ask/tell::

        es = rpsa.R1ES(x0, sigma0, popsize=None, rpsa=False, seed=0)
        while not es.stop():
            X = es.ask()                      # (popsize, n) float64, a new array
            es.tell(X, [f(x) for x in X])     # smaller is better
        es.result.xbest, es.result.fbest

    Arguments:

    - ``x0``: the initial mean m0, any 1-D array-like of n numbers.
    - ``sigma0``: the initial step size σ0 > 0.
    - ``popsize``: the initial population size λ ≥ 2 (default 4 + ⌊3 ln n⌋).
    - ``rpsa``: ``False`` (λ fixed), ``True`` (RPSA with its defaults) or a dict of
      RPSA parameters: ``c_lambda``, ``r_star``, ``d_lambda``, ``lambda_min``,
      ``lambda_max``, ``sign`` ("noise_grows" or "literal"); see crates/es/README.md.
    - ``seed``: every random draw; the same seed gives the same numbers, bit for
      bit, as ``rpsa es --seed`` and the trainer's ES.
    - ``f0``: the fitness of ``x0`` if known. It stands for the generation before
      the first (as in PyPop7 and ``rpsa es``, which evaluate x0 first) and counts
      as one evaluation; without it the first ``tell`` leaves σ (and λ) unchanged.
    - ``options``: a dict: stopping rules ``ftarget``, ``maxfevals``, ``maxiter``
      (pycma's names), ``tolsigma`` (stop when σ < it; default 1e-12), and the
      strategy's parameters ``c_cov``, ``c``, ``c_s``, ``q_star``, ``d_sigma``,
      ``weights`` ("li_zhang" or "pypop7"), ``threads`` (sampling threads; the
      samples do not depend on it). An unknown key is a ValueError naming it.

    Differences from pycma's ``CMAEvolutionStrategy``:

    - **λ changes under RPSA**: ``ask()``'s number of rows (``es.popsize``) may
      differ from one generation to the next; always size by ``len(X)``.
    - ``ask()`` takes no ``number`` other than ``popsize``, and asking twice without
      a ``tell`` returns the same population (samples are a function of seed,
      generation and index). ``tell(X, f)`` takes shape (λ, n) and fitness (λ,);
      as in pycma, the rows are used as given, so a row the caller changed (a
      repair, say) enters the update as it is, unclipped, and its fitness must be
      that of the changed row. ``ask()`` samples straight into the array it
      returns and ``tell`` reads the one it gets: no copy on either side.
    - NaN fitness is a ValueError naming its index (``inf`` is allowed).
    - ``stop()`` returns a dict of the criteria met, named ``ftarget``, ``maxfevals``,
      ``maxiter``, ``tolsigma`` and ``sigma_not_finite``; there are no pycma
      ``tolfun``/``tolx`` criteria.
    - ``result`` is a NamedTuple ``(xbest, fbest, evaluations, iterations,
      xfavorite, sigma, popsize, stop)``; ``xfavorite`` is the mean. ``es.mean``,
      ``es.sigma``, ``es.popsize``, ``es.countiter``, ``es.countevals``, ``es.path``
      (the rank-one direction p) are the state.

    ``pickle`` round-trips the whole state (also between ask and tell): a run
    unpickled and continued gives the same numbers as one never interrupted.
    """

    @property
    def result(self) -> Result:
        t = self.result_tuple
        return Result(*t, stop=dict(self.stop()))


def fmin(
    f: Callable[[np.ndarray], float],
    x0,
    sigma0: float,
    popsize: int | None = None,
    rpsa=False,
    seed: int = 0,
    options: dict | None = None,
) -> Result:
    """Minimises ``f`` with R1-ES (RPSA with ``rpsa=True`` or a dict) from ``x0``.

    As ``rpsa es`` does: f(x0) is evaluated first (``f0``), then generations run
    until ``es.stop()`` (``options``: ``ftarget``, ``maxfevals``, ``maxiter``,
    ``tolsigma``, see ``R1ES``). A generation is evaluated whole (``rpsa es`` stops
    at the first evaluation that reaches the target or the evaluation budget).
    Returns ``R1ES.result``.
    """
    x0 = np.asarray(x0, dtype=np.float64)
    es = R1ES(x0, sigma0, popsize=popsize, rpsa=rpsa, seed=seed, f0=float(f(x0)), options=options)
    while not es.stop():
        X = es.ask()
        es.tell(X, np.array([float(f(x)) for x in X]))
    return es.result


def test_function(name: str, x):
    """The test function ``name`` of ``rpsa es --fn`` (sphere, ellipsoid,
    rosenbrock, cigar, discus), computed in Rust as ``rpsa es`` does: a float for
    x of shape (n,), an array of shape (λ,) for X of shape (λ, n)."""
    return _core.test_function(name, x)
