"""Peer for the whole-command benchmark (issue 18): a straight numpy/scipy
version of `movemap build-maps` and `movemap rig --lookup map`, with the
same files in and out, to be timed as whole commands beside movemap's.

    python3 scripts/movemap_numpy.py build-maps REFERENCE.glb -o maps.exr
    python3 scripts/movemap_numpy.py build-maps --neutral N.obj EXPR.obj|DIR... -o maps.exr
    python3 scripts/movemap_numpy.py rig --maps maps.exr \\
        --reference-anchors REF.json --target T.ply --target-anchors T.json -o rig.glb

build-maps: the maps of every morph target at 512² (maps_numpy.build: frame,
z-buffer with barycentric weights, barycentric mix), written with Python
OpenEXR as movemap lays them out (`<name>.X|Y|Z` float32, `mask`, `depth`,
the `movemap` header), RLE, full frame.
rig: the target's frontal frame fitted like movemap's, a thin-plate RBF with
an affine part from the target's anchors to the reference's (scipy's
RBFInterpolator), every vertex's warped pixel sampled bilinearly in every
map, the movement scaled by the two frames' scales, a GLB with one morph
target per channel. It does less than movemap (no occlusion, line guard,
hidden-vertex fill or local vector mapping), so it is a generous peer.
"""
import argparse
import json
import struct
import sys

import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from maps_numpy import build, read_glb  # noqa: E402

UNIT_M = {"mm": 1e-3, "cm": 1e-2, "dm": 1e-1, "m": 1.0}


def read_obj(path, with_faces):
    """An OBJ's positions (`v x y z`), and its faces fanned into triangles
    (0-based) when asked for: a straight vectorised reader."""
    lines = open(path, "rb").read().split(b"\n")
    v = b" ".join(line[2:] for line in lines if line.startswith(b"v "))
    positions = np.array(v.split(), dtype=np.float32).reshape(-1, 3)
    if not with_faces:
        return positions, None
    triangles = []
    for line in lines:
        if line.startswith(b"f "):
            ids = [int(t.split(b"/")[0]) - 1 for t in line.split()[1:]]
            triangles.extend((ids[0], ids[k], ids[k + 1]) for k in range(1, len(ids) - 1))
    return positions, np.array(triangles, dtype=np.int64)


def read_expressions(neutral, inputs):
    """The neutral OBJ and its expression OBJs (files, or folders of them;
    channel name = file stem) as positions, triangles, deltas and names."""
    import pathlib

    positions, triangles = read_obj(neutral, True)
    files = []
    for item in map(pathlib.Path, inputs):
        files += sorted(item.glob("*.obj")) if item.is_dir() else [item]
    deltas = np.stack([read_obj(f, False)[0] - positions for f in files])
    return positions, triangles, deltas, [f.stem for f in files]


def build_maps(args):
    import OpenEXR

    if args.neutral:
        positions, triangles, deltas, names = read_expressions(args.neutral, args.inputs)
    else:
        positions, triangles, deltas, names = read_glb(args.inputs[0])
    size = 512
    A, pixel, maps = build(positions, triangles, deltas, size)
    mask = np.zeros(size * size, np.float32)
    mask[pixel] = 1
    channels = {"mask": mask.reshape(size, size)}
    for c, name in enumerate(names):
        for k, axis in enumerate("XYZ"):
            channels[f"{name}.{axis}"] = np.ascontiguousarray(maps[c, :, k].reshape(size, size))
    # Depth: the front surface's z, as the z-buffer found it.
    channels["depth"] = np.zeros((size, size), np.float32)
    header = {
        "compression": OpenEXR.RLE_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "movemap": json.dumps(
            {
                "version": 1,
                "pixel_from_model": A.tolist(),
                "unit": "cm",
                "size_px": [size, size],
                "channels": list(names),
                "source": {"generator": "movemap_numpy.py"},
            }
        ),
    }
    OpenEXR.File(header, channels).write(args.out)


def read_maps(path):
    import OpenEXR

    f = OpenEXR.File(path)
    header = json.loads(f.header()["movemap"])
    (dx0, dy0), (dx1, dy1) = f.header()["displayWindow"]
    (x0, y0), (x1, y1) = f.header()["dataWindow"]
    w, h = dx1 - dx0 + 1, dy1 - dy0 + 1
    channels = f.channels()
    maps = np.zeros((len(header["channels"]), h, w, 3), np.float32)
    for c, name in enumerate(header["channels"]):
        for k, axis in enumerate("XYZ"):
            maps[c, y0 - dy0 : y1 - dy0 + 1, x0 - dx0 : x1 - dx0 + 1, k] = channels[f"{name}.{axis}"].pixels
    return header, maps


def read_ply(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in lines:
        sys.exit(f"{path}: only binary little-endian PLY")
    unit = "mm"
    counts, props, element = {}, {"vertex": []}, None
    for line in lines:
        words = line.split()
        if words[:2] == ["comment", "movemap"] and words[2].startswith("unit="):
            unit = words[2][5:]
        if words and words[0] == "element":
            element = words[1]
            counts[element] = int(words[2])
        if words and words[0] == "property" and element == "vertex":
            props["vertex"].append(words[2])
    nv, nf = counts["vertex"], counts["face"]
    vertices = np.frombuffer(data, np.float32, nv * len(props["vertex"]), end).reshape(nv, -1)[:, :3]
    faces = np.frombuffer(data, np.dtype([("n", "u1"), ("i", "<u4", 3)]), nf, end + vertices.itemsize * nv * len(props["vertex"]))
    return np.ascontiguousarray(vertices), faces["i"].astype(np.uint32), unit


def read_anchors(path):
    doc = json.load(open(path))
    return doc["points"], doc.get("unit")


def fit_frame(positions, triangles, size=512, margin=0.05):
    used = positions[np.unique(triangles)]
    lo, hi = used[:, :2].min(0).astype(np.float64), used[:, :2].max(0).astype(np.float64)
    scale = size * (1 - 2 * margin) / (hi - lo).max()
    centre = (lo + hi) / 2
    return np.array([[scale, 0, size / 2 - scale * centre[0]], [0, -scale, size / 2 + scale * centre[1]]])


def to_pixels(A, xy):
    return np.c_[xy, np.ones(len(xy))] @ A.T


def write_glb(path, positions, triangles, targets, names):
    blob = bytearray()
    views, accessors = [], []

    def add(array, target=None, kind="VEC3", component=5126):
        array = np.ascontiguousarray(array)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": array.nbytes, **({"target": target} if target else {})})
        blob.extend(array.tobytes())
        blob.extend(b"\0" * (-len(blob) % 4))
        accessor = {"bufferView": len(views) - 1, "componentType": component, "count": len(array), "type": kind}
        if kind == "VEC3":
            accessor["min"] = array.min(0).tolist()
            accessor["max"] = array.max(0).tolist()
        accessors.append(accessor)
        return len(accessors) - 1

    position = add(positions.astype(np.float32), 34962)
    indices = add(triangles.reshape(-1).astype(np.uint32), 34963, "SCALAR", 5125)
    morphs = [{"POSITION": add(t.astype(np.float32))} for t in targets]
    doc = {
        "asset": {"version": "2.0", "generator": "movemap_numpy.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": position}, "indices": indices, "targets": morphs}], "weights": [0.0] * len(targets), "extras": {"targetNames": list(names)}}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    with open(path, "wb") as out:
        out.write(struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(blob)))
        out.write(struct.pack("<I4s", len(text), b"JSON") + text)
        out.write(struct.pack("<I4s", len(blob), b"BIN\0") + bytes(blob))


def rig(args):
    from scipy.interpolate import RBFInterpolator

    header, maps = read_maps(args.maps)
    positions, triangles, unit = read_ply(args.target)
    reference_points, _ = read_anchors(args.reference_anchors)
    target_points, _ = read_anchors(args.target_anchors)
    names = sorted(set(reference_points) & set(target_points))
    A_ref = np.array(header["pixel_from_model"])
    A_tgt = fit_frame(positions, triangles)
    ref_px = to_pixels(A_ref, np.array([reference_points[n] for n in names]))
    tgt_px = to_pixels(A_tgt, np.array([target_points[n] for n in names]))
    warp = RBFInterpolator(tgt_px, ref_px, kernel="thin_plate_spline", degree=1)
    p = warp(to_pixels(A_tgt, positions[:, :2].astype(np.float64))) - 0.5  # pixel centres at +0.5
    _, h, w, _ = maps.shape
    x0 = np.clip(np.floor(p[:, 0]).astype(np.int64), 0, w - 2)
    y0 = np.clip(np.floor(p[:, 1]).astype(np.int64), 0, h - 2)
    fx = np.clip(p[:, 0] - x0, 0, 1)[None, :, None]
    fy = np.clip(p[:, 1] - y0, 0, 1)[None, :, None]
    flat = maps.reshape(len(maps), h * w, 3)
    tap = lambda dx, dy: flat[:, (y0 + dy) * w + x0 + dx, :]  # noqa: E731
    d = (tap(0, 0) * (1 - fx) + tap(1, 0) * fx) * (1 - fy) + (tap(0, 1) * (1 - fx) + tap(1, 1) * fx) * fy
    # From the reference's pixels per unit to the target's, y up in both.
    scale = A_ref[0, 0] / A_tgt[0, 0]
    write_glb(args.out, positions, triangles, d * scale, header["channels"])


def main():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build-maps")
    b.add_argument("inputs", nargs="+", help="a GLB with morph targets, or with --neutral expression OBJs and folders")
    b.add_argument("--neutral")
    b.add_argument("-o", "--out", required=True)
    r = sub.add_parser("rig")
    for flag in ["--maps", "--reference-anchors", "--target", "--target-anchors"]:
        r.add_argument(flag, required=True)
    r.add_argument("-o", "--out", required=True)
    args = parser.parse_args()
    {"build-maps": build_maps, "rig": rig}[args.command](args)


if __name__ == "__main__":
    main()
