#!/usr/bin/env bash
# Makes the statistics reference venv in .deps/venv-stats (ignored) from the
# pinned requirements beside this script. Idempotent.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
venv="$root/.deps/venv-stats"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install --quiet -r "$here/requirements.txt"
echo "run: $venv/bin/python $here/gen_reference.py > crates/results/tests/data/stats_reference.json"
