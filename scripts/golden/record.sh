#!/usr/bin/env bash
# Records the trainer's golden runs: short runs of the four algorithms on
# Pendulum-v1 and Hopper-v5 (small networks, so the replay test is quick).
# crates/erl/tests/golden.rs replays each from its config.toml and checks
# metrics.jsonl and eval.jsonl byte for byte.
#   scripts/golden/record.sh [path/to/rpsa]     (default: a release build of this tree)
# Re-record only when a change of behaviour is intended, and say why in the commit.
#
# The runs are recorded per instruction set, in tests/golden/<isa>/: gemm (the
# matmul kernels of the SAC engine) runs AVX-512 kernels where the CPU has
# them, and they round differently from its AVX2 ones, so a SAC-using run on
# an AVX-512 CPU is not the same bits as on an AVX2-only one (our own kernels
# are: rpsa_core::isa). This script records the folder of the CPU it runs on
# (avx512: AVX-512 F, DQ and VL with AVX2 and FMA, as rpsa_core::Isa::detect;
# avx2: AVX2 and FMA); the test replays the folder of the CPU it runs on. A
# change of behaviour re-records every folder, each on a CPU of its kind.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-}
if [ -z "$bin" ]; then
  (cd "$root" && cargo build --release --quiet -p rpsa-rl --bin rpsa)
  bin="${CARGO_TARGET_DIR:-$root/target}/release/rpsa"
fi
flags=$(grep -m1 '^flags' /proc/cpuinfo || true)
has() { case " $flags " in *" $1 "*) return 0;; esac; return 1; }
if has avx2 && has fma && has avx512f && has avx512dq && has avx512vl; then isa=avx512
elif has avx2 && has fma; then isa=avx2
else isa=baseline; fi
dest="$root/crates/erl/tests/golden/$isa"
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
    echo "recorded $isa/$name: $(wc -l < "$dest/$name/metrics.jsonl") generations, $(wc -l < "$dest/$name/eval.jsonl") evaluations"
  done
done
