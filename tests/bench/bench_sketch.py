"""Sketch posing latency on a 100k-vertex character: preview per mouse move, release to skin.

Run: ``python -m tests.bench.bench_sketch [--levels 2] [--repeat 25]``.

The character is the shared mannequin (``m2m_human_male``, 7k vertices, its 66-joint artist rig)
refined by midpoint subdivision (each level splits every triangle in four; a new vertex takes the
mean weights of its edge's ends), 2 levels = ~110k vertices.  The stroke is a left-arm curve
projected with a 1280x720 camera, drawn point by point as mouse moves would deliver it.

- **preview** (per mouse move; target <= 16 ms): the steps the controller calls
  (:mod:`geometry.posing`) — stroke pixels to the view-plane curve (:func:`stroke_curve`),
  whole-chain growth and the predicted limb (:func:`predict_limb`), projection of the predicted
  limb to pixels.  Painting the overlay is a QPainter polyline, not a 3D render, so it is left
  out.
- **release** (target <= 50 ms, render excluded): the final curve (NURBS fit), the pose
  (:func:`release_pose`: fit with preserved lengths + :func:`pose_from_chain_positions`), the
  skinning matrices and LBS of every vertex (:func:`lbs_solve`); printed again with the vertex
  normals the viewport computes before uploading the points (a gather-bound step that suffers
  most when the shared machine is loaded).
- **release, Stretch Limbs**: the same release with the bones taking the stroke's length
  (``stretch=True``), as a ratio to the release keeping lengths.
- **baseline** (same run): the release path with the plain numpy LBS
  (:func:`geometry.skinning.lbs_reference`) instead of the precomputed sparse product.

With ``--window`` (run it under an X server: ``xvfb-run -a python -m tests.bench.bench_sketch
--window``) the same character is loaded into the real main window and the stroke is sent as
mouse events to the stroke overlay:

- **move**: one mouse-move event through the overlay, the controller and the guides, and the
  repaint of the overlay it schedules (``processEvents``); no 3D render is involved;
- **release**: the release event through the controller, the undo command, and the rig stage's
  pose handler (LBS, bones, in-place point and normal update), with ``Viewport.render`` stubbed
  out — and again with the render, for reference.

Times are the median (and minimum) over ``--repeat`` runs.  The machine is shared (2 cores, other
sessions running): the minimum is the fairer figure of what the code costs.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from geometry.camera import CameraState
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.normals import normals_precompute
from geometry.polyline import resample_polyline
from geometry.posing import (
    joint_positions,
    predict_limb,
    release_pose,
    stroke_curve,
)
from geometry.rig import Pose, Rig, skinning_matrices
from geometry.sketch import limb_chains
from geometry.skinning import lbs_precompute, lbs_reference, lbs_solve

if TYPE_CHECKING:
    from PySide6.QtCore import QPoint
    from PySide6.QtWidgets import QApplication, QWidget

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
PREVIEW_BUDGET_MS = 16.0
RELEASE_BUDGET_MS = 50.0


def subdivide(
    vertices: np.ndarray, faces: np.ndarray, weights: sp.csr_array
) -> tuple[np.ndarray, np.ndarray, sp.csr_array]:
    """One level of midpoint subdivision, weights carried linearly."""
    n = len(vertices)
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    key = e[:, 0] * n + e[:, 1]
    order = np.argsort(key, kind="stable")
    sk = key[order]
    first = np.concatenate([[True], sk[1:] != sk[:-1]])
    ids = np.cumsum(first) - 1
    edge_of = np.empty(len(key), dtype=np.int64)
    edge_of[order] = ids
    uniq = e[order][first]
    mids = n + edge_of.reshape(-1, 3)  # midpoints of edges (0-1, 1-2, 2-0) of each face
    v = np.vstack([vertices, 0.5 * (vertices[uniq[:, 0]] + vertices[uniq[:, 1]])])
    a, b, c = faces.T
    m01, m12, m20 = mids.T
    f = np.concatenate([
        np.column_stack([a, m01, m20]), np.column_stack([m01, b, m12]),
        np.column_stack([m20, m12, c]), np.column_stack([m01, m12, m20]),
    ])
    k = len(uniq)
    half = sp.csr_array(
        (np.full(2 * k, 0.5), (np.repeat(np.arange(k), 2), uniq.ravel())), shape=(k, n)
    )
    w = sp.csr_array(sp.vstack([weights, half @ weights]))
    return v, f, w


def timed(fn: Callable[[int], object], repeat: int) -> tuple[float, float]:
    fn(0)  # warm up
    ts = []
    for i in range(repeat):
        t0 = time.perf_counter()
        fn(i)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) * 1e3, float(np.min(ts)) * 1e3


def press_and_move(app: QApplication, overlay: QWidget, path: list[QPoint]) -> list[float]:
    """Press the left button at ``path[0]`` and move through the rest of the ``QPoint`` path:
    the seconds of each move, its events processed."""
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    times = []
    QTest.mousePress(overlay, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, path[0])
    for p in path[1:]:
        t0 = time.perf_counter()
        QTest.mouseMove(overlay, p)
        app.processEvents()
        times.append(time.perf_counter() - t0)
    return times


def window_bench(v: np.ndarray, f: np.ndarray, rig: Rig, repeat: int) -> bool:
    """Mouse events through the real window (needs an X server); True when within budget."""
    import tempfile

    from PySide6.QtCore import QPoint, QSettings, Qt
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QApplication

    from app.commands.open_mesh import OpenMeshCommand
    from app.commands.rig_commands import BindSkinCommand
    from app.main_window import MainWindow, Mode
    from geometry.mesh import TriMesh

    app = QApplication.instance() or QApplication([])
    with tempfile.TemporaryDirectory() as tmp:
        settings = QSettings(str(Path(tmp) / "bench.ini"), QSettings.Format.IniFormat)
        win = MainWindow(settings=settings, restore_layout=False)
        win.persist_layout = False
        win.resize(1280, 860)
        win.show()
        app.processEvents()
        win.undo_stack.push(OpenMeshCommand(win.document, None, TriMesh(v, f, "bench")))
        win.undo_stack.push(BindSkinCommand(win.document, rig))
        win.set_mode(Mode.SKETCH)
        win.sketch_controller.cursor_to_shadow = False
        vp = win.viewport
        app.processEvents()
        cam = vp.camera_state()
        right, up, _ = cam.frame()
        pos = joint_positions(rig, Pose.identity(rig.n_joints))
        chain = [rig.index(n) for n in ("upperarm_l", "lowerarm_l", "hand_l")]
        pts = [pos[chain[0]]]
        for k, a in enumerate(np.radians([60.0, 120.0])):
            length = np.linalg.norm(pos[chain[k + 1]] - pos[chain[k]])
            pts.append(pts[-1] + length * (np.cos(a) * right + np.sin(a) * up))
        path = [QPoint(round(float(x)), round(float(y)))
                for x, y in cam.project(resample_polyline(np.array(pts), 120))]
        overlay = vp.strokes
        left = Qt.MouseButton.LeftButton
        moves: list[float] = []
        releases: list[float] = []
        renders: list[float] = []
        real_render = vp.render
        for i in range(repeat):
            win.undo_stack.undo() if win.undo_stack.canUndo() and i else None
            app.processEvents()
            moves += press_and_move(app, overlay, path)
            with_render = i % 2 == 1
            if not with_render:
                vp.render = lambda: None  # type: ignore[method-assign]
            t0 = time.perf_counter()
            QTest.mouseRelease(overlay, left, Qt.KeyboardModifier.NoModifier, path[-1])
            dt = time.perf_counter() - t0
            vp.render = real_render  # type: ignore[method-assign]
            (renders if with_render else releases).append(dt)
        ok = win.undo_stack.undoText().startswith("Sketch")
        # baseline: the same moves with the sketch controller deaf to them (the stroke overlay
        # alone repaints: Qt composites the GL view under it every time)
        sc = win.sketch_controller
        overlay.stroke_moved.disconnect(sc._on_moved)
        handler: list[float] = []
        base = press_and_move(app, overlay, path)
        overlay.cancel()
        overlay.stroke_moved.connect(sc._on_moved)
        QTest.mousePress(overlay, left, Qt.KeyboardModifier.NoModifier, path[0])
        for p in path[1:]:
            t0 = time.perf_counter()
            QTest.mouseMove(overlay, p)  # the handlers only: repaints wait for the event loop
            handler.append(time.perf_counter() - t0)
            app.processEvents()
        overlay.cancel()
        win.close()
        app.processEvents()
    b_med, h_med = float(np.median(base)) * 1e3, float(np.median(handler)) * 1e3
    m_med, m_min = float(np.median(moves)) * 1e3, float(np.min(moves)) * 1e3
    r_med, r_min = float(np.median(releases)) * 1e3, float(np.min(releases)) * 1e3
    print(f"window: mouse move -> overlay repainted : median {m_med:7.2f} ms  min {m_min:7.2f} "
          f"ms  ({len(moves)} moves)")
    print(f"  of which the event handlers (preview): median {h_med:7.2f} ms; baseline, the "
          f"stroke overlay alone repainted: median {b_med:7.2f} ms")
    print(f"window: release -> skin updated (no render): median {r_med:7.2f} ms  min "
          f"{r_min:7.2f} ms")
    if renders:
        print(f"window: release with the render           : median "
              f"{float(np.median(renders)) * 1e3:7.2f} ms  (software GL, 1280x~700)")
    if not ok:
        print("FAILED: the strokes did not pose the arm in the window")
    return ok and m_med <= PREVIEW_BUDGET_MS and r_med <= RELEASE_BUDGET_MS


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, default=2, help="midpoint subdivision levels")
    ap.add_argument("--repeat", type=int, default=25)
    ap.add_argument("--window", action="store_true",
                    help="also send the stroke through the real window (needs an X server)")
    args = ap.parse_args(argv)
    mesh_path = DATA / "meshes" / "m2m_human_male.obj"
    rig_path = DATA / "rigs" / "m2m_human_male_rig.txt"
    if not mesh_path.exists():
        print(f"skipped: shared data not found at {DATA} (the mannequin and its rig)")
        return 0
    mesh = load_mesh(mesh_path)
    rig0 = read_rignet(rig_path, n_vertices=mesh.n_vertices)
    v, f, w = mesh.vertices, mesh.faces, rig0.weights
    for _ in range(args.levels):
        v, f, w = subdivide(v, f, w)
    rig = Rig(rig0.names, rig0.parents, rig0.rest_frames, w)
    print(f"character: m2m_human_male subdivided x{args.levels}: {len(v)} vertices, "
          f"{len(f)} faces, {rig.n_joints} joints")
    lbs = lbs_precompute(v, rig.weights)
    normals = normals_precompute(f, len(v))

    pose = Pose.identity(rig.n_joints)
    pos = joint_positions(rig, pose)
    limbs = limb_chains(rig.parents)
    chain = np.array([rig.index(n) for n in ("upperarm_l", "lowerarm_l", "hand_l")])
    cam = CameraState((0.0, 1.2, 4.0), (0.0, 1.2, 0.0), (0.0, 1.0, 0.0), 30.0, 1280, 720)
    _, _, forward = cam.frame()
    # the new arm: raised and bent, 150 mouse positions along it
    a, b = np.radians([60.0, 120.0])
    l1 = np.linalg.norm(pos[chain[1]] - pos[chain[0]])
    l2 = np.linalg.norm(pos[chain[2]] - pos[chain[1]])
    elbow = pos[chain[0]] + l1 * np.array([np.cos(a), np.sin(a), 0.0])
    hand = elbow + l2 * np.array([np.cos(b), np.sin(b), 0.0])
    pixels = np.round(cam.project(resample_polyline(np.array([pos[chain[0]], elbow, hand]), 150)))
    start = pos[chain[0]]

    def preview(i: int) -> object:
        k = 2 + (i * 37) % (len(pixels) - 2)  # partial strokes of every length
        curve = stroke_curve(pixels[:k], cam, point=start, normal=forward)
        predicted = predict_limb(rig, pos, limbs, chain, curve, normal=forward)
        return cam.project(predicted)

    def release(_i: int, skin: Callable[[np.ndarray], np.ndarray] | None = None,
                with_normals: bool = False, stretch: bool = False) -> np.ndarray:
        curve = stroke_curve(pixels, cam, point=start, normal=forward, nurbs=True)
        new_pose, _ = release_pose(rig, pose, pos, limbs, chain, curve, normal=forward,
                                   stretch=stretch)
        mats = skinning_matrices(rig, new_pose)
        pts = lbs_solve(lbs, mats) if skin is None else skin(mats)
        if with_normals:
            normals(pts)
        return pts

    # the posed skin is right: the sketched hand's vertices moved, the far foot's did not
    moved = np.linalg.norm(release(0) - v, axis=1)
    hand_w = np.asarray(w[:, [rig.index("hand_l")]].toarray()).ravel() > 0.5
    foot_w = np.asarray(w[:, [rig.index("foot_r")]].toarray()).ravel() > 0.5
    if not (moved[hand_w].min() > 0.1 and moved[foot_w].max() < 1e-9):
        print("FAILED: the released pose did not move the skin as sketched")
        return 1

    curve0 = stroke_curve(pixels, cam, point=start, normal=forward, nurbs=True)
    pose0, _ = release_pose(rig, pose, pos, limbs, chain, curve0, normal=forward)
    mats0 = skinning_matrices(rig, pose0)
    pts0 = lbs_solve(lbs, mats0)
    parts = {
        "curve (NURBS) + pose": lambda _i: release_pose(
            rig, pose, pos, limbs, chain,
            stroke_curve(pixels, cam, point=start, normal=forward, nurbs=True), normal=forward),
        "skinning matrices": lambda _i: skinning_matrices(rig, pose0),
        "LBS (sparse)": lambda _i: lbs_solve(lbs, mats0),
        "vertex normals": lambda _i: normals(pts0),
    }
    p_med, p_min = timed(preview, args.repeat * 4)
    r_med, r_min = timed(release, args.repeat)
    n_med, n_min = timed(lambda i: release(i, with_normals=True), args.repeat)
    s_med, s_min = timed(lambda i: release(i, stretch=True), args.repeat)
    b_med, b_min = timed(
        lambda i: release(i, lambda m: lbs_reference(v, rig.weights, m)), max(5, args.repeat // 3)
    )
    print(f"preview per mouse move : median {p_med:7.2f} ms  min {p_min:7.2f} ms  "
          f"(budget {PREVIEW_BUDGET_MS:.0f} ms, {p_med / PREVIEW_BUDGET_MS:.0%} of it)")
    print(f"release to skin        : median {r_med:7.2f} ms  min {r_min:7.2f} ms  "
          f"(budget {RELEASE_BUDGET_MS:.0f} ms, {r_med / RELEASE_BUDGET_MS:.0%} of it)")
    print(f"  + viewport normals   : median {n_med:7.2f} ms  min {n_min:7.2f} ms  "
          "(geometry.normals, what Viewport.update_points adds before the upload)")
    print(f"release, Stretch Limbs : median {s_med:7.2f} ms  min {s_min:7.2f} ms  "
          f"({s_med / r_med:.2f}x the release keeping lengths)")
    print(f"baseline (numpy LBS)   : median {b_med:7.2f} ms  min {b_min:7.2f} ms  "
          f"(release is {b_med / r_med:.1f}x faster)")
    for name, fn in parts.items():
        med, low = timed(fn, args.repeat)
        print(f"  of which {name:<20}: median {med:7.2f} ms  min {low:7.2f} ms")
    ok = p_med <= PREVIEW_BUDGET_MS and r_med <= RELEASE_BUDGET_MS
    if args.window:
        ok = window_bench(v, f, rig, max(4, args.repeat // 4)) and ok
    print("within budget" if ok else "OVER BUDGET (shared machine: rerun to check the noise)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
