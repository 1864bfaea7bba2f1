#!/usr/bin/env bash
# Sets up whatever is missing (scripts/setup.sh), builds `rpsa` in release mode and runs the
# main job on a default that works out of the box. Arguments replace the default job, e.g.
#   scripts/run.sh train --algo sac --env Pendulum-v1 --steps 20000 --seed 0
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh
if [ $# -eq 0 ]; then
  # The default job: RPSA-RL (R1-ES + RPSA + SAC, the paper's settings) on
  # Pendulum-v1 for 10k environment steps (a few minutes on 2 cores), in a
  # fresh run directory; then evaluate the trained policy.
  out="runs/quickstart-$(date +%Y%m%d-%H%M%S)"
  rpsa() { cargo run --release --quiet -p rpsa-rl --bin rpsa -- "$@"; }
  rpsa train --algo rpsa-rl --env Pendulum-v1 --steps 10000 --seed 0 --out "$out"
  rpsa eval "$out" --episodes 10
  exit 0
fi
exec cargo run --release --quiet -p rpsa-rl --bin rpsa -- "$@"
