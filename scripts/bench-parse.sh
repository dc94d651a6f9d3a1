#!/usr/bin/env bash
# OBJ parse benchmark: movemap vs tobj (criterion) and Python trimesh, in one run.
# Needs the ICT-FaceKit OBJs: $MOVEMAP_ICT_DIR or ../shared/data/ict/FaceXModel.
# Python peer: pip install numpy trimesh
set -euo pipefail
cd "$(dirname "$0")/.."
export MOVEMAP_ICT_DIR="${MOVEMAP_ICT_DIR:-$(cd .. && pwd)/shared/data/ict/FaceXModel}"
cargo bench -p movemap-io --bench parse 2>&1 | grep -E "parse bench|^ict_58_obj|time:"
if python3 -c "import numpy" 2>/dev/null; then
  python3 scripts/bench_parse.py "$MOVEMAP_ICT_DIR" 3
else
  echo "numpy not installed: pip install numpy trimesh"
fi
