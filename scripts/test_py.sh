#!/usr/bin/env bash
# The Python package's tests: makes the venv (scripts/setup_py.sh), builds and
# installs the package into it with `pip install .` (maturin, the workspace's
# dev profile, so that the Rust test build is reused; RPSA_PY_PROFILE=release
# for an optimised one), builds the `rpsa` CLI the tests compare against, checks
# the package's types with mypy (rpsa/_core.pyi), and runs pytest on
# crates/py/tests. The slow learning test is left out; run it with
# `scripts/test_py.sh -m slow` (extra arguments go to pytest). So are the
# tests that need PyTorch (not in the test venv: a 5 GB install); run them with
# `RPSA_PY_VENV=<a venv with torch, e.g. scripts/reference/torch_sac's> scripts/test_py.sh -m torch`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
venv="${RPSA_PY_VENV:-$root/.deps/venv-py}"
profile="${RPSA_PY_PROFILE:-dev}"
scripts/setup_py.sh
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
cargo build --profile "$profile" -p rpsa-rl --bin rpsa
case "$profile" in dev) dir=debug ;; *) dir=$profile ;; esac
export RPSA_BIN="$CARGO_TARGET_DIR/$dir/rpsa"
PATH="$venv/bin:$PATH" MATURIN_PEP517_ARGS="--profile $profile" \
  "$venv/bin/python" -m pip install --quiet --no-build-isolation --force-reinstall --no-deps .
# The package's types against the extension's stubs (pyproject.toml's [tool.mypy]),
# and the stubs against the installed extension (every name, signature and
# property of rpsa/_core.pyi is the module's; PEP 800's disjoint-base marks left out).
"$venv/bin/python" -m mypy
(cd crates/py/tests && "$venv/bin/python" -m mypy.stubtest rpsa._core --ignore-disjoint-bases)
# The render tests draw offscreen through Mesa's EGL (scripts/setup.sh installs it);
# MUJOCO_GL=osmesa also works where libosmesa6 is installed.
export MUJOCO_GL="${MUJOCO_GL:-egl}"
# Run from the tests' folder, so that `import rpsa` is the installed package.
cd crates/py/tests
if [ "$#" -eq 0 ]; then
  set -- -m "not slow and not torch" --durations=10
fi
exec "$venv/bin/python" -m pytest -q -p no:cacheprovider "$@"
