#!/usr/bin/env bash
# Sets up whatever is missing (scripts/setup.sh --mpi: also Open MPI from Debian) and runs every
# test of the workspace, then the MPI tests (feature mpi) under mpirun, np 1-3, then (without
# arguments) the grid scripts' tests (scripts/grid/test_grid_scripts.sh) and the Python
# package's tests (scripts/test_py.sh: a venv with pinned versions, `pip install .`, pytest;
# the slow learning test is left out). The Python venv is set up (scripts/setup_py.sh) in the
# background while the Rust tests build and run. Each stage's wall time is printed
# ("test: stage NAME Ns").
# Extra arguments go to `cargo test` only (e.g. `scripts/test.sh -p rpsa-es`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
stage() { # stage NAME COMMAND...: runs COMMAND, then prints its wall time
  local t0; t0=$(date +%s)
  "${@:2}"
  echo "test: stage $1 $(( $(date +%s) - t0 ))s" >&2
}
stage setup scripts/setup.sh --mpi
py_setup_log=
if [ "$#" -eq 0 ]; then
  py_setup_log=$(mktemp)
  scripts/setup_py.sh >"$py_setup_log" 2>&1 &
  py_setup=$!
fi
stage cargo-build cargo test --workspace --all-targets --no-run "$@"
stage cargo-test cargo test --workspace --all-targets "$@"
# Doc tests are run separately: --all-targets leaves them out.
stage doc-test cargo test --workspace --doc "$@"
# Runs across MPI ranks (the mpi feature of rpsa-rl) under mpirun.
stage mpi-build cargo test -p rpsa-rl --features mpi --test mpi --no-run
stage mpi-test cargo test -p rpsa-rl --features mpi --test mpi
if [ "$#" -eq 0 ]; then
  # The grid scripts' bookkeeping (by_task.sh), with a stand-in binary.
  stage grid-scripts scripts/grid/test_grid_scripts.sh
  rc=0; wait "$py_setup" || rc=$?
  cat "$py_setup_log" >&2; rm -f "$py_setup_log"
  [ "$rc" -eq 0 ] || { echo "test: scripts/setup_py.sh failed (exit $rc)" >&2; exit "$rc"; }
  stage python scripts/test_py.sh
fi
