"""Shared helpers of the rpsa Python tests (run by scripts/test_py.sh)."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
REFERENCE = REPO / "crates" / "envs" / "tests" / "data"


def rpsa_bin() -> str:
    """The `rpsa` CLI the comparisons run: $RPSA_BIN, else the workspace's
    debug build (scripts/test.sh builds it before the Python tests)."""
    if os.environ.get("RPSA_BIN"):
        return os.environ["RPSA_BIN"]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ("debug", "release"):
        p = target / profile / "rpsa"
        if p.is_file():
            return str(p)
    found = shutil.which("rpsa")
    if found:
        return found
    pytest.fail(
        "the rpsa CLI is not built: run `cargo build -p rpsa-rl` (or scripts/test.sh), "
        "or set RPSA_BIN to its path"
    )


def cli_es_checkpoint(tmp_path, generations: int, args: list[str]) -> dict:
    """The checkpoint of `rpsa es ARGS` after `generations` generations (no target)."""
    ck = tmp_path / f"ck{generations}.json"
    subprocess.run(
        [rpsa_bin(), "es", *args, "--no-target", "--max-generations", str(generations),
         "--checkpoint", str(ck), "--checkpoint-every", "1", "--quiet"],
        check=True, capture_output=True, text=True,
    )
    return json.loads(ck.read_text())


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "slow: minutes of training (run with `scripts/test_py.sh -m slow`; CI leaves them out)",
    )
    config.addinivalue_line(
        "markers",
        "torch: needs PyTorch, which the test venv leaves out (a 5 GB install); run with "
        "`RPSA_PY_VENV=<a venv with torch> scripts/test_py.sh -m torch`",
    )
