#!/usr/bin/env bash
# Sets up whatever is missing (scripts/setup.sh), builds `rpsa` in release mode and runs the
# main job on a default that works out of the box. Arguments replace the default job, e.g.
#   scripts/run.sh train --algo sac --env Pendulum-v1 --steps 20000 --seed 0
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh
if [ $# -eq 0 ]; then
  set -- demo --model hopper.xml --steps 2000 --seed 0
fi
exec cargo run --release --quiet -p rpsa-rl --bin rpsa -- "$@"
