#!/usr/bin/env bash
# Whole commands beside a numpy/scipy peer (issue 18), in one run: movemap's
# `build-maps --channels shapes` (57 channels at 512²) and `rig --lookup map`
# against scripts/movemap_numpy.py's, each the whole process (start, read,
# work, write), best of 3, wall clock. Targets: the evaluation subject
# (11,248 vertices, mm) and the same split into 3² (100,612 vertices), made
# by `examples/large_target.rs`. Also checks that the peer does the same
# work: its rig against movemap's on the front 40 % of the head's vertices
# (the peer has no occlusion, fill or line guard, so the back differs).
# build-maps also from the neutral and 57 expression OBJ files (the issue's
# setting), written from the bundled GLB.
# Python peer: pip install numpy scipy OpenEXR
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p docs/benchmarks
exec > >(tee "docs/benchmarks/peer.txt") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) $(nproc) cores, $(python3 -c 'import numpy, scipy; print(f"numpy {numpy.__version__}, scipy {scipy.__version__}")')"
cargo build --release --quiet --bin movemap
cargo build --release --quiet -p movemap-io --example large_target
work=target/bench-peer
mkdir -p "$work"
./target/release/examples/large_target "$work/t11k.ply" 1 >/dev/null
./target/release/examples/large_target "$work/t100k.ply" 3 >/dev/null
movemap=./target/release/movemap
peer="python3 scripts/movemap_numpy.py"

# Best of 3 wall-clock milliseconds of a command.
best_ms() {
  local best=999999
  for _ in 1 2 3; do
    local start end
    start=$(date +%s%N)
    "$@" >/dev/null 2>&1 || { echo "failed: $*" >&2; exit 1; }
    end=$(date +%s%N)
    local ms=$(((end - start) / 1000000))
    ((ms < best)) && best=$ms
  done
  echo "$best"
}

# The issue's setting: the neutral and the 57 expressions as OBJ files,
# trimmed to the mapped face, head and neck (the reference's first 11,248
# vertices), written from the bundled GLB.
python3 - "$work/obj" <<'PY'
import pathlib, sys
import numpy as np
sys.path.insert(0, "scripts")
from maps_numpy import read_glb
out = pathlib.Path(sys.argv[1])
(out / "shapes").mkdir(parents=True, exist_ok=True)
positions, triangles, deltas, names = read_glb("assets/ict/reference.glb")
keep = 11248
triangles = np.asarray(triangles).reshape(-1, 3)
triangles = triangles[(triangles < keep).all(1)]
faces = "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in triangles)
def write(path, p):
    path.write_text("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in p[:keep]) + faces)
write(out / "neutral.obj", positions)
for name, d in zip(names, deltas):
    write(out / "shapes" / f"{name}.obj", positions + d)
PY
ours_obj=$(best_ms "$movemap" build-maps --neutral "$work/obj/neutral.obj" "$work/obj/shapes" --unit cm --normalise none --channels shapes -o "$work/maps-obj.exr")
peer_obj=$(best_ms $peer build-maps --neutral "$work/obj/neutral.obj" "$work/obj/shapes" -o "$work/peer-maps-obj.exr")
echo "build-maps from 58 OBJ files (neutral + 57, 11,248 vertices each), 512²: movemap ${ours_obj} ms, numpy ${peer_obj} ms, $(echo "scale=1; $peer_obj / $ours_obj" | bc)×"
ours_build=$(best_ms "$movemap" build-maps -o "$work/maps.exr" --channels shapes)
peer_build=$(best_ms $peer build-maps assets/ict/reference.glb -o "$work/peer-maps.exr")
echo "build-maps, 57 channels, 512²: movemap ${ours_build} ms, numpy ${peer_build} ms, $(echo "scale=1; $peer_build / $ours_build" | bc)×"
for target in t11k t100k; do
  args=(--reference-anchors assets/ict/anchors.json --target "$work/$target.ply" --target-anchors "$work/$target.anchors.json")
  ours=$(best_ms "$movemap" rig --maps "$work/maps.exr" --lookup map "${args[@]}" -o "$work/$target.glb")
  theirs=$(best_ms $peer rig --maps "$work/peer-maps.exr" "${args[@]}" -o "$work/peer-$target.glb")
  vertices=$(python3 -c "import sys; sys.path.insert(0, 'scripts'); from maps_numpy import read_glb; print(len(read_glb('$work/$target.glb')[0]))")
  echo "rig $target ($vertices vertices, 57 channels): movemap ${ours} ms, numpy ${theirs} ms, $(echo "scale=1; $theirs / $ours" | bc)×"
  if [ "$target" = t11k ]; then
    echo "build-maps + rig $target: movemap $((ours_build + ours)) ms, numpy $((peer_build + theirs)) ms, $(echo "scale=1; ($peer_build + $theirs) / ($ours_build + $ours)" | bc)×"
    echo "build-maps from the OBJ files + rig $target: movemap $((ours_obj + ours)) ms, numpy $((peer_obj + theirs)) ms, $(echo "scale=1; ($peer_obj + $theirs) / ($ours_obj + $ours)" | bc)×"
  fi
done
python3 - "$work" <<'PY'
import sys
import numpy as np
sys.path.insert(0, "scripts")
from maps_numpy import read_glb
work = sys.argv[1]
theirs, _, d_theirs, names = read_glb(f"{work}/peer-t11k.glb")
ours, _, d_ours, our_names = read_glb(f"{work}/t11k.glb")
d_ours = d_ours * 1000.0  # movemap writes metres; the peer the target's mm
front = theirs[:, 2] > np.percentile(theirs[:, 2], 60)
at = {n: i for i, n in enumerate(our_names)}
rel = []
for c, name in enumerate(names):
    a, b = d_theirs[c][front], d_ours[at[name]][front]
    rms = np.sqrt((b ** 2).sum(1).mean())
    if rms > 1e-3:
        rel.append(np.sqrt(((a - b) ** 2).sum(1).mean()) / rms)
rel = np.array(rel)
print(f"same work: on the front 40 % of t11k's vertices the peer's rig differs from movemap's by a median {100 * np.median(rel):.0f} % RMS of the movement ({len(rel)} channels that move there; 90th percentile {100 * np.percentile(rel, 90):.0f} %)")
PY
