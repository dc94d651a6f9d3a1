#!/usr/bin/env bash
# Exactly what CI runs (.ci/run): formatting, clippy's lints on every target
# (in the tests' build), rustdoc with its warnings denied, the fuzz targets'
# type-check, then the README's test
# command (scripts/test.sh: installs what the tests need, runs the whole
# suite and the library example). Each step's start and the whole run's end
# are stamped, so CI logs show where the time goes.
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
# Clippy lints the workspace's crates while the tests' build compiles them:
# clippy-driver as the workspace's rustc wrapper, as `cargo clippy` runs it
# (same lints, every target, warnings denied), but in a build, so the
# dependencies are compiled once for the tests instead of once more checked
# for clippy (8 of CI's minutes). scripts/test.sh inherits the wrapper, so
# its `cargo test` reuses this build.
step "cargo clippy's lints in the build of every target"
export RUSTC_WORKSPACE_WRAPPER
RUSTC_WORKSPACE_WRAPPER=$(command -v clippy-driver)
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
cargo test --workspace --all-targets --locked --no-run
step "rustdoc: every crate's documentation, its warnings (broken links) denied"
(unset RUSTC_WORKSPACE_WRAPPER CLIPPY_ARGS; RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked --quiet)
step "fuzz targets type-check"
# The fuzz targets are a workspace of their own (`cargo fuzz run` builds
# them its own way): CI checks that they compile against today's API.
# Without libFuzzer's C++ (`link_libfuzzer`, a default feature of the
# targets): a type-check links nothing.
(unset RUSTC_WORKSPACE_WRAPPER CLIPPY_ARGS; cargo check --manifest-path fuzz/Cargo.toml --locked --no-default-features)
if [ -n "${CI:-}" ] && [ -z "${CARGO_TARGET_DIR:-}" ]; then
  cargo clean --manifest-path fuzz/Cargo.toml
fi
step "scripts/test.sh (disk free: $(disk))"
scripts/test.sh
step "done (disk free: $(disk), target: $(du -sh "${CARGO_TARGET_DIR:-target}" | cut -f1))"
