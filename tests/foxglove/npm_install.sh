#!/usr/bin/env bash
# Installs the live test's npm packages, pinned by package.json + package-lock.json beside this script
# (@foxglove/ws-protocol and ws), under PREFIX/node_modules with `npm ci`, once per build dir (again
# when the lockfile changes).
#   npm_install.sh PREFIX
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
prefix=$1
if [[ -f $prefix/installed.lock.json ]] && cmp -s "$here/package-lock.json" "$prefix/installed.lock.json" &&
  [[ -d $prefix/node_modules/@foxglove/ws-protocol ]]; then
  exit 0
fi
command -v npm >/dev/null || { echo "npm_install: npm not found on PATH (scripts/setup installs nodejs and npm)"; exit 1; }
mkdir -p "$prefix"
cp "$here/package.json" "$here/package-lock.json" "$prefix/"
if ! (cd "$prefix" && timeout 240 npm ci --no-audit --no-fund); then
  echo "npm_install: 'npm ci' of tests/foxglove/package-lock.json failed (is the npm registry reachable?)"
  exit 1
fi
cp "$here/package-lock.json" "$prefix/installed.lock.json"
