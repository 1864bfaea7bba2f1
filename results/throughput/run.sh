#!/usr/bin/env bash
# Throughput of our SAC and of the whole RPSA-RL pipeline on the protocol of
# shared/PEERS.md (Stable-Baselines3 SAC: Hopper-v5, batch 256, lr 3e-4,
# learning_starts 1000, one gradient step per env step, 6000 timesteps, CPU,
# one thread; steps/s counted after learning starts).
# Usage (repository root): results/throughput/run.sh [RPSA_BINARY]
# Writes results/throughput/<algo>/ (run logs; checkpoint.bin is git-ignored)
# and prints one JSON line per run.
set -euo pipefail
BIN=${1:-target/debug/rpsa}
OUT=results/throughput
for algo in sac rpsa-rl; do
  rm -rf "$OUT/$algo"
  load_before=$(cut -d' ' -f1 /proc/loadavg)
  "$BIN" train --algo "$algo" --env Hopper-v5 --steps 6000 --seed 0 --threads 1 --quiet \
    --set sac.batch_size=256 --set sac.actor_lr=3e-4 --set sac.critic_lr=3e-4 --set sac.alpha_lr=3e-4 \
    --set sac.learning_starts=1000 --set eval.every_steps=1000000 --set eval.episodes=1 \
    --out "$OUT/$algo" > "$OUT/$algo.log" 2>&1
  load_after=$(cut -d' ' -f1 /proc/loadavg)
  python3 - "$OUT/$algo/timing.jsonl" "$algo" "$load_before" "$load_after" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
i = next(k for k, r in enumerate(rows) if r["step"] >= 1000)
s0, w0, s1, w1 = rows[i]["step"], rows[i]["time/wall_s"], rows[-1]["step"], rows[-1]["time/wall_s"]
print(json.dumps({"algo": sys.argv[2], "env": "Hopper-v5", "steps": s1,
                  "steps_per_s_after_learning_starts": round((s1 - s0) / (w1 - w0), 2),
                  "steps_per_s_overall": round(s1 / w1, 2), "wall_s": round(w1, 2),
                  "loadavg_1min_before_after": [float(sys.argv[3]), float(sys.argv[4])]}))
PY
done
