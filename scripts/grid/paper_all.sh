#!/usr/bin/env bash
# The whole compute of issue #13, in the order of its bars, depth-first by
# task (scripts/grid/by_task.sh: every run of one task to the mark, then the
# next task, so a session that stops leaves whole tasks behind, and each
# task's runs are computed on one machine):
#   1. the paper grid's 90 SAC-using runs to 100k (R1-ES alone is already
#      there);
#   2. the SB3-preset SAC reference row (18 runs) to 100k;
#   3. the RL Zoo's Swimmer SAC row (gamma 0.9999, 3 runs) to 100k;
#   4. R1-ES alone to 1M (one group of the six tasks);
#   5. the paper grid to 200k.
# Runs whose logs already reach a mark are skipped, with or without their
# checkpoint, so the same command continues where an earlier one stopped,
# on this machine or a fresh one:
#   nohup nice -n 19 scripts/grid/paper_all.sh BIN >/dev/null 2>&1 &
# Each task's wall time goes to the config's <logdir>/tasks.tsv; commit
# results/ after each task (leave out the runs still in progress).
# (scripts/grid/rounds.sh runs breadth-first rounds instead: right on a
# machine that keeps its checkpoints between sessions.)
set -euo pipefail
bin=${1:-target/release/rpsa}
here=$(dirname "$0")
tasks=(Walker2d-v5 Hopper-v5 HalfCheetah-v5 Swimmer-v5 Reacher-v5 Ant-v5)
"$here/by_task.sh" "$bin" configs/experiments/paper_grid.toml results/paper_grid 100000 "${tasks[@]}"
"$here/by_task.sh" "$bin" configs/experiments/paper_grid_sac_sb3.toml results/paper_grid/sac_sb3 100000 "${tasks[@]}"
"$here/by_task.sh" "$bin" configs/experiments/paper_grid_sac_zoo_swimmer.toml results/paper_grid/sac_zoo 100000 Swimmer-v5
# R1-ES alone as one group, cheapest task first: the pool keeps both cores busy
# to the end, and a sitting that stops early leaves the cheap tasks at 1M
# (per seed per 100k: Reacher 6 s, Swimmer 24, HalfCheetah 29, Hopper 54,
# Walker2d 67, Ant 180 on the Xeon; about half that on the EPYC).
"$here/by_task.sh" "$bin" configs/experiments/paper_grid_r1es.toml results/paper_grid/r1es_1m 1000000 \
  Reacher-v5,Swimmer-v5,HalfCheetah-v5,Hopper-v5,Walker2d-v5,Ant-v5
"$here/by_task.sh" "$bin" configs/experiments/paper_grid.toml results/paper_grid 200000 "${tasks[@]}"
