#!/usr/bin/env bash
# Side by side on the same machine, in the same time window, one process per
# core: our `rpsa train` (sac, then rpsa-rl) against Stable-Baselines3's SAC
# (scripts/reference/sb3/bench_sb3.py, PEERS.md protocol: Hopper-v5, batch 256,
# lr 3e-4, learning_starts 1000, 1 gradient step per env step, 6000 steps,
# torch 1 thread). Steps/s after learning starts for both.
# Usage (repository root): [OUT=DIR] results/throughput/pair.sh [RPSA_BINARY]
set -euo pipefail
BIN=${1:-target/debug/rpsa}
OUT=${OUT:-results/throughput/pair}
mkdir -p "$OUT"
for algo in sac rpsa-rl; do
  rm -rf "$OUT/$algo"
  echo "{\"pair\": \"$algo vs sb3\", \"loadavg_1min_before\": $(cut -d' ' -f1 /proc/loadavg)}"
  taskset -c 1 .deps/venv-sb3/bin/python scripts/reference/sb3/bench_sb3.py --lib sb3 --threads 1 > "$OUT/sb3_with_$algo.json" 2> "$OUT/sb3_with_$algo.stderr" &
  sb3=$!
  taskset -c 0 "$BIN" train --algo "$algo" --env Hopper-v5 --steps 6000 --seed 0 --threads 1 --quiet \
    --set sac.batch_size=256 --set sac.actor_lr=3e-4 --set sac.critic_lr=3e-4 --set sac.alpha_lr=3e-4 \
    --set sac.learning_starts=1000 --set eval.every_steps=1000000 --set eval.episodes=1 \
    --out "$OUT/$algo" > "$OUT/$algo.log" 2>&1
  wait "$sb3"
  python3 - "$OUT/$algo/timing.jsonl" "$algo" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
i = next(k for k, r in enumerate(rows) if r["step"] >= 1000)
s0, w0, s1, w1 = rows[i]["step"], rows[i]["time/wall_s"], rows[-1]["step"], rows[-1]["time/wall_s"]
print(json.dumps({"ours": sys.argv[2], "steps": s1, "steps_per_s_after_learning_starts": round((s1 - s0) / (w1 - w0), 2), "wall_s": round(w1, 2)}))
PY
  cat "$OUT/sb3_with_$algo.json"
  echo "{\"loadavg_1min_after\": $(cut -d' ' -f1 /proc/loadavg)}"
done
