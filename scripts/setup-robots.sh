#!/usr/bin/env bash
# Public robot descriptions, installed as packages (not copied into this repository): the
# example-robot-data wheel from PyPI (pinned; Franka Panda with its hand, Unitree Z1, SO-100/101,
# UR, xArm ... with their meshes) into the project virtualenv ($SIMRIG_VENV, default .venv).
# The wheel is a cmeel install prefix (an ament layout: share/<package>/...), so simrig finds
# its `package://example-robot-data/...` URIs through AMENT_PREFIX_PATH. Prints that prefix:
#     export AMENT_PREFIX_PATH=$(scripts/setup-robots.sh)${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${SIMRIG_VENV:-$PWD/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV" >&2 2>/dev/null || { SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"; $SUDO apt-get install -y -qq python3-venv >&2; python3 -m venv "$VENV" >&2; }
fi
prefix() {
  "$VENV/bin/python" -c 'import sysconfig, os; print(os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix"))'
}
P="$(prefix)"
if [ ! -f "$P/share/example-robot-data/package.xml" ]; then
  echo "installing the robot descriptions (example-robot-data 6.0.0, ~130 MB) into $VENV" >&2
  # --no-deps: its two dependencies are the build tools that made the wheel.
  "$VENV/bin/pip" install -q --disable-pip-version-check --no-deps "example-robot-data==6.0.0" >&2
fi
[ -f "$P/share/example-robot-data/package.xml" ] || { echo "setup-robots: example-robot-data did not install under $P" >&2; exit 1; }
echo "$P"
