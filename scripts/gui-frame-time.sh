#!/usr/bin/env bash
# Slider drag to updated picture in a real window (issue 6's goal: ≤ 16 ms for
# a 50k-vertex target): the ICT neutral with every face split into quads
# (57,450 vertices, as benches/slider.rs) is opened in movemap-gui under Xvfb,
# xdotool drags the AU12 slider, and the app prints eframe's CPU time of every
# frame that redrew the viewport (MOVEMAP_GUI_FRAME_LOG=1).
# Needs xvfb, xauth, xdotool, Mesa GL; run from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p movemap -p movemap-gui
work=$(mktemp -d)
trap '[ -n "${KEEP:-}" ] || rm -rf "$work"' EXIT
target/release/movemap convert assets/ict/reference.glb "$work/ict.obj" >/dev/null 2>&1
python3 - "$work" <<'PY'
import json, sys
work = sys.argv[1]
v, faces = [], []
for line in open(f"{work}/ict.obj"):
    if line.startswith("v "):
        v.append([float(x) for x in line.split()[1:4]])
    elif line.startswith("f "):
        faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
mid = {}
def m(a, b):
    k = (min(a, b), max(a, b))
    if k not in mid:
        v.append([(v[a][i] + v[b][i]) / 2 for i in range(3)])
        mid[k] = len(v) - 1
    return mid[k]
quads = []
for f in faces:
    c = len(v)
    v.append([sum(v[i][k] for i in f) / len(f) for k in range(3)])
    n = len(f)
    for k in range(n):
        p, h, q = f[k - 1], f[k], f[(k + 1) % n]
        quads.append([h, m(h, q), c, m(p, h)])
with open(f"{work}/split.obj", "w") as out:
    for p in v:
        out.write("v %.6f %.6f %.6f\n" % tuple(p))
    for q in quads:
        out.write("f " + " ".join(str(i + 1) for i in q) + "\n")
anchors = json.load(open("assets/ict/anchors.json"))
project = {"format": "movemap-project", "version": 1,
           "reference": {"mesh": None, "anchors": None},
           "target": {"mesh": f"{work}/split.obj", "unit": "cm", "anchors": anchors},
           "settings": {}, "pose": {"weights": {}}}
json.dump(project, open(f"{work}/split.movemap.json", "w"))
print(f"target: {len(v)} vertices, {2 * len(quads)} triangles")
PY
export XDG_RUNTIME_DIR="$work/run" MOVEMAP_CONFIG_DIR="$work/config" MOVEMAP_GUI_FRAME_LOG=1
mkdir -m 700 "$XDG_RUNTIME_DIR"
xvfb-run -a -s "-screen 0 1400x860x24" bash -c "
  target/release/movemap-gui --view synthesis '$work/split.movemap.json' 2> '$work/frames.log' &
  pid=\$!
  sleep \${GUI_WAIT_S:-25}
  # The process's CPU time (all its threads: the app's, rayon's and the GL
  # driver's, which share this machine's cores) and frames, before and after.
  cpu() { awk '{print \$14 + \$15}' /proc/\$pid/stat; }
  frames() { grep -c 'movemap-gui frame' '$work/frames.log' || true; }
  c0=\$(cpu); n0=\$(frames)
  # The AU12 slider (Action Units, lower face) in the 1400×860 window.
  xdotool mousemove 45 446 mousedown 1
  for x in \$(seq 46 2 132) \$(seq 132 -2 46); do xdotool mousemove \$x 446; sleep 0.03; done
  xdotool mouseup 1
  sleep 1
  c1=\$(cpu); n1=\$(frames)
  echo \"\$((c1 - c0)) \$((n1 - n0)) \$(getconf CLK_TCK)\" > '$work/cpu'
  kill \$pid"
grep 'movemap-gui frame' "$work/frames.log" | awk '{print $3}' | sort -n | awk '
  { t[NR] = $1 } END {
    if (NR == 0) { print "no frames logged"; exit 1 }
    printf "frames that redrew the viewport: %d; CPU time per frame: median %.1f ms, 90th percentile %.1f ms, max %.1f ms\n",
      NR, t[int((NR + 1) / 2)], t[int(NR * 0.9 + 0.5)], t[NR] }'
# The whole process's CPU per redrawn frame of the drag: steadier than the
# frame times on a loaded machine, and it counts the software GL driver's
# threads, which the frame times leave out (they draw after the frame).
read -r ticks drag_frames hz < "$work/cpu"
if [ "$drag_frames" -gt 0 ]; then
  echo "process CPU (all threads, GL driver included) per redrawn frame of the drag: $(echo "scale=1; 1000 * $ticks / $hz / $drag_frames" | bc) ms over $drag_frames frames"
fi
