"""Peers for the alignment benchmark, on the same 110 anchor pairs as
`cargo bench -p movemap-io --bench align` (which writes them to
target/align-anchors.json): SciPy's RBFInterpolator (thin_plate_spline) and
OpenCV's thin-plate-spline shape transformer, fitting and evaluating the warp
on all 512² pixel centres. Prints the best of 5 in milliseconds.
"""
import json
import pathlib
import sys
import time

import numpy as np


def best_ms(function, repeats=5):
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best * 1000, result


def main():
    path = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/align-anchors.json")
    pairs = np.array(json.loads(path.read_text()), dtype=np.float64)
    target, reference = pairs[:, :2], pairs[:, 2:]
    ys, xs = np.mgrid[0:512, 0:512]
    centres = np.c_[xs.ravel() + 0.5, ys.ravel() + 0.5]

    from scipy.interpolate import RBFInterpolator
    import scipy

    fit_ms, rbf = best_ms(lambda: RBFInterpolator(target, reference, kernel="thin_plate_spline"))
    eval_ms, values = best_ms(lambda: rbf(centres), repeats=3)
    print(f"scipy {scipy.__version__} RBFInterpolator: fit {fit_ms:.2f} ms, evaluate 512² {eval_ms:.0f} ms")
    anchors_error = np.abs(rbf(target) - reference).max()
    print(f"  anchors reproduced to {anchors_error:.1e} px")

    import cv2

    def opencv_fit():
        tps = cv2.createThinPlateSplineShapeTransformer()
        source = target.astype(np.float32).reshape(1, -1, 2)
        dest = reference.astype(np.float32).reshape(1, -1, 2)
        matches = [cv2.DMatch(i, i, 0) for i in range(len(target))]
        tps.estimateTransformation(source, dest, matches)
        return tps

    fit_ms, tps = best_ms(opencv_fit)
    points = centres.astype(np.float32).reshape(1, -1, 2)
    eval_ms, _ = best_ms(lambda: tps.applyTransformation(points), repeats=3)
    print(f"opencv {cv2.__version__} ThinPlateSplineShapeTransformer: fit {fit_ms:.2f} ms, evaluate 512² {eval_ms:.0f} ms")
    image = np.random.default_rng(0).integers(0, 255, (512, 512, 3), dtype=np.uint8)
    warp_ms, _ = best_ms(lambda: tps.warpImage(image), repeats=3)
    print(f"  warpImage 512² RGB: {warp_ms:.0f} ms")


if __name__ == "__main__":
    main()
