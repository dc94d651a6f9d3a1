#!/usr/bin/env bash
# Exactly what CI runs after installing its tools (see .ci/run): formatting,
# lints on every target, the fuzz targets' build, and the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo build --manifest-path fuzz/Cargo.toml --locked
cargo test --workspace --locked
# The library example in the README, built and run.
cargo run --locked -q -p movemap-io --example rig_a_mesh
