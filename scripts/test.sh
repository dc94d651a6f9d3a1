#!/usr/bin/env bash
# The README's test command: installs what the tests need (scripts/setup.sh),
# then runs the whole suite and the library example. Works on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
# The GUI's headless tests render on Mesa's software Vulkan driver.
export WGPU_BACKEND=vulkan
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
  XDG_RUNTIME_DIR=$(mktemp -d)
  export XDG_RUNTIME_DIR
fi
cargo test --workspace --locked
# The library example in the README, built and run.
cargo run --locked -q -p movemap-io --example rig_a_mesh
