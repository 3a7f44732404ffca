#!/usr/bin/env bash
# The install of cmake/JetswarmInstall.cmake, checked from a build tree:
#   install_test.sh prefix CMAKE BUILD_DIR VERSION PROGRAM...   cmake --install into a temporary prefix: every
#       PROGRAM is in bin/ and prints "PROGRAM VERSION" for --version from there, man reads its man page; every unit's binaries and
#       config examples are installed; systemd-analyze verify accepts the units (where it runs)
#   install_test.sh deb CMAKE BUILD_DIR VERSION PROGRAM...      cpack -G DEB: both packages, their control fields and
#       contents, every PROGRAM in its package, the units naming /usr/bin (skipped, 77, without dpkg-deb)
set -uo pipefail
mode=$1 cmake=$2 build=$3 version=$4
shift 4
programs=("$@")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAIL: $1"; fail=1; fi; }

# man_page PROG FILE: PROG's page is installed and man reads it: its NAME line names PROG with the first sentence
# of its --help (not help2man's "manual page for"), its options are there.
man_page() {
  local text
  text=$(MANWIDTH=200 man -l "$2" 2>/dev/null) || { check "$1: man -l $2 reads its man page" false; return; }
  check "$1: its man page's NAME is '$1 - <what it does>'" "grep -A1 '^NAME' <<<\"\$text\" | grep -qE '^ +$1 - [a-z]' && ! grep -q 'manual page for' <<<\"\$text\""
  check "$1: its man page lists --version" "grep -q -- '--version' <<<\"\$text\""
}

# The absolute paths a unit runs (ExecStart=, ExecStopPost=, also inside `/bin/sh -c '...'`).
unit_binaries() { grep -hE '^Exec[A-Za-z]*=' "$@" | grep -oE "/[^ '\"]*/(swarm-[a-z-]+|swarmctl)" | sort -u; }

if [[ $mode == prefix ]]; then
  p=$work/prefix
  "$cmake" --install "$build" --prefix "$p" >"$work/install.log" 2>&1 || { cat "$work/install.log"; exit 1; }
  echo "--- installed under $p:"
  (cd "$p" && find . -type f | sort | grep -v '/doc/jetswarm/.*\.\(md\|png\|py\)$')
  for prog in "${programs[@]}"; do
    check "$prog --version from $p/bin prints '$prog $version'" \
      "[[ \$('$p/bin/$prog' --version 2>&1 | head -1) == '$prog $version'* ]]"
    man_page "$prog" "$p/share/man/man1/$prog.1.gz"
  done
  units=("$p"/lib/systemd/system/*.service)
  check "the units are installed: ${#units[@]} (broker, vision@, dashboard, foxglove, record, fw, fw-motor-stop)" \
    "(( ${#units[@]} >= 6 ))"
  for bin in $(unit_binaries "${units[@]}"); do
    check "a unit runs $bin: installed and executable" "[[ $bin == '$p/bin/'* && -x $bin ]]"
  done
  check "no unit names /usr/local/bin (they name this prefix's bindir)" "! grep -l /usr/local/bin ${units[*]}"
  check "the sysusers.d files make the jetswarm user" "grep -q '^u jetswarm ' '$p/lib/sysusers.d/jetswarm-camera-pc.conf' '$p/lib/sysusers.d/jetswarm-robot.conf'"
  check "config examples and docs are installed" \
    "[[ -f $p/share/jetswarm/examples/robot.example.toml && -f $p/share/jetswarm/examples/broker.example.toml && -f $p/share/doc/jetswarm/DEPLOY.md && -f $p/share/doc/jetswarm/README.md ]]"
  check "the udev rule is installed" "[[ -f $p/lib/udev/rules.d/60-jetswarm-i2c.rules ]]"
  # systemd-analyze verify needs no running systemd; it checks the syntax and that each Exec binary exists.
  if command -v systemd-analyze >/dev/null; then
    verify_units=()
    for u in "${units[@]}"; do [[ $u == *@.service ]] && verify_units+=("${u%@.service}@cam0.service") || verify_units+=("$u"); done
    cp "$p/lib/systemd/system/swarm-vision@.service" "$p/lib/systemd/system/swarm-vision@cam0.service" 2>/dev/null || true
    verify_rc=0
    systemd-analyze verify --man=no "${verify_units[@]}" >"$work/verify.log" 2>&1 || verify_rc=$?
    check "systemd-analyze verify accepts every unit (exit $verify_rc, nothing said)" \
      "(( verify_rc == 0 )) && [[ ! -s '$work/verify.log' ]]"
    cat "$work/verify.log"
  fi
  exit $fail
fi

# deb
command -v dpkg-deb >/dev/null || { echo "dpkg-deb missing: skipped"; exit 77; }
cpack=$(dirname "$cmake")/cpack
# dpkg-shlibdeps for the robot's one binary only: for the camera PC's eight it took 12 s of the test's 16 (the
# same tool, the same rule: the robot's Depends show it works).
(cd "$work" && "$cpack" -G DEB -D CPACK_DEBIAN_CAMERA-PC_PACKAGE_SHLIBDEPS=OFF --config "$build/CPackConfig.cmake" \
  -B "$work/out" >"$work/cpack.log" 2>&1) ||
  { cat "$work/cpack.log"; exit 1; }
for pkg in jetswarm-camera-pc jetswarm-robot; do
  deb=$(ls "$work/out/${pkg}_${version}_"*.deb 2>/dev/null | head -1)
  check "$pkg: the .deb is made" "[[ -f '$deb' ]]" || continue
  [[ -f $deb ]] || continue
  echo "--- $(basename "$deb"): $(du -h "$deb" | cut -f1)"
  dpkg-deb -I "$deb" | sed -n '/Package:/,$p'
  dpkg-deb -c "$deb" | awk '{print $6}' | grep -v '/doc/jetswarm/.*\.\(md\|png\|py\)$'
  check "$pkg: Depends lists systemd" "dpkg-deb -f '$deb' Depends | grep -q 'systemd'"
  [[ $pkg == jetswarm-robot ]] &&
    check "$pkg: Depends lists the libraries' packages (dpkg-shlibdeps)" "dpkg-deb -f '$deb' Depends | grep -q 'libzmq5'"
  check "$pkg: a postinst that runs systemd-sysusers" "dpkg-deb -I '$deb' postinst | grep -q systemd-sysusers"
  dpkg-deb -x "$deb" "$work/root-$pkg"
  for bin in $(unit_binaries "$work/root-$pkg"/usr/lib/systemd/system/*.service); do
    check "$pkg: a unit runs $bin, in the package" "[[ $bin == /usr/bin/* && -x '$work/root-$pkg$bin' ]]"
  done
done
for prog in "${programs[@]}"; do
  owner=jetswarm-camera-pc
  [[ $prog == swarm-fw ]] && owner=jetswarm-robot
  check "$prog is in $owner" "[[ -x '$work/root-$owner/usr/bin/$prog' ]]"
  check "$prog's man page is in $owner" "[[ -f '$work/root-$owner/usr/share/man/man1/$prog.1.gz' ]]"
done
exit $fail
