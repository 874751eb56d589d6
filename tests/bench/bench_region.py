"""Smoothing region and reference curves: what they cost per frame and per edit.

    python -m tests.bench.bench_region [--repeat N]

On the benchmark's 110k-vertex character (m2m_human_male, midpoint-subdivided twice, as in
bench_dualres) with a 10k-face coarse mesh and 10 Taubin iterations: median per-frame time of
the dual-resolution pipeline with no region (the baseline of the same run), with the Joints
region, with a user selection, and with one and three reference curves (ratios to the
baseline); full-resolution Taubin with and without a region; and the one-off costs of an edit: a
lasso selection of the displayed mesh, the region weights with their fall-off, finding a
reference curve's limb and profile, and rebuilding the pipeline.  Wall and CPU medians; the
machine has 2 shared cores, so compare ratios within one run and report ``uptime`` with them.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from geometry.camera import CameraState
from geometry.deform import DeformSettings, Method, deform_precompute, deform_solve
from geometry.metrics.deform_metrics import scripted_pose
from geometry.normals import normals_precompute
from geometry.polyline import resample_polyline
from geometry.reference import limb_assignment, reference_from_curve, rig_limbs
from geometry.region import region_weights, screen_select
from geometry.rig import skinning_matrices
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from tests.bench.bench_dualres import LAST_CPU, load_gt, median_ms, subdivide


def curve_beside(mesh, rig, limb_name: str, factor: float) -> np.ndarray:
    """A curve beside a limb at ``factor`` times its mean radius (middle half of the limb)."""
    limbs = rig_limbs(rig)
    k = next(i for i, c in enumerate(limbs) if rig.index(limb_name) in c)
    lines = [rig.positions[c] for c in limbs]
    which, dist, par = limb_assignment(mesh.vertices, lines)
    r0 = float(dist[(which == k) & (par > 0.25) & (par < 0.75)].mean())
    line = lines[k]
    side = np.cross(line[-1] - line[0], [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    return resample_polyline(line, 80)[20:60] + factor * r0 * side


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=25)
    args = ap.parse_args(argv)
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    mesh, rig = load_gt("m2m_human_male")
    w = rig.weights
    for _ in range(2):
        mesh, w = subdivide(mesh, w)
    rig = rig.with_weights(w)
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends, target_faces=10000).coarse
    print(f"{mesh.n_vertices} fine vertices, coarse {coarse.n_vertices} vertices / "
          f"{coarse.n_faces} faces, 10 Taubin iterations")
    poses = [skinning_matrices(rig, scripted_pose(rig, rig.index(j), a, twist=tw))
             for j, a, tw in [("lowerarm_l", 90, False), ("calf_l", 120, False),
                              ("hand_l", 90, True), ("neck_01", 60, False)]]

    # -- one-off costs of the edits --------------------------------------------------------------
    c = (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0)) / 2
    cam = CameraState((c[0], c[1], c[2] + 4.0), tuple(c), (0.0, 1.0, 0.0), 30.0, 1280, 720)
    normals = normals_precompute(mesh.faces, mesh.n_vertices)(mesh.vertices)
    lasso = np.array([[560, 200], [760, 210], [780, 520], [540, 500]], dtype=float)
    t = time.perf_counter()
    sel = screen_select(mesh.vertices, normals, cam, lasso)
    t_lasso = time.perf_counter() - t
    t = time.perf_counter()
    weights_sel = region_weights("SELECTION", mesh.faces, mesh.vertices, selection=sel)
    t_sel = time.perf_counter() - t
    t = time.perf_counter()
    weights_joints = region_weights("JOINTS", mesh.faces, mesh.vertices, rig=rig)
    t_joints = time.perf_counter() - t
    curves = [curve_beside(mesh, rig, name, 1.3) for name in ("upperarm_l", "thigh_l",
                                                              "upperarm_r")]
    t = time.perf_counter()
    refs = [reference_from_curve(cv, rig, rig.positions, mesh.vertices) for cv in curves]
    t_ref = (time.perf_counter() - t) / len(curves)
    print(f"lasso selection of {sel.size} vertices: {1e3 * t_lasso:.0f} ms; region weights: "
          f"selection {1e3 * t_sel:.0f} ms, joints {1e3 * t_joints:.0f} ms "
          f"({int((weights_joints > 0).sum())} vertices); a reference curve's limb and profile: "
          f"{1e3 * t_ref:.0f} ms")

    # -- per frame -------------------------------------------------------------------------------
    cases = [
        ("dual-res, everywhere (baseline)", Method.DUAL_RESOLUTION, None, []),
        ("dual-res, joints region", Method.DUAL_RESOLUTION, weights_joints, []),
        ("dual-res, lasso selection", Method.DUAL_RESOLUTION, weights_sel, []),
        ("dual-res, 1 reference curve", Method.DUAL_RESOLUTION, None, refs[:1]),
        ("dual-res, 3 reference curves", Method.DUAL_RESOLUTION, None, refs),
        ("full Taubin, everywhere", Method.TAUBIN_FULL, None, []),
        ("full Taubin, joints region", Method.TAUBIN_FULL, weights_joints, []),
    ]
    base = None
    print(f"\n{'case':34s} {'precompute s':>12s} {'frame ms':>9s} {'cpu ms':>7s} {'ratio':>6s}")
    for label, method, region, rf in cases:
        t = time.perf_counter()
        d = deform_precompute(mesh, rig, settings=DeformSettings(method=method), coarse=coarse,
                              region=region, references=rf)
        t_pre = time.perf_counter() - t
        deform_solve(d, poses[0])
        k = iter(range(10**9))
        ms = median_ms(lambda d=d, k=k: deform_solve(d, poses[next(k) % 4]), args.repeat)
        cpu = LAST_CPU[0]
        base = ms if base is None else base
        print(f"{label:34s} {t_pre:12.2f} {ms:9.1f} {cpu:7.1f} {ms / base:6.2f}")
    print(f"load: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
