#!/usr/bin/env bash
# swarm-sim run --mcap: the demo scenario (3 robots, an obstacle, a goal), 6 simulated seconds, read back
# by check_foxglove.mjs (@mcap/core, every message validated against @foxglove/schemas' JSON Schema).
#   foxglove_sim_test.sh SWARM_SIM SOURCE_DIR NODE_DIR
set -u
sim=$1
src=$2
node_dir=$3
source "$src/tests/support/cli_check.sh"

bash "$src/tests/record/npm_install.sh" "$node_dir" >"$work/npm.log" 2>&1 || { cat "$work/npm.log"; exit 1; }

"$sim" run "$src/scenarios/demo_swarm_obstacle.toml" --duration 6 --out "$work/report" --no-plots \
  --mcap "$work/run.mcap" >"$work/run.log" 2>&1
rc=$?
check "swarm-sim run --mcap exits 0" "[[ $rc -eq 0 ]]"
check "it says what it wrote" "grep -q 'messages on the Foxglove channels' '$work/run.log'"
echo '{"robots": 3, "obstacles": 1, "goal": true, "setpoints": true, "plots": true}' >"$work/expect.json"
node "$src/tests/record/check_foxglove.mjs" "$node_dir" "$work/run.mcap" "$work/expect.json" >"$work/check.log" 2>&1
rc=$?
cat "$work/check.log"
check "every Foxglove message validates and the scene shows 3 robots, the obstacle, the goal and set points" \
  "[[ $rc -eq 0 ]]"

"$sim" run "$src/scenarios/demo_swarm_obstacle.toml" --duration 1 --out "$work/r2" --no-plots \
  --mcap /nonexistent-dir/x.mcap >"$work/bad.log" 2>&1
rc=$?
check "an unwritable --mcap file fails (exit 1) naming it" "[[ $rc -eq 1 ]] && grep -q '/nonexistent-dir/x.mcap' '$work/bad.log'"
cli_done "swarm-sim run --mcap (Foxglove)"
