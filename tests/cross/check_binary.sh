#!/usr/bin/env bash
# The Jetson binary: ELF 64-bit ARM aarch64, and either statically linked or needing no glibc symbol version
# newer than GLIBC_2.27 (JetPack 4.6, Ubuntu 18.04). Prints what `file` and `readelf` say.
#   check_binary.sh path/to/swarm-fw [max_glibc]
set -euo pipefail
bin=${1:?usage: check_binary.sh path/to/swarm-fw [max_glibc]}
max=${2:-2.27}
readelf=$(command -v aarch64-linux-gnu-readelf || command -v readelf)
desc=$(file -b "$bin")
echo "file: $desc"
"$readelf" -h "$bin" | grep -E 'Class:|Machine:|Type:'
[[ $desc == *"ELF 64-bit"*"ARM aarch64"* ]] || { echo "FAIL: not an ELF 64-bit ARM aarch64 executable" >&2; exit 1; }
"$readelf" -h "$bin" | grep -q 'Machine:.*AArch64' || { echo "FAIL: readelf: machine is not AArch64" >&2; exit 1; }
if [[ $desc == *"statically linked"* ]] && ! "$readelf" -l "$bin" | grep -q INTERP; then
  "$readelf" -d "$bin" | head -1
  echo "ok: statically linked aarch64 (no interpreter, no dynamic section): runs on any glibc"
  exit 0
fi
newest=$("$readelf" -V --dyn-syms "$bin" | grep -o 'GLIBC_[0-9][0-9.]*' | sed 's/GLIBC_//' | sort -uV | tail -1)
echo "dynamically linked; newest glibc symbol version: GLIBC_${newest:-none}"
if [[ -n $newest ]] && [[ $(printf '%s\n%s\n' "$newest" "$max" | sort -V | tail -1) != "$max" ]]; then
  echo "FAIL: needs GLIBC_$newest, newer than GLIBC_$max (JetPack 4.6)" >&2
  "$readelf" --dyn-syms "$bin" | grep "GLIBC_$newest" | head -5 >&2
  exit 1
fi
echo "ok: needs at most GLIBC_$max"
