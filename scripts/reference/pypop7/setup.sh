#!/usr/bin/env bash
# Makes the PyPop7 reference venv in .deps/venv-pypop7 (ignored) from the
# pinned requirements beside this script. Idempotent.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
venv="$root/.deps/venv-pypop7"
if [ ! -x "$venv/bin/python" ]; then
  python3.11 -m venv "$venv" 2>/dev/null || python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet -r "$here/requirements.txt"
"$venv/bin/python" -c "import pypop7.optimizers.es.r1es, pypop7.benchmarks.base_functions; print('pypop7 ok')"
echo "run: $venv/bin/python $here/run_r1es.py  (from the repository root)"
