#!/usr/bin/env bash
# Makes (once) the virtualenv with the pinned `bpy` (Blender as a Python module, ~1 GB: its own
# venv, since nothing else needs it) and prints its python.
set -euo pipefail
VENV="${SIMRIG_BPY_VENV:-$HOME/.cache/simrig-bpy}"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import bpy" 2>/dev/null; then
  echo "installing bpy 5.0.1 (Blender as a Python module, ~1 GB) into $VENV" >&2
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q --disable-pip-version-check "bpy==5.0.1" >&2
fi
echo "$VENV/bin/python"
