#!/usr/bin/env bash
# Depth-first by task: every run of one task to UNTIL, then the next task.
#
#   scripts/grid/by_task.sh BIN CONFIG LOGDIR UNTIL TASK...
#   scripts/grid/by_task.sh target/release/rpsa configs/experiments/paper_grid.toml \
#       results/paper_grid 100000 Walker2d-v5 Hopper-v5
#
# Breadth-first rounds (rounds.sh) are the right order on a machine that keeps
# its checkpoints between sittings. On one that does not (a fresh machine per
# session: only the committed logs survive), a run stopped short of UNTIL is
# lost and starts again from 0, so the work that lasts is the runs that get to
# UNTIL within one sitting. This script finishes whole tasks, one at a time,
# so whatever sitting stops it leaves complete tasks behind (all algorithms
# and seeds at UNTIL), ready for `rpsa report` and to commit.
#
# Each task runs the experiment file with its `envs` list narrowed to that
# task (same `out`, same overrides, so the runs are the grid's own runs).
# A TASK may be a group, A,B,C: those tasks in one experiment, so that the
# runner keeps every core busy where each task has fewer runs left than
# `parallel` (one line in tasks.tsv for the group).
# Each task's wall time goes to <LOGDIR>/tasks.tsv and its runner output to
# <LOGDIR>/experiment_<TASK>_until<UNTIL>.log (a group's names joined by +).
set -euo pipefail
bin=$1; config=$2; logdir=$3; until=$4; shift 4
# PARALLEL=N overrides the file's `parallel` (two chains side by side, one
# core each, keep both cores busy where one task's runs would leave one idle).
parallel=${PARALLEL:-$(sed -n 's/^parallel *= *\([0-9]*\).*/\1/p' "$config" | head -1)}
par=(); [ -z "${PARALLEL:-}" ] || par=(--parallel "$PARALLEL")
grep -q '^envs *= *\[' "$config" || { echo "no one-line envs = [...] in $config" >&2; exit 2; }
mkdir -p "$logdir"
tsv="$logdir/tasks.tsv"
[ -f "$tsv" ] || printf 'task\tuntil\tparallel\tstart_utc\tend_utc\twall_s\trc\n' >"$tsv"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
for task in "$@"; do
  one="$tmp/$(basename "$config")"
  list=\"${task//,/\", \"}\"
  sed "s/^envs *= *\[.*\]/envs = [$list]/" "$config" >"$one"
  log="$logdir/experiment_${task//,/+}_until${until}.log"
  start=$(date -u +%FT%TZ); t0=$(date +%s); rc=0
  "$bin" experiment "$one" --until "$until" "${par[@]}" >>"$log" 2>&1 || rc=$?
  t1=$(date +%s)
  if [ "$rc" -eq 0 ] && tail -1 "$log" | grep -q ' 0 started, 0 resumed'; then
    echo "$task: every run already at $until"
    continue
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$task" "$until" "${parallel:-1}" "$start" "$(date -u +%FT%TZ)" "$((t1 - t0))" "$rc" >>"$tsv"
  [ "$rc" -eq 0 ] || exit "$rc"
done
