#!/usr/bin/env bash
# Installs what a fresh Debian needs to build and test simrig, when it is missing: a C compiler
# (zstd, lz4 and aws-lc build C code), pkg-config, and Mesa's software Vulkan (lavapipe) so the
# camera renders on machines without a GPU (wgpu dlopens libvulkan: no -dev packages needed),
# and libjpeg-turbo's TurboJPEG library, which the dataset writer dlopens for its JPEGs (without
# it simrig falls back to a pure-Rust encoder, ~3x slower).
# The Rust toolchain (rustc >= 1.95) must already be installed.
set -euo pipefail
need_apt=()
command -v cc >/dev/null 2>&1 || need_apt+=(build-essential)
command -v pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
command -v python3 >/dev/null 2>&1 || need_apt+=(python3 python3-venv)
ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || need_apt+=(mesa-vulkan-drivers)
ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1' || need_apt+=(libvulkan1)
ldconfig -p 2>/dev/null | grep -q 'libturbojpeg.so.0' || need_apt+=(libturbojpeg0)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "installing ${need_apt[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}"
fi
if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    echo "cargo is in ~/.cargo/bin: add it to PATH (source ~/.cargo/env)" >&2
  else
    echo "no Rust toolchain: install rustc >= 1.95 (rustup, or Debian's cargo if new enough)" >&2
  fi
  exit 1
fi
