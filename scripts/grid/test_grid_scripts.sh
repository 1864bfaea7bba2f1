#!/usr/bin/env bash
# Tests of by_task.sh's bookkeeping, with a stand-in for the rpsa binary that
# records the experiment file it is given (no training): the envs list each
# task (or group A,B) runs with, the log each writes to, the tasks.tsv line,
# the skip of a task whose runs are all done, and an exit status passed on.
#   scripts/grid/test_grid_scripts.sh      # run by scripts/test.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fails=0
check() { # check DESCRIPTION COMMAND...
  if "${@:2}"; then echo "ok: $1"; else echo "FAIL: $1" >&2; fails=$((fails + 1)); fi
}

# The stand-in: `BIN experiment FILE --until N` prints FILE's envs line, then
# its other arguments, then the runner's last line; $FAKE_RC is its exit status, $FAKE_DONE=1 says every
# run was already at N.
cat >"$tmp/rpsa" <<'EOF'
#!/usr/bin/env bash
[ "$1" = experiment ] || exit 2
grep '^envs' "$2"
echo "args: ${*:3}"
if [ "${FAKE_DONE:-0}" = 1 ]; then echo "grid: 2 runs: 0 started, 0 resumed"; else echo "grid: 2 runs: 2 started, 0 resumed"; fi
exit "${FAKE_RC:-0}"
EOF
chmod +x "$tmp/rpsa"
cat >"$tmp/grid.toml" <<'EOF'
name = "t"
out = "runs"
algos = ["sac"]
envs = ["Hopper-v5", "Ant-v5", "Swimmer-v5", "Reacher-v5"]
seeds = [0, 1]
parallel = 2
EOF

logs="$tmp/logs"
"$here/by_task.sh" "$tmp/rpsa" "$tmp/grid.toml" "$logs" 100 Ant-v5,Swimmer-v5,Reacher-v5 Hopper-v5 >/dev/null
check "a group runs as one experiment with the group's envs" \
  grep -qxF 'envs = ["Ant-v5", "Swimmer-v5", "Reacher-v5"]' "$logs/experiment_Ant-v5+Swimmer-v5+Reacher-v5_until100.log"
check "a single task runs with its own envs only" \
  grep -qxF 'envs = ["Hopper-v5"]' "$logs/experiment_Hopper-v5_until100.log"
check "tasks.tsv: a header and one line per task or group, in order" \
  test "$(cut -f1,2,3,7 "$logs/tasks.tsv" | tr '\t\n' ' |')" = "task until parallel rc|Ant-v5,Swimmer-v5,Reacher-v5 100 2 0|Hopper-v5 100 2 0|"

out=$(FAKE_DONE=1 "$here/by_task.sh" "$tmp/rpsa" "$tmp/grid.toml" "$logs" 100 Hopper-v5)
check "a task whose runs are all at the mark is skipped and not logged in tasks.tsv" \
  test "$out" = "Hopper-v5: every run already at 100" -a "$(wc -l <"$logs/tasks.tsv")" -eq 3

rc=0
FAKE_RC=75 "$here/by_task.sh" "$tmp/rpsa" "$tmp/grid.toml" "$logs" 100 Swimmer-v5 Reacher-v5 >/dev/null || rc=$?
check "a stopped experiment's status (75) is passed on and the next task not started" \
  test "$rc" -eq 75 -a "$(tail -1 "$logs/tasks.tsv" | cut -f1,7)" = "$(printf 'Swimmer-v5\t75')" -a ! -e "$logs/experiment_Reacher-v5_until100.log"

PARALLEL=1 "$here/by_task.sh" "$tmp/rpsa" "$tmp/grid.toml" "$logs" 200 Hopper-v5 >/dev/null
check "PARALLEL=1 passes --parallel 1 and tasks.tsv records 1" \
  test "$(grep '^args' "$logs/experiment_Hopper-v5_until200.log")" = "args: --until 200 --parallel 1" -a "$(tail -1 "$logs/tasks.tsv" | cut -f1-3)" = "$(printf 'Hopper-v5\t200\t1')"
check "without PARALLEL no --parallel is passed (the file's own value holds)" \
  test "$(grep '^args' "$logs/experiment_Hopper-v5_until100.log" | sort -u)" = "args: --until 100"

[ "$fails" -eq 0 ] || { echo "$fails grid script test(s) failed" >&2; exit 1; }
echo "grid scripts: all tests passed"
