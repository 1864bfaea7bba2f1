#!/usr/bin/env bash
# The whole compute of issue #13, breadth-first, in the order of its bars:
#   1. the paper grid's 90 SAC-using runs to 100k (R1-ES alone is already
#      there), in rounds of 10k;
#   2. the SB3-preset SAC reference row (18 runs) to 100k, in rounds of 20k;
#   3. R1-ES alone to 1M, in rounds of 100k;
#   4. the paper grid toward 200k, in rounds of 20k.
# A round already done is skipped at once (every run is at or past it), so
# the same command continues where an earlier one stopped:
#   nohup nice -n 19 scripts/grid/paper_all.sh BIN >/dev/null 2>&1 &
# Each round's wall time goes to the config's <logdir>/rounds.tsv; commit
# results/ after each.
set -euo pipefail
bin=${1:-target/release/rpsa}
here=$(dirname "$0")
"$here/rounds.sh" "$bin" configs/experiments/paper_grid.toml results/paper_grid \
  10000 20000 30000 40000 50000 60000 70000 80000 90000 100000
"$here/rounds.sh" "$bin" configs/experiments/paper_grid_sac_sb3.toml results/paper_grid/sac_sb3 \
  20000 40000 60000 80000 100000
"$here/rounds.sh" "$bin" configs/experiments/paper_grid_r1es.toml results/paper_grid/r1es_1m \
  200000 300000 400000 500000 600000 700000 800000 900000 1000000
"$here/rounds.sh" "$bin" configs/experiments/paper_grid.toml results/paper_grid \
  120000 140000 160000 180000 200000
