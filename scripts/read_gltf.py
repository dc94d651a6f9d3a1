#!/usr/bin/env python3
"""An independent glTF reader (pygltflib + numpy) for the tests: prints, as JSON,
the morph target names and counts of a GLB's first mesh and its animations'
key times and weights (or, for a rotation or translation channel, values). Usage: read_gltf.py FILE.glb"""
import json
import sys

import numpy as np
import pygltflib

COMPONENTS = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def accessor(gltf, blob, index):
    a = gltf.accessors[index]
    dtype = COMPONENTS[a.componentType]
    width = WIDTH[a.type]
    if a.bufferView is None:
        values = np.zeros((a.count, width), dtype)
    else:
        view = gltf.bufferViews[a.bufferView]
        start = (view.byteOffset or 0) + (a.byteOffset or 0)
        values = np.frombuffer(blob, dtype, a.count * width, start).reshape(a.count, width).copy()
    if a.sparse is not None:
        s = a.sparse
        iv = gltf.bufferViews[s.indices.bufferView]
        vv = gltf.bufferViews[s.values.bufferView]
        idx = np.frombuffer(blob, COMPONENTS[s.indices.componentType], s.count,
                            (iv.byteOffset or 0) + (s.indices.byteOffset or 0))
        val = np.frombuffer(blob, dtype, s.count * width,
                            (vv.byteOffset or 0) + (s.values.byteOffset or 0)).reshape(s.count, width)
        values[idx] = val
    return values


def main():
    gltf = pygltflib.GLTF2().load(sys.argv[1])
    blob = gltf.binary_blob()
    mesh = gltf.meshes[0]
    prim = mesh.primitives[0]
    positions = accessor(gltf, blob, prim.attributes.POSITION)
    targets = prim.targets or []
    moved = [int((np.abs(accessor(gltf, blob, t["POSITION"])).sum(1) > 0).sum()) for t in targets]
    out = {
        "vertices": int(positions.shape[0]),
        "target_names": (mesh.extras or {}).get("targetNames", []),
        "targets": len(targets),
        "moved_per_target": moved,
        "animations": [],
    }
    for anim in gltf.animations or []:
        for ch in anim.channels:
            sampler = anim.samplers[ch.sampler]
            times = accessor(gltf, blob, sampler.input)[:, 0]
            values = accessor(gltf, blob, sampler.output)
            entry = {
                "name": anim.name, "path": ch.target.path, "node": ch.target.node,
                "interpolation": sampler.interpolation, "times": times.tolist(),
            }
            if ch.target.path == "weights":
                entry["weights"] = values[:, 0].reshape(len(times), -1).tolist()
            else:
                entry["values"] = values.tolist()
            out["animations"].append(entry)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
