#!/usr/bin/env bash
# Regenerates the Draco-compressed test files with glTF-Transform's Draco
# encoder (what users get from `gltf-transform draco` and most web
# pipelines): assets/character/character-draco.glb from the test character,
# and the fuzz seed fuzz/regressions/ok-draco-face.glb from the Meshopt test
# face. Needs Node.js and the npm registry.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
npm install --prefix "$tmp" --silent @gltf-transform/cli@4.5.1
tool="$tmp/node_modules/.bin/gltf-transform"
"$tool" draco assets/character/character.glb assets/character/character-draco.glb
"$tool" draco crates/movemap-io/tests/data/canonical_face.meshopt.glb fuzz/regressions/ok-draco-face.glb
