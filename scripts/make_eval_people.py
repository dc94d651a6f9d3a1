#!/usr/bin/env python3
"""Regenerates assets/eval/people.bin and people.json: the evaluation people of
docs/rig-accuracy-people.md (issue 17).

Development tool (the tests use the committed files). Needs the shared data folder beside the
project (../shared/data/ict/ict_identity_deltas.npz: 89 of ICT-FaceKit's 100 identity modes as
float32 deltas from the generic neutral, centimetres; MIT). Fixed seed: running it again writes
the same bytes.

Each person is ICT's generic neutral plus a random mix of the 89 modes, on ICT's skin vertices
[0, 11248) (face, head and neck; the topology of assets/eval/identity_skin.obj). Realistic people
draw every coefficient from N(0, 1) (a mode's delta is one standard deviation); extreme ones put
the ten largest modes at 2.5 to 3 standard deviations, random signs, and the rest at N(0, 1).
people.bin holds, person after person, vertex after vertex, x y z of each delta as little-endian
int16 in units of 0.01 mm (0.001 cm); a person's positions are the neutral's plus these.

people.json lists, per person, its half (dev: tune on it; test: never tune on it), how it is
made (kind, seed of its coefficients) and what the test does to it before the rig: scale about
the nose tip (expressions scaled with it), re-tessellation, unit, rotation in degrees (yaw about
y, pitch about x, roll about z), an offset, and Gaussian noise in mm on the positions (truth
unchanged). The pairs of people share a recipe; one of each pair is dev, the other test.
"""
import json
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NPZ = os.path.join(ROOT, "..", "shared", "data", "ict", "ict_identity_deltas.npz")
SKIN = 11248
UNIT_PER_CM = 1000  # stored units (0.01 mm) per cm
SEED = 17

# One recipe per pair of people: (kind, scale, tessellation, unit, rotation, offset, noise_mm).
RECIPES = [
    ("realistic", 1.0, {"kind": "split", "k": 2}, "mm", [0, 0, 0], [0, 0, 0], 0.0),
    ("realistic", 1.0, {"kind": "decimate", "vertices": 3000}, "mm", [0, 0, 0], [0, 0, 0], 0.1),
    ("realistic", 1.0, {"kind": "decimate", "vertices": 6000}, "cm", [3, -2, 2], [0, 0, 0], 0.0),
    ("extreme", 1.0, {"kind": "midpoint"}, "mm", [0, 0, 0], [12, -30, 5], 0.0),
    ("realistic", 0.9, {"kind": "cluster", "cell_mm": 2.2}, "m", [-2, 3, -1], [0, 0, 0], 0.0),
    ("extreme", 1.1, {"kind": "split", "k": 3}, "mm", [0, 0, 0], [0, 0, 0], 0.1),
]


def main():
    deltas = np.load(NPZ)["deltas"][:, :SKIN, :].astype(np.float64)
    modes = deltas.shape[0]
    # The modes ranked by their mean vertex movement (largest first).
    size = np.linalg.norm(deltas, axis=2).mean(axis=1)
    largest = np.argsort(-size)[:10]
    rng = np.random.default_rng(SEED)
    people, blobs = [], []
    for pair, (kind, scale, tess, unit, rotation, offset, noise) in enumerate(RECIPES):
        for half in ("dev", "test"):
            seed = int(rng.integers(1 << 31))
            r = np.random.default_rng(seed)
            c = r.standard_normal(modes)
            if kind == "extreme":
                c[largest] = r.uniform(2.5, 3.0, largest.size) * r.choice([-1.0, 1.0], largest.size)
            delta = np.tensordot(c, deltas, axes=1)
            q = np.rint(delta * UNIT_PER_CM)
            assert np.abs(q).max() < 32767, "a delta beyond int16"
            blobs.append(q.astype("<i2").tobytes())
            people.append({
                "name": f"p{len(people):02}",
                "half": half,
                "kind": kind,
                "coefficient_seed": seed,
                "largest_coefficient": round(float(np.abs(c).max()), 3),
                "scale": scale,
                "tessellation": tess,
                "unit": unit,
                "rotation_deg": rotation,
                "offset": offset,
                "noise_mm": noise,
                "noise_seed": 1000 + len(people),
            })
    out = os.path.join(ROOT, "assets", "eval")
    with open(os.path.join(out, "people.bin"), "wb") as fh:
        fh.write(b"".join(blobs))
    manifest = {
        "format": "movemap-eval-people",
        "version": 1,
        "source": "ICT-FaceKit identity modes (github.com/ICT-VGL/ICT-FaceKit, commit da5f95a), "
                  "MIT licence; made by scripts/make_eval_people.py",
        "vertices": SKIN,
        "delta_unit": "0.01 mm, int16 little-endian, x y z per vertex, person after person",
        "seed": SEED,
        "people": people,
    }
    with open(os.path.join(out, "people.json"), "w") as fh:
        json.dump(manifest, fh, indent=1)
        fh.write("\n")
    print("wrote", len(people), "people")


if __name__ == "__main__":
    main()
