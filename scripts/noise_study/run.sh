#!/usr/bin/env bash
# The noise study's 80 runs (configs/experiments/noise_study/), one variant
# after the other, each with `rpsa experiment` (which skips finished runs and
# resumes checkpointed ones), so the script can be stopped and started again.
#
#   scripts/noise_study/run.sh [BIN] [VARIANT...]
#
# BIN defaults to target/release/rpsa; VARIANTS to all of them, the noisiest
# level first. PARALLEL=N overrides the files' `parallel = 1`. Each variant's
# wall time goes to results/noise_study/tasks.tsv and its runner output to
# results/noise_study/experiment_<VARIANT>.log.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
bin=${1:-target/release/rpsa}; [ $# -gt 0 ] && shift
variants=("$@")
[ ${#variants[@]} -gt 0 ] || variants=(fixed_s3 rpsa_s3 fixed_s0 rpsa_s0 fixed_s1 rpsa_s1 rpsa_clambda0.1_s3 rpsa_literal_s3)
par=(); [ -z "${PARALLEL:-}" ] || par=(--parallel "$PARALLEL")
logdir=results/noise_study
mkdir -p "$logdir"
tsv="$logdir/tasks.tsv"
[ -f "$tsv" ] || printf 'variant\tparallel\tstart_utc\tend_utc\twall_s\trc\n' >"$tsv"
for v in "${variants[@]}"; do
  config=configs/experiments/noise_study/$v.toml
  [ -f "$config" ] || { echo "no such variant: $config" >&2; exit 2; }
  log="$logdir/experiment_$v.log"
  start=$(date -u +%FT%TZ); t0=$(date +%s); rc=0
  "$bin" experiment "$config" "${par[@]}" >>"$log" 2>&1 || rc=$?
  if [ "$rc" -eq 0 ] && tail -1 "$log" | grep -q ' 0 started, 0 resumed'; then
    echo "$v: every run already done"
    continue
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$v" "${PARALLEL:-1}" "$start" "$(date -u +%FT%TZ)" "$(( $(date +%s) - t0 ))" "$rc" >>"$tsv"
  [ "$rc" -eq 0 ] || exit "$rc"
done
