#!/usr/bin/env bash
# Large-target benchmark (issue 14): `movemap rig` of a 2.2 M-vertex head
# (the evaluation subject with every triangle split into 14² on its plane,
# mm, binary PLY, made by `examples/large_target.rs`) with the default maps
# of the bundled reference (86 channels), whole command, three runs: wall
# clock and peak memory (GNU time), the rig's own time from `--report`, and
# the GLB's size (`write` in the report: the base mesh, each channel as it
# comes, the document). Goals: the rig ≤ 5 s, peak ≤ 2 GB.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/benchmarks
exec > >(tee "docs/benchmarks/large.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores"
cargo build --release --quiet --bin movemap
cargo build --release --quiet -p movemap-io --example large_target
work=target/bench-large
mkdir -p "$work"
./target/release/examples/large_target "$work/head.ply" 14
./target/release/movemap build-maps -o "$work/maps.exr" 2>/dev/null
for run in 1 2 3; do
  # The previous steps' dirty pages (a 1.3 GB GLB) are flushed first, so
  # their write-back does not run during this run.
  sync
  /usr/bin/time -f "run $run: wall %e s, peak %M KB" ./target/release/movemap rig \
    --maps "$work/maps.exr" --reference-anchors assets/ict/anchors.json \
    --target "$work/head.ply" --target-anchors "$work/head.anchors.json" \
    -o "$work/rig.glb" --report "$work/report.json" 2>&1 | grep -E "^run|^warning"
  python3 -c "
import json, os, sys
r = json.load(open(sys.argv[1]))
t = r['time_ms']
print(f\"  read {t['read']:.0f} ms, rig {t['rig']:.0f} ms, write {t['write']:.0f} ms, total {t['total']:.0f} ms; GLB {os.path.getsize(sys.argv[2]) / 1e6:.0f} MB\")
" "$work/report.json" "$work/rig.glb"
done
