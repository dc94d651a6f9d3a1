#!/usr/bin/env bash
# Issue 16's speed goal: a 50k-vertex character with 5 head primitives rigged
# (map lookup, ARKit names) in ≤ 1 s. The bundled test character's body is
# split into four triangles each (scripts/subdivide_glb.py: 55,784 body
# vertices; eyes, teeth, tongue and lashes as they are: 6 head primitives),
# then `movemap rig` runs five times as a whole process; its own split
# (--report time_ms) is printed for each. Needs numpy.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/benchmarks target/bench-character
exec > >(tee "docs/benchmarks/character.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores"
cargo build --release --quiet -p movemap
bin=./target/release/movemap
dir=target/bench-character
python3 scripts/subdivide_glb.py assets/character/character.glb "$dir/character55k.glb"
"$bin" build-maps -o "$dir/maps.exr" >/dev/null 2>&1
for run in 1 2 3 4 5; do
  start=$(date +%s.%N)
  "$bin" rig --maps "$dir/maps.exr" --reference-anchors assets/ict/anchors.json \
    --target "$dir/character55k.glb" --target-anchors assets/character/anchors.json \
    --names arkit -o "$dir/rig.glb" --report "$dir/report.json" 2>/dev/null
  end=$(date +%s.%N)
  split=$(python3 -c "import json; t = json.load(open('$dir/report.json'))['time_ms']; print(', '.join(f'{k} {t[k]:.0f}' for k in ('read_maps', 'read_target', 'rig', 'write')))")
  echo "rig run $run: $(echo "$end - $start" | bc) s (ms: $split)"
done
ls -l "$dir/rig.glb" | awk '{print "rig.glb: " $5 " bytes"}'
