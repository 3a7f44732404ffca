#!/usr/bin/env bash
# scripts/deploy against a real ssh server on loopback: Debian's sshd, started here on an ephemeral port of
# 127.0.0.1 with its own config, host key and a throwaway user key (nothing of the system's ssh setup is used or
# changed). Each "robot" is a folder standing in for its root (--root); on the target side uname says aarch64,
# the aarch64 swarm-fw runs through qemu-aarch64 (JETSWARM_TARGET_EMULATOR), and systemctl, udevadm, useradd and
# groupadd are stand-ins that record their calls. Everything started is stopped and removed on exit.
#   deploy_test.sh path/to/aarch64/swarm-fw SOURCE_DIR
set -uo pipefail
fw=$(realpath "${1:?usage: deploy_test.sh swarm-fw SOURCE_DIR}")
src=$(realpath "${2:?usage: deploy_test.sh swarm-fw SOURCE_DIR}")
deploy=$src/scripts/deploy
sshd=/usr/sbin/sshd
for tool in "$sshd" ssh ssh-keygen qemu-aarch64 python3; do
  command -v "$tool" >/dev/null || { echo "SKIP: $tool not installed (scripts/setup-cross installs it)"; exit 77; }
done
# The target side installs files owned by root, as on a robot (the deploy user is root or has sudo there).
[[ $(id -u) -eq 0 ]] || { echo "SKIP: needs root (CI runs as root)"; exit 77; }

work=$(mktemp -d /tmp/jetswarm-deploy-test.XXXXXX)
sshd_pid=
made_privsep=0
cleanup() {
  [[ -n $sshd_pid ]] && kill "$sshd_pid" 2>/dev/null && wait "$sshd_pid" 2>/dev/null
  ((made_privsep)) && rmdir /run/sshd 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
fail=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAIL: $1"; fail=1; fi; }

# --- the ssh server ---------------------------------------------------------------------------------------
ssh-keygen -q -t ed25519 -N '' -f "$work/host_key" -C jetswarm-test-host
ssh-keygen -q -t ed25519 -N '' -f "$work/user_key" -C jetswarm-test-user
cp "$work/user_key.pub" "$work/authorized_keys"
mkdir -p "$work/stubs"
for cmd in systemctl udevadm useradd groupadd; do
  printf '#!/bin/sh\necho "%s $*" >>"%s/calls"\n' "$cmd" "$work" >"$work/stubs/$cmd"
done
# `systemctl is-active` answers "active"; `uname -m` says what $work/arch says (aarch64: a Jetson).
printf '#!/bin/sh\necho "systemctl $*" >>"%s/calls"\ncase "$1" in is-active) exit 0 ;; esac\n' "$work" >"$work/stubs/systemctl"
printf '#!/bin/sh\nif [ "$1" = -m ]; then cat "%s/arch"; else exec /usr/bin/uname "$@"; fi\n' "$work" >"$work/stubs/uname"
chmod +x "$work"/stubs/*
echo aarch64 >"$work/arch"
# sshd needs its privilege-separation directory (a runtime directory, normally made by its service unit).
if [[ ! -d /run/sshd ]]; then mkdir -m 0755 /run/sshd && made_privsep=1; fi

start_sshd() {
  port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  cat >"$work/sshd_config" <<CFG
ListenAddress 127.0.0.1:$port
HostKey $work/host_key
AuthorizedKeysFile $work/authorized_keys
PidFile $work/sshd.pid
AllowUsers $(id -un)
PermitRootLogin prohibit-password
PubkeyAuthentication yes
PasswordAuthentication no
KbdInteractiveAuthentication no
UsePAM no
StrictModes no
SetEnv PATH=$work/stubs:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin JETSWARM_TARGET_EMULATOR=qemu-aarch64
CFG
  "$sshd" -D -e -f "$work/sshd_config" 2>>"$work/sshd.log" &
  sshd_pid=$!
  for _ in $(seq 50); do
    (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && return 0
    kill -0 "$sshd_pid" 2>/dev/null || break
    sleep 0.1
  done
  kill "$sshd_pid" 2>/dev/null; wait "$sshd_pid" 2>/dev/null; sshd_pid=
  return 1
}
started=0
for _ in 1 2 3; do start_sshd && { started=1; break; }; done  # a port taken between probe and bind: try another
((started)) || { echo "FAIL: sshd did not start"; cat "$work/sshd.log"; exit 1; }
echo "sshd on 127.0.0.1:$port (pid $sshd_pid)"
echo "[127.0.0.1]:$port $(cut -d' ' -f1,2 "$work/host_key.pub")" >"$work/known_hosts"
cat >"$work/ssh_config" <<CFG
Host robot1 robot2 robot3
  HostName 127.0.0.1
  Port $port
  User $(id -un)
  IdentityFile $work/user_key
  IdentitiesOnly yes
  UserKnownHostsFile $work/known_hosts
  StrictHostKeyChecking yes
  LogLevel ERROR
CFG

# --- the robots' files on the PC ---------------------------------------------------------------------------
mkdir -p "$work/fleet" "$work/keys"
robot_config() {  # robot_config ID BUS
  sed -e "s/^bus = 1 /bus = $2 /" "$src/firmware/app/robot.example.toml"
  printf '\n[robot]\nid = %s\n\n[bus]\nfrontend = "tcp://192.168.1.10:5555"\nbackend = "tcp://192.168.1.10:5556"\n' "$1"
  printf 'curve_secret_key_file = "/etc/jetswarm/keys/robot.key"\ncurve_server_public_key_file = "/etc/jetswarm/keys/broker.pub"\n'
}
for i in 1 2 3; do robot_config "$i" 1 >"$work/fleet/robot-$i.toml"; done
robot_config 3 7 >"$work/fleet/robot-3.toml"  # robot 3 names /dev/i2c-7, which its root does not have
# Z85 CURVE keys (the ZeroMQ RFC 26 test vectors): deploy copies them, the broker would check them.
echo 'Yne@$w-vo<fVvi]a<NY6T1ed:M$fCG*[IaLV{hID' >"$work/keys/broker.pub"
for i in 1 2 3; do echo 'D:)Q[IlAW!ahhC2ac:9*A}h:p?([4%wOTJ%JR%cs' >"$work/keys/robot-$i.key"; done
new_root() {  # a robot's root: /dev/i2c-1 (a stand-in file), a calibration file and an old config
  mkdir -p "$1/dev" "$1/etc/jetswarm"
  : >"$1/dev/i2c-1"
  printf '# measured on the floor\n[board.left]\ngain_mps_per_duty = 0.47\n' >"$1/etc/jetswarm/calibration.toml"
  printf '[robot]\nid = 1\n# the old config\n' >"$1/etc/jetswarm/robot.toml"
}
d=(--ssh-config "$work/ssh_config" --binary "$fw" --keys "$work/keys")

# --- dry run: prints, touches nothing ------------------------------------------------------------------------
new_root "$work/dry"
before=$(find "$work/dry" -type f | sort | xargs sha256sum)  # read by check (eval) below
"$deploy" robot1 --id 1 --config "$work/fleet/robot-1.toml" --root "$work/dry" "${d[@]}" --dry-run >"$work/dry.out" 2>&1
rc=$?
check "--dry-run exits 0" "[[ $rc -eq 0 ]]"
check "--dry-run prints the ssh command and the robot's install steps" \
  "grep -q '^+ tar' '$work/dry.out' && grep -q 'ssh.*robot1' '$work/dry.out' && grep -q 'systemctl restart swarm-fw.service' '$work/dry.out'"
check "--dry-run changes nothing on the robot and calls nothing" \
  "[[ \"\$(find '$work/dry' -type f | sort | xargs sha256sum)\" == \"\$before\" && ! -e '$work/calls' ]]"

# --- one robot -------------------------------------------------------------------------------------------------
r=$work/robot1
new_root "$r"
cal_before=$(sha256sum <"$r/etc/jetswarm/calibration.toml")
"$deploy" robot1 --id 1 --config "$work/fleet/robot-1.toml" --root "$r" "${d[@]}" >"$work/one.out" 2>&1
rc=$?
cat "$work/one.out"
check "deploy robot1 exits 0" "[[ $rc -eq 0 ]]"
check "the target check ran the aarch64 binary there (qemu): --version and /dev/i2c-1" \
  "grep -q 'target ok: aarch64, swarm-fw [0-9.]* (aarch64, .*/dev/i2c-1 present' '$work/one.out'"
echo "--- the robot's root after the deploy:"
(cd "$r" && find . -type f -printf '%m %u:%g %s %p\n' | sort -k4)
check "the binary is installed, executable, identical" "[[ -x '$r/usr/local/bin/swarm-fw' ]] && cmp -s '$fw' '$r/usr/local/bin/swarm-fw'"
check "the config is installed; the old one kept as robot.toml.prev" \
  "cmp -s '$work/fleet/robot-1.toml' '$r/etc/jetswarm/robot.toml' && grep -q 'the old config' '$r/etc/jetswarm/robot.toml.prev'"
check "the CurveZMQ keys are installed, the secret one not world-readable" \
  "cmp -s '$work/keys/robot-1.key' '$r/etc/jetswarm/keys/robot.key' && cmp -s '$work/keys/broker.pub' '$r/etc/jetswarm/keys/broker.pub' && [[ \$(stat -c %a '$r/etc/jetswarm/keys/robot.key') == 640 ]]"
unit_of() { sed 's|@CMAKE_INSTALL_FULL_BINDIR@|/usr/local/bin|g' "$src/scripts/systemd/$1.in"; }
check "the units (scripts/systemd's, for /usr/local/bin) and the udev rule are installed" \
  "cmp -s <(unit_of swarm-fw.service) '$r/etc/systemd/system/swarm-fw.service' && cmp -s <(unit_of swarm-fw-motor-stop.service) '$r/etc/systemd/system/swarm-fw-motor-stop.service' && [[ -f '$r/etc/udev/rules.d/60-jetswarm-i2c.rules' ]]"
echo "--- $r/etc/systemd/system/swarm-fw.service:"
grep -E '^(ExecStart|ExecStopPost|WatchdogSec|User)=' "$r/etc/systemd/system/swarm-fw.service"
check "the unit stops the motors after every exit (ExecStopPost)" \
  "grep -qx 'ExecStopPost=/usr/local/bin/swarm-fw motor stop --config /etc/jetswarm/robot.toml' '$r/etc/systemd/system/swarm-fw.service'"
check "the calibration file is untouched" "[[ \"\$(sha256sum <'$r/etc/jetswarm/calibration.toml')\" == \"$cal_before\" ]]"
echo "--- calls on the robot:"
cat "$work/calls"
check "systemctl: daemon-reload, enable both units, restart swarm-fw" \
  "grep -qx 'systemctl daemon-reload' '$work/calls' && grep -qx 'systemctl enable swarm-fw-motor-stop.service swarm-fw.service' '$work/calls' && grep -qx 'systemctl restart swarm-fw.service' '$work/calls'"

# A second deploy (an update) still leaves the calibration alone, and replaces the running binary by rename.
echo '# a newer config' >>"$work/fleet/robot-1.toml"
"$deploy" robot1 --config "$work/fleet/robot-1.toml" --root "$r" "${d[@]}" >"$work/two.out" 2>&1
rc=$?
check "a second deploy (id from the config) exits 0 and installs the new config" \
  "[[ $rc -eq 0 ]] && grep -q 'a newer config' '$r/etc/jetswarm/robot.toml'"
check "the calibration file is still untouched" "[[ \"\$(sha256sum <'$r/etc/jetswarm/calibration.toml')\" == \"$cal_before\" ]]"

# --- checks that stop before anything is installed -----------------------------------------------------------
empty_after() { [[ ! -e $1/usr/local/bin/swarm-fw && ! -e $1/etc/systemd/system/swarm-fw.service ]]; }
: >"$work/calls"
new_root "$work/wrongarch"
echo x86_64 >"$work/arch"
"$deploy" robot1 --id 1 --config "$work/fleet/robot-1.toml" --root "$work/wrongarch" "${d[@]}" >"$work/arch.out" 2>&1
rc=$?
echo aarch64 >"$work/arch"
check "a non-aarch64 target: non-zero, says so, installs nothing" \
  "[[ $rc -ne 0 ]] && grep -q 'the target is x86_64' '$work/arch.out' && empty_after '$work/wrongarch' && [[ ! -s '$work/calls' ]]"
new_root "$work/badbin"
printf '#!/bin/sh\nexit 3\n' >"$work/not-swarm-fw"
"$deploy" robot1 --id 1 --config "$work/fleet/robot-1.toml" --root "$work/badbin" --ssh-config "$work/ssh_config" \
  --binary "$work/not-swarm-fw" >"$work/bin.out" 2>&1
rc=$?
check "a binary that does not start there: non-zero, says so, installs nothing" \
  "[[ $rc -ne 0 ]] && grep -q 'does not start on the target' '$work/bin.out' && empty_after '$work/badbin'"
"$deploy" robot1 --id 2 --config "$work/fleet/robot-1.toml" --root "$work/badbin" "${d[@]}" >"$work/id.out" 2>&1
rc=$?
check "a config of another robot: refused before connecting" \
  "[[ $rc -ne 0 ]] && grep -q 'id = 1, but it is being deployed as robot 2' '$work/id.out'"

# --- a fleet: robot 3's bus does not exist; the others are deployed, the exit says which failed ---------------
printf '# id host [config]\n1 robot1\n2 robot2 robot-2.toml\n\n3 robot3\n' >"$work/fleet/fleet.txt"
: >"$work/calls"
new_root "$work/fleetroot"
"$deploy" --fleet "$work/fleet/fleet.txt" --root "$work/fleetroot" "${d[@]}" >"$work/fleet.out" 2>&1
rc=$?
cat "$work/fleet.out"
check "fleet: non-zero when one robot fails, naming it" "[[ $rc -ne 0 ]] && grep -q '2 of 3 robots deployed; failed: 3' '$work/fleet.out'"
check "fleet: robot 3 stopped at the I2C check with what to fix" \
  "grep -q '/dev/i2c-7 does not exist' '$work/fleet.out' && grep -q 'Orin Nano: 7' '$work/fleet.out'"
check "fleet: robots 1 and 2 installed and restarted" \
  "grep -q 'robot 1): installed' '$work/fleet.out' && grep -q 'robot 2): installed' '$work/fleet.out' && [[ \$(grep -cx 'systemctl restart swarm-fw.service' '$work/calls') -eq 2 ]]"

exit $fail
