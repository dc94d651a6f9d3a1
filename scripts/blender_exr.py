#!/usr/bin/env python3
"""Opens an OpenEXR file as an image in Blender (the `bpy` PyPI package) and
prints, after `BLENDER-EXR `, its size and channel count and the largest
value of its pixels, read through Blender:

    blender_exr.py FILE.exr"""
import sys

import bpy


def main():
    image = bpy.data.images.load(sys.argv[1])
    pixels = image.pixels[:]
    print(f"BLENDER-EXR Blender {bpy.app.version_string} opened it: "
          f"{image.size[0]}×{image.size[1]} px, {image.channels} channels, "
          f"largest value {max(pixels):.4g}")


if __name__ == "__main__":
    main()
