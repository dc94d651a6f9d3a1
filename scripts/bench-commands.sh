#!/usr/bin/env bash
# Whole commands, end to end (issue 18), in one run: where each command's time
# goes, from the commands' own figures (`build-maps` prints read / build /
# write; `rig --report` records read / warp / lookup / rig / total, the rig
# without the time spent writing the GLB), best of three, with peak memory
# (GNU time). Targets: the evaluation subject (11,248 vertices) and the same
# with every triangle split into 3² (100,612 vertices), mm, binary PLY, made
# by `examples/large_target.rs`; the default maps of the bundled reference
# (maps of the 57 shapes, and of shapes and AUs, at 512², with the reference
# mesh for the surface lookup); the rigs use the 57 shape channels.
# Bundled data only.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/benchmarks
exec > >(tee "docs/benchmarks/commands.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores"
cargo build --release --quiet --bin movemap
cargo build --release --quiet -p movemap-io --example large_target
work=target/bench-commands
mkdir -p "$work"
./target/release/examples/large_target "$work/t11k.ply" 1 >/dev/null
./target/release/examples/large_target "$work/t100k.ply" 3 >/dev/null
movemap=./target/release/movemap

for channels in both shapes; do
  best=""
  for _ in 1 2 3; do
    line=$("$movemap" build-maps -o "$work/maps-$channels.exr" --channels "$channels" 2>&1 | grep "time:")
    total=$(echo "$line" | sed -E 's/.*total ([0-9]+) ms.*/\1/')
    if [ -z "$best" ] || [ "$total" -lt "${best%% *}" ]; then best="$total $line"; fi
  done
  rss=$( { /usr/bin/time -f "%M" "$movemap" build-maps -o "$work/maps-$channels.exr" --channels "$channels" 2>&1 >/dev/null; } | tail -1)
  size=$(stat -c %s "$work/maps-$channels.exr")
  echo "build-maps --channels $channels (best of 3):${best#* }; peak RSS $((rss / 1024)) MB; file $((size / 1000000)) MB"
done

for target in t11k t100k; do
  for lookup in map surface registered; do
    # 57 channels (the shapes), as issue 18's goals count them.
    for _ in 1 2 3; do
      /usr/bin/time -f "%M" -o "$work/rss" "$movemap" rig --maps "$work/maps-shapes.exr" \
        --reference-anchors assets/ict/anchors.json --lookup "$lookup" \
        --target "$work/$target.ply" --target-anchors "$work/$target.anchors.json" \
        -o "$work/$target.glb" --report "$work/$target-$lookup-$RANDOM.json" 2>/dev/null
    done
    python3 - "$work" "$target" "$lookup" <<'EOF'
import glob, json, os, sys
work, target, lookup = sys.argv[1:]
runs = []
for path in glob.glob(f"{work}/{target}-{lookup}-*.json"):
    runs.append(json.load(open(path))["time_ms"])
    os.remove(path)
t = min(runs, key=lambda r: r["total"])
rss = int(open(f"{work}/rss").read().split()[-1]) // 1024
rest = t["total"] - t["read"] - t["warp"] - t["rig"]
print(f"rig {target} --lookup {lookup} (best of 3): read {t['read']:.0f} ms "
      f"(maps {t['read_maps']:.0f}, target {t['read_target']:.0f}, map lines {t['map_lines']:.0f}), "
      f"warp {t['warp']:.0f} ms, rig {t['rig']:.0f} ms (lookup and fill), "
      f"writing the GLB and the rest {rest:.0f} ms, total {t['total']:.0f} ms; peak RSS {rss} MB (last run)")
EOF
  done
done

for run in 1 2 3; do
  start=$(date +%s.%N)
  "$movemap" demo --out "$work/demo" >/dev/null 2>&1
  end=$(date +%s.%N)
  echo "demo run $run: $(echo "$end - $start" | bc) s"
done
