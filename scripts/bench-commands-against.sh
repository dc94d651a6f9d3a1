#!/usr/bin/env bash
# Whole commands of this checkout beside another movemap binary (an earlier
# commit's, built with CARGO_TARGET_DIR elsewhere), in one run, the two
# alternated, best of 3 wall-clock runs each: build-maps (57 and 86
# channels, each binary its own file), rig of the 11k and 100k targets with
# the 57 shape channels (map lookup, then the default registered lookup),
# rig of scripts/bench-character.sh's character, and the demo; peak memory of
# build-maps. Usage: scripts/bench-commands-against.sh OTHER_MOVEMAP LABEL [OUT.txt]
# (LABEL names the other binary in the output, e.g. its commit).
set -euo pipefail
cd "$(dirname "$0")/.."
other=$(realpath "$1")
label=$2
out=${3:-docs/benchmarks/commands-against.txt}
mkdir -p "$(dirname "$out")"
exec > >(tee "$out") 2>&1
echo "# $(date -u +%F) $(git rev-parse --short HEAD) (this) against $label (other), $(nproc) cores"
cargo build --release --quiet --bin movemap
cargo build --release --quiet -p movemap-io --example large_target
work=target/bench-against
mkdir -p "$work"
./target/release/examples/large_target "$work/t11k.ply" 1 >/dev/null
./target/release/examples/large_target "$work/t100k.ply" 3 >/dev/null
this=./target/release/movemap

# One timed run: wall milliseconds.
run_ms() {
  local start end
  start=$(date +%s%N)
  "$@" >/dev/null 2>&1
  end=$(date +%s%N)
  echo $(((end - start) / 1000000))
}

# Best of 3 for both binaries, alternated: `compare LABEL ARGS...` where
# ARGS may hold @ for the binary's own work folder name (this / other).
compare() {
  local label=$1
  shift
  local best_this=999999 best_other=999999
  for _ in 1 2 3; do
    for who in this other; do
      local bin=$this
      [ "$who" = other ] && bin=$other
      local args=("${@//@/$who}")
      local ms
      ms=$(run_ms "$bin" "${args[@]}")
      if [ "$who" = this ]; then ((ms < best_this)) && best_this=$ms; else ((ms < best_other)) && best_other=$ms; fi
    done
  done
  echo "$label: this ${best_this} ms, other ${best_other} ms"
}

for channels in shapes both; do
  compare "build-maps --channels $channels" build-maps -o "$work/@-$channels.exr" --channels "$channels"
  for who in this other; do
    bin=$this
    [ "$who" = other ] && bin=$other
    rss=$( { /usr/bin/time -f "%M" "$bin" build-maps -o "$work/$who-$channels.exr" --channels "$channels" 2>&1 >/dev/null; } | tail -1)
    echo "  $who: peak RSS $((rss / 1024)) MB, file $(($(stat -c %s "$work/$who-$channels.exr") / 1000000)) MB"
  done
done
for target in t11k t100k; do
  compare "rig $target, 57 channels, map lookup" rig --maps "$work/@-shapes.exr" \
    --reference-anchors assets/ict/anchors.json --lookup map --target "$work/$target.ply" \
    --target-anchors "$work/$target.anchors.json" -o "$work/@-$target.glb"
done
for target in t11k t100k; do
  compare "rig $target, 57 channels, registered lookup (the default)" rig --maps "$work/@-shapes.exr" \
    --reference-anchors assets/ict/anchors.json --target "$work/$target.ply" \
    --target-anchors "$work/$target.anchors.json" -o "$work/@-$target.glb"
done
python3 scripts/subdivide_glb.py assets/character/character.glb "$work/character55k.glb" >/dev/null
compare "rig the 55k-vertex character (scripts/bench-character.sh's), registered lookup (the default)" \
  rig --maps "$work/@-both.exr" --reference-anchors assets/ict/anchors.json \
  --target "$work/character55k.glb" --target-anchors assets/character/anchors.json \
  --names arkit -o "$work/@-character.glb"
compare "demo" demo --out "$work/@-demo"
