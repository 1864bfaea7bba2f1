#!/usr/bin/env bash
# Breadth-first rounds of an experiment grid: every run to the first `until`,
# then every run to the next, and so on. Each round's wall time and its
# parallelism are appended to <log dir>/rounds.tsv, and each round's runner
# output to <log dir>/experiment_until<N>.log, so the logs can be committed
# after each round.
#
#   scripts/grid/rounds.sh BIN CONFIG LOGDIR UNTIL...
#   scripts/grid/rounds.sh target/release/rpsa configs/experiments/paper_grid.toml \
#       results/paper_grid 10000 20000 30000
#
# A round that every run had already reached is skipped without a line in
# rounds.tsv, so rerunning the same command continues where it stopped.
# Run it under `nice -n 19` to leave the cores to builds first.
set -euo pipefail
bin=$1; config=$2; logdir=$3; shift 3
parallel=$(sed -n 's/^parallel *= *\([0-9]*\).*/\1/p' "$config" | head -1)
mkdir -p "$logdir"
tsv="$logdir/rounds.tsv"
[ -f "$tsv" ] || printf 'until\tparallel\tstart_utc\tend_utc\twall_s\trc\n' >"$tsv"
for until in "$@"; do
  start=$(date -u +%FT%TZ); t0=$(date +%s)
  rc=0
  log="$logdir/experiment_until${until}.log"
  "$bin" experiment "$config" --until "$until" >>"$log" 2>&1 || rc=$?
  t1=$(date +%s)
  # A round every run had already reached (a rerun of this script) is not a round.
  if [ "$rc" -eq 0 ] && tail -1 "$log" | grep -q ' 0 started, 0 resumed'; then
    echo "round $until: every run already there"
    continue
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$until" "${parallel:-1}" "$start" "$(date -u +%FT%TZ)" "$((t1 - t0))" "$rc" >>"$tsv"
  [ "$rc" -eq 0 ] || exit "$rc"
done
