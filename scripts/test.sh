#!/usr/bin/env bash
# Sets up whatever is missing (scripts/setup.sh) and runs every test of the workspace.
# Extra arguments go to `cargo test` (e.g. `scripts/test.sh -p rpsa-es`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh
cargo test --workspace --all-targets "$@"
# Doc tests are run separately: --all-targets leaves them out.
cargo test --workspace --doc "$@"
