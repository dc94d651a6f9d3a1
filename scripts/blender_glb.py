#!/usr/bin/env python3
"""Imports a GLB into Blender (the `bpy` PyPI package, Blender as a Python
module) and prints, as JSON after `BLENDER-GLB `, what a user would see of
its first mesh with shape keys: the object's size in Blender's metres, its
scale, whether its faces are shaded smooth, whether custom (file) normals
came in, the shape keys' names, and each key's largest offset from the basis
in metres and at which vertex:

    blender_glb.py FILE.glb [--summary]

With --summary, a few lines for a person instead (what
scripts/check-glb-in-blender.sh records)."""
import json
import sys

import bpy


def main():
    path = sys.argv[1]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    obj = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    mesh = obj.data
    corners = [obj.matrix_world @ v.co for v in mesh.vertices]
    size = [max(c[k] for c in corners) - min(c[k] for c in corners) for k in range(3)]
    keys = mesh.shape_keys.key_blocks if mesh.shape_keys else []
    moves = {}
    for key in keys[1:]:
        basis = key.relative_key
        best, at = 0.0, -1
        for i, (a, b) in enumerate(zip(key.data, basis.data)):
            d = (a.co - b.co).length
            if d > best:
                best, at = d, i
        moves[key.name] = {"largest_m": best, "vertex": at}
    if "--summary" in sys.argv:
        print(f"{path.rsplit('/', 1)[-1]}: Blender {bpy.app.version_string}, "
              f"{len(mesh.vertices)} vertices, size "
              + " × ".join(f"{s:.3f}" for s in size) + " m, scale "
              + ", ".join(f"{s:g}" for s in obj.scale)
              + f", {sum(p.use_smooth for p in mesh.polygons)} of {len(mesh.polygons)} faces"
              f" smooth, custom normals {mesh.has_custom_normals}, {len(keys) - 1} shape keys")
        for name, move in list(moves.items())[:4]:
            print(f"  {name}: largest offset {move['largest_m'] * 1000:.2f} mm")
        return
    print("BLENDER-GLB " + json.dumps({
        "blender": bpy.app.version_string,
        "vertices": len(mesh.vertices),
        "size_m": size,
        "scale": list(obj.scale),
        "smooth_faces": sum(p.use_smooth for p in mesh.polygons),
        "faces": len(mesh.polygons),
        "custom_normals": mesh.has_custom_normals,
        "shape_keys": [k.name for k in keys[1:]],
        "moves": moves,
    }))


if __name__ == "__main__":
    main()
