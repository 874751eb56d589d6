"""Dual-resolution smoothing: deformation quality table and per-frame speed.

    python -m tests.bench.bench_dualres [--quick] [--characters a,b,c]

Quality (scripted poses: elbow 90°, knee 120°, forearm twist 90°, neck bend 60°) for LBS, DQS,
full-resolution Taubin and dual-resolution on real characters from ../shared/data: joint volume
change, sharpest new crease and folded faces around the joint, detail error away from joints,
time per frame.  Characters with ground-truth rigs (m2m_*), and human_man_smpl and
armadillo_29k through the skeleton extractor and the skin binder (geometry.binding.bind_skin),
posed on the limbs the extractor found.

For m2m_human_male, modelled in pieces, more joints are reported apart (:data:`EXTRA_POSES`:
three finger bends, the thumb's base, the hip raised and lowered, the shoulder, the spine),
with the volume change and the folded faces of each method.  The fox's knee is bent 60°, to a
knee flexed 120° (it rests flexed 60°).

Speed: a 110k-vertex fine mesh (m2m_human_male, midpoint-subdivided twice, weights averaged at
the new vertices, vertices renumbered in surface order) with a ~5k-vertex coarse mesh and 10
Taubin iterations: median per-frame time of each method, the ratio to full-resolution Taubin, a
breakdown of the dual-resolution path, simplification time of 100k-face meshes and displacement
binding time of 100k fine vertices.  The machine has 2 cores shared with other work: timings are
noisy, compare ratios within one run.

References
----------
Chen, Wu, Lin, Su (2009), sections IV-B, IV-C, IV-D.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from geometry.deform import (
    FINE_BLOCK,
    DeformSettings,
    Method,
    _smoothed_coarse,
    deform_precompute,
    deform_solve,
)
from geometry.displacement import displacement_bind
from geometry.errors import GeometryError
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.mesh import TriMesh
from geometry.metrics.deform_metrics import (
    detail_error,
    joint_artifact,
    joint_region,
    limb_poses,
    rigid_groups,
    scripted_pose,
)
from geometry.refit import refit_weights
from geometry.rig import Rig, forward_kinematics, skinning_matrices
from geometry.simplify import (
    limb_errors,
    rig_skeleton_points,
    simplify_with_skeleton,
)
from geometry.smoothing import mesh_edges, taubin_solve

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"

#: (label, joint, angle in degrees, twist) per character with a ground-truth rig.
POSES: dict[str, list[tuple[str, str, float, bool]]] = {
    "m2m_human_male": [
        ("elbow 90", "lowerarm_l", 90, False),
        ("knee 120", "calf_l", 120, False),
        ("twist 90", "hand_l", 90, True),
        ("neck 60", "neck_01", 60, False),
    ],
    "m2m_trex": [
        ("elbow 90", "Front_Leg_Lower_L", 90, False),
        ("knee 120", "Back_Leg_Lower_L", 120, False),
        ("twist 90", "Hand_L", 90, True),
        ("neck 60", "Head", 60, False),
    ],
    "m2m_fox": [
        ("elbow 90", "Front_Leg_Lower_L", 90, False),
        # The fox's hind knee is flexed 60° at rest: 60° more is a knee bent 120°.  Bent 120°
        # more, the shin lies inside the thigh and every method loses 56-90 % of the joint's
        # volume, which measures the pose, not the skin.
        ("knee 60", "Back_Leg_Lower_L", 60, False),
        ("twist 90", "Front_Leg_Ankle_L", 90, True),
        ("neck 60", "Head", 60, False),
    ],
    "m2m_shark": [
        ("fin 90", "front_fin_1_l", 90, False),
        ("tail 60", "tail_4", 60, False),
        ("fin twist 90", "front_fin_1_l", 90, True),
        ("neck 40", "head", 40, False),
    ],
}


#: Extra poses, reported apart from the main table and its floors: the fingers of a character
#: modelled in pieces (each finger segment its own part; see geometry.simplify's notes), and
#: the joints where a patch holds parts that turn about other joints (a hip's holds the top
#: of the thigh, a shoulder's the top of the arm) or only a few coarse vertices (the thumb's
#: base).
EXTRA_POSES: dict[str, list[tuple[str, str, float, bool]]] = {
    "m2m_human_male": [
        ("index 90", "index_02_l", 90, False),
        ("middle 90", "middle_02_l", 90, False),
        ("thumb 90", "thumb_02_l", 90, False),
        ("thumb base 90", "thumb_01_l", 90, False),
        ("hip 90", "thigh_l", 90, False),
        ("hip -90", "thigh_l", -90, False),
        ("shoulder 90", "upperarm_l", 90, False),
        ("spine 45", "spine_02", 45, False),
    ],
}


#: (label, method, keep_radius, other settings): the four methods, the smoothing ones with and
#: without the rest-radius constraint, and the dual-resolution variants the module notes of
#: geometry.deform compare (without the joint-volume step, the paper's displacement rebuild
#: with LBS and with DQS, the correction with LBS).
CONFIGS: list[tuple[str, Method, float, dict]] = [
    ("lbs", Method.LBS, 0.0, {}),
    ("dqs", Method.DQS, 0.0, {}),
    ("taubin_full_plain", Method.TAUBIN_FULL, 0.0, {}),
    ("taubin_full", Method.TAUBIN_FULL, 1.0, {}),
    ("dual_plain", Method.DUAL_RESOLUTION, 0.0, {}),
    ("dual", Method.DUAL_RESOLUTION, 1.0, {}),
    ("dual_novol", Method.DUAL_RESOLUTION, 1.0, {"keep_volume": 0.0}),
    ("dual_displ_lbs", Method.DUAL_RESOLUTION, 1.0, {"rebuild": "displacement",
                                                     "skinning": "lbs"}),
    ("dual_displ_dqs", Method.DUAL_RESOLUTION, 1.0, {"rebuild": "displacement"}),
    ("dual_corr_lbs", Method.DUAL_RESOLUTION, 1.0, {"skinning": "lbs"}),
]


#: Fastest run of the last :func:`median_ms` call (less sensitive to other load than the median).
LAST_MIN = [0.0]


#: CPU-time median of the last :func:`median_ms` call: on a machine shared with other work the
#: wall clock also counts the time this process waited for a core.
LAST_CPU = [0.0]


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    times = []
    cpu = []
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    LAST_MIN[0] = 1e3 * float(np.min(times))
    LAST_CPU[0] = 1e3 * float(np.median(cpu))
    return 1e3 * float(np.median(times))


def load_gt(name: str) -> tuple[TriMesh, Rig]:
    mesh = load_mesh(DATA / "meshes" / f"{name}.obj")
    rig = read_rignet(DATA / "rigs" / f"{name}_rig.txt", n_vertices=mesh.n_vertices)
    return mesh, rig


def load_extracted(name: str) -> tuple[TriMesh, Rig, list] | None:
    """Mesh, extracted-and-bound rig and generic scripted poses, or None without the stages.

    Poses on the limbs found by the extractor (no joint names to go by): the longest limb bent
    90° at half its length ("elbow"), the second longest bent 120° there ("knee"), the longest
    twisted 90° at three quarters ("twist"), and the limb reaching highest bent 60° at a third
    ("neck").
    """
    try:
        from geometry.binding import bind_skin
        from geometry.skeleton.extract import extract_skeleton
        from geometry.skeleton.graph import NodeKind
        from geometry.skeleton.io import skeleton_to_rig
    except ImportError as exc:
        print(f"\n== {name}: skipped ({exc})")
        return None
    mesh = load_mesh(DATA / "meshes" / f"{name}.obj")
    t = time.perf_counter()
    sk = extract_skeleton(mesh)
    rig = skeleton_to_rig(sk)
    t1 = time.perf_counter()
    rig = rig.with_weights(bind_skin(mesh, rig))
    print(f"\n(   {name}: skeleton {t1 - t:.1f} s, {rig.n_joints} joints; binding "
          f"{time.perf_counter() - t1:.1f} s)")
    kinds = {f"node{i}": int(k) for i, k in enumerate(sk.kinds)}
    try:
        poses = limb_poses(
            rig, [n for n, k in kinds.items() if k == NodeKind.END],
            [n for n, k in kinds.items() if k == NodeKind.JOINT],
        )
    except GeometryError as exc:
        print(f"   {name}: {exc}, skipped")
        return None
    return mesh, rig, poses


def subdivide(mesh: TriMesh, weights: sp.csr_array) -> tuple[TriMesh, sp.csr_array]:
    """Midpoint subdivision (1 -> 4 faces) with weights averaged at edge midpoints."""
    n = mesh.n_vertices
    f = mesh.faces
    e = mesh_edges(f, n)
    key = e[:, 0] * n + e[:, 1]
    mid = 0.5 * (mesh.vertices[e[:, 0]] + mesh.vertices[e[:, 1]])

    def eid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return n + np.searchsorted(key, np.minimum(a, b) * n + np.maximum(a, b))

    a, b, c = f.T
    ab, bc, ca = eid(a, b), eid(b, c), eid(c, a)
    nf = np.stack(
        [np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]], axis=1
    ).reshape(-1, 3)
    avg = sp.csr_array(
        (np.full(2 * len(e), 0.5), (np.repeat(np.arange(len(e)), 2), e.ravel())),
        shape=(len(e), n),
    )
    w = sp.csr_array(sp.vstack([weights, avg @ weights]))
    v = np.vstack([mesh.vertices, mid])
    # Renumber vertices in order of first use so that memory order follows the surface, as in
    # a scanned or modelled mesh (block order would make every gather a cache miss).
    _, first = np.unique(nf.ravel(), return_index=True)
    order = np.argsort(first, kind="stable")
    new = np.empty(v.shape[0], dtype=np.int64)
    new[order] = np.arange(v.shape[0])
    return TriMesh(v[order], new[nf], mesh.name + "_sub"), sp.csr_array(w[order])


def quality(name: str, mesh: TriMesh, rig: Rig, poses, *, iterations: int) -> list[dict]:
    pts, ends = rig_skeleton_points(rig)
    t = time.perf_counter()
    simp = simplify_with_skeleton(mesh, pts, ends)
    t_simp = time.perf_counter() - t
    coarse = simp.coarse
    print(
        f"\n== {name}: {mesh.n_vertices} vertices / {mesh.n_faces} faces; coarse "
        f"{coarse.n_vertices} v / {coarse.n_faces} f (auto target, {t_simp:.2f} s), "
        f"coarse-to-fine hausdorff {simp.hausdorff / mesh.bbox_diagonal:.4f} diag, "
        f"worst limb tip {simp.limb_errors.max():.2f}x thickness"
    )
    datas = {}
    for label, m, keep, extra in CONFIGS:
        datas[label] = deform_precompute(
            mesh, rig, coarse=coarse,
            settings=DeformSettings(method=m, iterations=iterations, keep_radius=keep, **extra),
        )
    rest = deform_solve(datas["dual"], np.tile(np.eye(4), (rig.n_joints, 1, 1)))
    err = np.abs(rest.vertices - mesh.vertices).max() / mesh.bbox_diagonal
    dm = datas["dual"].dmap
    assert dm is not None
    print(f"   dual-res rest round trip max error {err:.2e} diag; {dm.n_mls} MLS-bound vertices")
    try:
        groups = rigid_groups(rig, mesh.vertices, faces=mesh.faces)
    except GeometryError:
        groups = []
    print(f"   detail measured on {sum(g.size for g in groups)} vertices in {len(groups)} bones"
          + ("" if groups else " (no one-ring one bone moves rigidly: detail not measured)"))
    print(
        f"   {'pose':14s} {'method':16s} {'dV %':>8s} {'crease°':>8s} {'folds':>6s} "
        f"{'detail':>7s} {'ms':>6s}"
    )
    rows = []
    for label, joint_name, angle, twist in poses:
        j = rig.index(joint_name)
        pose = scripted_pose(rig, j, angle, twist=twist)
        mats = skinning_matrices(rig, pose)
        fk = forward_kinematics(rig, pose)
        region = joint_region(rig, mesh.vertices, j, faces=mesh.faces)
        for m, d in datas.items():
            res = deform_solve(d, mats)
            ms = median_ms(lambda d=d, mats=mats: deform_solve(d, mats), 5)
            art = joint_artifact(
                mesh.vertices, res.vertices, mesh.faces, region, rig.positions[j], fk[j, :3, 3]
            )
            det = (detail_error(mesh.vertices, res.vertices, mesh.faces, groups) if groups
                   else float("nan"))
            rows.append(
                dict(character=name, pose=label, method=m, dv=art.volume_change,
                     crease=art.max_crease_deg, folds=art.folded_faces, detail=det, ms=ms)
            )
            print(
                f"   {label:14s} {m:16s} {100 * art.volume_change:+8.1f} "
                f"{art.max_crease_deg:8.1f} {art.folded_faces:6d} {det:7.3f} {ms:6.1f}"
            )
    # Refit: bake the dual-resolution key-poses into LBS weights.
    key = [scripted_pose(rig, rig.index(p[1]), p[2], twist=p[3]) for p in poses]
    mats = np.stack([skinning_matrices(rig, p) for p in key])
    targets = np.stack([deform_solve(datas["dual"], m).vertices for m in mats])
    t = time.perf_counter()
    ref = refit_weights(mesh.vertices, rig.weights, mats, targets, rig=rig)
    print(
        f"   refit to the dual-res key-poses ({time.perf_counter() - t:.2f} s, "
        f"{ref.refitted} vertices): residual rms {ref.rms_before / mesh.bbox_diagonal:.2e} -> "
        f"{ref.rms_after / mesh.bbox_diagonal:.2e} diag, max "
        f"{ref.max_before / mesh.bbox_diagonal:.2e} -> {ref.max_after / mesh.bbox_diagonal:.2e}"
    )
    return rows


def extra(name: str, mesh: TriMesh, rig: Rig, poses, *, iterations: int) -> None:
    """|dV| and folded faces of :data:`EXTRA_POSES` for LBS, DQS, full Taubin and dual."""
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends).coarse
    methods = ("lbs", "dqs", "taubin_full", "dual")
    datas = {label: deform_precompute(
        mesh, rig, coarse=coarse,
        settings=DeformSettings(method=m, iterations=iterations, keep_radius=keep, **extra))
        for label, m, keep, extra in CONFIGS if label in methods}
    print(f"\n== {name}: more joints (dV % / folded faces of the joint region)")
    print("   " + f"{'pose':14s}" + "".join(f"{m:>18s}" for m in methods))
    for label, joint_name, angle, twist in poses:
        j = rig.index(joint_name)
        pose = scripted_pose(rig, j, angle, twist=twist)
        fk = forward_kinematics(rig, pose)
        region = joint_region(rig, mesh.vertices, j, faces=mesh.faces)
        cells = []
        for m in methods:
            art = joint_artifact(mesh.vertices, deform_solve(datas[m], pose).vertices,
                                 mesh.faces, region, rig.positions[j], fk[j, :3, 3])
            cells.append(f"{100 * art.volume_change:+8.1f} / {art.folded_faces:4d}")
        print(f"   {label:14s}" + "".join(f"{c:>18s}" for c in cells))


def summary(rows: list[dict]) -> None:
    print("\n== summary over all characters and poses (mean |dV|, mean crease, folds, detail "
          "where measured)")
    for label, *_ in CONFIGS:
        r = [x for x in rows if x["method"] == label]
        if not r:
            continue
        print(
            f"   {label:16s} |dV| {100 * np.mean([abs(x['dv']) for x in r]):6.1f} %  "
            f"crease {np.mean([x['crease'] for x in r]):6.1f}°  folds "
            f"{sum(x['folds'] for x in r):4d}  detail {np.nanmean([x['detail'] for x in r]):.3f}"
        )
    by = {(x["character"], x["pose"], x["method"]): x for x in rows}
    keys = sorted({(x["character"], x["pose"]) for x in rows})
    measured = [k for k in keys if not np.isnan(by[(*k, "lbs")]["detail"])]
    for dual, full in (("dual", "taubin_full"), ("dual", "taubin_full_plain"),
                       ("dual_novol", "taubin_full"),
                       ("dual_plain", "taubin_full_plain"),
                       ("dual_displ_lbs", "taubin_full"), ("dual_displ_dqs", "taubin_full"),
                       ("dual_corr_lbs", "taubin_full")):
        vol_ok = [k for k in keys if abs(by[(*k, dual)]["dv"]) <= abs(by[(*k, full)]["dv"])]
        vol_lbs = [k for k in keys if abs(by[(*k, dual)]["dv"]) < abs(by[(*k, "lbs")]["dv"])]
        det_ok = [k for k in measured
                  if by[(*k, dual)]["detail"] <= 0.5 * by[(*k, full)]["detail"]]
        print(
            f"   floors {dual} vs {full}: |dV| <= full Taubin's in {len(vol_ok)}/{len(keys)}, "
            f"< LBS's in {len(vol_lbs)}/{len(keys)}; detail <= half of full Taubin's in "
            f"{len(det_ok)}/{len(measured)} measured"
        )
        if dual == "dual":
            for what, ok, among in (("|dV| > full Taubin's", vol_ok, keys),
                                    ("|dV| >= LBS's", vol_lbs, keys),
                                    ("detail > half of full Taubin's", det_ok, measured)):
                miss = [f"{c} {p}" for c, p in among if (c, p) not in ok]
                if miss:
                    print(f"      {what}: {', '.join(miss)}")
    # The floors on each character's means over its poses, as the table reads them.
    print("   floors on each character's mean over its poses (dual against full Taubin with the "
          "radius / the paper's plain full Taubin, and LBS):")
    for name in sorted({c for c, _ in keys}):
        own = [k for k in keys if k[0] == name]

        def mean(method: str, what: str, own: list = own) -> float:
            vals = [abs(by[(*k, method)][what]) for k in own]
            return float(np.nanmean(vals)) if not np.isnan(vals).all() else float("nan")

        d, t, tp, lb = (mean(m, "dv") for m in ("dual", "taubin_full", "taubin_full_plain",
                                                 "lbs"))
        dd, td, tpd = (mean(m, "detail") for m in ("dual", "taubin_full", "taubin_full_plain"))
        ok = d <= t and d <= tp and d < lb and (np.isnan(dd) or dd <= 0.5 * min(td, tpd))
        detail = ("not measured" if np.isnan(dd)
                  else f"detail {dd:.3f} / {td:.3f} / {tpd:.3f}")
        print(f"      {name:16s} |dV| {100 * d:5.1f} % / {100 * t:5.1f} / {100 * tp:5.1f}, "
              f"LBS {100 * lb:5.1f}; {detail}: {'all met' if ok else 'NOT MET'}")


def speed(iterations: int, repeat: int, *, quick: bool = False) -> None:
    mesh, rig = load_gt("m2m_human_male")
    w = rig.weights
    for _ in range(2):
        mesh, w = subdivide(mesh, w)
    rig = rig.with_weights(w)
    print(f"\n== speed: {mesh.n_vertices} fine vertices / {mesh.n_faces} faces")
    pts, ends = rig_skeleton_points(rig)
    t = time.perf_counter()
    simp = simplify_with_skeleton(mesh, pts, ends, target_faces=10000)
    t_simp = time.perf_counter() - t
    coarse = simp.coarse
    print(f"   simplification {mesh.n_faces} -> {coarse.n_faces} faces ({coarse.n_vertices} v): "
          f"{t_simp:.2f} s (includes the limb check)")
    t = time.perf_counter()
    dm = displacement_bind(mesh.vertices, coarse.vertices, coarse.faces)
    t_bind = time.perf_counter() - t
    print(f"   displacement binding of {mesh.n_vertices} fine vertices: {t_bind:.2f} s "
          f"({dm.n_mls} MLS)")
    poses = [
        skinning_matrices(rig, scripted_pose(rig, rig.index(j), a, twist=tw))
        for j, a, tw in [("lowerarm_l", 90, False), ("calf_l", 120, False),
                         ("hand_l", 90, True), ("neck_01", 60, False)]
    ]
    datas = {}
    for m in Method:
        datas[m] = deform_precompute(mesh, rig, coarse=coarse,
                                     settings=DeformSettings(method=m, iterations=iterations))
        deform_solve(datas[m], poses[0])
    dual = datas[Method.DUAL_RESOLUTION]
    # Round robin in bursts: every method's frames are spread over the same stretch of time,
    # so a load spike or the memory manager's work on this shared machine weighs on all of
    # them alike and the ratios hold (timed one after the other, full Taubin's median moved
    # from 68 to 115 ms between runs).  Each burst plays the four poses in turn, the first
    # frame of a burst warms the caches after the other methods and is not counted, as in
    # playback, where one method runs frame after frame.
    walls: dict[Method, list[float]] = {m: [] for m in Method}
    cpu_s: dict[Method, list[float]] = {m: [] for m in Method}
    burst = 5
    for _ in range(max(1, repeat // (burst - 1))):
        for m, d in datas.items():
            for i in range(burst):
                c = time.process_time()
                t0 = time.perf_counter()
                deform_solve(d, poses[i % 4])
                if i:
                    walls[m].append(time.perf_counter() - t0)
                    cpu_s[m].append(time.process_time() - c)
    times = {m: 1e3 * float(np.median(v)) for m, v in walls.items()}
    mins = {m: 1e3 * float(np.min(v)) for m, v in walls.items()}
    cpus = {m: 1e3 * float(np.median(v)) for m, v in cpu_s.items()}
    d = deform_precompute(mesh, rig, coarse=coarse, settings=DeformSettings(
        method=Method.DUAL_RESOLUTION, iterations=iterations, carried_normals=False))
    exact = deform_solve(d, poses[0])
    k2 = iter(range(10**9))
    times_exact = median_ms(lambda: deform_solve(d, poses[next(k2) % 4]), repeat)
    approx = deform_solve(dual, poses[0])
    ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", exact.normals, approx.normals),
                                       -1, 1)))
    print(f"   dual-res with exact fine normals (from the fine faces) {times_exact:.1f} ms/frame;"
          f" carried normals differ from exact by {np.median(ang):.2f}° median, "
          f"{np.percentile(ang, 99):.1f}° p99, {ang.max():.1f}° max (elbow 90 pose)")
    full = times[Method.TAUBIN_FULL]
    for m, ms in times.items():
        print(f"   {m.value:16s} {ms:7.1f} ms/frame median wall ({mins[m]:6.1f} min, "
              f"{cpus[m]:6.1f} CPU median)   full-res Taubin / this = {full / ms:5.1f}x "
              f"(CPU: {cpus[Method.TAUBIN_FULL] / cpus[m]:5.1f}x)")
    # The numpy forms of the compiled steps (deform_solve(..., reference=True): the fine
    # level in blocks, the sparse normal products, scipy's Taubin steps) against the
    # kernels, round robin in the same bursts.
    pairs = {f"{m.value}{tag}": partial(deform_solve, datas[m], reference=ref)
             for m in Method for tag, ref in (("", False), (" numpy", True))}
    walls2: dict[str, list[float]] = {k: [] for k in pairs}
    for _ in range(max(1, repeat // (burst - 1))):
        for label, fn in pairs.items():
            for i in range(burst):
                t0 = time.perf_counter()
                fn(poses[i % 4])
                if i:
                    walls2[label].append(time.perf_counter() - t0)
    med2 = {k: 1e3 * float(np.median(v)) for k, v in walls2.items()}
    for m in Method:
        fast, slow = med2[m.value], med2[f"{m.value} numpy"]
        print(f"   {m.value:16s} compiled kernels {fast:7.2f} ms, numpy forms {slow:7.2f} ms: "
              f"{slow / fast:4.1f}x")
    mats = poses[0]
    t_dual = times[Method.DUAL_RESOLUTION]
    t_coarse = median_ms(lambda: _smoothed_coarse(dual, mats), repeat)
    t_taubin = median_ms(lambda: taubin_solve(dual.taubin, dual.coarse.vertices,
                                              iterations=iterations), repeat)
    print(f"   dual-resolution breakdown (median ms): coarse skin + Taubin + radius {t_coarse:.2f}"
          f" (Taubin alone {t_taubin:.2f}), fine level (interpolated skin, correction and "
          f"carried normals, float32 in blocks of {FINE_BLOCK}) and the rest "
          f"{t_dual - t_coarse:.2f}")
    for label, extra in (("paper's displacement rebuild, LBS", {"rebuild": "displacement",
                                                                "skinning": "lbs"}),
                         ("correction with LBS", {"skinning": "lbs"})):
        d = deform_precompute(mesh, rig, coarse=coarse, settings=DeformSettings(
            method=Method.DUAL_RESOLUTION, iterations=iterations, **extra))
        deform_solve(d, poses[0])
        k3 = iter(range(10**9))
        ms = median_ms(lambda d=d, k3=k3: deform_solve(d, poses[next(k3) % 4]), repeat)
        print(f"   dual-resolution, {label}: {ms:.1f} ms/frame median ({LAST_CPU[0]:.1f} CPU)")
    print(f"   load average while measuring: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    ok6 = times[Method.DUAL_RESOLUTION] <= 6.0
    print(f"   target: dual-res <= 6 ms at 110k (median wall): "
          f"{'yes' if ok6 else 'NO'} ({times[Method.DUAL_RESOLUTION]:.1f} ms)")
    ok16 = min(times[Method.DUAL_RESOLUTION], cpus[Method.DUAL_RESOLUTION]) <= 16.0
    ok5 = full / times[Method.DUAL_RESOLUTION] >= 5.0
    print(f"   floors: dual-res <= 16 ms (wall or CPU median): {'yes' if ok16 else 'NO'}; "
          f">= 5x faster than full-res "
          f"Taubin: {'yes' if ok5 else 'NO'}; peer (Blender 3.4 Corrective Smooth, 10 it., 112k "
          f"vertices, measured by the issue on this machine): ~97-116 ms")
    for name in ("lucy_100k", "scorpion_100k"):
        m100 = load_mesh(DATA / "meshes" / f"{name}.obj")
        sk = skeleton_for(m100)
        if sk is None:
            continue
        spts, sends = sk
        target = int(0.05 * m100.n_faces)
        runs = 1 if quick else 3
        w_s, c_s, r = timed_runs(partial(simplify_with_skeleton, m100, spts, sends,
                                         target_faces=target), runs)
        w_p, c_p, plain = timed_runs(partial(simplify_with_skeleton, m100, spts, sends,
                                             target_faces=target, use_skeleton=False,
                                             check_limbs=False), runs)
        w_m, c_m, _ = timed_runs(partial(pymeshlab_default_qem, m100, target), runs)
        le_s = limb_errors(m100, r.coarse, sends)
        le_p = limb_errors(m100, plain.coarse, sends)
        print(f"   {name} {m100.n_faces} faces -> {r.coarse.n_faces} (median of {runs}, wall / "
              f"CPU): skeleton-weighted with the limb check {w_s:.2f} / {c_s:.2f} s (hausdorff "
              f"{r.hausdorff / m100.bbox_diagonal:.4f} diag, worst tip {le_s.max():.2f}x "
              f"thickness), plain QEM {w_p:.2f} / {c_p:.2f} s (hausdorff "
              f"{plain.hausdorff / m100.bbox_diagonal:.4f}, worst tip {le_p.max():.2f}); "
              f"pymeshlab's QEM with its defaults alone {w_m:.2f} / {c_m:.2f} s: ours / it = "
              f"{c_s / c_m:.2f} (CPU); floor <= 2 s: {'yes' if min(w_s, c_s) <= 2.0 else 'NO'}")


def timed_runs(fn: Callable[[], object], runs: int) -> tuple[float, float, object]:
    """Median wall and CPU seconds of ``runs`` calls, and the last result."""
    walls, cpus, out = [], [], None
    for _ in range(runs):
        c, t = time.process_time(), time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return float(np.median(walls)), float(np.median(cpus)), out


def pymeshlab_default_qem(mesh: TriMesh, target: int) -> object:
    """pymeshlab's quadric edge collapse with its default parameters: the baseline."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target))
    return ms.current_mesh().face_number()


def skeleton_for(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray] | None:
    """Skeleton samples and end points from the extractor, or None when it is unavailable."""
    try:
        from geometry.skeleton.extract import extract_skeleton
        from geometry.skeleton.graph import NodeKind
    except ImportError:
        print(f"   ({mesh.name}: no skeleton extractor, skipped)")
        return None
    t = time.perf_counter()
    sk = extract_skeleton(mesh)
    pts = np.concatenate([link.points for link in sk.linkages])
    ends = sk.nodes[sk.kinds == NodeKind.END]
    print(f"   ({mesh.name}: skeleton extracted in {time.perf_counter() - t:.1f} s, "
          f"{len(sk.linkages)} linkages, {ends.shape[0]} ends)")
    return pts, ends


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--characters",
        default="m2m_trex,m2m_fox,m2m_shark,m2m_human_male,human_man_smpl,armadillo_29k",
        help="m2m_* use their ground-truth rigs; others the extractor and the binder",
    )
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--no-speed", action="store_true")
    ap.add_argument("--speed-only", action="store_true")
    args = ap.parse_args(argv)
    if not (DATA / "meshes").is_dir():
        print(f"shared data not found at {DATA}: nothing to measure")
        return 0
    rows: list[dict] = []
    for name in [] if args.speed_only else args.characters.split(","):
        if name in POSES:
            mesh, rig = load_gt(name)
            rows += quality(name, mesh, rig, POSES[name], iterations=args.iterations)
            if name in EXTRA_POSES:
                extra(name, mesh, rig, EXTRA_POSES[name], iterations=args.iterations)
        else:
            loaded = load_extracted(name)
            if loaded is not None:
                rows += quality(name, *loaded, iterations=args.iterations)
    if rows:
        summary(rows)
    if not args.no_speed:
        speed(args.iterations, 10 if args.quick else 30, quick=args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
