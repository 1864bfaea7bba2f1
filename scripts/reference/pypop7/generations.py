"""One generation of each large-scale ES of PyPop7 0.0.82, as its own
`optimize` runs it (the loop body: `iterate` + `_update_distribution`, with
the generation counter advanced where the update reads it; restarts left
out), for timing against ours. Used by `scripts/bench/es_vs_pypop7.py`
(native ours) and `crates/py/bench/bench_es_kinds.py` (ours from Python).
"""
import time

import numpy as np
from pypop7.benchmarks.base_functions import sphere
from pypop7.optimizers.es.lmmaes import LMMAES
from pypop7.optimizers.es.r1es import R1ES
from pypop7.optimizers.es.rmes import RMES
from pypop7.optimizers.es.sepcmaes import SEPCMAES

CLASSES = {"r1es": R1ES, "rmes": RMES, "lmmaes": LMMAES, "sepcmaes": SEPCMAES}


def pypop7_generation(kind, n, sigma, lam=10, seed=0):
    """A function that runs one generation of PyPop7's `kind` on the sphere in
    n dimensions (mean uniform in [-10, 10]^n, PyPop7's default start), with
    lam candidates and step size sigma."""
    problem = {"fitness_function": sphere, "ndim_problem": n,
               "lower_boundary": -10.0 * np.ones(n), "upper_boundary": 10.0 * np.ones(n)}
    options = {"max_function_evaluations": np.inf, "seed_rng": seed, "sigma": sigma,
               "n_individuals": lam, "verbose": False}
    es = CLASSES[kind](problem, options)
    es.start_time = time.time()
    state = list(es.initialize())

    def r1es():
        x, mean, p, s, y = state
        y_bak = np.copy(y)
        x, y = es.iterate(x, mean, p, y)
        mean, p, s = es._update_distribution(x, mean, p, s, y, y_bak)
        state[:] = [x, mean, p, s, y]

    def rmes():
        x, mean, p, s, mp, t_hat, y = state
        y_bak = np.copy(y)
        x, y = es.iterate(x, mean, mp, y)
        es._n_generations += 1
        mean, p, s, mp, t_hat = es._update_distribution(x, mean, p, s, mp, t_hat, y, y_bak)
        state[:] = [x, mean, p, s, mp, t_hat, y]

    def lmmaes():
        z, d, mean, s, tm, y = state
        z, d, y = es.iterate(z, d, mean, tm, y)
        es._n_generations += 1
        mean, s, tm = es._update_distribution(z, d, mean, s, tm, y)
        state[:] = [z, d, mean, s, tm, y]

    def sepcmaes():
        z, x, mean, s, p, c, d, y = state
        z, x, y = es.iterate(z, x, mean, d, y)
        mean, s, p, c, d = es._update_distribution(z, x, s, p, c, d, y)
        es._n_generations += 1
        state[:] = [z, x, mean, s, p, c, d, y]

    return {"r1es": r1es, "rmes": rmes, "lmmaes": lmmaes, "sepcmaes": sepcmaes}[kind]


def time_block(gen, seconds):
    """Seconds per call of gen over a block of at least `seconds` (and 3
    calls), after one call to warm up; returns (seconds per call, calls)."""
    gen()
    k, t0 = 0, time.perf_counter()
    while True:
        gen()
        k += 1
        dt = time.perf_counter() - t0
        if dt >= seconds and k >= 3:
            return dt / k, k
