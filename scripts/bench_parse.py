"""Peers for the OBJ parse benchmark, on the same 58 ICT files as the Rust bench.

- numpy: a vectorised reader (positions as float32, face corners with their
  polygon sizes, texture coordinates), the usual fast way to read OBJ in Python.
- trimesh 5 (`process=False, maintain_order=True, skip_materials=True`): a
  full-featured loader; note it splits vertices per texture corner.

Each runs sequentially and with two worker processes (the machine's two
cores); prints the best of N passes in milliseconds.
"""
import concurrent.futures
import pathlib
import sys
import time
import warnings

import numpy as np


def numpy_load(path):
    lines = pathlib.Path(path).read_bytes().split(b"\n")
    v = [l[2:] for l in lines if l.startswith(b"v ")]
    positions = np.array(b" ".join(v).split(), dtype=np.float32).reshape(-1, 3)
    vt = [l[3:] for l in lines if l.startswith(b"vt ")]
    uvs = np.array(b" ".join(vt).split(), dtype=np.float32).reshape(-1, 2)
    faces = [l[2:].split() for l in lines if l.startswith(b"f ")]
    sizes = np.fromiter((len(f) for f in faces), dtype=np.int32, count=len(faces))
    corners = b" ".join(b" ".join(f) for f in faces).replace(b"/", b" ").split()
    corners = np.array(corners, dtype=np.int64).reshape(int(sizes.sum()), -1) - 1
    return len(positions) + 0 * len(uvs) + 0 * len(corners)


def trimesh_load(path):
    import trimesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = trimesh.load(
            str(path), process=False, maintain_order=True, force="mesh", skip_materials=True
        )
    return len(mesh.vertices)


def best_ms(function, files, repeats, workers):
    best = float("inf")
    if workers == 1:
        for _ in range(repeats):
            start = time.perf_counter()
            counts = [function(p) for p in files]
            best = min(best, time.perf_counter() - start)
    else:
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
            list(pool.map(function, files[:workers]))  # start the workers
            for _ in range(repeats):
                start = time.perf_counter()
                counts = list(pool.map(function, files))
                best = min(best, time.perf_counter() - start)
    return best * 1000, counts[0]


def main():
    folder = pathlib.Path(sys.argv[1])
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    files = sorted(p for p in folder.glob("*.obj") if not p.stem.startswith("identity"))
    size_mb = sum(p.stat().st_size for p in files) / 1e6
    print(f"python peers: {len(files)} files, {size_mb:.1f} MB, numpy {np.__version__}")
    for name, function, reps in [("numpy", numpy_load, repeats), ("trimesh", trimesh_load, 1)]:
        if name == "trimesh":
            try:
                import trimesh  # noqa: F401
            except ImportError:
                print("trimesh not installed: pip install trimesh")
                continue
        for workers in (1, 2):
            ms, vertices = best_ms(function, files, reps, workers)
            label = "sequential" if workers == 1 else "2_processes"
            print(f"{name}_{label}: {ms:.0f} ms ({vertices} vertices in the first file)")


if __name__ == "__main__":
    main()
