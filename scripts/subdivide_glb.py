#!/usr/bin/env python3
"""Splits every triangle of one mesh of a GLB into four (edge midpoints), for benchmarks.

Usage: python3 scripts/subdivide_glb.py IN.glb OUT.glb [MESH_NAME]   (default mesh: Body)

The mesh's first primitive gets the new vertices: POSITION, NORMAL (renormalised) and
TEXCOORD_0 at the midpoints, JOINTS_0/WEIGHTS_0 of the edge's first vertex; its indices
become 32-bit. Everything else of the document is kept; the new data is appended to the
BIN chunk. Needs numpy. `scripts/bench-character.sh` makes its 55k-vertex character so.
"""
import json
import struct
import sys

import numpy as np

TYPES = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def main():
    src, dst = sys.argv[1], sys.argv[2]
    mesh_name = sys.argv[3] if len(sys.argv) > 3 else "Body"
    data = open(src, "rb").read()
    json_len = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20:20 + json_len])
    bin_ = bytearray(data[20 + json_len + 8:])

    def read(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        width = WIDTH[a["type"]]
        offset = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        return np.frombuffer(bin_, dtype=TYPES[a["componentType"]], count=a["count"] * width,
                             offset=offset).reshape(a["count"], width).copy()

    def append(array, component, kind, bounds=False):
        while len(bin_) % 4:
            bin_.append(0)
        raw = np.ascontiguousarray(array).tobytes()
        doc["bufferViews"].append({"buffer": 0, "byteOffset": len(bin_), "byteLength": len(raw)})
        bin_.extend(raw)
        accessor = {"bufferView": len(doc["bufferViews"]) - 1, "componentType": component,
                    "count": int(array.shape[0]), "type": kind}
        if bounds:
            accessor["min"] = [float(x) for x in array.min(axis=0)]
            accessor["max"] = [float(x) for x in array.max(axis=0)]
        doc["accessors"].append(accessor)
        return len(doc["accessors"]) - 1

    mesh = next(m for m in doc["meshes"] if m.get("name") == mesh_name)
    primitive = mesh["primitives"][0]
    attributes = primitive["attributes"]
    tris = read(primitive["indices"]).reshape(-1, 3).astype(np.int64)
    n = read(attributes["POSITION"]).shape[0]
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    mid = n + inverse.reshape(3, -1).T  # per triangle: midpoints of (01, 12, 20)
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    ab, bc, ca = mid[:, 0], mid[:, 1], mid[:, 2]
    new_tris = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                               np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)])
    for name in list(attributes):
        values = read(attributes[name])
        a_ = doc["accessors"][attributes[name]]
        if name in ("POSITION", "NORMAL", "TEXCOORD_0"):
            midpoints = 0.5 * (values[unique[:, 0]].astype(np.float64) + values[unique[:, 1]])
            if name == "NORMAL":
                midpoints /= np.maximum(np.linalg.norm(midpoints, axis=1, keepdims=True), 1e-12)
            out = np.concatenate([values, midpoints.astype(values.dtype)])
        else:
            out = np.concatenate([values, values[unique[:, 0]]])
        attributes[name] = append(out, a_["componentType"], a_["type"], bounds=(name == "POSITION"))
    primitive["indices"] = append(new_tris.reshape(-1).astype(np.uint32), 5125, "SCALAR")
    while len(bin_) % 4:
        bin_.append(0)
    doc["buffers"][0]["byteLength"] = len(bin_)
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(bin_), 0x004E4942) + bytes(bin_)
    with open(dst, "wb") as f:
        f.write(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    print(f"{dst}: {mesh_name} {n} → {n + len(unique)} vertices, {len(tris)} → {len(new_tris)} triangles")


if __name__ == "__main__":
    main()
