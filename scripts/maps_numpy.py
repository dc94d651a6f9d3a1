"""Peer for the maps benchmark: the same work as `build-maps --channels shapes`
(frame, z-buffer with barycentric weights at pixel centres, barycentric mix of
57 channels at 512²) as a vectorised numpy program.

Usage: python3 scripts/maps_numpy.py assets/ict/reference.glb [maps.exr]
Times the work after parsing (best of 3). With a maps.exr written by movemap
(`--channels shapes`), also checks that both give the same maps.
"""
import json
import struct
import sys
import time

import numpy as np

COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def read_glb(path):
    data = open(path, "rb").read()
    _, _, _ = struct.unpack_from("<4sII", data, 0)
    json_len, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20 : 20 + json_len])
    bin_start = 20 + json_len + 8
    blob = data[bin_start:]

    def view(index, offset, dtype, count):
        v = doc["bufferViews"][index]
        start = v.get("byteOffset", 0) + offset
        return np.frombuffer(blob, dtype=dtype, count=count, offset=start)

    def accessor(index):
        a = doc["accessors"][index]
        dtype, width, count = COMPONENT[a["componentType"]], WIDTH[a["type"]], a["count"]
        if "bufferView" in a:
            out = view(a["bufferView"], a.get("byteOffset", 0), dtype, count * width).reshape(count, width).copy()
        else:
            out = np.zeros((count, width), dtype)
        if "sparse" in a:
            s = a["sparse"]
            idx = view(s["indices"]["bufferView"], s["indices"].get("byteOffset", 0), COMPONENT[s["indices"]["componentType"]], s["count"])
            val = view(s["values"]["bufferView"], s["values"].get("byteOffset", 0), dtype, s["count"] * width)
            out[idx.astype(np.int64)] = val.reshape(-1, width)
        return out

    mesh = doc["meshes"][0]
    prim = mesh["primitives"][0]
    positions = accessor(prim["attributes"]["POSITION"])
    indices = accessor(prim["indices"]).reshape(-1, 3).astype(np.int64)
    deltas = np.stack([accessor(t["POSITION"]) for t in prim["targets"]])
    return positions, indices, deltas, mesh["extras"]["targetNames"]


def frame(positions, triangles, size=512, margin=0.05):
    used = positions[np.unique(triangles)]
    lo, hi = used[:, :2].min(0).astype(np.float64), used[:, :2].max(0).astype(np.float64)
    extent = (hi - lo).max()
    scale = size * (1 - 2 * margin) / extent
    centre = (lo + hi) / 2
    return np.array([[scale, 0, size / 2 - scale * centre[0]], [0, -scale, size / 2 + scale * centre[1]]])


def rasterize(points, triangles, size):
    p = points[triangles]  # (T, 3, 3)
    x, y, z = p[..., 0].astype(np.float64), p[..., 1].astype(np.float64), p[..., 2].astype(np.float64)
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (y[:, 1] - y[:, 0]) * (x[:, 2] - x[:, 0])
    i0 = np.clip(np.ceil(x.min(1) - 0.5), 0, None).astype(np.int64)
    i1 = np.clip(np.floor(x.max(1) - 0.5), None, size - 1).astype(np.int64)
    j0 = np.clip(np.ceil(y.min(1) - 0.5), 0, None).astype(np.int64)
    j1 = np.clip(np.floor(y.max(1) - 0.5), None, size - 1).astype(np.int64)
    nx, ny = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = np.where(np.abs(area) >= 1e-12, nx * ny, 0)
    tri = np.repeat(np.arange(len(triangles)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    pi = i0[tri] + local % nx[tri]
    pj = j0[tri] + local // nx[tri]
    cx, cy = pi + 0.5, pj + 0.5

    def edge(a, b):
        return (x[tri, b] - x[tri, a]) * (cy - y[tri, a]) - (y[tri, b] - y[tri, a]) * (cx - x[tri, a])

    w0 = edge(1, 2) / area[tri]
    w1 = edge(2, 0) / area[tri]
    w2 = 1 - w0 - w1
    inside = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
    tri, pi, pj, w0, w1, w2 = tri[inside], pi[inside], pj[inside], w0[inside], w1[inside], w2[inside]
    depth = w0 * z[tri, 0] + w1 * z[tri, 1] + w2 * z[tri, 2]
    pixel = pj * size + pi
    order = np.lexsort((tri, -depth, pixel))  # per pixel: largest depth first, then first triangle
    first = np.ones(len(order), bool)
    first[1:] = pixel[order][1:] != pixel[order][:-1]
    keep = order[first]
    return pixel[keep], tri[keep], np.stack([w0[keep], w1[keep], w2[keep]], 1).astype(np.float32)


def build(positions, triangles, deltas, size=512):
    A = frame(positions, triangles, size)
    xy1 = np.c_[positions[:, :2].astype(np.float64), np.ones(len(positions))]
    points = np.c_[(xy1 @ A.T).astype(np.float32), positions[:, 2]]
    pixel, tri, weights = rasterize(points, triangles, size)
    corners = triangles[tri]  # (P, 3)
    mixed = np.einsum("pk,cpkd->cpd", weights, deltas[:, corners, :])
    maps = np.zeros((deltas.shape[0], size * size, 3), np.float32)
    maps[:, pixel, :] = mixed
    return A, pixel, maps


def main():
    positions, triangles, deltas, names = read_glb(sys.argv[1])
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        A, pixel, maps = build(positions, triangles, deltas)
        best = min(best, time.perf_counter() - start)
    print(f"numpy_build_{len(names)}_channels: {best * 1000:.0f} ms ({len(pixel)} covered pixels, numpy {np.__version__})")
    if len(sys.argv) > 2:
        import OpenEXR

        f = OpenEXR.File(sys.argv[2])
        channels = f.channels()
        (dx0, dy0), (dx1, dy1) = f.header()["displayWindow"]
        (x0, y0), (x1, y1) = f.header()["dataWindow"]

        def full(name):
            # The data window (the face's box) placed in the frame, zero outside.
            out = np.zeros((dy1 - dy0 + 1, dx1 - dx0 + 1), np.float32)
            out[y0 - dy0 : y1 - dy0 + 1, x0 - dx0 : x1 - dx0 + 1] = channels[name].pixels
            return out.reshape(-1)

        worst = 0.0
        for c, name in enumerate(names):
            ours = np.stack([full(f"{name}.{a}") for a in "XYZ"], 1)
            scale = max(float(np.abs(ours).max()), 1e-12)
            worst = max(worst, float(np.abs(ours - maps[c]).max()) / scale)
        mask = full("mask")
        print(f"same maps as movemap: coverage {int(mask.sum())} vs {len(pixel)} pixels, worst relative difference {worst:.2e}")


if __name__ == "__main__":
    main()
