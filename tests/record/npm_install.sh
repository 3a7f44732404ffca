#!/usr/bin/env bash
# Installs @mcap/core (pinned) under PREFIX/node_modules for the end-to-end test, once per build dir.
#   npm_install.sh PREFIX
set -euo pipefail
prefix=$1
version=2.2.2
if [[ -f $prefix/node_modules/@mcap/core/package.json ]] &&
  grep -q "\"version\": \"$version\"" "$prefix/node_modules/@mcap/core/package.json"; then
  exit 0
fi
command -v npm >/dev/null || { echo "npm_install: npm not found on PATH (scripts/setup installs nodejs and npm)"; exit 1; }
mkdir -p "$prefix"
if ! timeout 240 npm install --no-save --no-audit --no-fund --prefix "$prefix" "@mcap/core@$version"; then
  echo "npm_install: 'npm install @mcap/core@$version' failed (is the npm registry reachable?)"
  exit 1
fi
