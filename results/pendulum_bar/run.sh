#!/usr/bin/env bash
# The hybrid issue's Pendulum bar (>= -200 within 30k steps, 3 of 3 seeds) for rpsa-rl and
# r1es-rl, 20k steps, 10 deterministic evaluation episodes every 2000 steps.
# Usage (repository root): results/pendulum_bar/run.sh [RPSA_BINARY] > results/pendulum_bar/summary.txt
# Ran here with the release build of commit a9e83af.
set -u
BIN=${1:-target/release/rpsa}
for algo in rpsa-rl r1es-rl; do for seed in 0 1 2; do
  d=results/pendulum_bar/$algo-s$seed; rm -rf $d
  $BIN train --algo $algo --env Pendulum-v1 --steps 20000 --seed $seed --threads 1 --quiet \
    --set eval.every_steps=2000 --set eval.episodes=10 --out $d > $d.log 2>&1
  echo "$algo seed $seed: $(python3 -c "
import json
rows=[json.loads(l) for l in open('$d/eval.jsonl')]
hit=[(r['step'],round(r['eval/return'],1)) for r in rows if r['eval/return']>=-200]
print('first >= -200:', hit[0] if hit else None, 'last:', (rows[-1]['step'], round(rows[-1]['eval/return'],1)))
")"
done; done
