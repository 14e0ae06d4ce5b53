#!/usr/bin/env bash
# Runs the test suite (release profile, no doc-tests: there are none) and closes with one
# summary line over every test binary: "N passed, N failed".
set -uo pipefail
# Mesa warns about an unset XDG_RUNTIME_DIR on headless machines.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
# The pose net links libtorch from the PyPI torch wheel (installed on first use).
LIBTORCH="$("$(dirname "$0")/setup-libtorch.sh")" || exit 1
export LIBTORCH
# The independent references some tests compare with (numpy/scipy, mcap, movement_primitives).
SIMRIG_TEST_PYTHON="$("$(dirname "$0")/setup-test-refs.sh")" || exit 1
export SIMRIG_TEST_PYTHON
# The public robot descriptions (example-robot-data, airo-models) the third-party robot tests
# name by package:// URI, found through AMENT_PREFIX_PATH and SIMRIG_PACKAGE_PATH.
ROBOTS_ENV="$("$(dirname "$0")/setup-robots.sh")" || exit 1
eval "$ROBOTS_ENV"
# The output goes to stdout as it comes and to a log the summary is counted from (tee to a
# file of its own: teeing to /dev/stderr would truncate a log file stderr is redirected to).
log="$(mktemp "${TMPDIR:-/tmp}/simrig-tests.XXXXXX")"
cargo test --release --locked --no-fail-fast --lib --bins --tests "$@" 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
awk '
  /^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
  END { printf "%d passed, %d failed\n", p, f }' "$log"
rm -f "$log"
exit "$status"
