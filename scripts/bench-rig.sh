#!/usr/bin/env bash
# Rig benchmarks, in one run: rigging a 100k-vertex target with 57 channels
# (goal ≤ 300 ms) and posing all 57 channels on it (goal ≤ 2 ms), criterion;
# then the whole demo (goal ≤ 10 s), three times, wall clock.
set -euo pipefail
cd "$(dirname "$0")/.."
# The raw output is kept in docs/benchmarks/ (docs/benchmarks.md quotes it).
mkdir -p docs/benchmarks
exec > >(tee "docs/benchmarks/rig.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores"
cargo bench -p movemap-io --bench rig 2>&1 | grep -E "^target:|^rig:|^rig/|time:"
cargo build --release --quiet
for run in 1 2 3; do
  start=$(date +%s.%N)
  ./target/release/movemap demo --out target/bench-demo >/dev/null 2>&1
  end=$(date +%s.%N)
  echo "demo run $run: $(echo "$end - $start" | bc) s"
done
