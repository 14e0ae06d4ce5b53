#!/usr/bin/env bash
# Project-local virtualenv for the benchmark peers and independent file checks (PyPI only):
# pybullet (physics peer), movement_primitives (DMP peer), pyrender (rendering peer, EGL),
# mcap (independent MCAP reader).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv 2>/dev/null || { apt-get install -y -qq python3-venv && python3 -m venv .venv; }
fi
if ! .venv/bin/python -c "import pybullet, mcap, numpy, pyrender, trimesh, PIL; from movement_primitives.dmp import DMP" 2>/dev/null; then
  .venv/bin/pip install -q --disable-pip-version-check "numpy<3" "pybullet==3.2.7" "movement_primitives" "pytransform3d" "scipy" "mcap==1.6.0" "pyrender" "trimesh" "pillow"
fi
echo .venv/bin/python
