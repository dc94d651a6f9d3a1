#!/usr/bin/env bash
# ARKit take benchmark (issue 19): `movemap animate --arkit` of a Live Link
# Face CSV of 10 minutes at 60 fps (36,000 frames × 61 values, made by
# `make-arkit-fixtures.py --take`), onto two rigs of the bundled data (the
# MediaPipe canonical face, 468 vertices, and the MakeHuman head, 86
# channels each), whole command, three runs each: wall clock and peak
# memory (GNU time); then the Khronos validator on the last output.
# Goal: ≤ 1 s.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/benchmarks
exec > >(tee "docs/benchmarks/arkit.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores"
cargo build --release --quiet --bin movemap
work=target/bench-arkit
mkdir -p "$work"
python3 scripts/make-arkit-fixtures.py --take 36000 "$work/take.csv"
echo "take: $(wc -l < "$work/take.csv") lines, $(du -h "$work/take.csv" | cut -f1)"
./target/release/movemap build-maps -o "$work/maps.exr" 2>/dev/null
./target/release/movemap rig --maps "$work/maps.exr" --reference-anchors assets/ict/anchors.json \
  --target assets/mediapipe/canonical_face_model.obj --unit cm \
  --target-anchors assets/mediapipe/anchors.json -o "$work/mediapipe.glb" 2>/dev/null
./target/release/movemap rig --maps "$work/maps.exr" --reference-anchors assets/ict/anchors.json \
  --target assets/makehuman/head.obj --target-anchors assets/makehuman/anchors.json \
  -o "$work/makehuman.glb" 2>/dev/null
for rig in mediapipe makehuman; do
  echo "rig $rig: $(./target/release/movemap info "$work/$rig.glb" | grep -E '^vertices' | tr -s ' ')"
  for run in 1 2 3; do
    /usr/bin/time -f "  run $run: wall %e s, peak %M KB" ./target/release/movemap animate \
      --rig "$work/$rig.glb" --arkit "$work/take.csv" -o "$work/$rig-anim.glb" 2>&1 |
      grep -E "^  run"
  done
  echo "  output: $(du -h "$work/$rig-anim.glb" | cut -f1)"
done
node tools/gltf-validator/validate.mjs "$work/makehuman-anim.glb" |
  grep -o '"numErrors":[0-9]*,"numWarnings":[0-9]*' | sed 's/^/validator: /'
