#!/usr/bin/env python3
"""Regenerates assets/makehuman/{head.obj, landmarks68.template.json}.

Development tool, not needed by the demo or the tests (they use the committed files).
Needs numpy, scipy and the shared data folder beside the project (../shared/data):
the MakeHuman base mesh (CC0) and the ICT-FaceKit neutral with its 68 landmark ids (MIT).

1. head.obj: the faces of group `body` whose vertices all lie above the shoulders
   (y > 5.85 dm), vertex and face order kept, UVs kept, unit dm; groups `face` (the face
   mask, cut like the reference's face region) and `head_neck`.
2. The 68 iBUG landmarks, measured on the head's frontal depth buffer (512 px, the frame
   `movemap render` uses: the mesh's x, y box, square, centred):
   - eyes 36-47: the eye openings (pixels at least 0.12 dm deeper than the skin around
     them); corners are their extreme columns, the lids are read at 1/3 and 2/3 of the width;
   - mouth corners 48, 54, 60, 64 and inner lips 61-63, 65-67: the lip slit (>= 0.08 dm
     deep), the inner points one pixel above and below it at 1/4, 1/2, 3/4;
   - nose tip 30: the frontmost vertex of the nose;
   - the rest (jaw, brows, nose bridge and base, outer lips): the ICT-FaceKit landmarks
     carried over by a thin-plate spline fitted on the points above.
   Jaw points that land outside the silhouette move inward onto it.
   Each landmark becomes the visible triangle under it with barycentric weights, so the
   template reproduces the measured position exactly.
"""
import json
import os
import sys

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.interpolate import RBFInterpolator

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "..", "shared", "data")
OUT = os.path.join(ROOT, "assets", "makehuman")
SIZE = 512
NECK_CUT_DM = 5.85
MARGIN = 0.05  # as `movemap render`


def read_obj(path):
    v, vt, faces, group = [], [], [], None
    with open(path) as f:
        for line in f:
            s = line.split()
            if not s:
                continue
            if s[0] == "v":
                v.append([float(x) for x in s[1:4]])
            elif s[0] == "vt":
                vt.append([float(x) for x in s[1:3]])
            elif s[0] == "g":
                group = s[1]
            elif s[0] == "f":
                corners = []
                for c in s[1:]:
                    parts = (c.split("/") + ["", ""])[:2]
                    corners.append(tuple(int(p) - 1 if p else -1 for p in parts))
                faces.append((group, corners))
    return np.array(v), np.array(vt), faces


def write_head(group_of_face=None):
    v, vt, faces = read_obj(os.path.join(DATA, "makehuman", "base.obj"))
    keep = [c for g, c in faces if g == "body" and all(v[i][1] > NECK_CUT_DM for i, _ in c)]
    vids = sorted({i for c in keep for i, _ in c})
    vmap = {i: k for k, i in enumerate(vids)}
    tids = sorted({t for c in keep for _, t in c})
    tmap = {t: k for k, t in enumerate(tids)}
    lines = [
        "# MakeHuman base mesh (hm08, makehumancommunity/makehuman data/3dobjs/base.obj), CC0 1.0:",
        f"# the faces of group body above y = {NECK_CUT_DM} dm (head and neck), vertex order kept.",
        "# Made by scripts/make_makehuman_assets.py.",
        "# movemap: unit=dm",
    ]
    lines += ["v %.4f %.4f %.4f" % tuple(v[i]) for i in vids]
    lines += ["vt %.6f %.6f" % tuple(vt[t]) for t in tids]
    current = None
    for n, c in enumerate(keep):
        group = group_of_face(n) if group_of_face else "head"
        if group != current:
            lines.append(f"g {group}")
            current = group
        lines.append("f " + " ".join("%d/%d" % (vmap[i] + 1, tmap[t] + 1) for i, t in c))
    with open(os.path.join(OUT, "head.obj"), "w") as f:
        f.write("\n".join(lines) + "\n")
    # Read back what was written (4-decimal coordinates) so the template matches the file.
    hv, _, hf = read_obj(os.path.join(OUT, "head.obj"))
    return hv, [[i for i, _ in c] for _, c in hf]


def frame(v):
    lo, hi = v[:, :2].min(0), v[:, :2].max(0)
    scale = SIZE * (1.0 - 2 * MARGIN) / (hi - lo).max()
    centre = (lo + hi) / 2
    return scale, centre


def zbuffer(v, faces, scale, centre):
    px = (v[:, 0] - centre[0]) * scale + SIZE / 2
    py = -(v[:, 1] - centre[1]) * scale + SIZE / 2
    depth = np.full((SIZE, SIZE), -np.inf)
    tri_at = np.full((SIZE, SIZE), -1)
    tris = [(f[0], f[i], f[i + 1]) for f in faces for i in range(1, len(f) - 1)]
    for t, (a, b, c) in enumerate(tris):
        xs, ys = px[[a, b, c]], py[[a, b, c]]
        x0, x1 = max(int(xs.min()), 0), min(int(np.ceil(xs.max())), SIZE - 1)
        y0, y1 = max(int(ys.min()), 0), min(int(np.ceil(ys.max())), SIZE - 1)
        d = (ys[1] - ys[2]) * (xs[0] - xs[2]) + (xs[2] - xs[1]) * (ys[0] - ys[2])
        if x1 < x0 or y1 < y0 or abs(d) < 1e-12:
            continue
        gx, gy = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
        l0 = ((ys[1] - ys[2]) * (gx - xs[2]) + (xs[2] - xs[1]) * (gy - ys[2])) / d
        l1 = ((ys[2] - ys[0]) * (gx - xs[2]) + (xs[0] - xs[2]) * (gy - ys[2])) / d
        l2 = 1 - l0 - l1
        z = l0 * v[a, 2] + l1 * v[b, 2] + l2 * v[c, 2]
        inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        sub, st = depth[y0:y1 + 1, x0:x1 + 1], tri_at[y0:y1 + 1, x0:x1 + 1]
        upd = inside & (z > sub)
        sub[upd], st[upd] = z[upd], t
    return depth, tri_at, tris, px, py


def measured_landmarks(v, depth, px, py):
    covered = np.isfinite(depth)
    k = 9
    padded = np.pad(np.where(covered, depth, -10.0), k)
    skin = sliding_window_view(padded, (2 * k + 1, 2 * k + 1)).max(axis=(2, 3))
    deficit = np.where(covered, skin - depth, 0.0)

    def region(box, threshold):
        x0, x1, y0, y1 = box
        ys, xs = np.nonzero(deficit[y0:y1, x0:x1] > threshold)
        if len(xs) == 0:
            sys.exit(f"no opening found in box {box}")
        return xs + x0 + 0.5, ys + y0 + 0.5

    lm = {}

    def eye(first, box):
        xs, ys = region(box, 0.12)
        left, right = xs.min(), xs.max()
        cl = (left, ys[xs == left].mean())
        cr = (right, ys[xs == right].mean())

        def lids(x):
            sel = np.abs(xs - x) < 0.6
            return ys[sel].min() - 0.5, ys[sel].max() + 0.5

        a, b = left + (right - left) / 3, left + 2 * (right - left) / 3
        (ta, ba), (tb, bb) = lids(a), lids(b)
        # iBUG order: image-left corner, upper lid left to right, right corner, lower lid right to left.
        for k2, p in enumerate([cl, (a, ta), (b, tb), cr, (b, bb), (a, ba)]):
            lm[first + k2] = p

    eye(36, (150, 240, 220, 260))
    eye(42, (272, 362, 220, 260))
    xs, ys = region((190, 322, 340, 370), 0.08)
    c0 = (xs.min(), ys[xs == xs.min()].mean())
    c1 = (xs.max(), ys[xs == xs.max()].mean())
    lm[48] = lm[60] = c0
    lm[54] = lm[64] = c1
    for i, t in zip((61, 62, 63), (0.25, 0.5, 0.75)):
        x = c0[0] + (c1[0] - c0[0]) * t
        lm[i] = (x, ys[np.abs(xs - x) < 0.6].min() - 1.0)
    for i, t in zip((65, 66, 67), (0.75, 0.5, 0.25)):
        x = c0[0] + (c1[0] - c0[0]) * t
        lm[i] = (x, ys[np.abs(xs - x) < 0.6].max() + 1.0)
    nose = (np.abs(px - SIZE / 2) < 40) & (py > 250) & (py < 330)
    tip = int(np.argmax(np.where(nose, v[:, 2], -np.inf)))
    lm[30] = (px[tip], py[tip])
    return lm


def main():
    v, faces = write_head()
    scale, centre = frame(v)
    depth, tri_at, tris, px, py = zbuffer(v, faces, scale, centre)
    lm = measured_landmarks(v, depth, px, py)

    ict_v, _, _ = read_obj(os.path.join(DATA, "ict", "FaceXModel", "generic_neutral_mesh.obj"))
    with open(os.path.join(DATA, "ict", "ict_landmarks68.json")) as f:
        ict_ids = json.load(f)["multipie68"]
    ict2 = ict_v[ict_ids][:, :2]
    known = sorted(lm)
    tps = RBFInterpolator(
        ict2[known], np.array([lm[k] for k in known]), kernel="thin_plate_spline", smoothing=1.0
    )
    carried = tps(ict2)

    points = {}
    for k in range(68):
        x, y = lm.get(k, tuple(carried[k]))
        t = tri_at[int(y), int(x)]
        # Jaw points carried over from a wider face can land just outside the
        # silhouette: move them toward the middle onto the skin.
        steps = 0
        while t < 0 and k <= 16 and steps < 40:
            x += 1.0 if x < SIZE / 2 else -1.0
            steps += 1
            t = tri_at[int(y), int(x)]
        if t >= 0 and steps:
            x += 1.0 if x < SIZE / 2 else -1.0
            t = tri_at[int(y), int(x)]
        if t < 0:
            sys.exit(f"landmark {k} at pixel ({x:.1f}, {y:.1f}) is off the mesh")
        a, b, c = tris[t]
        xs, ys = px[[a, b, c]], py[[a, b, c]]
        d = (ys[1] - ys[2]) * (xs[0] - xs[2]) + (xs[2] - xs[1]) * (ys[0] - ys[2])
        l0 = ((ys[1] - ys[2]) * (x - xs[2]) + (xs[2] - xs[1]) * (y - ys[2])) / d
        l1 = ((ys[2] - ys[0]) * (x - xs[2]) + (xs[0] - xs[2]) * (y - ys[2])) / d
        w = [round(float(l0), 6), round(float(l1), 6)]
        w.append(round(1.0 - w[0] - w[1], 6))
        points[f"lm.{k:02}"] = {"triangle": [int(a), int(b), int(c)], "weights": w}
    template = {
        "format": "movemap-anchor-template",
        "version": 1,
        "topology": {
            "name": f"MakeHuman hm08 head and neck (assets/makehuman/head.obj, {len(v)} vertices)",
            "vertex_count": len(v),
        },
        "source": "measured on the frontal depth buffer and carried over from ICT-FaceKit's 68 "
        "landmarks by scripts/make_makehuman_assets.py",
        "points": points,
    }
    with open(os.path.join(OUT, "landmarks68.template.json"), "w") as f:
        json.dump(template, f, indent=1)
        f.write("\n")

    # Groups like the reference's: `face` is the face mask (in front of a plane through
    # the front of the ears at eye level and the forehead at 0.81 eye-to-chin spans above
    # the eyes, ICT-FaceKit's face region measured the same way), `head_neck` the rest.
    def at(k):
        p = points[f"lm.{k:02}"]
        return sum(w * v[i] for i, w in zip(p["triangle"], p["weights"]))

    eye_y = np.mean([at(k)[1] for k in range(36, 48)])
    span = eye_y - at(8)[1]
    tip_z = at(30)[2]

    def group_of_face(n):
        centre = v[faces[n]].mean(0)
        y_rel, z_rel = (centre[1] - eye_y) / span, (centre[2] - tip_z) / span
        front = z_rel > -1.285 + 1.14 * max(y_rel, 0.0)
        return "face" if front and y_rel > -1.15 else "head_neck"

    write_head(group_of_face)
    print(f"wrote head.obj ({len(v)} vertices, {len(faces)} faces) and 68 landmarks")


if __name__ == "__main__":
    main()
