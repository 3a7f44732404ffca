#!/usr/bin/env bash
# A doctest case whose name holds ';' is split by ctest's discovery into names that match nothing,
# and doctest then exits 0 having run nothing: such a test would pass without running. Refuse them.
cd "$(dirname "$0")"
bad=$(grep -rnE 'TEST_CASE\("[^"]*;' --include='*.cpp' . || true)
if [[ -n $bad ]]; then
  echo "test names must not contain ';' (ctest would split them and run nothing):"
  echo "$bad"
  exit 1
fi
echo "test names: 1 passed, 0 failed"
