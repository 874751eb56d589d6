"""Bone-heat binding at 100k, 500k and 1M faces: time and peak memory, against domain binding.

Run: ``python -m tests.bench.bench_heat [--sizes 100000 500000 1000000] [--methods ...]
[--cache DIR]``.  ``heat-direct`` factorizes the whole mesh at every size (the binding before
:data:`geometry.binding.HEAT_DIRECT_FACES`), for comparison.

The meshes are ``lucy_100k`` (100k faces) as it is, and subdivided twice (4-to-1 midpoint
split, 1.6M faces, the same surface) then reduced by pymeshlab's quadric edge collapse to each
larger size; the rig is the skeleton extracted once from the 100k mesh.  Each binding runs in
its own child process, so that its peak resident memory (``VmHWM``, Linux) is its own; the mesh
and rig are handed over as a pickle and the load is part of the child's baseline, printed apart.
Targets: bone heat at 1M faces within 60 s and 2 GB (above
:data:`geometry.binding.HEAT_DIRECT_FACES` it solves on a simplified copy).  The machine is
shared and noisy: run the big cases once, by hand.
"""

from __future__ import annotations

import argparse
import json
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from geometry.io.meshio import load_mesh
from geometry.mesh import TriMesh

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
SOURCE = "lucy_100k"

_CHILD = """
import json, pickle, sys, time
import geometry.binding as binding
from geometry.binding import bind_skin_result
method = sys.argv[2]
if method == "heat-direct":  # the whole mesh factorized, whatever its size
    binding.HEAT_DIRECT_FACES, method = 1 << 62, "heat"
with open(sys.argv[1], "rb") as fh:
    mesh, rig = pickle.load(fh)
def hwm():  # peak resident memory of this process, kB (ru_maxrss would count the parent's)
    with open("/proc/self/status") as fh:
        return next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM"))
base = hwm()
t = time.perf_counter()
result = bind_skin_result(mesh, rig, method=method)
dt = time.perf_counter() - t
print(json.dumps({"seconds": dt, "peak_kb": hwm(), "base_kb": base,
                  "notes": list(result.notes), "timings": result.timings}))
"""


def subdivide(mesh: TriMesh) -> TriMesh:
    """4-to-1 midpoint split (the surface is unchanged)."""
    v, f = mesh.vertices, mesh.faces
    n = v.shape[0]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(e[:, 0] * n + e[:, 1], return_inverse=True)
    mid = n + inv.reshape(3, -1).T
    m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
    faces = np.concatenate([
        np.stack([f[:, 0], m01, m20], 1), np.stack([m01, f[:, 1], m12], 1),
        np.stack([m20, m12, f[:, 2]], 1), np.stack([m01, m12, m20], 1),
    ])
    verts = np.concatenate([v, 0.5 * (v[uniq // n] + v[uniq % n])])
    return TriMesh(verts, faces)


def reduce_to(mesh: TriMesh, faces: int) -> TriMesh:
    """pymeshlab's quadric edge collapse to ``faces`` faces."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(faces), preservetopology=True,
                                                optimalplacement=True, autoclean=True)
    out = ms.current_mesh()
    return TriMesh(np.array(out.vertex_matrix(), dtype=np.float64),
                   np.array(out.face_matrix(), dtype=np.int64))


def meshes(sizes: list[int], cache: Path | None = None) -> dict[int, TriMesh]:
    """The mesh of each size; with ``cache``, built once and kept there as ``.npz``."""
    base = load_mesh(DATA / "meshes" / f"{SOURCE}.obj")
    out: dict[int, TriMesh] = {}
    fine = None
    for size in sizes:
        kept = cache / f"{SOURCE}_{size}.npz" if cache is not None else None
        if kept is not None and kept.is_file():
            z = np.load(kept)
            out[size] = TriMesh(z["vertices"], z["faces"])
            continue
        if size <= base.n_faces:
            out[size] = base if size == base.n_faces else reduce_to(base, size)
            continue
        if fine is None:
            fine = subdivide(subdivide(base))
        out[size] = reduce_to(fine, size)
        if kept is not None:
            np.savez(kept, vertices=out[size].vertices, faces=out[size].faces)
    return out


def run_child(path: Path, method: str) -> dict[str, object]:
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(path), method],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "?"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 500_000, 1_000_000])
    ap.add_argument("--methods", nargs="+", default=["heat", "heat-direct", "domain"],
                    choices=["heat", "heat-direct", "domain"])
    ap.add_argument("--cache", type=Path, help="keep the built meshes in this folder")
    args = ap.parse_args(argv)
    if not (DATA / "meshes").is_dir():
        print(f"skipped: {DATA} is absent")
        return 0
    from geometry.skeleton import extract_skeleton, skeleton_to_rig

    t = time.perf_counter()
    rig = skeleton_to_rig(extract_skeleton(load_mesh(DATA / "meshes" / f"{SOURCE}.obj")))
    built = meshes(sorted(args.sizes), args.cache)
    print(f"{SOURCE}: rig of {rig.n_joints} joints; meshes built in "
          f"{time.perf_counter() - t:.1f} s")
    with tempfile.TemporaryDirectory() as tmp:
        for size, mesh in built.items():
            path = Path(tmp) / f"m{size}.pickle"
            path.write_bytes(pickle.dumps((mesh, rig)))
            for method in args.methods:
                r = run_child(path, method)
                head = f"{mesh.n_faces:>9,} faces {mesh.n_vertices:>8,} vertices  {method:<11}"
                if "error" in r:
                    print(f"{head}  failed: {r['error']}")
                    continue
                peak = float(r["peak_kb"]) / 1024**2  # type: ignore[arg-type]
                base = float(r["base_kb"]) / 1024**2  # type: ignore[arg-type]
                print(f"{head}  {float(r['seconds']):7.1f} s  peak {peak:5.2f} GB "  # type: ignore[arg-type]
                      f"(loaded: {base:4.2f} GB)")
                steps = r["timings"]  # type: ignore[assignment]
                print("      " + ", ".join(f"{k} {v:.1f}" for k, v in steps.items()  # type: ignore[attr-defined]
                                          if k not in ("total",) and not k.endswith("solves")))
                for note in r["notes"]:  # type: ignore[attr-defined]
                    print(f"      note: {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
