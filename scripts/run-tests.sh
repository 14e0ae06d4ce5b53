#!/usr/bin/env bash
# Runs the test suite (release profile, no doc-tests: there are none) and closes with one
# summary line over every test binary: "N passed, N failed".
set -uo pipefail
# Mesa warns about an unset XDG_RUNTIME_DIR on headless machines.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
# The pose net links libtorch from the PyPI torch wheel (installed on first use).
LIBTORCH="$("$(dirname "$0")/setup-libtorch.sh")" || exit 1
export LIBTORCH
cargo test --release --locked --no-fail-fast --lib --bins --tests "$@" 2>&1 | tee /dev/stderr | awk '
  /^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
  END { printf "%d passed, %d failed\n", p, f }' > "${TMPDIR:-/tmp}/simrig-test-summary.$$"
status=${PIPESTATUS[0]}
cat "${TMPDIR:-/tmp}/simrig-test-summary.$$"
rm -f "${TMPDIR:-/tmp}/simrig-test-summary.$$"
exit "$status"
