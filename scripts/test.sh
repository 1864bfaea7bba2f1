#!/usr/bin/env bash
# Sets up whatever is missing (scripts/setup.sh --mpi: also Open MPI from Debian) and runs every
# test of the workspace, then the MPI tests (feature mpi) under mpirun, np 1-3, then (without
# arguments) the grid scripts' tests (scripts/grid/test_grid_scripts.sh) and the Python
# package's tests (scripts/test_py.sh: a venv with pinned versions, `pip install .`, pytest;
# the slow learning test is left out).
# Extra arguments go to `cargo test` only (e.g. `scripts/test.sh -p rpsa-es`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh --mpi
cargo test --workspace --all-targets "$@"
# Doc tests are run separately: --all-targets leaves them out.
cargo test --workspace --doc "$@"
# Runs across MPI ranks (the mpi feature of rpsa-rl) under mpirun.
cargo test -p rpsa-rl --features mpi --test mpi
if [ "$#" -eq 0 ]; then
  # The grid scripts' bookkeeping (by_task.sh), with a stand-in binary.
  scripts/grid/test_grid_scripts.sh
  scripts/test_py.sh
fi
