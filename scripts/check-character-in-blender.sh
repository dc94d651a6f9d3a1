#!/usr/bin/env bash
# Opens the test character rigged by movemap (GLB and VRM) in Blender (the
# `bpy` PyPI package: pip install bpy) and records what a user sees there in
# docs/character-in-blender.txt: the armature and its bones, every mesh with
# its shape keys (skinned, smooth, textured), the animation, life size, and
# jawOpen's largest offset on each mesh (the lower teeth and tongue move with
# the jaw, the upper teeth do not). Not part of the test suite (bpy is
# ~300 MB); the validator, three.js and three-vrm read the same files there.
set -euo pipefail
cd "$(dirname "$0")/.."
work=target/check-character-blender
mkdir -p "$work"
cargo build --release --quiet --bin movemap
mm=./target/release/movemap
$mm build-maps --size 256 -o "$work/maps.exr" 2>/dev/null
for f in glb vrm; do
  $mm rig --maps "$work/maps.exr" --reference-anchors assets/ict/anchors.json \
    --target "assets/character/character.$f" --target-anchors assets/character/anchors.json \
    --names arkit -o "$work/rig.$f" 2>/dev/null
done
{
  echo "# What Blender shows of the test character rigged by movemap (scripts/check-character-in-blender.sh)"
  for f in glb vrm; do
    python3 scripts/blender_character.py "$work/rig.$f" jawOpen 2>/dev/null \
      | grep -v '^Import\|^\s*$\|^Read\|INFO\|^Data\|^Blender quit' || true
  done
} | tee docs/character-in-blender.txt
