#!/usr/bin/env bash
# Checks that two simrig binaries give the same outputs on the default scenario at its seed: the
# taught demo and skill, a 40-image dataset, a 2-epoch training on it (weights byte for byte),
# that net's estimates on all 40 images (eval.json without timings and paths), and a 6-trial
# oracle run (report without its timing section, trial MCAPs byte for byte). Used to show that
# a refactor changed no behaviour.
#
#   scripts/same-outputs.sh OLD_BINARY NEW_BINARY [SCENARIO]
#
# The .rrd files are left out (rerun stamps recording ids and wall-clock times into them).
set -euo pipefail
# A side whose outputs are missing fails the comparison (python exits non-zero under -e).
old=${1:?usage: same-outputs.sh OLD_BINARY NEW_BINARY [SCENARIO]}
new=${2:?usage: same-outputs.sh OLD_BINARY NEW_BINARY [SCENARIO]}
scenario=${3:-scenarios/brass_bushing.yaml}
name=$(basename "$scenario" .yaml)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}

for side in old new; do
  bin=${!side}
  "$bin" dataset "$scenario" --images 40 --no-rrd --recordings "$work/$side" --out "$work/$side/ds" --format pvnet >/dev/null 2>&1
  "$bin" train "$scenario" --dataset "$work/$side/ds" --epochs 2 --no-rrd --recordings "$work/$side" --out "$work/$side/model" >/dev/null 2>&1
  "$bin" eval "$scenario" --model "$work/$side/model" --dataset "$work/$side/ds" --all-images --no-rrd --recordings "$work/$side" >/dev/null 2>&1
  "$bin" run "$scenario" --trials 6 --perception oracle --no-rrd --recordings "$work/$side" --out "$work/$side/run" >/dev/null 2>&1 || true
  python3 - "$work/$side/run/report.json" > "$work/$side/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
r.pop("timing", None)
print(json.dumps(r, indent=1, sort_keys=True))
PY
  # model.json names the dataset folder it was trained on, which differs between the sides.
  python3 - "$work/$side/model/model.json" > "$work/$side/model.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
m["dataset"].pop("dir", None)
print(json.dumps(m, indent=1, sort_keys=True))
PY
  python3 - "$work/$side/eval.json" > "$work/$side/eval-estimates.json" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
for k in ("model", "dataset"):
    e.pop(k, None)
e["summary"] = {k: v for k, v in e["summary"].items() if not k.endswith("_ms")}
print(json.dumps(e, indent=1, sort_keys=True))
PY
done

status=0
same() { if cmp -s "$1" "$2"; then echo "same: ${1#$work/old/}"; else echo "DIFFERENT: ${1#$work/old/}"; status=1; fi; }
same "$work/old/$name/demo.mcap" "$work/new/$name/demo.mcap"
same "$work/old/$name/skill.json" "$work/new/$name/skill.json"
same "$work/old/report.json" "$work/new/report.json"
same "$work/old/model.json" "$work/new/model.json"
same "$work/old/model/weights.safetensors" "$work/new/model/weights.safetensors"
same "$work/old/eval-estimates.json" "$work/new/eval-estimates.json"
for f in "$work"/old/run/trial_*.mcap; do same "$f" "$work/new/run/$(basename "$f")"; done
if diff -r "$work/old/ds" "$work/new/ds" >/dev/null; then
  echo "same: dataset ($(find "$work/old/ds" -type f | wc -l) files)"
else
  echo "DIFFERENT: dataset"; diff -rq "$work/old/ds" "$work/new/ds" | head -5; status=1
fi
exit $status
