#!/usr/bin/env bash
# The learners grid's report and curves, beside the paper grid's SAC and
# RPSA-RL rows at the same budget (results/REPORT.md section 9).
#
#   scripts/grid/learners_report.sh BIN [TASKS]
#   scripts/grid/learners_report.sh target/release/rpsa HalfCheetah-v5,Hopper-v5,Walker2d-v5
#
# OUT=DIR writes elsewhere. Checks the grid against the fair-comparison
# protocol first (the shared check_grid.py, CHECK_GRID=PATH) (every label
# exact, the hybrid's choice on held-out episodes), for the tasks given;
# then writes results/learners_grid/report/ (report.md, report.csv,
# tests.csv, aggregates.csv: Welch per task, Holm over tasks, bootstrap CIs;
# RPSA-TD3 and CEM-RL each against TD3, RPSA-RL against SAC; TD3 and the
# hybrids against SB3's TD3 where it has runs) and the curves
# (one PNG and SVG per task) with the policy each run reports, and the
# report of the TD3 actor alone (report/policy_td3/: TD3 and RPSA-TD3's
# actor, what TD3 reaches inside the hybrid; CEM-RL evaluates its CEM mean
# only, as its paper reports).
set -euo pipefail
bin=$1; tasks=${2:-HalfCheetah-v5,Hopper-v5,Walker2d-v5}
out=${OUT:-results/learners_grid/report}
check=${CHECK_GRID:-../shared/tools/check_grid.py}
if [ -f "$check" ]; then
  python3 "$check" . 100000 --grid results/learners_grid \
    --tasks "$tasks" --algos td3,rpsa-td3,cem-rl --hybrids rpsa-td3
else
  echo "no $check (CHECK_GRID=path/to/check_grid.py): the protocol check is skipped" >&2
fi
common=(results/learners_grid/runs results/paper_grid/runs --steps 100000 --envs "$tasks")
# Stable-Baselines3's own TD3 at the grid's settings on Walker2d-v5
# (results/td3_learning_starts/README.md) as the reference row sb3-td3: TD3
# and both hybrids are tested against it too.
shown=(--reference sb3-td3=results/td3_learning_starts/sb3_ls10000
  --algos td3,rpsa-td3,cem-rl,sac,rpsa-rl,sb3-td3)
"$bin" report "${common[@]}" "${shown[@]}" --out "$out"
"$bin" plot "${common[@]}" "${shown[@]}" --out "$out"
"$bin" report "${common[@]}" --algos td3,rpsa-td3 --policy td3 --out "$out"  # writes $out/policy_td3/
