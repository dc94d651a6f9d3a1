#!/usr/bin/env bash
# Exactly what CI runs (.ci/run): formatting, lints on every target, the fuzz
# targets' build, then the README's test command (scripts/test.sh: installs
# what the tests need, runs the whole suite and the library example).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo build --manifest-path fuzz/Cargo.toml --locked
scripts/test.sh
