#!/usr/bin/env bash
# libtorch 2.13.0 for tch 0.26, from the PyPI torch wheel (its build script cannot download here).
# Installs the slim CPU set into the project virtualenv ($SIMRIG_VENV, default .venv) when missing
# and prints the folder to use as LIBTORCH on stdout:
#     export LIBTORCH=$(scripts/setup-libtorch.sh)
# libtorch_cpu.so itself needs libcudart and libcupti, hence the two nvidia wheels even on CPU.
# CUDA: SIMRIG_TORCH=full installs the whole torch stack (4.7 GB); build with `--features cuda`.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${SIMRIG_VENV:-$PWD/.venv}"
find_torch() { ls -d "$VENV"/lib/python3*/site-packages/torch 2>/dev/null | head -n1; }
torch_ok() {
  local t; t="$(find_torch)"
  [ -n "$t" ] && [ -f "$t/lib/libtorch_cpu.so" ] && grep -q "__version__ = '2\.13\.0" "$t/version.py" 2>/dev/null
}
if ! torch_ok; then
  if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV" >&2 2>/dev/null || { echo "python3-venv missing: installing it" >&2; SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"; $SUDO apt-get install -y -qq python3-venv >&2; python3 -m venv "$VENV" >&2; }
  fi
  echo "installing libtorch 2.13.0 (PyPI torch wheel, ~530 MB) into $VENV" >&2
  if [ "${SIMRIG_TORCH:-slim}" = full ]; then
    "$VENV/bin/pip" install -q --disable-pip-version-check "torch==2.13.0" >&2
  else
    "$VENV/bin/pip" install -q --disable-pip-version-check --no-deps "torch==2.13.0" "nvidia-cuda-runtime==13.0.96" "nvidia-cuda-cupti==13.0.85" >&2
  fi
fi
t="$(find_torch)"
[ -f "$t/lib/libtorch_cpu.so" ] || { echo "libtorch install in $VENV failed: no torch/lib/libtorch_cpu.so" >&2; exit 1; }
echo "$t"
