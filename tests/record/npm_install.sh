#!/usr/bin/env bash
# Installs what tests/record's Node.js checks need (package.json, pinned by package-lock.json: @mcap/core,
# @foxglove/schemas, ajv) under PREFIX/node_modules, once per build dir and again when the lock changes.
#   npm_install.sh PREFIX
# Several tests may call it at once: the first installs under a lock, the others wait for it.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
prefix=$1
mkdir -p "$prefix"
exec 9>"$prefix/.npm_install.lock"
flock -w 300 9 || { echo "npm_install: $prefix is locked by another install for 300 s"; exit 1; }
stamp=$prefix/node_modules/.jetswarm-package-lock.json
if [[ -f $stamp ]] && cmp -s "$stamp" "$here/package-lock.json"; then
  exit 0
fi
command -v npm >/dev/null || { echo "npm_install: npm not found on PATH (scripts/setup installs nodejs and npm)"; exit 1; }
cp "$here/package.json" "$here/package-lock.json" "$prefix/"
if ! (cd "$prefix" && timeout 240 npm ci --no-audit --no-fund); then
  echo "npm_install: 'npm ci' of tests/record/package-lock.json failed (is the npm registry reachable?)"
  exit 1
fi
cp "$here/package-lock.json" "$stamp"
