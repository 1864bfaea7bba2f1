#!/usr/bin/env bash
# Makes the Python venv the reference scripts run in: .deps/venv-gym, with the
# pinned stack of requirements.txt (gymnasium 1.4.0, mujoco 3.17.0, numpy 2.4.6).
# The gymnasium and mujoco wheels scripts/setup.sh already checked by SHA-256 in
# .deps/wheels are used when present; the rest comes from PyPI. Idempotent.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
venv="$root/.deps/venv-gym"
stamp="$venv/.complete-$(sha256sum "$here/requirements.txt" | cut -c1-16)"
if [ -f "$stamp" ]; then
  exit 0
fi
"$root/scripts/setup.sh"
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet --find-links "$root/.deps/wheels" -r "$here/requirements.txt"
"$venv/bin/python" - <<'PY'
import gymnasium, mujoco, numpy
assert gymnasium.__version__ == "1.4.0", gymnasium.__version__
assert mujoco.__version__ == "3.17.0", mujoco.__version__
assert numpy.__version__ == "2.4.6", numpy.__version__
print("[venv-gym] gymnasium", gymnasium.__version__, "mujoco", mujoco.__version__, "numpy", numpy.__version__)
PY
touch "$stamp"
