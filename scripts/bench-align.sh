#!/usr/bin/env bash
# Alignment benchmark, in one run: movemap (criterion: fit 110 anchors, evaluate
# W on 512², warp 57 channels) and the Python peers on the same anchors
# (SciPy RBFInterpolator, OpenCV thin-plate spline).
# Python peers: pip install numpy scipy opencv-contrib-python-headless
set -euo pipefail
cd "$(dirname "$0")/.."
cargo bench -p movemap-io --bench align 2>&1 | grep -E "^align_512|time:|grid"
python3 scripts/bench_align.py target/align-anchors.json
