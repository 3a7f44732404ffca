#!/usr/bin/env bash
# The Python install exactly as README.md and docs/PYTHON.md give it, offline (PIP_NO_INDEX: no network), in a
# fresh venv over Debian's python3-zmq and python3-flatbuffers; the installed package imports outside the checkout,
# has the project's version, and the install wrote nothing into the checkout (no build/, dist/, *.egg-info).
#   pip_install_test.sh SOURCE_DIR PROJECT_VERSION
set -euo pipefail
src=$1 version=$2
for need in "import venv, ensurepip" "import flit_core" "import zmq, flatbuffers"; do
  /usr/bin/python3 -c "$need" 2>/dev/null || { echo "'$need' fails (scripts/setup installs it): skipped"; exit 77; }
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
touch "$work/stamp"
export PIP_NO_INDEX=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_ROOT_USER_ACTION=ignore
cd "$src"
# The documented command (README.md "Quick start", docs/PYTHON.md):
/usr/bin/python3 -m venv --system-site-packages "$work/venv"
"$work/venv/bin/pip" install --quiet --no-build-isolation ./python
cd "$work"
"$work/venv/bin/python" - "$version" <<'PY'
import importlib.metadata, sys
import jetswarm, jetswarm.wire.State
assert "/venv/" in jetswarm.__file__, jetswarm.__file__
assert importlib.metadata.version("jetswarm") == sys.argv[1], (importlib.metadata.version("jetswarm"), sys.argv[1])
print("ok: jetswarm", sys.argv[1], "imports from", jetswarm.__file__, "; MODES[4] =", jetswarm.MODES[4])
PY
left=$(find "$src/python" \( -name build -o -name dist -o -name '*.egg-info' \) -newer "$work/stamp" -print)
[[ -z $left ]] || { echo "FAIL: the install wrote into the checkout: $left"; exit 1; }
echo "ok: nothing written into $src/python"
