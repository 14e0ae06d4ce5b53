#!/usr/bin/env bash
# Trials per minute of `simrig run` on one worker and on N, taking turns (the machine is shared:
# compare the ratio within a pair). Oracle perception, so the net's training is not needed;
# MCAP recording on, rerun off.
#
#   scripts/bench-jobs.sh [SIMRIG_BINARY] [TRIALS] [PAIRS] [JOBS]
set -euo pipefail
bin=${1:-${CARGO_TARGET_DIR:-target}/release/simrig}
trials=${2:-40}
pairs=${3:-3}
jobs=${4:-$(nproc)}
scenario=scenarios/brass_bushing.yaml
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
# Teach and fit once, outside the timing.
"$bin" --recordings "$work/rec" --no-rrd run "$scenario" --trials 1 --perception oracle --out "$work/warm" >/dev/null 2>&1 || true
rate() {
  "$bin" --recordings "$work/rec" --no-rrd run "$scenario" --trials "$trials" --perception oracle \
    --jobs "$1" --out "$work/j$1" >/dev/null 2>&1 || true
  python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['timing']['trials_per_minute'])" "$work/j$1/report.json"
}
echo "pair  jobs=1 trials/min  jobs=$jobs trials/min  ratio"
for p in $(seq 1 "$pairs"); do
  one=$(rate 1)
  many=$(rate "$jobs")
  python3 -c "import sys; a,b=map(float,sys.argv[2:]); print(f'{sys.argv[1]:>4}  {a:17.1f}  {b:18.1f}  {b/a:5.2f}x')" "$p" "$one" "$many"
  cmp -s <(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); r.pop('timing'); print(json.dumps(r, sort_keys=True))" "$work/j1/report.json") \
         <(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); r.pop('timing'); print(json.dumps(r, sort_keys=True))" "$work/j$jobs/report.json") \
    || { echo "the reports of --jobs 1 and --jobs $jobs differ" >&2; exit 1; }
done
