#!/usr/bin/env bash
# Exactly what CI runs (.ci/run): formatting, lints on every target, the fuzz
# targets' build, then the README's test command (scripts/test.sh: installs
# what the tests need, runs the whole suite and the library example). Each
# step's start and the whole run's end are stamped, so CI logs show where
# the time goes.
set -euo pipefail
cd "$(dirname "$0")/.."
started=$(date +%s)
step() { echo "[check] $(($(date +%s) - started)) s: $*"; }
step "cargo fmt"
cargo fmt --all -- --check
step "cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
step "fuzz targets build"
cargo build --manifest-path fuzz/Cargo.toml --locked
step "scripts/test.sh"
scripts/test.sh
step "done"
