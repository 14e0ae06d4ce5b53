#!/usr/bin/env bash
# A path-traced reference set of the default part for the gap check: Blender Cycles (the PyPI
# `bpy` wheel, pinned, in its own virtualenv: it is 1 GB, and nothing else needs it), the part on
# a white floor and on a wood-grain table with boxes, in the clean-pvnet layout, each frame's
# scene beside it (scene/{i}.json: simrig's gap check draws it again, side by side).
#     scripts/pathtrace-reference.sh OUT_DIR [IMAGES=50] [SEED=101] [SAMPLES=32]
# then:  simrig gap scenarios/brass_bushing.yaml --dataset OUT_DIR/cycles_white --dataset OUT_DIR/cycles_table
# About 10 s an image at 32 samples on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:?usage: scripts/pathtrace-reference.sh OUT_DIR [IMAGES] [SEED] [SAMPLES]}"
IMAGES="${2:-50}"; SEED="${3:-101}"; SAMPLES="${4:-32}"
PY="$(scripts/bpy-venv.sh)"
# The default scenario's camera (scenarios/brass_bushing.yaml) and part.
K="--fx 900 --fy 900 --cx 319.5 --cy 239.5 --width 640 --height 480 --samples $SAMPLES"
seed=$SEED
for scene in white table; do
  "$PY" scripts/pathtrace_reference.py sim/parts/brass_bushing/bushing.stl \
    "$OUT/cycles_$scene" "$scene" "$IMAGES" "$seed" $K 2>&1 \
    | grep --line-buffered -E "^[0-9]+/|^image|images in" >&2
  echo "$OUT/cycles_$scene"
  seed=$((seed + 1))
done
