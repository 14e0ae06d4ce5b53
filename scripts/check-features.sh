#!/usr/bin/env bash
# Fails when `cargo test` would resolve a dependency with other features than `cargo build`:
# then `make test` after `make demo` recompiles that crate and everything above it (tens of
# minutes on 2 cores). Crates that only the tests use are fine; a shared crate whose feature
# set differs is not (give it the missing features as a direct dependency in Cargo.toml).
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree --locked -e "$1" -f '{p} {f}' --prefix none | sort -u; }
build=$(tree normal,build)
test=$(tree normal,build,dev)
# Lines of the build resolution that the test resolution lacks: a shared crate changed features.
changed=$(comm -23 <(echo "$build") <(echo "$test"))
if [ -n "$changed" ]; then
  echo "check-features: these crates get other features under cargo test:" >&2
  echo "$changed" >&2
  exit 1
fi
echo "check-features: cargo build and cargo test resolve the same features"
