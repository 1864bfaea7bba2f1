#!/usr/bin/env bash
# Side-by-side throughput against the peers of shared/PEERS.md, on a machine
# with nothing else running (pause other jobs first). Writes
# results/throughput/peers/*.json(l) and prints one JSON line per measurement.
#   SAC (Hopper-v5, batch 256, 256-256, lr 3e-4, learning_starts 1000, one
#   gradient step per env step, 6000 steps; steps/s after learning starts):
#     1 core each, side by side: ours (core 0) | SB3 torch 1 thread (core 1),
#     then ours (core 0) | sbx (core 1);
#     2 cores, one at a time: ours --threads 2 (grad_threads 2), SB3 2 threads, sbx.
#   `rpsa bench sac`: one update per engine and thread count, GFLOP/s against
#   the single-thread gemm rate (part "update").
#   r1es on HalfCheetah-v5, 2 threads, against the raw env pool (rpsa bench env).
#   R1-ES generation time (λ = 10) against PyPop7, 1 and 2 sampling threads.
# Usage (repository root): [PARTS="sac update r1es es"] [OUT=DIR] results/throughput/peers.sh [RPSA_BINARY] [ES_SPEED_BINARY]
# PARTS picks the measurements (default: all three); OUT the output folder.
set -euo pipefail
PARTS=${PARTS:-sac update r1es es}
part() { [[ " $PARTS " == *" $1 "* ]]; }
BIN=${1:-target/release/rpsa}
ES=${2:-target/release/examples/speed}
OUT=${OUT:-results/throughput/peers}
mkdir -p "$OUT"
SB3=.deps/venv-sb3/bin/python
SBX=.deps/venv-sbx/bin/python
load() { cut -d' ' -f1 /proc/loadavg; }

ours() { # ours NAME THREADS [taskset-cpus]
  local name=$1 th=$2 cpus=${3:-0-1}
  rm -rf "$OUT/$name"
  taskset -c "$cpus" "$BIN" train --algo sac --env Hopper-v5 --steps 6000 --seed 0 --threads "$th" --set grad_threads="$th" --quiet \
    --set sac.batch_size=256 --set sac.actor_lr=3e-4 --set sac.critic_lr=3e-4 --set sac.alpha_lr=3e-4 \
    --set sac.learning_starts=1000 --set eval.every_steps=1000000 --set eval.episodes=1 \
    --out "$OUT/$name" > "$OUT/$name.log" 2>&1
  python3 - "$OUT/$name/timing.jsonl" "$name" "$th" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
i = next(k for k, r in enumerate(rows) if r["step"] >= 1000)
s0, w0, s1, w1 = rows[i]["step"], rows[i]["time/wall_s"], rows[-1]["step"], rows[-1]["time/wall_s"]
print(json.dumps({"lib": "rpsa", "run": sys.argv[2], "threads": int(sys.argv[3]), "steps": s1,
                  "steps_per_s_after_learning_starts": round((s1 - s0) / (w1 - w0), 2)}))
PY
}

echo "{\"loadavg_1min_before\": $(load)}"
if part sac; then
# 1 core each, side by side.
taskset -c 1 $SB3 scripts/reference/sb3/bench_sb3.py --lib sb3 --threads 1 > "$OUT/sb3_1.json" 2> "$OUT/sb3_1.stderr" &
p=$!; ours ours_1_vs_sb3 1 0; wait $p; cat "$OUT/sb3_1.json"
taskset -c 1 $SBX scripts/reference/sb3/bench_sb3.py --lib sbx > "$OUT/sbx_1.json" 2> "$OUT/sbx_1.stderr" &
p=$!; ours ours_1_vs_sbx 1 0; wait $p; cat "$OUT/sbx_1.json"
# 2 cores, one at a time.
ours ours_2 2
$SB3 scripts/reference/sb3/bench_sb3.py --lib sb3 --threads 2 > "$OUT/sb3_2.json" 2> "$OUT/sb3_2.stderr"; cat "$OUT/sb3_2.json"
$SBX scripts/reference/sb3/bench_sb3.py --lib sbx > "$OUT/sbx_2.json" 2> "$OUT/sbx_2.stderr"; cat "$OUT/sbx_2.json"
fi

part update && "$BIN" bench sac --json | tee "$OUT/bench_sac.json"

# r1es on HalfCheetah-v5 with 2 threads against the raw 2-thread env pool, twice, alternating.
part r1es && for rep in 1 2; do
  "$BIN" bench env --env HalfCheetah-v5 --threads 2 --json > "$OUT/bench_env_hc_$rep.json"
  cat "$OUT/bench_env_hc_$rep.json"; echo
  rm -rf "$OUT/r1es_hc"
  "$BIN" train --algo r1es --env HalfCheetah-v5 --steps 60000 --seed 0 --threads 2 --quiet \
    --set eval.every_steps=1000000 --set eval.episodes=1 --out "$OUT/r1es_hc" > "$OUT/r1es_hc.log" 2>&1
  python3 - "$OUT/r1es_hc/timing.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
# Skip the first generation (thread and env start-up).
s0, w0, s1, w1 = rows[0]["step"], rows[0]["time/wall_s"], rows[-1]["step"], rows[-1]["time/wall_s"]
print(json.dumps({"run": "r1es HalfCheetah-v5 threads 2", "steps": s1,
                  "env_steps_per_s": round((s1 - s0) / (w1 - w0), 1)}))
PY
done

# R1-ES against PyPop7, twice, alternating.
part es && for rep in 1 2; do
  "$ES" 10000,100000,1000000 1,2 5 | tee "$OUT/es_speed_$rep.txt"
  .deps/venv-pypop7/bin/python scripts/reference/pypop7/run_r1es.py --timing-only --out "$OUT/pypop7_timing_$rep.json" > /dev/null
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(json.dumps(d.get('timing', d)))" "$OUT/pypop7_timing_$rep.json"
done
echo "{\"loadavg_1min_after\": $(load)}"
