#!/usr/bin/env bash
# Plays an animation that `movemap animate --arkit` wrote from the bundled
# Live Link fixture in Blender (the `bpy` PyPI package: pip install bpy) and
# compares, at 10 of the take's frames, Blender's shape-key values with the
# file's weights and its rotation angle with the head angles' (yaw, pitch,
# roll → quaternion as `movemap_core::arkit::head_rotation`). Writes
# docs/arkit-in-blender.txt. Not part of the test suite (bpy is ~300 MB);
# three.js plays the same file in the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
work=target/check-arkit-blender
mkdir -p "$work"
cargo build --release --quiet --bin movemap
./target/release/movemap build-maps --size 256 -o "$work/maps.exr" 2>/dev/null
./target/release/movemap rig --maps "$work/maps.exr" --reference-anchors assets/ict/anchors.json \
  --target assets/makehuman/head.obj --target-anchors assets/makehuman/anchors.json \
  -o "$work/rig.glb" 2>/dev/null
./target/release/movemap animate --rig "$work/rig.glb" --arkit assets/arkit/livelink_take.csv \
  -o "$work/anim.glb" 2>/dev/null
python3 - "$work/anim.glb" <<'PY' | tee docs/arkit-in-blender.txt
import csv, json, math, subprocess, sys
rows = list(csv.DictReader(open("assets/arkit/livelink_take.csv")))
def seconds(code):
    h, m, s, f = code.split(":")
    return int(h) * 3600 + int(m) * 60 + int(s) + float(f) / 60
t0 = seconds(rows[0]["Timecode"])
picked = list(range(0, len(rows), 9))
times = [seconds(rows[i]["Timecode"]) - t0 for i in picked]
out = subprocess.run([sys.executable, "scripts/blender_sample.py", sys.argv[1], *map(str, times)],
                     capture_output=True, text=True, check=True).stdout
line = next(l for l in out.splitlines() if l.startswith("BLENDER-SAMPLES "))
played = json.loads(line[len("BLENDER-SAMPLES "):])
pairs = [("EyeBlinkLeft", "eyeBlink_L"), ("JawOpen", "jawOpen"), ("MouthSmileRight", "mouthSmile_R"),
         ("BrowInnerUp", "browInnerUp_L"), ("BrowInnerUp", "browInnerUp_R"), ("JawLeft", "jawLeft")]
worst_w, worst_r = 0.0, 0.0
for i, sample in zip(picked, played["samples"]):
    for file, key in pairs:
        worst_w = max(worst_w, abs(sample["weights"][key] - float(rows[i][file])))
    y, p, r = (math.radians(float(rows[i][n]) * 180) for n in ("HeadYaw", "HeadPitch", "HeadRoll"))
    # Angle of Ry(y) Rx(-p) Rz(-r), from its quaternion's w.
    cy, sy, cp, sp, cr, sr = math.cos(y/2), math.sin(y/2), math.cos(-p/2), math.sin(-p/2), math.cos(-r/2), math.sin(-r/2)
    # q = qy * qx * qz
    w1, x1, y1, z1 = cy * cp, cy * sp, sy * cp, -sy * sp
    w = w1 * cr - z1 * sr
    angle = math.degrees(2 * math.acos(min(1.0, abs(w))))
    worst_r = max(worst_r, abs(sample["rotation_angle_deg"] - angle))
print(f"Blender {played['blender']} (bpy), scene at {played['fps']:g} fps, glTF importer defaults")
print(f"{len(picked)} frames of assets/arkit/livelink_take.csv, {len(pairs)} shape keys each")
print(f"largest |shape key - file weight|: {worst_w:.2e}")
print(f"largest |rotation angle - head angles' rotation angle|: {worst_r:.3f} deg")
PY
