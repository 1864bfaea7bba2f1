#!/usr/bin/env bash
# RPSA over each other ES in the hybrid (configs/experiments/es_first_look/),
# task by task: the four kinds' experiments two at a time, one run (one core)
# each, every run of a task before the next task.
#
#   scripts/grid/es_first_look.sh BIN TASK...
#   scripts/grid/es_first_look.sh target/release/rpsa Hopper-v5 HalfCheetah-v5
#
# Each kind's runs, experiment log and tasks.tsv go to results/es_first_look/<kind>/
# (scripts/grid/by_task.sh). The R1-ES row is results/paper_grid's rpsa-rl.
set -euo pipefail
bin=$1; shift
dir=configs/experiments/es_first_look
for task in "$@"; do
  printf '%s\n' rmes lmmaes sepcmaes openai-es |
    xargs -P 2 -I{} env PARALLEL=1 scripts/grid/by_task.sh "$bin" "$dir/{}.toml" \
      "results/es_first_look/{}" 100000 "$task"
done
