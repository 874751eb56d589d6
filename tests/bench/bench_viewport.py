"""Benchmark of the viewport's per-frame path: in-place point updates versus re-adding the mesh.

Run under an X server: ``xvfb-run -a python -m tests.bench.bench_viewport [MESH.obj ...]``
(default: the 100k-vertex meshes of ../shared/data).  Each row times, on the same mesh and in the
same run, (a) our normals (sparse, precomputed) against ``vtkPolyDataNormals``, and (b) one frame
of ``Viewport.update_points`` + render against replacing the mesh actor (what a naive per-frame
``add_mesh`` costs).  The machine has 2 shared cores: read the ratios, not the milliseconds.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from tests.bench.timing import median_ms

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "meshes"
DEFAULT = ["scorpion_100k.obj", "lucy_100k.obj", "human_man_smpl.obj"]
SIZE = (1280, 720)
#: timed calls of each step
REPEAT = 7


def bench_one(vp, app, path: Path) -> str:
    import pyvista as pv

    from geometry.io.meshio import load_mesh
    from geometry.normals import normals_precompute

    mesh = load_mesh(path)
    v, f = mesh.vertices, mesh.faces
    op = normals_precompute(f, len(v))
    ours = median_ms(lambda: op(v), REPEAT)
    poly = pv.PolyData.from_regular_faces(v, f)
    vtk = median_ms(lambda: poly.compute_normals(cell_normals=False, split_vertices=False),
                    REPEAT)
    vp.set_mesh(v, f)
    app.processEvents()
    rng = np.random.default_rng(0)
    wobble = [v + rng.normal(scale=1e-3 * mesh.bbox_diagonal, size=v.shape) for _ in range(3)]
    k = iter(range(10**9))

    def update() -> None:
        vp.update_points(wobble[next(k) % 3])  # renders once

    def readd() -> None:
        w = wobble[next(k) % 3]
        p = pv.PolyData.from_regular_faces(w.astype(np.float32), f)
        p.point_data["Normals"] = op(w).astype(np.float32)
        vp.plotter.add_mesh(p, name="mesh", color=(0.8, 0.74, 0.68), render=False,
                            reset_camera=False)
        vp.plotter._render_now()

    up = median_ms(update, REPEAT)
    re = median_ms(readd, REPEAT)
    vp.set_mesh(None, None)
    return (f"{path.stem:<22}{len(v):>8}  {ours:>7.1f}ms {vtk:>7.1f}ms {vtk / ours:>5.1f}  "
            f"{up:>7.1f}ms {re:>7.1f}ms {re / up:>5.1f}")


def main(names: list[str]) -> int:
    from PySide6.QtWidgets import QApplication

    from widgets.viewport import Viewport

    app = QApplication.instance() or QApplication([])
    vp = Viewport()
    vp.resize(*SIZE)
    vp.show()
    app.processEvents()
    print(f"{'mesh':<22}{'verts':>8}  {'normals':>8} {'vtk':>8} {'x':>5}  "
          f"{'update':>8} {'re-add':>8} {'x':>5}")
    for name in names:
        path = Path(name) if Path(name).exists() else DATA / name
        if not path.exists():
            print(f"{name}: not found (needs ../shared/data)")
            continue
        print(bench_one(vp, app, path), flush=True)
    vp.close_plotter()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or DEFAULT))
