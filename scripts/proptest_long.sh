#!/usr/bin/env bash
# The property suite's long run (crates/cli/tests/properties.rs): every
# property with CASES cases (default 143000: with the checkpoint resume
# property's fiftieth, over 10^6 generated inputs in all), in the dev profile
# (optimised). Prints the cases each property ran and their sum; fails on
# the first panic, failed check or abort.
#
#   scripts/proptest_long.sh [CASES]
set -euo pipefail
cd "$(dirname "$0")/.."
cases="${1:-143000}"
# Built first, then run outside cargo (which would hold the build lock).
bin=$(cargo test -p rpsa-rl --test properties --no-run 2>&1 |
    sed -nE 's/.*tests\/properties\.rs \((.*)\).*/\1/p' | tail -1)
[ -x "$bin" ] || { echo "the properties test binary was not built" >&2; exit 1; }
log="$(mktemp -t proptest_long.XXXXXX)"
start=$(date +%s)
set +e
RPSA_PROPTEST_CASES="$cases" "$bin" --nocapture >"$log" 2>&1
status=$?
set -e
grep -E '^property |^test result|panicked|FAILED' "$log" || true
end=$(date +%s)
total=$(sed -nE 's/^property .*: ([0-9]+) cases.*/\1/p' "$log" | awk '{s += $1} END {print s + 0}')
echo "cases in all: $total; wall time: $((end - start)) s; exit status: $status (log: $log)"
exit "$status"
