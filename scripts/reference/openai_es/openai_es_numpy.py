#!/usr/bin/env python3
"""A NumPy transcription of OpenAI-ES's update (Salimans et al. 2017, the
public code's es_distributed/es.py and optimizers.py), run on fixed cases
with the normals the Rust `OpenAiEs` draws, for
`crates/es/tests/openai_es_reference.rs` to check the Rust update against to
1e-12.

The transcription below follows the published code: mirrored pairs
theta + sigma*eps, theta - sigma*eps; returns of shape (pairs, 2) shaped by
`compute_centered_ranks` (ranks over all 2*pairs returns, divided by
size - 1, minus 0.5); `g = (proc[:, 0] - proc[:, 1]) @ eps / returns.size`;
`optimizer.update(-g + l2coeff * theta)` with the code's Adam
(`a = stepsize * sqrt(1 - beta2**t) / (1 - beta1**t)`,
`step = -a * m / (sqrt(v) + epsilon)`). It maximises returns, as the code
does. Two departures, both to compare in double precision: float64 where the
code has float32, and the noise comes from the Rust side rather than from a
shared noise table.

The normals: `cargo run -p rpsa-es --example openai_es_normals --
SEED DIM PAIRS GENERATIONS` prints, for each generation t, the eps_k of its
pairs k (the Rust streams (seed, ES, t, k)); this script runs it for each
case (or reads the files given with --normals) and writes them into the
output next to the fitness told, theta, m and v after each update.

Run from the repository root (the pinned NumPy of scripts/reference/pypop7):
    scripts/reference/pypop7/setup.sh
    .deps/venv-pypop7/bin/python scripts/reference/openai_es/openai_es_numpy.py
It writes crates/es/tests/data/openai_es_numpy.json.
"""

import argparse
import json
import os
import subprocess
import sys

import numpy as np


def compute_ranks(x):
    """Ranks in [0, len(x)), the lowest value 0."""
    assert x.ndim == 1
    ranks = np.empty(len(x), dtype=int)
    ranks[x.argsort()] = np.arange(len(x))
    return ranks


def compute_centered_ranks(x):
    y = compute_ranks(x.ravel()).reshape(x.shape).astype(np.float64)
    y /= (x.size - 1)
    y -= .5
    return y


class Adam:
    """optimizers.py's Adam (its `update` adds the step to theta)."""

    def __init__(self, dim, stepsize, beta1=0.9, beta2=0.999, epsilon=1e-08):
        self.t = 0
        self.stepsize, self.beta1, self.beta2, self.epsilon = stepsize, beta1, beta2, epsilon
        self.m = np.zeros(dim)
        self.v = np.zeros(dim)

    def update(self, theta, globalg):
        self.t += 1
        a = self.stepsize * np.sqrt(1 - self.beta2 ** self.t) / (1 - self.beta1 ** self.t)
        self.m = self.beta1 * self.m + (1 - self.beta1) * globalg
        self.v = self.beta2 * self.v + (1 - self.beta2) * (globalg * globalg)
        step = -a * self.m / (np.sqrt(self.v) + self.epsilon)
        return theta + step


def rosenbrock(x):
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def ellipsoid(x):
    n = x.size
    return float(np.sum(np.power(1e6, np.arange(n) / (n - 1)) * x * x))


def sphere(x):
    return float(np.sum(x * x))


# (seed, dim, pairs, sigma, stepsize, beta1, beta2, epsilon, l2coeff, function,
#  how the Rust side is told: "minimise" the value f, or "maximise" the return -f)
CASES = [
    (11, 6, 4, 0.05, 0.01, 0.9, 0.999, 1e-8, 0.005, "rosenbrock", "minimise"),
    (12, 15, 10, 0.02, 0.03, 0.9, 0.999, 1e-8, 0.01, "ellipsoid", "maximise"),
    (13, 9, 1, 0.1, 0.02, 0.8, 0.99, 1e-6, 0.0, "sphere", "minimise"),
]
FUNCTIONS = {"rosenbrock": rosenbrock, "ellipsoid": ellipsoid, "sphere": sphere}
GENERATIONS = 50


def normals_from_rust(root, seed, dim, pairs, generations):
    cmd = ["cargo", "run", "--quiet", "-p", "rpsa-es", "--example", "openai_es_normals",
           "--", str(seed), str(dim), str(pairs), str(generations)]
    out = subprocess.run(cmd, cwd=root, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    ap.add_argument("--out", default=os.path.join(root, "crates/es/tests/data/openai_es_numpy.json"))
    ap.add_argument("--normals", nargs="*", default=None,
                    help="files with the example's output, one per case, instead of running cargo")
    args = ap.parse_args()
    cases = []
    for c, (seed, dim, pairs, sigma, lr, b1, b2, eps_adam, l2, fname, told) in enumerate(CASES):
        if args.normals:
            with open(args.normals[c]) as f:
                noise = json.load(f)
        else:
            noise = normals_from_rust(root, seed, dim, pairs, GENERATIONS)
        rng = np.random.default_rng(20261223 + seed)
        theta0 = rng.uniform(-1.0, 1.0, dim)
        theta = theta0.copy()
        opt = Adam(dim, lr, b1, b2, eps_adam)
        fun = FUNCTIONS[fname]
        gens = []
        for t in range(GENERATIONS):
            eps = np.array(noise[t], dtype=np.float64)
            assert eps.shape == (pairs, dim)
            # The Rust population: the pairs' + candidates, then their - candidates.
            pos = [theta + sigma * e for e in eps]
            neg = [theta - sigma * e for e in eps]
            returns_n2 = np.array([[-fun(p), -fun(q)] for p, q in zip(pos, neg)])
            proc = compute_centered_ranks(returns_n2)
            g = (proc[:, 0] - proc[:, 1]) @ eps
            g /= returns_n2.size
            theta = opt.update(theta, -g + l2 * theta)
            values = [float(-r) for r in returns_n2[:, 0]] + [float(-r) for r in returns_n2[:, 1]]
            fitness = values if told == "minimise" else [-v for v in values]
            gens.append({"fitness": fitness, "theta": theta.tolist(), "m": opt.m.tolist(),
                         "v": opt.v.tolist()})
        cases.append({
            "seed": seed, "dim": dim, "lambda": 2 * pairs, "sigma": sigma, "lr": lr, "beta1": b1,
            "beta2": b2, "epsilon": eps_adam, "l2coeff": l2, "function": fname, "told": told,
            "theta0": theta0.tolist(), "noise": noise[:GENERATIONS], "generations": gens,
        })
        print(f"case {c}: {fname} n={dim} lambda={2 * pairs}: f(theta) {fun(theta0):.4g} -> {fun(theta):.4g}")
    out = {
        "about": "OpenAI-ES's update transcribed in NumPy (scripts/reference/openai_es/openai_es_numpy.py), "
                 "fed the normals of rpsa-es's OpenAiEs",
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
