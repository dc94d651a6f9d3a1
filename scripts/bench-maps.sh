#!/usr/bin/env bash
# Maps benchmark, in one run: the build after parsing (criterion), the same work
# in numpy (scripts/maps_numpy.py, which also checks the maps are the same), and
# the whole `build-maps` command with its peak memory. Bundled data only.
# Python peer: pip install numpy OpenEXR
set -euo pipefail
cd "$(dirname "$0")/.."
# The raw output is kept in docs/benchmarks/ (docs/benchmarks.md quotes it).
mkdir -p docs/benchmarks
exec > >(tee "docs/benchmarks/maps.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores"
cargo build --release -q
cargo bench -p movemap-io --bench maps 2>&1 | grep -E "^maps_512|time:"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for channels in shapes both; do
  best=999999
  for _ in 1 2 3 4 5; do
    start=$(date +%s%N)
    ./target/release/movemap build-maps -o "$out/maps.exr" --channels "$channels" 2>/dev/null
    ms=$(( ($(date +%s%N) - start) / 1000000 ))
    (( ms < best )) && best=$ms
  done
  rss=$( { /usr/bin/time -f "%M" ./target/release/movemap build-maps -o "$out/maps.exr" --channels "$channels" 2>&1 >/dev/null; } | tail -1)
  echo "build-maps --channels $channels (whole command, best of 5): ${best} ms, peak RSS $((rss / 1024)) MB"
done
./target/release/movemap build-maps -o "$out/shapes.exr" --channels shapes 2>/dev/null
python3 scripts/maps_numpy.py assets/ict/reference.glb "$out/shapes.exr"
