#!/usr/bin/env python3
"""A NumPy transcription of CEM-RL's diagonal CEM (`sepCEM` in ES.py of
Pourchot & Sigaud's code, https://github.com/apourchot/CEM-RL), run on fixed
seeds, for `crates/es/tests/cem_reference.rs` to check the Rust `Cem`
update against to 1e-12.

The class below follows the published `sepCEM` (ask with antithetic
sampling, tell with the damping decay, the weighted mean of the best half
and the variance `1 / parents * weights @ (z * z) + damp`). Its `tell` takes
scores to maximise, as CEM-RL does. Each generation's asked population, the
scores told and the distribution after the tell are written, so that the
Rust strategy can be handed the same population (by injecting every
candidate) and compared.

Run from the repository root (the pinned NumPy of scripts/reference/pypop7):
    scripts/reference/pypop7/setup.sh
    .deps/venv-pypop7/bin/python scripts/reference/cem/cem_numpy.py
It writes crates/es/tests/data/cem_numpy.json.
"""

import argparse
import json
import os
import sys

import numpy as np


class SepCEM:
    """CEM-RL's sepCEM: diagonal covariance, additive decaying noise."""

    def __init__(self, num_params, mu_init, sigma_init=1e-3, pop_size=10, damp=1e-3,
                 damp_limit=1e-5, parents=None, antithetic=True, rng=None):
        self.num_params = num_params
        self.mu = np.array(mu_init, dtype=np.float64)
        self.sigma = sigma_init
        self.damp = damp
        self.damp_limit = damp_limit
        self.tau = 0.95
        self.cov = self.sigma * np.ones(self.num_params)
        self.pop_size = pop_size
        self.antithetic = antithetic
        self.parents = parents if parents is not None else pop_size // 2
        self.weights = np.array([np.log((self.parents + 1) / i) for i in range(1, self.parents + 1)])
        self.weights /= self.weights.sum()
        self.rng = rng

    def ask(self, pop_size):
        if self.antithetic and not pop_size % 2:
            epsilon_half = self.rng.standard_normal((pop_size // 2, self.num_params))
            epsilon = np.concatenate([epsilon_half, -epsilon_half])
        else:
            epsilon = self.rng.standard_normal((pop_size, self.num_params))
        return self.mu + epsilon * np.sqrt(self.cov)

    def tell(self, solutions, scores):
        scores = np.array(scores)
        scores *= -1
        idx_sorted = np.argsort(scores)
        old_mu = self.mu
        self.damp = self.damp * self.tau + (1 - self.tau) * self.damp_limit
        self.mu = self.weights @ solutions[idx_sorted[:self.parents]]
        z = solutions[idx_sorted[:self.parents]] - old_mu
        self.cov = 1 / self.parents * self.weights @ (z * z) + self.damp * np.ones(self.num_params)


def rosenbrock(x):
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    ap.add_argument("--out", default=os.path.join(root, "crates/es/tests/data/cem_numpy.json"))
    args = ap.parse_args()
    cases = []
    for seed, (dim, pop, sigma_init, antithetic) in enumerate([(7, 10, 1e-3, True), (5, 9, 0.25, False)]):
        rng = np.random.default_rng(20261221 + seed)
        mu0 = rng.uniform(-2, 2, dim)
        es = SepCEM(dim, mu0, sigma_init=sigma_init, pop_size=pop, antithetic=antithetic, rng=rng)
        gens = []
        for _ in range(50):
            x = es.ask(pop)
            # Maximise the negative Rosenbrock (CEM-RL maximises returns).
            scores = [-rosenbrock(xi) for xi in x]
            es.tell(x, scores)
            gens.append({
                "population": x.tolist(),
                "scores": scores,
                "mean": es.mu.tolist(),
                "var": es.cov.tolist(),
                "damp": es.damp,
            })
        cases.append({
            "dim": dim, "lambda": pop, "sigma_init": sigma_init, "antithetic": antithetic,
            "m0": mu0.tolist(), "generations": gens,
        })
        print(f"case {seed}: dim {dim}, lambda {pop}: f(mu) {rosenbrock(mu0):.3f} -> {rosenbrock(es.mu):.3f}")
    out = {
        "about": "CEM-RL's sepCEM transcribed in NumPy (scripts/reference/cem/cem_numpy.py)",
        "versions": {"python": sys.version.split()[0], "numpy": np.__version__},
        "cases": cases,
    }
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f)
        f.write("\n")
    os.replace(tmp, args.out)
    print(f"wrote {args.out} ({os.path.getsize(args.out)} bytes)")


if __name__ == "__main__":
    main()
