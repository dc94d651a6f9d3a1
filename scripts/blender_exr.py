#!/usr/bin/env python3
"""Opens an OpenEXR file as an image in Blender (the `bpy` PyPI package) and
prints, after `BLENDER-EXR `, what Blender makes of it: the image type and,
for a multilayer file, the layer a compositor Image node shows and its
passes (Blender reads a multilayer file's pixels only when a
node uses them):

    blender_exr.py FILE.exr"""
import sys

import bpy


def main():
    image = bpy.data.images.load(sys.argv[1])
    tree = bpy.data.node_groups.new("check", "CompositorNodeTree")
    node = tree.nodes.new("CompositorNodeImage")
    node.image = image
    passes = [o.name for o in node.outputs]
    print(f"BLENDER-EXR Blender {bpy.app.version_string} opened it: {image.type}, "
          f"layer {node.layer}: {len(passes)} passes "
          f"({', '.join(passes[:4])}, …)")


if __name__ == "__main__":
    main()
