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
# The library example in the README, run as `cargo test` built it above
# (with the workspace's features: `cargo run -p movemap-io` would build the
# crates again, 3 minutes of CI).
"${CARGO_TARGET_DIR:-target}/debug/examples/rig_a_mesh"
# And a whole character, written where nothing else is.
character_out=$(mktemp -d)
"${CARGO_TARGET_DIR:-target}/debug/examples/rig_a_character" "$character_out/character.rig.glb"
rm -rf "$character_out"
