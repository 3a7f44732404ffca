#!/usr/bin/env bash
# swarm-sim as a user meets it: --help, a bad file (message + exit 2), a good run's report.
set -u
sim=$1
src=$2
source "$(dirname "$0")/../support/cli_check.sh"

"$sim" --help >"$work/help" 2>&1
check "--help exits 0 and names the run subcommand" "grep -q 'run' '$work/help'"

printf 'duration_s = 10\n[[robots]]\nid = 1\nstart = [0, 0]\n' >"$work/bad.toml"
"$sim" run "$work/bad.toml" --out "$work/out" >"$work/stdout" 2>"$work/stderr"
rc=$?
check "a bad scenario exits 2 (bad input, as every binary)" "[[ $rc -eq 2 ]]"
check "the message names the file, line and key" "grep -q 'bad.toml:4:9: robots\[0\].start: must have 3 numbers' '$work/stderr'"
check "no report is left behind for a bad scenario" "[[ ! -e '$work/out' ]]"

"$sim" run /nonexistent.toml --out "$work/out" 2>"$work/stderr2"
rc=$?
check "a missing file is named, exit 2" "[[ $rc -eq 2 ]] && grep -q '/nonexistent.toml: cannot open file' '$work/stderr2'"

"$sim" run "$src/scenarios/paper_c_leader_obstacle.toml" --out "$work/c" --no-plots >"$work/c.log" 2>&1
rc=$?
check "a good run exits 0" "[[ $rc -eq 0 ]]"
for f in trajectories.csv metrics.json scene.json; do
  check "the report has $f" "[[ -s '$work/c/$f' ]]"
done
check "metrics.json says the goal was reached" "grep -q '\"goal_reached\": true' '$work/c/metrics.json'"
check "the report's location is printed" "grep -q 'report: ' '$work/c.log'"
# trajectories.csv: 10 rows a second by default (a 100-robot run wrote 264-400 MB at the control rate), every
# control step with --csv-rate 0; the metrics are the same either way (they use every step).
sim_s=$(grep -o '"simulated_s": [0-9.]*' "$work/c/metrics.json" | grep -o '[0-9.]*$')
rows=$(($(wc -l <"$work/c/trajectories.csv") - 1))
check "trajectories.csv has about 10 rows a second by default ($rows rows, $sim_s s)" \
  "awk -v r=$rows -v s=$sim_s 'BEGIN { exit !(r >= 10 * s - 1 && r <= 10 * s + 2) }'"
"$sim" run "$src/scenarios/paper_c_leader_obstacle.toml" --out "$work/c0" --no-plots --csv-rate 0 >/dev/null 2>&1
rows0=$(($(wc -l <"$work/c0/trajectories.csv") - 1))
check "--csv-rate 0 writes a row per control step (50 Hz: $rows0 rows)" \
  "awk -v r=$rows0 -v s=$sim_s 'BEGIN { exit !(r >= 50 * s - 1 && r <= 50 * s + 2) }'"
check "the metrics do not depend on the CSV's rate" "cmp -s '$work/c/metrics.json' '$work/c0/metrics.json'"
for bad in nan -1 1e9; do
  "$sim" run "$src/scenarios/paper_c_leader_obstacle.toml" --out "$work/cbad" --no-plots --csv-rate "$bad" \
    >/dev/null 2>"$work/cbad.err"
  rc=$?
  check "--csv-rate $bad exits 2 and names the option" "[[ $rc -eq 2 ]] && grep -q 'csv-rate' '$work/cbad.err'"
done
"$sim" run "$src/scenarios/paper_c_leader_obstacle.toml" --out "$work/dnan" --duration nan >/dev/null 2>"$work/dnan.err"
rc=$?
check "--duration nan exits 2 (NaN passes CLI11's PositiveNumber)" "[[ $rc -eq 2 ]] && [[ ! -e '$work/dnan' ]]"

"$sim" check "$src"/scenarios/*.toml >"$work/check" 2>&1
rc=$?
check "every shipped scenario validates" "[[ $rc -eq 0 ]]"
"$sim" check "$work/bad.toml" >/dev/null 2>&1
rc=$?
check "check of a bad scenario exits 2" "[[ $rc -eq 2 ]]"
"$sim" run --no-such-option >/dev/null 2>&1
rc=$?
check "an unknown option exits 2, not CLI11's own code" "[[ $rc -eq 2 ]]"
"$sim" world "$src/scenarios/cams_two_crossing.toml" --frames-bind 'tcp://127.0.0.1:*' --duration 1 >/dev/null 2>"$work/fb"
rc=$?
check "--frames-bind without --render exits 2 and says why" "[[ $rc -eq 2 ]] && grep -q 'frames-bind is for --render' '$work/fb'"
"$sim" world "$src/scenarios/cams_two_crossing.toml" --render --camera-configs "$work/cams" --duration 1 >/dev/null 2>"$work/cc"
rc=$?
check "--camera-configs without --frames-bind exits 2 and says why" "[[ $rc -eq 2 ]] && grep -q 'camera-configs needs --frames-bind' '$work/cc'"
cli_done swarm-sim
