#!/usr/bin/env bash
# swarm-fw's bench CLI as a user meets it: --help, --version, the dry-run trace of motor set (exact
# register writes), bad input (message + non-zero exit), a missing bus, Ctrl-C stopping the motors.
set -u
fw=$1
src=$2
source "$(dirname "$0")/../support/cli_check.sh"

"$fw" --help >"$work/help" 2>&1
rc=$?
check "--help exits 0" "[[ $rc -eq 0 ]]"
for word in i2c motor battery --dry-run --i2c-trace --config --board --bus --address; do
  check "--help mentions $word" "grep -q -- '$word' '$work/help'"
done
"$fw" motor --help >"$work/mhelp" 2>&1
check "motor --help lists set, stop and sweep" "grep -q 'set' '$work/mhelp' && grep -q 'stop' '$work/mhelp' && grep -q 'sweep' '$work/mhelp'"

"$fw" --version >"$work/version" 2>&1
check "--version names the version and this build's architecture" "grep -q '^swarm-fw [0-9.]* ($(uname -m), ' '$work/version'"

# adafruit, +0.5 left / -0.25 right: init (DESIGN §5), prescale 3, the two wheels, then stop.
"$fw" --dry-run --i2c-trace motor set --left 0.5 --right -0.25 --duration 0.05 >"$work/set" 2>&1
rc=$?
check "a dry-run motor set exits 0" "[[ $rc -eq 0 ]]"
grep '^W ' "$work/set" >"$work/set.w"
cat >"$work/set.expected" <<'X'
W 1 0x60 0xfa 0x00
W 1 0x60 0xfb 0x00
W 1 0x60 0xfc 0x00
W 1 0x60 0xfd 0x10
W 1 0x60 0x01 0x04
W 1 0x60 0x00 0x01
W 1 0x60 0x00 0x01
W 1 0x60 0x00 0x11
W 1 0x60 0xfe 0x03
W 1 0x60 0x00 0x01
W 1 0x60 0x00 0x81
W 1 0x60 0xfa 0x00
W 1 0x60 0xfb 0x00
W 1 0x60 0xfc 0x00
W 1 0x60 0xfd 0x10
W 1 0x60 0x26 0x00
W 1 0x60 0x27 0x00
W 1 0x60 0x28 0x00
W 1 0x60 0x29 0x08
W 1 0x60 0x2e 0x00
W 1 0x60 0x2f 0x00
W 1 0x60 0x30 0x00
W 1 0x60 0x31 0x10
W 1 0x60 0x2a 0x00
W 1 0x60 0x2b 0x10
W 1 0x60 0x2c 0x00
W 1 0x60 0x2d 0x00
W 1 0x60 0x3a 0x00
W 1 0x60 0x3b 0x00
W 1 0x60 0x3c 0x00
W 1 0x60 0x3d 0x04
W 1 0x60 0x36 0x00
W 1 0x60 0x37 0x00
W 1 0x60 0x38 0x00
W 1 0x60 0x39 0x10
W 1 0x60 0x32 0x00
W 1 0x60 0x33 0x10
W 1 0x60 0x34 0x00
W 1 0x60 0x35 0x00
W 1 0x60 0xfa 0x00
W 1 0x60 0xfb 0x00
W 1 0x60 0xfc 0x00
W 1 0x60 0xfd 0x10
X
check "the trace is exactly init, set_frequency(1600), ch8/10/9 and ch13/12/11, then ALL_LED off" \
  "diff -u '$work/set.expected' '$work/set.w'"
check "the run ends with 'motors stopped'" "tail -1 '$work/set' | grep -q 'motors stopped'"

"$fw" --dry-run --i2c-trace --board waveshare --bus 7 motor set -l 0.5 -r 0.5 -d 0.01 >"$work/ws" 2>&1
check "waveshare: left forward PWMs ch1 (OFF_H 0x0d = 0x08) on bus 7" "grep -qx 'W 7 0x60 0x0d 0x08' '$work/ws'"
check "waveshare: right forward PWMs ch2 (OFF_H 0x11 = 0x08)" "grep -qx 'W 7 0x60 0x11 0x08' '$work/ws'"

"$fw" --dry-run --config "$src/firmware/app/robot.example.toml" motor set --mps -l 0.2 -r 0 -d 0.01 >"$work/mps" 2>&1
check "--mps goes through the calibration (0.12 + 0.2 / 0.5 = 0.52)" "grep -q 'duty +0.520' '$work/mps'"

"$fw" --dry-run --i2c-trace motor stop >"$work/stop" 2>&1
rc=$?
check "motor stop writes exactly ALL_LED full off" "[[ $rc -eq 0 && \$(grep -c '^W ' '$work/stop') -eq 4 ]] && grep -qx 'W 1 0x60 0xfd 0x10' '$work/stop'"

"$fw" --dry-run motor sweep --steps 2 --step-duration 0.01 >"$work/sweep" 2>&1
rc=$?
check "a dry-run sweep shows its progress and stops" "[[ $rc -eq 0 ]] && grep -q '16/16' '$work/sweep' && tail -1 '$work/sweep' | grep -q 'stopped'"

"$fw" --dry-run --board waveshare battery >"$work/bat" 2>&1
check "battery on the waveshare board reads the INA219" "grep -q 'battery: 11.70 V, 0.350 A' '$work/bat'"
"$fw" --dry-run battery >"$work/bat2" 2>&1
rc=$?
check "battery on the adafruit board says it has none and exits non-zero" "[[ $rc -ne 0 ]] && grep -q 'no battery monitor' '$work/bat2'"

"$fw" --dry-run motor set --left 2 --right 0 >"$work/bad1" 2>&1
rc=$?
check "a duty outside -1..1 exits 2 with a message" "[[ $rc -eq 2 ]] && grep -q -- '-1..1' '$work/bad1'"
"$fw" --dry-run motor set --left 0.2 >"$work/bad2" 2>&1
rc=$?
check "a missing --right exits 2 naming it" "[[ $rc -eq 2 ]] && grep -q -- '--right' '$work/bad2'"
# exit_codes_are_the_documented_ones (issue 13 item 13): CLI11's own 101-114 were returned for bad input.
"$fw" --no-such-option motor stop >"$work/bad2b" 2>&1
rc=$?
check "an unknown option exits 2" "[[ $rc -eq 2 ]]"
"$fw" --bus abc --dry-run motor stop >"$work/bad2c" 2>&1
rc=$?
check "a malformed --bus exits 2" "[[ $rc -eq 2 ]]"
# nan_refused_by_every_numeric_option (issue 13 item 13)
while read -r args; do
  # shellcheck disable=SC2086
  "$fw" --dry-run $args >"$work/nan" 2>&1
  rc=$?
  check "NaN/inf refused with exit 2: $args" "[[ $rc -eq 2 ]] && grep -qi 'finite' '$work/nan'"
done <<'X'
motor set -l nan -r 0
motor set -l 0 -r inf
motor set -l 0 -r 0 -d nan
motor sweep --max nan
motor sweep --step-duration nan
run --duration nan
calibrate --area-width nan
calibrate --area-height nan
calibrate --max-duty nan
calibrate --center-x nan --center-y 0
calibrate --center-x 0 --center-y -inf
X
"$fw" --board jetbot motor stop >"$work/bad3" 2>&1
rc=$?
check "an unknown board exits non-zero listing the boards" "[[ $rc -ne 0 ]] && grep -q 'waveshare-hat' '$work/bad3'"
"$fw" >"$work/bad4" 2>&1
rc=$?
check "no subcommand exits non-zero" "[[ $rc -ne 0 ]]"
printf '[board]\ntype = "jetbot"\n' >"$work/bad.toml"
"$fw" --config "$work/bad.toml" --dry-run motor stop >"$work/bad5" 2>&1
rc=$?
check "a bad config exits 2 naming file, line and key" "[[ $rc -eq 2 ]] && grep -q 'bad.toml:2:8: board.type' '$work/bad5'"
# motor_stop_with_any_config_problem_still_writes_full_off (issue 13 item 2): the stop after a crash and at
# boot never depends on a valid config.
for bad in 'type = "jetbot"' 'frequency = 1600' '[board' 'missing'; do
  if [[ $bad == missing ]]; then cfg="$work/none.toml"; else printf '[board]\n%s\n' "$bad" >"$work/bad6.toml"; cfg="$work/bad6.toml"; fi
  "$fw" --config "$cfg" --dry-run --i2c-trace motor stop >"$work/bad6" 2>"$work/bad6.err"
  rc=$?
  check "motor stop with a bad config ($bad) writes ALL_LED full off at 0x60 and 0x40, then exits 2 naming the problem" \
    "[[ $rc -eq 2 ]] && grep -qx 'W 1 0x60 0xfd 0x10' '$work/bad6' && grep -qx 'W 1 0x40 0xfd 0x10' '$work/bad6' && grep -q \"\$(basename $cfg)\" '$work/bad6.err'"
done
printf '[board]\nbus = 7\nfrequency = 1600\n' >"$work/bad7.toml"
"$fw" --config "$work/bad7.toml" --dry-run --i2c-trace --board waveshare-hat motor stop >"$work/bad7" 2>&1
rc=$?
check "motor stop with a bad config and --board stops that board only, on the file's bus" \
  "[[ $rc -eq 2 ]] && grep -qx 'W 7 0x40 0xfd 0x10' '$work/bad7' && ! grep -q '0x60' '$work/bad7'"

if [[ ! -e /dev/i2c-99 ]]; then
  "$fw" --bus 99 motor stop >"$work/nobus" 2>&1
  rc=$?
  check "a missing bus exits 1 naming the bus and ENOENT" "[[ $rc -eq 1 ]] && grep -q 'i2c bus 99 (/dev/i2c-99)' '$work/nobus' && grep -q 'ENOENT' '$work/nobus'"
fi

for sig in INT TERM; do
  "$fw" --dry-run --i2c-trace motor set -l 0.5 -r 0.5 -d 30 >"$work/sig$sig" 2>&1 &
  pid=$!
  for _ in $(seq 50); do grep -q running "$work/sig$sig" && break; sleep 0.05; done
  kill -$sig $pid
  wait $pid
  rc=$?
  check "SIG$sig stops the motors (ALL_LED off last) and exits 130" \
    "[[ $rc -eq 130 ]] && grep -q 'interrupted: motors stopped' '$work/sig$sig' && [[ \$(grep '^W ' '$work/sig$sig' | tail -1) == 'W 1 0x60 0xfd 0x10' ]]"
done

cli_done swarm-fw
