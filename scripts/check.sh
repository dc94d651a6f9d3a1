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
# CI builds once from clean: incremental caches would only take disk (a CI
# machine once ran out of it linking the tests).
if [ -n "${CI:-}" ]; then
  export CARGO_INCREMENTAL=0
fi
disk() { df -h --output=avail . | tail -1 | tr -d ' '; }
step "cargo fmt (disk free: $(disk))"
cargo fmt --all -- --check
step "cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
step "fuzz targets build"
cargo build --manifest-path fuzz/Cargo.toml --locked
# The fuzz build is a workspace of its own, with its own target folder; CI
# only needs to know it builds (a shared CARGO_TARGET_DIR is left alone).
if [ -n "${CI:-}" ] && [ -z "${CARGO_TARGET_DIR:-}" ]; then
  cargo clean --manifest-path fuzz/Cargo.toml
fi
step "scripts/test.sh (disk free: $(disk))"
scripts/test.sh
step "done (disk free: $(disk), target: $(du -sh "${CARGO_TARGET_DIR:-target}" | cut -f1))"
