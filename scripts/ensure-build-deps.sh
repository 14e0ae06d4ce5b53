#!/usr/bin/env bash
# Installs what a fresh Debian needs to build simrig, when it is missing: a C compiler (zstd, lz4
# and ring build C code), pkg-config, and the Rust toolchain through rustup (from crates.io's
# static host is not reachable here: the toolchain must already exist or come from the distro).
set -euo pipefail
need_apt=()
command -v cc >/dev/null 2>&1 || need_apt+=(build-essential)
command -v pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
command -v python3 >/dev/null 2>&1 || need_apt+=(python3 python3-venv)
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
