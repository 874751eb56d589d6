"""Per-frame cost against the vertex count: 100k, 200k, 500k and 1M vertices of one character.

    python -m tests.bench.bench_scaling [--sizes 100000 200000 500000 1000000] [--repeat 12]

The mesh is m2m_human_male from ../shared/data with its ground-truth rig, midpoint-subdivided
(:func:`tests.bench.bench_dualres.subdivide`, weights averaged at the new vertices) to the first
level past the size asked, then decimated to it with pymeshlab's quadric edge collapse (weights
of the nearest subdivided vertex).  The coarse mesh of the dual resolution has ~5k vertices
(10k faces), as in ``bench_dualres``.

Per size, timed round robin in bursts so that a load spike on this shared 2-core machine weighs
on every variant alike (compare the ratios printed in one run; medians of the frames):

- ``lbs positions``: :func:`geometry.skinning.lbs_solve` (the compiled kernel) and the compact
  and stacked CSR layouts it replaced, with the bandwidth floor: a numpy copy of as many bytes
  as the kernel reads;
- ``lbs + normals``: ``deform_solve`` with ``Method.LBS`` (kernel LBS and kernel normals), and
  the former frame: the compact CSR and the sparse normal products;
- ``dual resolution``: ``deform_solve`` with the default settings, and with
  ``reference=True`` (the numpy fine level in blocks and the sparse normals).

Growth factors are each time divided by the time at the first size, beside the vertex ratio:
equal numbers mean linear growth.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry.deform import DeformSettings, Method, deform_precompute, deform_solve
from geometry.mesh import TriMesh
from geometry.normals import normals_precompute
from geometry.rig import Rig, skinning_matrices
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from geometry.skinning import lbs_precompute, lbs_solve
from tests.bench.bench_dualres import load_gt, scripted_pose, subdivide

POSES = [("lowerarm_l", 90, False), ("calf_l", 120, False), ("hand_l", 90, True),
         ("neck_01", 60, False)]


def character(n: int) -> tuple[TriMesh, Rig]:
    """m2m_human_male with about ``n`` vertices and its rig's weights carried along."""
    mesh, rig = load_gt("m2m_human_male")
    w = rig.weights
    while mesh.n_vertices < n:
        mesh, w = subdivide(mesh, w)
    if mesh.n_vertices > 1.05 * n:
        import pymeshlab

        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces))
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=2 * n, preservetopology=True)
        ms.meshing_remove_unreferenced_vertices()
        out = ms.current_mesh()
        v = np.asarray(out.vertex_matrix(), dtype=np.float64)
        _, near = cKDTree(mesh.vertices).query(v)
        w = sp.csr_array(w[near])
        mesh = TriMesh(v, np.asarray(out.face_matrix(), dtype=np.int64), mesh.name + "_dec")
    return mesh, rig.with_weights(w)


def bursts(
    fns: dict[str, Callable[[int], object]], repeat: int, burst: int = 4
) -> dict[str, float]:
    """Median ms of each function, called round robin in bursts (first call of a burst dropped)."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, repeat // (burst - 1))):
        for k, fn in fns.items():
            for i in range(burst):
                t = time.perf_counter()
                fn(i)
                if i:
                    times[k].append(time.perf_counter() - t)
    return {k: 1e3 * float(np.median(v)) for k, v in times.items()}


def run(n: int, repeat: int, *, dual: bool) -> dict[str, float]:
    t0 = time.perf_counter()
    mesh, rig = character(n)
    mats = [skinning_matrices(rig, scripted_pose(rig, rig.index(j), a, twist=tw))
            for j, a, tw in POSES]
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    lbs_data = deform_precompute(mesh, rig, settings=DeformSettings(method=Method.LBS))
    kernel = lbs_precompute(mesh.vertices, rig.weights)
    compact = lbs_precompute(mesh.vertices, rig.weights, layout="compact")
    stacked = lbs_precompute(mesh.vertices, rig.weights, layout="stacked")
    normals = normals_precompute(mesh.faces, mesh.n_vertices)
    t_pre = time.perf_counter() - t0
    assert kernel.rest is not None and kernel.joints is not None and kernel.values is not None
    nbytes = kernel.rest.nbytes + kernel.joints.nbytes + kernel.values.nbytes + 24 * n
    src = np.ones(nbytes // 8)
    dst = np.empty_like(src)
    fns: dict[str, Callable[[int], object]] = {
        "lbs kernel": lambda i: lbs_solve(kernel, mats[i % 4]),
        "lbs csr compact": lambda i: lbs_solve(compact, mats[i % 4]),
        "lbs csr stacked": lambda i: lbs_solve(stacked, mats[i % 4]),
        "copy floor": lambda i: np.copyto(dst, src),
        "lbs+normals": lambda i: deform_solve(lbs_data, mats[i % 4]),
        "lbs+normals before": lambda i: normals.reference(lbs_solve(compact, mats[i % 4])),
    }
    line = (f"\n== {mesh.n_vertices:,} vertices / {mesh.n_faces:,} faces (mesh {t_mesh:.1f} s, "
            f"LBS precomputes {t_pre:.1f} s)")
    if dual:
        pts, ends = rig_skeleton_points(rig)
        t0 = time.perf_counter()
        coarse = simplify_with_skeleton(mesh, pts, ends, target_faces=10000).coarse
        d = deform_precompute(mesh, rig, coarse=coarse)
        line += (f"; coarse {coarse.n_vertices} v, dual-resolution precompute "
                 f"{time.perf_counter() - t0:.1f} s")
        fns["dual"] = lambda i: deform_solve(d, mats[i % 4])
        fns["dual before"] = lambda i: deform_solve(d, mats[i % 4], reference=True)
    print(line)
    for fn in fns.values():
        fn(0)
    t = bursts(fns, repeat)
    load = os.getloadavg()[0]
    print(f"   LBS positions: kernel {t['lbs kernel']:.2f} ms, compact CSR "
          f"{t['lbs csr compact']:.2f} ({t['lbs csr compact'] / t['lbs kernel']:.1f}x), stacked "
          f"CSR {t['lbs csr stacked']:.2f} ({t['lbs csr stacked'] / t['lbs kernel']:.1f}x); copy "
          f"floor {t['copy floor']:.2f} ms ({nbytes / 2**20:.0f} MB, "
          f"{nbytes / t['copy floor'] / 1e6:.1f} GB/s): kernel / floor "
          f"{t['lbs kernel'] / t['copy floor']:.1f}")
    print(f"   LBS with normals: {t['lbs+normals']:.2f} ms, before {t['lbs+normals before']:.2f} "
          f"({t['lbs+normals before'] / t['lbs+normals']:.1f}x)")
    if dual:
        print(f"   dual resolution: {t['dual']:.2f} ms, before {t['dual before']:.2f} "
              f"({t['dual before'] / t['dual']:.1f}x)")
    print(f"   load average {load:.2f} on {os.cpu_count()} cores")
    t["n"] = float(mesh.n_vertices)
    return t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 200_000, 500_000, 1_000_000])
    ap.add_argument("--repeat", type=int, default=12)
    ap.add_argument("--no-dual", action="store_true", help="skip the dual resolution")
    args = ap.parse_args(argv)
    print("targets: LBS positions <= 1.5 ms at 110k, <= 12 ms at 1M; LBS with normals <= 4 ms "
          "at 110k, <= 40 ms at 1M, linear; dual resolution <= 6 ms at 110k, <= 33 ms at 1M")
    rows = [run(n, args.repeat, dual=not args.no_dual) for n in args.sizes]
    keys = ["lbs kernel", "lbs csr compact", "lbs+normals", "lbs+normals before", "copy floor"]
    if not args.no_dual:
        keys += ["dual", "dual before"]
    first = rows[0]
    print("\n== growth against the first size (time ratio; vertex ratio in the first column)")
    print("   " + f"{'vertices':>10s} {'n ratio':>8s}" + "".join(f"{k:>20s}" for k in keys))
    for r in rows:
        cells = "".join(f"{r[k]:9.2f} ms {r[k] / first[k]:6.1f}x" for k in keys)
        print(f"   {int(r['n']):10,d} {r['n'] / first['n']:8.1f}{cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
