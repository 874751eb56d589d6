"""Skin binding on the ground-truth rigs (both methods, on the GT skeleton) and at ~100k vertices.

Run: ``python -m tests.bench.bench_binding [--skip-large]``.

Part 1, per GT rig in ``../shared/data/rigs``: the domain-ball and bone-heat bindings on the GT
skeleton (only the joints that carry weight in the GT may get weight), side by side: time,
influence precision and recall, mean L1 weight error, and the mean / max vertex distance between
our skin and the GT skin under 10 random poses (up to 45° per joint), as fractions of the bbox
diagonal.  Targets: mean precision >= 0.8, recall >= 0.7.

Part 2, time at ~100k vertices with every step: ``m2m_human_male`` subdivided twice (4-to-1
midpoint split, 110k vertices, GT weights carried to the new vertices by averaging) on its GT
skeleton, so its metrics are printed too; and ``scorpion_100k`` (50k vertices, 100k faces) with
an extracted skeleton.  Target: <= 3 s.  The machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from geometry.binding import bind_skin_result
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.mesh import TriMesh
from geometry.metrics.skin_metrics import ground_truth_bindable, skin_metrics

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
RIGS = ["m2m_human_male", "m2m_fox", "m2m_bird", "m2m_trex", "m2m_shark", "panda3d_panda"]
METHODS = ("domain", "heat")


def subdivide(mesh: TriMesh, weights: sp.csr_array) -> tuple[TriMesh, sp.csr_array]:
    """4-to-1 midpoint subdivision; new vertices average their edge's weights."""
    v, f = mesh.vertices, mesh.faces
    n = v.shape[0]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    key = e[:, 0] * n + e[:, 1]
    uniq, inv = np.unique(key, return_inverse=True)
    a, b = uniq // n, uniq % n
    mid = n + inv.reshape(3, -1).T
    m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
    faces = np.concatenate(
        [
            np.stack([f[:, 0], m01, m20], 1),
            np.stack([m01, f[:, 1], m12], 1),
            np.stack([m20, m12, f[:, 2]], 1),
            np.stack([m01, m12, m20], 1),
        ]
    )
    ne = uniq.size
    avg = sp.csr_array(
        (np.full(2 * ne, 0.5), (np.repeat(np.arange(ne), 2), np.stack([a, b], 1).ravel())),
        shape=(ne, n),
    )
    interp = sp.vstack([sp.eye_array(n, format="csr"), avg]).tocsr()
    return TriMesh(np.vstack([v, 0.5 * (v[a] + v[b])]), faces), sp.csr_array(interp @ weights)


def steps(timings: dict[str, float]) -> str:
    out = ", ".join(f"{k} {v:.2f}" for k, v in timings.items() if k not in ("total", "solves"))
    if "solves" in timings:
        out += f"; {int(timings['solves'])} heat solves"
    return out


def gt_table() -> None:
    print("Binding on the GT skeleton (pose distances: fraction of the bbox diagonal)")
    head = f"{'rig':16s} {'verts':>6s} {'method':7s} {'time s':>7s} {'prec':>6s} {'recall':>6s}"
    print(head + f" {'L1':>6s} {'pose mean':>9s} {'pose max':>8s}")
    sums = {m: [] for m in METHODS}
    for name in RIGS:
        mesh = load_mesh(DATA / "meshes" / f"{name}.obj")
        rig = read_rignet(DATA / "rigs" / f"{name}_rig.txt", n_vertices=mesh.n_vertices)
        mask = ground_truth_bindable(rig)
        for method in METHODS:
            res = bind_skin_result(mesh, rig, method=method, bindable=mask)
            met = skin_metrics(mesh, rig, res.weights, rig.weights, np.random.default_rng(0))
            sums[method].append(met)
            print(
                f"{name:16s} {mesh.n_vertices:6d} {method:7s} {res.timings['total']:7.2f} "
                f"{met['precision']:6.3f} {met['recall']:6.3f} {met['l1']:6.3f} "
                f"{met['pose_mean_rel']:9.4f} {met['pose_max_rel']:8.3f}"
            )
    for method in METHODS:
        ms = sums[method]
        mean = {k: float(np.mean([m[k] for m in ms])) for k in ms[0]}
        print(
            f"{'MEAN':16s} {'':6s} {method:7s} {'':7s} {mean['precision']:6.3f} "
            f"{mean['recall']:6.3f} {mean['l1']:6.3f} {mean['pose_mean_rel']:9.4f} "
            f"{mean['pose_max_rel']:8.3f}"
        )
    print("targets: mean precision >= 0.8, mean recall >= 0.7")


def large() -> None:
    print("\nTime at ~100k vertices (target <= 3 s)")
    mesh = load_mesh(DATA / "meshes" / "m2m_human_male.obj")
    rig = read_rignet(DATA / "rigs" / "m2m_human_male_rig.txt", n_vertices=mesh.n_vertices)
    w = rig.weights
    for _ in range(2):
        mesh, w = subdivide(mesh, w)
    mask = ground_truth_bindable(rig)
    for method in METHODS:
        c0 = time.process_time()
        res = bind_skin_result(mesh, rig, method=method, bindable=mask)
        cpu = time.process_time() - c0
        met = skin_metrics(mesh, rig, res.weights, w, np.random.default_rng(0), n_poses=3)
        print(
            f"human_male x16 ({mesh.n_vertices} v, {mesh.n_faces} f) {method:6s} "
            f"total {res.timings['total']:.2f} s wall, {cpu:.2f} s CPU  "
            f"[{steps(res.timings)}]  P {met['precision']:.3f} R {met['recall']:.3f}"
        )
    try:
        from geometry.bones import rig_from_skeleton
        from geometry.skeleton import extract_skeleton
    except ImportError as exc:  # pragma: no cover - the skeleton stage is optional here
        print(f"scorpion_100k skipped: {exc}")
        return
    mesh = load_mesh(DATA / "meshes" / "scorpion_100k.obj")
    t0 = time.perf_counter()
    skel_rig = rig_from_skeleton(extract_skeleton(mesh))
    t_skel = time.perf_counter() - t0
    for method in METHODS:
        c0 = time.process_time()
        res = bind_skin_result(mesh, skel_rig, method=method)
        cpu = time.process_time() - c0
        print(
            f"scorpion_100k ({mesh.n_vertices} v, {mesh.n_faces} f, {skel_rig.n_joints} joints, "
            f"skeleton {t_skel:.1f} s) {method:6s} total {res.timings['total']:.2f} s wall, "
            f"{cpu:.2f} s CPU  [{steps(res.timings)}]"
        )


def load_probe() -> str:
    """A fixed workload (sparse LU of a 200x200 grid Laplacian) to show how busy the machine is."""
    import scipy.sparse.linalg as spla

    g = 200
    lap1 = sp.diags_array([-np.ones(g - 1), 2 * np.ones(g), -np.ones(g - 1)], offsets=[-1, 0, 1])
    eye = sp.eye_array(g)
    a = sp.csc_array(sp.kron(lap1, eye) + sp.kron(eye, lap1) + 1e-3 * sp.eye_array(g * g))
    t0, c0 = time.perf_counter(), time.process_time()
    spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return f"{time.perf_counter() - t0:.2f} s wall / {time.process_time() - c0:.2f} s CPU"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-large", action="store_true", help="only the GT-rig table")
    args = parser.parse_args()
    if not (DATA / "rigs").is_dir():
        print(f"skipped: {DATA} is absent", file=sys.stderr)
        return 0
    print(f"load probe (40k grid LU): {load_probe()}")
    gt_table()
    if not args.skip_large:
        large()
    print(f"load probe (40k grid LU): {load_probe()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
