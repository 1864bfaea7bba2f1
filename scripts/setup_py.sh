#!/usr/bin/env bash
# Makes the Python venv the rpsa package is built and tested in (default
# .deps/venv-py; RPSA_PY_VENV=DIR for another), with the pins of
# crates/py/requirements-test.txt (maturin, pytest, numpy, gymnasium 1.4.0,
# mujoco 3.17.0). `--bench` also installs the peers the measurements compare
# against (crates/py/requirements-bench.txt: pycma, PyPop7). The gymnasium and
# mujoco wheels that scripts/setup.sh checked by SHA-256 are used. Idempotent.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="${RPSA_PY_VENV:-$root/.deps/venv-py}"
reqs=("$root/crates/py/requirements-test.txt")
if [ "${1:-}" = "--bench" ]; then
  reqs+=("$root/crates/py/requirements-bench.txt")
fi
stamp="$venv/.complete-$(cat "${reqs[@]}" | sha256sum | cut -c1-16)"
if [ -f "$stamp" ]; then
  exit 0
fi
"$root/scripts/setup.sh"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip
args=()
for r in "${reqs[@]}"; do args+=(-r "$r"); done
(cd "$root/crates/py" && "$venv/bin/python" -m pip install --quiet --find-links "$root/.deps/wheels" "${args[@]}")
"$venv/bin/python" - <<'PY'
import gymnasium, mujoco, numpy
assert gymnasium.__version__ == "1.4.0", gymnasium.__version__
assert mujoco.__version__ == "3.17.0", mujoco.__version__
print("[setup_py] gymnasium", gymnasium.__version__, "mujoco", mujoco.__version__, "numpy", numpy.__version__)
PY
touch "$stamp"
