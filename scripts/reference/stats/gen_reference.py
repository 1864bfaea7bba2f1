#!/usr/bin/env python3
"""Reference values for rpsa-results' statistics, computed by SciPy:

- the probability of improvement P(X > Y) of one task, as
  scipy.stats.mannwhitneyu(x, y).statistic / (n·m) (U of x: pairs with
  x > y, ties counting one half), and its mean over tasks (Agarwal et al.
  2021, rliable's probability_of_improvement, which computes it the same way);
- Welch's t-test, scipy.stats.ttest_ind(x, y, equal_var=False): t, df, p.

    .deps/venv-stats/bin/python scripts/reference/stats/gen_reference.py \\
        > crates/results/tests/data/stats_reference.json

(scripts/reference/stats/setup.sh makes the venv from the pinned
requirements beside this script.) The samples are seeded draws, rounded so
that many values tie, of the sizes the grid has (3 to 5 seeds a side).
"""

import json

import numpy as np
from scipy import stats


def main():
    rng = np.random.default_rng(20261218)
    cases = []
    for k in range(24):
        n_tasks = int(rng.integers(1, 7))
        tasks = []
        for _ in range(n_tasks):
            n, m = int(rng.integers(2, 6)), int(rng.integers(2, 6))
            scale = float(rng.choice([1.0, 10.0, 1000.0]))
            shift = float(rng.normal(0, 1))
            # Coarse rounding makes ties common.
            x = np.round(rng.normal(shift, 1.0, n), 0 if k % 2 else 1) * scale
            y = np.round(rng.normal(0.0, 1.0, m), 0 if k % 2 else 1) * scale
            u = stats.mannwhitneyu(x, y, alternative="two-sided").statistic
            w = stats.ttest_ind(x, y, equal_var=False)
            tasks.append({
                "x": x.tolist(),
                "y": y.tolist(),
                "prob_greater": float(u) / (n * m),
                "welch": None if not np.isfinite(w.statistic) else {
                    "t": float(w.statistic), "df": float(w.df), "p": float(w.pvalue)},
            })
        cases.append({
            "tasks": tasks,
            "prob_improvement": float(np.mean([t["prob_greater"] for t in tasks])),
        })
    print(json.dumps({
        "generator": "scripts/reference/stats/gen_reference.py",
        "scipy": __import__("scipy").__version__,
        "numpy": np.__version__,
        "cases": cases,
    }, indent=1))


if __name__ == "__main__":
    main()
