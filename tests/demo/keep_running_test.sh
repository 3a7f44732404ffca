#!/usr/bin/env bash
# scripts/demo --keep-running, as a user plays with it: it stays up after its goal wait, prints the endpoints and
# the recording's path; swarmctl (an e-stop every robot confirms) and the Python API (every robot's state) reach
# it; SIGINT (Ctrl-C) stops every process it started and the report is made from the recording.
#   keep_running_test.sh SOURCE_DIR BUILD_DIR
set -uo pipefail
src=$1 build=$2
work=$(mktemp -d)
fail=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAIL: $1"; fail=1; fi; }
# --timeout 1: the goal wait gives up at once (the goal itself is the aarch64 stage's test); --any-port: free ports.
# A background job's SIGINT is ignored, and a shell cannot trap a signal ignored at its start: env gives the demo
# the default disposition a terminal's Ctrl-C finds.
env --default-signal=INT "$src/scripts/demo" --build-dir "$build" --scenario "$src/scenarios/ci_short_goal.toml" --timeout 1 --keep-running \
  --any-port --out "$work/out" >"$work/demo.log" 2>&1 &
demo=$!
cleanup() {
  kill -TERM "$demo" 2>/dev/null
  wait "$demo" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
for _ in $(seq 300); do grep -q 'the swarm keeps running' "$work/demo.log" && break; sleep 0.1; done
cat "$work/demo.log"
check "the demo says the swarm keeps running" "grep -q 'the swarm keeps running' '$work/demo.log'"
frontend=$(sed -n 's/^  broker *publish to \([^,]*\), subscribe at \(.*\)$/\1/p' "$work/demo.log")
backend=$(sed -n 's/^  broker *publish to \([^,]*\), subscribe at \(.*\)$/\2/p' "$work/demo.log")
check "it prints the broker's endpoints ($frontend, $backend)" "[[ $frontend == tcp://127.0.0.1:* && $backend == tcp://127.0.0.1:* ]]"
check "it prints where the recording goes" "grep -q '^  recording   $work/out/run/bus.mcap' '$work/demo.log'"
check "swarmctl reaches it: an e-stop all three robots confirm" \
  "'$build/operator/swarmctl/swarmctl' --frontend '$frontend' --backend '$backend' --robots 1,2,3 --timeout 10 estop"
check "the Python API reaches it: all three robots' states" \
  "PYTHONPATH='$src/python' /usr/bin/python3 -c \"
import time, jetswarm
with jetswarm.connect('$frontend', '$backend') as s:
    end = time.monotonic() + 10
    while time.monotonic() < end and sorted(s.states()) != [1, 2, 3]:
        time.sleep(0.1)
    assert sorted(s.states()) == [1, 2, 3], s.states()
\""
mapfile -t children < <(pgrep -P "$demo")
check "the demo's processes are up: ${#children[@]}" "(( ${#children[@]} >= 6 ))"  # broker, record, world, 3 robots
kill -INT "$demo"
for _ in $(seq 300); do kill -0 "$demo" 2>/dev/null || break; sleep 0.1; done
check "SIGINT ends the demo within 30 s" "! kill -0 $demo 2>/dev/null"
wait "$demo"
rc=$?
tail -5 "$work/demo.log"
check "the demo exits 0 after SIGINT (exit $rc)" "[[ $rc -eq 0 ]]"
left=()
for p in "${children[@]}"; do kill -0 "$p" 2>/dev/null && left+=("$p"); done
check "no process it started is left running" "(( ${#left[@]} == 0 ))"
check "the report is made from the recording" "[[ -f '$work/out/metrics.json' && -s '$work/out/run/bus.mcap' ]]"
exit $fail
