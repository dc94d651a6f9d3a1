#!/usr/bin/env python3
"""Writes the ARKit-weight fixtures in assets/arkit/ (made here from the
published formats; no third-party take is in them), or with --take N a Live
Link Face CSV of N frames at 60 fps for benches:

    make-arkit-fixtures.py                # the committed fixtures
    make-arkit-fixtures.py --take 36000 OUT.csv

Every weight is a function of time (see `weight`), so a test can check a
reader against it exactly: shape k at frame time t is
0.5 + 0.5 sin(2 pi (0.5 + 0.05 k) t + k), rounded to 4 decimals."""
import json
import math
import sys
from pathlib import Path

# ARKit's 52 in Live Link Face's order.
SHAPES = """EyeBlinkLeft EyeLookDownLeft EyeLookInLeft EyeLookOutLeft EyeLookUpLeft
EyeSquintLeft EyeWideLeft EyeBlinkRight EyeLookDownRight EyeLookInRight
EyeLookOutRight EyeLookUpRight EyeSquintRight EyeWideRight JawForward JawLeft
JawRight JawOpen MouthClose MouthFunnel MouthPucker MouthLeft MouthRight
MouthSmileLeft MouthSmileRight MouthFrownLeft MouthFrownRight MouthDimpleLeft
MouthDimpleRight MouthStretchLeft MouthStretchRight MouthRollLower
MouthRollUpper MouthShrugLower MouthShrugUpper MouthPressLeft MouthPressRight
MouthLowerDownLeft MouthLowerDownRight MouthUpperUpLeft MouthUpperUpRight
BrowDownLeft BrowDownRight BrowInnerUp BrowOuterUpLeft BrowOuterUpRight
CheekPuff CheekSquintLeft CheekSquintRight NoseSneerLeft NoseSneerRight
TongueOut""".split()
ANGLES = ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch",
          "LeftEyeRoll", "RightEyeYaw", "RightEyePitch", "RightEyeRoll"]
assert len(SHAPES) == 52


def weight(k, t):
    return round(0.5 + 0.5 * math.sin(2 * math.pi * (0.5 + 0.05 * k) * t + k), 4)


def angle(k, t):
    # Live Link's -1..1 for -180..180 degrees: up to 0.1 (18 degrees).
    return round(0.1 * math.sin(2 * math.pi * 0.25 * t + k), 4)


def lower_camel(name):
    return name[0].lower() + name[1:]


def live_link(frames, fps=60):
    rows = ["Timecode,BlendShapeCount," + ",".join(SHAPES + ANGLES)]
    for i in range(frames):
        t = i / fps
        s, f = divmod(i, fps)
        h, rest = divmod(s, 3600)
        m, s = divmod(rest, 60)
        # Live Link writes a fractional frame.
        code = f"{h:02d}:{m:02d}:{s:02d}:{f:02d}.{(i * 7) % 1000:03d}"
        values = [weight(k, t) for k in range(52)] + [angle(k, t) for k in range(9)]
        rows.append(f"{code},61," + ",".join(f"{v:g}" for v in values))
    return "\n".join(rows) + "\n"


def main():
    if len(sys.argv) == 4 and sys.argv[1] == "--take":
        Path(sys.argv[3]).write_text(live_link(int(sys.argv[2])))
        return
    out = Path(__file__).resolve().parent.parent / "assets" / "arkit"
    out.mkdir(exist_ok=True)
    # Live Link: 1.5 s at 60 fps (frame numbers show the rate).
    (out / "livelink_take.csv").write_text(live_link(90))
    # MediaPipe blendshapes as CSV: _neutral first, no tongueOut, lowerCamel,
    # ms timestamps at 30 fps; rows 3 and 4 swapped, a NaN and an empty cell.
    names = ["_neutral"] + [lower_camel(n) for n in SHAPES[:-1]]
    rows = []
    for i in range(30):
        t_ms = round(i * 1000 / 30, 3)
        values = [0.0] + [weight(k, t_ms / 1000) for k in range(51)]
        cells = [f"{t_ms:g}"] + [f"{v:g}" for v in values]
        if i == 5:
            cells[1 + 1 + 17] = "NaN"  # jawOpen
        if i == 6:
            cells[1 + 1 + 0] = ""  # eyeBlinkLeft
        rows.append(",".join(cells))
    rows[3], rows[4] = rows[4], rows[3]
    (out / "mediapipe_blendshapes.csv").write_text(
        "timestamp_ms," + ",".join(names) + "\n" + "\n".join(rows) + "\n")
    # MediaPipe as JSON records: face_blendshapes (a list of faces, each a list
    # of categories); frame 10 found no face.
    records = []
    for i in range(20):
        t_ms = round(i * 1000 / 30, 3)
        faces = [] if i == 10 else [[
            {"index": j, "score": 0.0 if j == 0 else weight(j - 1, t_ms / 1000),
             "category_name": n, "display_name": ""}
            for j, n in enumerate(names)]]
        records.append({"timestamp_ms": t_ms, "face_blendshapes": faces})
    (out / "mediapipe_blendshapes.json").write_text(json.dumps(records, indent=1) + "\n")
    # 0-100, ICT spelling, a column missing at the end of one row, an extra column.
    ict = ["eyeBlink_L", "eyeBlink_R", "jawOpen", "mouthSmile_L", "mouthSmile_R", "browInnerUp_L"]
    rows = ["frame," + ",".join(ict) + ",comment"]
    for i in range(10):
        values = [f"{100 * weight(k, i / 30):.2f}" for k in range(len(ict))]
        if i == 4:
            values = values[:-1]
            rows.append(f"{i}," + ",".join(values))
        else:
            rows.append(f"{i}," + ",".join(values) + ",ok")
    (out / "percent_ict_names.csv").write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
