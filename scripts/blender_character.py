#!/usr/bin/env python3
"""Imports a rigged character (GLB or VRM movemap wrote) into Blender (the `bpy`
PyPI package) and prints what a user sees: Blender's version; the armature and
its bones; each mesh object with its vertex count, shape key count, whether it
is skinned (an Armature modifier) and shaded smooth; the images its materials
use; the animations; the scene's height in metres; and, for one shape key, its
largest offset from the basis on each mesh, in millimetres:

    blender_character.py FILE [SHAPE_KEY]      (default shape key: jawOpen)

A .vrm is copied to .glb first (Blender's importer goes by the extension).
What scripts/check-character-in-blender.sh records."""
import os
import shutil
import sys
import tempfile

import bpy


def main():
    path = sys.argv[1]
    key_name = sys.argv[2] if len(sys.argv) > 2 else "jawOpen"
    with tempfile.TemporaryDirectory() as tmp:
        glb = os.path.join(tmp, "in.glb")
        shutil.copyfile(path, glb)
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.import_scene.gltf(filepath=glb)
    objects = bpy.context.scene.objects
    armatures = [o for o in objects if o.type == "ARMATURE"]
    # The importer adds a bone-shape mesh (an icosphere) of its own: only the
    # file's meshes, the skinned ones and those with shape keys, are looked at.
    meshes = [o for o in objects if o.type == "MESH"
              and (o.data.shape_keys or any(m.type == "ARMATURE" for m in o.modifiers))]
    print(f"{os.path.basename(path)}: Blender {bpy.app.version_string}")
    for a in armatures:
        print(f"  armature {a.name}: {len(a.data.bones)} bones")
    lo = [float("inf")] * 3
    hi = [float("-inf")] * 3
    for o in meshes:
        mesh = o.data
        for v in mesh.vertices:
            p = o.matrix_world @ v.co
            for k in range(3):
                lo[k], hi[k] = min(lo[k], p[k]), max(hi[k], p[k])
        keys = mesh.shape_keys.key_blocks if mesh.shape_keys else []
        skinned = any(m.type == "ARMATURE" for m in o.modifiers)
        images = sorted({n.image.name for mat in mesh.materials if mat and mat.node_tree
                         for n in mat.node_tree.nodes if n.type == "TEX_IMAGE" and n.image})
        smooth = sum(p.use_smooth for p in mesh.polygons)
        offset = ""
        if key_name in keys:
            key = keys[key_name]
            largest = max(((a.co - b.co).length for a, b in zip(key.data, key.relative_key.data)), default=0.0)
            offset = f", {key_name} largest offset {largest * 1000:.2f} mm"
        print(f"  mesh {o.name}: {len(mesh.vertices)} vertices, {max(len(keys) - 1, 0)} shape keys, "
              f"skinned {skinned}, {smooth} of {len(mesh.polygons)} faces smooth"
              + (f", images {', '.join(images)}" if images else "") + offset)
    print(f"  animations: {', '.join(sorted(a.name for a in bpy.data.actions)) or 'none'}")
    # glTF's y up is Blender's z up.
    print(f"  standing {hi[2] - lo[2]:.3f} m tall, feet at z = {lo[2]:.3f} m "
          f"(size {hi[0] - lo[0]:.3f} × {hi[1] - lo[1]:.3f} × {hi[2] - lo[2]:.3f} m)")


if __name__ == "__main__":
    main()
