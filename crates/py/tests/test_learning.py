"""Learning through a real Gymnasium environment (slow: run with
`scripts/test_py.sh -m slow`; 4 minutes for the 3 seeds on 2 cores with
RPSA_PY_PROFILE=release, under load)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import rpsa


@pytest.mark.slow
def test_rpsa_rl_learns_pendulum_through_gymnasium(tmp_path):
    finals = []
    for seed in range(3):
        r = rpsa.train(algo="rpsa-rl", env=lambda: gymnasium.make("Pendulum-v1"), steps=15_000,
                       seed=seed, out=tmp_path / f"seed{seed}", verbose=True)
        run = rpsa.load_run(r.dir, as_frame=False)
        assert run.evals["grid_step"][-1] == 15_000
        finals.append(float(run.evals["eval/return"][-1]))
    print("final eval/return per seed:", finals, "mean", np.mean(finals))
    assert np.mean(finals) >= -200, finals
