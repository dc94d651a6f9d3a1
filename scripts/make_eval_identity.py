#!/usr/bin/env python3
"""Regenerates assets/eval/identity_skin.obj: the evaluation subject of docs/rig-accuracy.md.

Development tool (the tests use the committed file). Needs the shared data folder beside the
project (../shared/data/ict, ICT-FaceKit, MIT). The subject is ICT-FaceKit's generic neutral
plus its three identity modes (identity000..002.obj are each the neutral plus one mode):
    subject = neutral + (id000 - neutral) + (id001 - neutral) + (id002 - neutral)
restricted to the skin (face and head/neck regions, ICT vertices [0, 11248), ids unchanged),
in centimetres. Because ICT expressions are additive deltas, this person's true expression
shapes are subject + (expression - neutral) for every one of the 57 shapes.
"""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ICT = os.path.join(ROOT, "..", "shared", "data", "ict", "FaceXModel")
SKIN = 11248


def read(path):
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                f.append([int(c.split("/")[0]) - 1 for c in line.split()[1:]])
    return v, f


def main():
    neutral, faces = read(os.path.join(ICT, "generic_neutral_mesh.obj"))
    modes = [read(os.path.join(ICT, f"identity{k:03}.obj"))[0] for k in range(3)]
    out = os.path.join(ROOT, "assets", "eval", "identity_skin.obj")
    with open(out, "w") as fh:
        fh.write("# ICT-FaceKit (MIT): generic neutral + identity modes 0, 1, 2; skin vertices [0, 11248).\n")
        fh.write("# Made by scripts/make_eval_identity.py.\n# movemap: unit=cm\n")
        for i in range(SKIN):
            p = [neutral[i][a] + sum(m[i][a] - neutral[i][a] for m in modes) for a in range(3)]
            fh.write("v %.6g %.6g %.6g\n" % tuple(p))
        for f in faces:
            if all(i < SKIN for i in f):
                fh.write("f " + " ".join(str(i + 1) for i in f) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
