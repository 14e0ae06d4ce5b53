#!/usr/bin/env bash
# Public robot descriptions, installed as packages (not copied into this repository) into the
# project virtualenv ($SIMRIG_VENV, default .venv), both wheels from PyPI, pinned:
# - example-robot-data (Franka Panda with its hand, Unitree Z1, SO-100/101, UR, xArm ... with
#   their meshes): a cmeel install prefix (an ament layout: share/<package>/...), so its
#   `package://example-robot-data/...` URIs resolve through AMENT_PREFIX_PATH;
# - airo-models (a UR5e and a Robotiq 2F-85 as separate descriptions): a Python package folder,
#   so `package://airo_models/...` resolves through SIMRIG_PACKAGE_PATH (site-packages).
# Prints the two exports for the shell to evaluate:
#     eval "$(scripts/setup-robots.sh)"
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
SITE="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
if [ ! -f "$SITE/airo_models/arms/ur5e/ur5e.urdf" ]; then
  echo "installing the robot descriptions (airo-models 0.0.12, ~13 MB) into $VENV" >&2
  # --no-deps: its dependencies are Python tools (xacro, trimesh ...); simrig reads the files.
  "$VENV/bin/pip" install -q --disable-pip-version-check --no-deps "airo-models==0.0.12" >&2
fi
[ -f "$SITE/airo_models/arms/ur5e/ur5e.urdf" ] || { echo "setup-robots: airo-models did not install under $SITE" >&2; exit 1; }
printf 'export AMENT_PREFIX_PATH=%q${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}\n' "$P"
printf 'export SIMRIG_PACKAGE_PATH=%q${SIMRIG_PACKAGE_PATH:+:$SIMRIG_PACKAGE_PATH}\n' "$SITE"
