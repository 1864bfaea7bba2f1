#!/usr/bin/env bash
# Sets up whatever is missing (scripts/setup.sh) and runs every test of the workspace:
# the Rust tests, then (without arguments) the Python package's (scripts/test_py.sh:
# a venv with pinned versions, `pip install .`, pytest; the slow learning test is
# left out). Extra arguments go to `cargo test` only (e.g. `scripts/test.sh -p rpsa-es`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh
cargo test --workspace --all-targets "$@"
# Doc tests are run separately: --all-targets leaves them out.
cargo test --workspace --doc "$@"
if [ "$#" -eq 0 ]; then
  scripts/test_py.sh
fi
