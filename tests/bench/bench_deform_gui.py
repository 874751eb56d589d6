"""The Deformation dock's methods in the window: precompute, per-pose time, playback fps.

Run under an X server: ``xvfb-run -a python -m tests.bench.bench_deform_gui`` (needs
../shared/data).  The rigged human of ``gltf/m2m_human_male.glb`` (7.4k vertices) and the same
character subdivided twice (~118k vertices, see ``bench_playback``) are posed through the real
window with each method of the dock: the table gives the background precompute (simplification
included for dual-resolution), the median time of one pose change through the window (solve +
point upload + render), the solve alone, and the achieved fps of 3 s of playback at 24 fps (with
dual-resolution the coarse mesh is drawn while playing when the fine one is slower than a frame).
LBS in the same run is the baseline.  2 shared cores and software GL: read the ratios.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

from tests.bench.bench_playback import human_characters, key_three_poses, open_window

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
SIZE = (1280, 720)
PLAY_S = 3.0
FPS = 24.0
METHODS = ("LBS", "DQS", "TAUBIN_FULL", "DUAL_RESOLUTION")


def wait_ready(app, dc, limit_s: float = 120.0) -> float:
    t = time.perf_counter()
    while not (dc.ready and not dc.busy):
        app.processEvents()
        time.sleep(0.01)  # leave the worker thread the interpreter
        if time.perf_counter() - t > limit_s:
            raise RuntimeError("precompute did not finish")
    return time.perf_counter() - t


def bench(app, window, mesh, rig) -> list[dict[str, float]]:

    from app.commands.deform_commands import SetSmoothingCommand

    doc = window.document
    ac, dc = window.animation_controller, window.deform_controller
    window.undo_stack.push(SetSmoothingCommand(doc, method="LBS"))  # no precompute of the
    wait_ready(app, dc)  # previous method for the new mesh
    key_three_poses(window, mesh, rig)
    rows = []
    for method in METHODS:
        window.undo_stack.push(SetSmoothingCommand(doc, method=method))
        pre = wait_ready(app, dc)
        for _ in range(10):
            app.processEvents()
        dc._measure_fine_draw()
        times, solves = [], []
        for k in range(9):
            ac.go_to(5 + 5 * k)
            t = time.perf_counter()
            window.skin_model.update()
            times.append(1e3 * (time.perf_counter() - t))
            solves.append(dc.solve_ms if method != "LBS" else float("nan"))
        frames: list[int] = []

        def count() -> None:
            frames.append(doc.state.timeline.current)  # noqa: B023 - read within this loop

        doc.timeline_changed.connect(count)
        coarse_seen = False
        ac.toggle_play()
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < PLAY_S:
            app.processEvents()
            coarse_seen = coarse_seen or dc.showing_coarse
        ac.toggle_play()
        elapsed = time.perf_counter() - t0
        doc.timeline_changed.disconnect(count)
        t = time.perf_counter()
        while dc.showing_coarse and time.perf_counter() - t < 2.0:
            app.processEvents()
        rows.append(dict(method=method, pre_s=pre, frame_ms=statistics.median(times),
                         solve_ms=float(np.nanmedian(solves)) if method != "LBS" else 0.0,
                         fine_draw_ms=dc.fine_draw_ms, fps=len(frames) / elapsed,
                         coarse=coarse_seen))
    return rows


def main() -> int:
    if not (DATA / "gltf").is_dir():
        print("../shared/data is absent: nothing to measure")
        return 1
    app, window = open_window("bench_deform_gui.ini")
    print(f"window {SIZE[0]}x{SIZE[1]}, playback {FPS:g} fps, {PLAY_S:g} s per method")
    for name, m, r in human_characters():
        print(f"\n{name}: {m.n_vertices:,} vertices, {m.n_faces:,} faces")
        print(f"   {'method':16s} {'prep s':>7s} {'pose ms':>8s} {'solve ms':>9s} "
              f"{'fine draw':>9s} {'play fps':>9s} coarse-while-playing")
        rows = bench(app, window, m, r)
        base = rows[0]["frame_ms"]
        for x in rows:
            print(f"   {x['method']:16s} {x['pre_s']:7.2f} {x['frame_ms']:8.1f} "
                  f"{x['solve_ms']:9.2f} {x['fine_draw_ms']:9.1f} {x['fps']:9.1f} "
                  f"{'yes' if x['coarse'] else 'no'}   (pose {x['frame_ms'] / base:.1f}x LBS)")
    window.undo_stack.setClean()
    window.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
