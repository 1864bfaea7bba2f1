"""`import rpsa` checks the mujoco and gymnasium it uses: a mismatch is an
ImportError that names the fix."""

from __future__ import annotations

import os
import subprocess
import sys


def import_rpsa(prelude: str = "", **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", prelude + "\nimport rpsa"], capture_output=True,
                          text=True, env={**os.environ, **env})


def test_imports_cleanly():
    p = import_rpsa()
    assert p.returncode == 0, p.stderr


def test_other_mujoco_version_names_the_fix():
    fake = ("import importlib.metadata as m\n_v = m.version\n"
            "m.version = lambda n: '3.2.7' if n == 'mujoco' else _v(n)")
    p = import_rpsa(fake)
    assert p.returncode != 0
    assert "ImportError" in p.stderr and "mujoco 3.2.7 is installed" in p.stderr
    assert "pip install mujoco==3.17.0" in p.stderr


def test_other_gymnasium_version_names_the_fix():
    fake = ("import importlib.metadata as m\n_v = m.version\n"
            "m.version = lambda n: '1.0.0' if n == 'gymnasium' else _v(n)")
    env = {k: v for k, v in os.environ.items() if k != "RPSA_ASSETS_DIR"}
    p = subprocess.run([sys.executable, "-c", fake + "\nimport rpsa"], capture_output=True,
                       text=True, env=env)
    assert p.returncode != 0 and "pip install gymnasium==1.4.0" in p.stderr, p.stderr


def test_missing_assets_name_the_fix(tmp_path):
    p = import_rpsa(RPSA_ASSETS_DIR=str(tmp_path))
    assert p.returncode != 0
    assert "ImportError" in p.stderr and "is missing" in p.stderr
    assert "gymnasium==1.4.0" in p.stderr and "RPSA_ASSETS_DIR" in p.stderr
