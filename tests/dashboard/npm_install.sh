#!/usr/bin/env bash
# Installs playwright-core (pinned; it drives Debian's /usr/bin/chromium, it downloads no browser)
# under PREFIX/node_modules for the browser test, once per build dir.
#   npm_install.sh PREFIX
set -euo pipefail
prefix=$1
version=1.56.0
pkg=$prefix/node_modules/playwright-core/package.json
if [[ -f $pkg ]] && grep -q "\"version\": \"$version\"" "$pkg"; then
  exit 0
fi
command -v npm >/dev/null || { echo "npm_install: npm not found on PATH (scripts/setup installs nodejs and npm)"; exit 1; }
mkdir -p "$prefix"
# Beside whatever else the build dir's node/ holds (tests/record's @mcap/core): --no-save keeps both.
if ! PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 timeout 240 npm install --no-save --no-audit --no-fund --prefix "$prefix" \
  "playwright-core@$version"; then
  echo "npm_install: 'npm install playwright-core@$version' failed (is the npm registry reachable?)"
  exit 1
fi
