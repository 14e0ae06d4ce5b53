#!/usr/bin/env bash
# The path-traced frames the default scenario mixes into its training images
# (`training.mix_in`, never held out): Blender Cycles at 32 samples, the bushing on a wood-grain
# table with boxes (60 frames, seed 702) and on a white floor (30 frames, seed 701) — other
# seeds than the gap check's reference sets (101, 102, 202) and the calibration's (501, 502).
#     scripts/pathtrace-training.sh [OUT_DIR=sim/parts/brass_bushing/pathtraced]
# About 15 s a frame on 2 cores (~25 min). Each set is written beside its place and moved in
# when complete; the per-frame scene descriptions (scene/, for `simrig gap`'s side-by-side
# images) are left out.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-sim/parts/brass_bushing/pathtraced}"
PY="$(scripts/bpy-venv.sh)"
# The default scenario's camera (scenarios/brass_bushing.yaml) and part.
K="--fx 900 --fy 900 --cx 319.5 --cy 239.5 --width 640 --height 480 --samples 32"
mkdir -p "$OUT"
for set in "table 60 702" "white 30 701"; do
  read -r scene images seed <<<"$set"
  tmp="$OUT/.$scene.partial"
  rm -rf "$tmp"
  "$PY" scripts/pathtrace_reference.py sim/parts/brass_bushing/bushing.stl \
    "$tmp" "$scene" "$images" "$seed" $K 2>&1 \
    | grep --line-buffered -E "^[0-9]+/|^image|images in" >&2
  rm -rf "$tmp/scene"
  rm -rf "$OUT/$scene.old"
  [ ! -e "$OUT/$scene" ] || mv "$OUT/$scene" "$OUT/$scene.old"
  mv "$tmp" "$OUT/$scene"
  rm -rf "$OUT/$scene.old"
  echo "$OUT/$scene"
done
