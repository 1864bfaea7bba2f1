#!/usr/bin/env bash
# Every figure and table of REPORT.md section 1 (issue #13), from the run
# logs under results/paper_grid/, every run cut at the same step:
#   scripts/grid/paper_figures.sh [STEPS [OUT]]   # default 100000, results/paper_grid
# - figure2.{png,svg} (+ one per task): evaluation return, mean ± std over
#   seeds, the SB3-preset SAC as the reference row `sac-sb3` where its runs
#   reached STEPS, and the RL Zoo's Swimmer SAC (gamma 0.9999) as `sac-zoo`;
#   figure2 with bootstrap 95% CI bands under ci95/;
# - metric_es_lambda/, metric_es_sigma/: RPSA's population size and the step
#   size, rpsa-rl against r1es-rl;
# - policy_es_mean/, policy_sac/: the same figure and tables for each of the
#   hybrids' two policies instead of the reported one; policy_es_mean/ also
#   holds RPSA's primary test, the paired ES-mean difference RPSA-RL − R1-ES-RL
#   (same seed): its section of report.md, paired.csv, paired_aggregates.csv;
# - reacher_200k/policy_es_mean/: that test on Reacher-v5 at 200k, the task
#   whose hybrids' logs reach 200k (with ENVS, only where it names Reacher-v5);
# - report.md, report.csv, tests.csv, aggregates.csv: final return and AUC with CIs, the
#   paper's two claims with a verdict per task;
# - lambda.md: lambda_table.py's summary of where lambda grew;
# - r1es_1m/: R1-ES alone's figure, its sigma and its table at 1M, and
#   r1es.md (r1es_table.py: its return at 100k-1M and where sigma fell);
# - with BEHAVIOUR=1, behaviour.md: behaviour.py's split of each policy's
#   return into its reward terms, the reference row's after the grid's. It
#   evaluates the runs' checkpoints, so it needs the machine that trained them.
# RPSA=path/to/rpsa picks the binary (default target/release/rpsa); RUNS=dir
# the run logs (default results/paper_grid/runs: a copy of them, say); ENVS=A,B
# only those tasks (default: all).
set -euo pipefail
steps=${1:-100000}
bin=${RPSA:-target/release/rpsa}
runs=${RUNS:-results/paper_grid/runs}
out=${2:-results/paper_grid}
ref=()
envs=()
[ -n "${ENVS:-}" ] && envs=(--envs "$ENVS")
# The reference rows (LABEL=DIR) whose runs are here.
for r in sac-sb3=results/paper_grid/sac_sb3_runs sac-zoo=results/paper_grid/sac_zoo_runs; do
  [ -d "${r#*=}" ] && ref+=(--reference "$r")
done
"$bin" plot "$runs" --steps "$steps" --out "$out" "${ref[@]}" "${envs[@]}"
"$bin" plot "$runs" --steps "$steps" --out "$out/ci95" --band ci95 "${ref[@]}" "${envs[@]}"
for key in es/lambda es/sigma; do
  "$bin" plot "$runs" --steps "$steps" --metric "$key" --algos rpsa-rl,r1es-rl --out "$out" "${envs[@]}"
done
for policy in es_mean sac; do
  "$bin" plot "$runs" --steps "$steps" --policy "$policy" --out "$out" "${envs[@]}"
  "$bin" report "$runs" --steps "$steps" --policy "$policy" --out "$out" "${envs[@]}" >/dev/null
done
if [ -z "${ENVS:-}" ] || [[ ",$ENVS," == *,Reacher-v5,* ]]; then
  "$bin" report "$runs" --steps 200000 --envs Reacher-v5 --algos rpsa-rl,r1es-rl --policy es_mean \
    --out "$out/reacher_200k" >/dev/null
fi
"$bin" report "$runs" --steps "$steps" --out "$out" "${ref[@]}" "${envs[@]}" >/dev/null
python3 results/paper_grid/lambda_table.py --steps "$steps" ${ENVS:+--envs "$ENVS"} "$runs" >"$out/lambda.md"
if [ "${BEHAVIOUR:-0}" = 1 ]; then
  python3 results/paper_grid/behaviour.py --bin "$bin" --steps "$steps" ${ENVS:+--tasks "$ENVS"} "${ref[@]}" "$runs" >"$out/behaviour.md.tmp"
  mv "$out/behaviour.md.tmp" "$out/behaviour.md"
fi
# R1-ES alone to 1M (issue #13: "the R1-ES-alone runs are cheap: take them to
# 1M"): its learning curves and table at 1M, in r1es_1m/ (runs not at 1M yet
# are listed and left out). R1ES_STEPS=N cuts them at N instead.
r1es_steps=${R1ES_STEPS:-1000000}
"$bin" plot "$runs" --algos r1es --steps "$r1es_steps" --out "$out/r1es_1m" "${envs[@]}"
"$bin" plot "$runs" --algos r1es --steps "$r1es_steps" --metric es/sigma --out "$out/r1es_1m" "${envs[@]}"
"$bin" report "$runs" --algos r1es --steps "$r1es_steps" --out "$out/r1es_1m" "${envs[@]}" >/dev/null
python3 results/paper_grid/r1es_table.py --marks "100000,200000,500000,$r1es_steps" ${ENVS:+--envs "$ENVS"} "$runs" >"$out/r1es_1m/r1es.md"
echo "wrote $out/r1es_1m/{figure2.*,metric_es_sigma,report.md,report.csv,tests.csv,aggregates.csv,r1es.md}"
echo "wrote $out/{figure2.*,ci95,metric_es_lambda,metric_es_sigma,policy_es_mean,policy_sac,reacher_200k,report.md,report.csv,tests.csv,aggregates.csv,lambda.md${BEHAVIOUR:+,behaviour.md}}"
