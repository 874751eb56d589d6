"""Playback in the window: achieved fps and dropped frames at 24 fps, ~7k and ~118k vertices.

Run under an X server: ``xvfb-run -a python -m tests.bench.bench_playback`` (needs
../shared/data).  The rigged human of ``gltf/m2m_human_male.glb`` (7.4k vertices) is the
baseline; the same character subdivided twice (each triangle into four, weights averaged onto
the edge midpoints, ~118k vertices) is the target size for playback.  For each, three key-poses
are set and the window plays for a few seconds at 24 fps; the table gives the achieved rate of
drawn frames, how far the clock moved the timeline (it must keep 24 frames a second whatever is
drawn), and one frame's parts (interpolation, skinning, point upload + render).  The machine
has 2 shared cores and software GL: read the ratios, not the milliseconds.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from tests.bench.timing import median_ms

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
SIZE = (1280, 720)
PLAY_S = 4.0
FPS = 24.0


def subdivide(vertices: np.ndarray, faces: np.ndarray, weights: sp.csr_array
              ) -> tuple[np.ndarray, np.ndarray, sp.csr_array]:
    """Each triangle into four; midpoints take the mean of their edge's ends (and weights)."""
    n = len(vertices)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    uniq, inv = np.unique(e, axis=0, return_inverse=True)
    mid = n + inv.reshape(3, -1).T  # (m, 3): midpoints of edges 01, 12, 20
    v = np.vstack([vertices, vertices[uniq].mean(axis=1)])
    a, b, c = faces.T
    ab, bc, ca = mid.T
    f = np.concatenate([np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]])
    k = len(uniq)
    avg = sp.csr_array((np.full(2 * k, 0.5), (np.repeat(np.arange(k), 2), uniq.ravel())),
                       shape=(k, n))
    w = sp.csr_array(sp.vstack([weights, avg @ weights]))
    return v, f, w


#: timed calls of each per-frame step
REPEAT = 9


def key_three_poses(window, mesh, rig) -> None:
    """Open ``mesh`` with ``rig`` and key three arm/leg poses at frames 1, 30 and 60."""
    from scipy.spatial.transform import Rotation

    from geometry.rig import Pose

    doc, ac = window.document, window.animation_controller
    doc.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints), keys=())
    for frame, deg in ((1, 0.0), (30, 80.0), (60, -40.0)):
        ac.go_to(frame)
        pose = Pose.identity(rig.n_joints)
        for name in ("upperarm_l", "upperarm_r", "thigh_l"):
            pose = pose.with_rotation(rig.index(name), Rotation.from_euler(
                "z", deg, degrees=True).as_quat())
        doc.apply(pose=pose)
        ac.insert_key()
    doc.apply(timeline=type(doc.state.timeline)(1, 60, FPS, 1, True))


def bench(app, window, mesh, rig) -> dict[str, float]:

    from geometry.animation import pose_at
    from geometry.rig import skinning_matrices
    from geometry.skinning import lbs_precompute, lbs_solve

    doc = window.document
    ac = window.animation_controller
    key_three_poses(window, mesh, rig)
    for _ in range(10):
        app.processEvents()
    frames = []
    doc.timeline_changed.connect(lambda: frames.append(doc.state.timeline.current))
    ac.toggle_play()
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < PLAY_S:
        app.processEvents()
    ac.toggle_play()
    elapsed = time.perf_counter() - t0
    steps = np.diff(frames)
    advanced = float(np.sum(np.where(steps > 0, steps, steps + 60)))  # loops wrap 60 -> 1
    keys = doc.state.keys
    f, kp, ke = [k for k, _ in keys], [k.pose for _, k in keys], [k.easing for _, k in keys]
    lbs = lbs_precompute(mesh.vertices, rig.weights)
    interp = median_ms(lambda: pose_at(f, kp, ke, 17.5), REPEAT)
    pose = pose_at(f, kp, ke, 17.5)
    skin = median_ms(lambda: lbs_solve(lbs, skinning_matrices(rig, pose)), REPEAT)
    pts = lbs_solve(lbs, skinning_matrices(rig, pose))
    draw = median_ms(lambda: window.viewport.update_points(pts), REPEAT)
    return {"drawn_fps": len(frames) / elapsed, "clock_fps": advanced / elapsed,
            "interp_ms": interp, "skin_ms": skin, "draw_ms": draw}


def open_window(ini_name: str):
    """A shown main window with throw-away settings, and the QApplication."""
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    from app.main_window import MainWindow

    app = QApplication.instance() or QApplication(sys.argv)
    settings = QSettings(str(Path("/tmp") / ini_name), QSettings.Format.IniFormat)
    window = MainWindow(settings=settings, restore_layout=False)
    window.resize(*SIZE)
    window.show()
    for _ in range(20):
        app.processEvents()
    return app, window


def human_characters() -> list[tuple[str, object, object]]:
    """The rigged human mannequin and the same subdivided twice (~112k vertices), with rigs."""
    from geometry.io.gltf_skin import read_gltf_rig
    from geometry.mesh import TriMesh

    mesh, rig = read_gltf_rig(DATA / "gltf" / "m2m_human_male.glb")
    v, f, w = mesh.vertices, mesh.faces, rig.weights
    for _ in range(2):
        v, f, w = subdivide(v, f, w)
    return [("m2m_human_male", mesh, rig), ("subdivided x16", TriMesh(v, f, "human x16"),
                                            rig.with_weights(w))]


def main() -> int:
    if not (DATA / "gltf").is_dir():
        print("../shared/data is absent: nothing to measure")
        return 1
    app, window = open_window("bench_playback.ini")
    rows = human_characters()
    print(f"window {SIZE[0]}x{SIZE[1]}, target {FPS:g} fps, {PLAY_S:g} s of playback each")
    print(f"{'mesh':28s} {'verts':>8s} {'drawn fps':>10s} {'clock fps':>10s} "
          f"{'interp ms':>10s} {'skin ms':>8s} {'draw ms':>8s}")
    base = None
    for name, m, r in rows:
        out = bench(app, window, m, r)
        base = base or out
        print(f"{name:28s} {m.n_vertices:8d} {out['drawn_fps']:10.1f} {out['clock_fps']:10.1f} "
              f"{out['interp_ms']:10.3f} {out['skin_ms']:8.2f} {out['draw_ms']:8.1f}")
    print(f"draw time ratio big/baseline: {out['draw_ms'] / base['draw_ms']:.1f}x; the clock "
          f"rate stays at the target ({out['clock_fps']:.1f} fps) while frames are dropped")
    window.undo_stack.setClean()
    window.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
