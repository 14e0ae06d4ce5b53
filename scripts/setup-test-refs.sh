#!/usr/bin/env bash
# The independent references the test suite checks simrig against (PyPI, pinned), installed into
# the project virtualenv ($SIMRIG_VENV, default .venv; the one libtorch comes from) when missing:
# numpy + scipy (an independent DMP rollout), mcap (the official MCAP reader), movement_primitives
# (a peer DMP fitted to the same demonstration), rerun-sdk (reads the .rrd recordings back, and
# its `rerun rrd verify`), foxglove-sdk (Foxglove's own layout model, for the shipped layout),
# rosbags (an independent rosbag2 reader and writer, for the ROS 2 export and import),
# opencv-python-headless (OpenCV's lens model, for the camera's distortion).
# Prints the Python to use on stdout:
#     export SIMRIG_TEST_PYTHON=$(scripts/setup-test-refs.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${SIMRIG_VENV:-$PWD/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV" >&2 2>/dev/null || { SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"; $SUDO apt-get install -y -qq python3-venv >&2; python3 -m venv "$VENV" >&2; }
fi
if ! "$VENV/bin/python" -c "import numpy, scipy, mcap; from movement_primitives.dmp import DMPWithFinalVelocity; import rerun, foxglove.layouts, rosbags.rosbag2, cv2" 2>/dev/null; then
  echo "installing the test references (numpy, scipy, mcap, movement_primitives, rerun-sdk, foxglove-sdk, rosbags, opencv-python-headless) into $VENV" >&2
  "$VENV/bin/pip" install -q --disable-pip-version-check "numpy==2.4.6" "scipy==1.17.1" "mcap==1.6.0" \
    "movement_primitives==0.9.1" "pytransform3d==3.18.0" "rerun-sdk==0.36.3" "pyarrow==26.0.1" \
    "foxglove-sdk==0.30.3" "rosbags==0.11.9" "opencv-python-headless==4.14.0.94" >&2
fi
# rerun's CLI sends no usage data from the tests (it asks once per machine otherwise).
"$VENV/bin/python" -m rerun analytics disable >/dev/null 2>&1 || true
echo "$VENV/bin/python"
