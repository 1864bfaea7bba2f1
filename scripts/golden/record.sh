#!/usr/bin/env bash
# Records the trainer's golden runs: short runs of the four algorithms on
# Pendulum-v1 and Hopper-v5 (small networks, so the replay test is quick).
# crates/erl/tests/golden.rs replays each from its config.toml and checks
# metrics.jsonl and eval.jsonl byte for byte.
#   scripts/golden/record.sh [path/to/rpsa]     (default: a release build of this tree)
# Re-record only when a change of behaviour is intended, and say why in the commit.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-}
if [ -z "$bin" ]; then
  (cd "$root" && cargo build --release --quiet -p rpsa-rl --bin rpsa)
  bin="${CARGO_TARGET_DIR:-$root/target}/release/rpsa"
fi
dest="$root/crates/erl/tests/golden"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
common=(--set sac.hidden=[32,32] --set sac.batch_size=32 --set eval.every_steps=1000
        --set eval.episodes=2 --set checkpoint_every_steps=1000 --set es.r1es.lambda=4 --threads 2 --quiet)
for env in Pendulum-v1 Hopper-v5; do
  extra=()
  [ "$env" = Hopper-v5 ] && extra=(--set max_episode_steps=200)
  for algo in rpsa-rl r1es-rl r1es sac; do
    name="${env}_${algo}"
    "$bin" train --algo "$algo" --env "$env" --steps 3000 --seed 7 --out "$tmp/$name" "${common[@]}" "${extra[@]}" >/dev/null
    mkdir -p "$dest/$name"
    cp "$tmp/$name/config.toml" "$tmp/$name/metrics.jsonl" "$tmp/$name/eval.jsonl" "$dest/$name/"
    echo "recorded $name: $(wc -l < "$dest/$name/metrics.jsonl") generations, $(wc -l < "$dest/$name/eval.jsonl") evaluations"
  done
done
