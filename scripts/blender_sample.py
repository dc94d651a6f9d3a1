#!/usr/bin/env python3
"""Plays a GLB's animation in Blender (the `bpy` PyPI package, Blender as a
Python module) and prints, as JSON, the shape-key values of its first mesh
with shape keys and that object's rotation angle at each given time:

    blender_sample.py FILE.glb T1 T2 ...

Blender's glTF importer keys the action at time × the scene's frame rate
(the file's times need not fall on frames: sub-frames are evaluated)."""
import json
import math
import sys

import bpy


def main():
    path, times = sys.argv[1], [float(t) for t in sys.argv[2:]]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    scene = bpy.context.scene
    obj = next(o for o in scene.objects if o.type == "MESH" and o.data.shape_keys)
    keys = obj.data.shape_keys.key_blocks
    fps = scene.render.fps / scene.render.fps_base
    # The first key of the weights action: where the file's time 0 is.
    actions = [a for a in bpy.data.actions]
    start = min(a.frame_range[0] for a in actions) if actions else 0.0
    samples = []
    for t in times:
        frame = start + t * fps
        whole = math.floor(frame)
        scene.frame_set(int(whole), subframe=frame - whole)
        # The object's rotation (the glTF node's, in Blender's Z-up frame).
        rotation = obj.matrix_world.to_quaternion()
        samples.append({
            "time": t,
            "weights": {k.name: k.value for k in keys[1:]},
            "rotation_angle_deg": math.degrees(rotation.angle),
        })
    print("BLENDER-SAMPLES " + json.dumps({
        "blender": bpy.app.version_string, "fps": fps, "start_frame": start,
        "samples": samples,
    }))


if __name__ == "__main__":
    main()
