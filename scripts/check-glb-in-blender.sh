#!/usr/bin/env bash
# Opens what movemap writes in Blender (the `bpy` PyPI package: pip install
# bpy) and records what a user sees there in docs/glb-in-blender.txt: a rig of
# the bundled MakeHuman head (decimetres in) and the ICT reference converted
# to GLB (centimetres in) must come in life size with scale 1 and shaded
# smooth; the shape keys keep their names and deltas; and maps.exr must open
# as an image (Blender 5.0 crashed on a multi-part EXR whose later part is
# wider or taller than part 0). Not part of the test suite (bpy is ~300 MB);
# the validator and three.js read the same files in the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
work=target/check-glb-blender
mkdir -p "$work"
cargo build --release --quiet --bin movemap
mm=./target/release/movemap
$mm build-maps --size 256 -o "$work/maps.exr" 2>/dev/null
$mm rig --maps "$work/maps.exr" --reference-anchors assets/ict/anchors.json \
  --target assets/makehuman/head.obj --target-anchors assets/makehuman/anchors.json \
  --channels jawOpen,eyeBlink_L --normal-targets -o "$work/makehuman.glb" 2>/dev/null
$mm convert assets/ict/reference.glb "$work/ict.glb" 2>/dev/null
{
  echo "# What Blender shows of movemap's files (scripts/check-glb-in-blender.sh)"
  for f in makehuman ict; do
    python3 scripts/blender_glb.py "$work/$f.glb" --summary 2>/dev/null | grep -v '^Import\|^\s*$\|^Read\|INFO\|^Data' || true
  done
  python3 scripts/blender_exr.py "$work/maps.exr" 2>/dev/null | grep '^BLENDER-EXR ' \
    | sed 's/^BLENDER-EXR /maps.exr: /' || echo "maps.exr: Blender could not open it (exit ${PIPESTATUS[0]})"
} | tee docs/glb-in-blender.txt
