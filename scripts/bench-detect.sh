#!/usr/bin/env bash
# Face detection benchmark (issue 15): `movemap anchors detect` on heads of
# 14k (the bundled ICT reference), 11k and 100k vertices (the evaluation
# subject split 1² and 3² by `examples/large_target.rs`, mm, binary PLY):
# whole command (reading included) best of 3, and the split the command
# prints (renders, models). Goal: detection with its renders ≤ 300 ms for a
# 100k-vertex head.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/benchmarks
exec > >(tee "docs/benchmarks/detect.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores"
cargo build --release --quiet --bin movemap
cargo build --release --quiet -p movemap-io --example large_target
work=target/bench-detect
mkdir -p "$work"
./target/release/examples/large_target "$work/t11k.ply" 1 >/dev/null
./target/release/examples/large_target "$work/t100k.ply" 3 >/dev/null
for mesh in assets/ict/reference.glb "$work/t11k.ply" "$work/t100k.ply"; do
  best=""
  for run in 1 2 3; do
    start=$(date +%s.%N)
    line=$(./target/release/movemap anchors detect --mesh "$mesh" -o "$work/anchors.json" 2>&1 | grep "found a face")
    wall=$(echo "$(date +%s.%N) - $start" | bc)
    if [ -z "$best" ] || [ "$(echo "$wall < $best" | bc)" = 1 ]; then best=$wall; best_line=$line; fi
  done
  echo "$(basename "$mesh"): whole command $(printf '%.0f' "$(echo "$best * 1000" | bc)") ms (best of 3); ${best_line##*: }"
done
