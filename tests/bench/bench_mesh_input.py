"""Benchmark of mesh input: load (every format), validate and repair on the largest shared meshes.

Run: ``python -m tests.bench.bench_mesh_input [NAME ...]`` (needs ../shared/data; default
scorpion_100k and lucy_100k).  Each time is the best of 3.  Baselines measured in the same run:
pymeshlab's own OBJ import (``x pymeshlab load``) and pymeshlab's topological measures
(``x pymeshlab topo``), so the ratios say what our strictness and extra checks cost whatever the
machine's load.  The machine has 2 cores shared with other work: read absolute times as rough.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from geometry.io.meshio import load_mesh, open_mesh
from geometry.repair import repair_mesh
from geometry.validate import validate_mesh

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
DEFAULT = ("scorpion_100k", "lucy_100k")


def best(fn: Callable[[], object], repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _write_formats(mesh, folder: Path) -> dict[str, Path]:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(mesh.vertices, mesh.faces))
    out = {}
    for ext in ("ply", "stl", "off"):
        p = folder / f"m.{ext}"
        ms.save_current_mesh(str(p), binary=ext != "off") if ext != "off" else \
            ms.save_current_mesh(str(p))
        out[ext] = p
    return out


def bench(name: str) -> None:
    import pymeshlab

    path = DATA / "meshes" / f"{name}.obj"
    mesh = load_mesh(path)

    def pml_load() -> None:
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(path))
        ms.current_mesh().face_matrix()

    def pml_topo() -> None:
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(mesh.vertices, mesh.faces))
        ms.get_topological_measures()

    t_pml_load, t_pml_topo = best(pml_load), best(pml_topo)
    t_load = best(lambda: load_mesh(path))
    t_val = best(lambda: validate_mesh(mesh))
    t_rep = best(lambda: repair_mesh(mesh))
    # a mesh that needs every repair: triangle soup (3 vertices per face), all faces reversed
    soup = type(mesh)(mesh.vertices[mesh.faces[:, ::-1].reshape(-1)],
                      np.arange(3 * mesh.n_faces).reshape(-1, 3))
    t_rep_soup = best(lambda: repair_mesh(soup), repeat=1)
    t_open = best(lambda: open_mesh(path))
    print(f"{name}: {mesh.n_vertices} vertices, {mesh.n_faces} faces")
    print(f"  baseline pymeshlab OBJ load   {t_pml_load * 1e3:7.1f} ms")
    print(f"  baseline pymeshlab topo       {t_pml_topo * 1e3:7.1f} ms")
    print(f"  load_mesh (OBJ)               {t_load * 1e3:7.1f} ms  "
          f"({t_load / t_pml_load:.2f} x pymeshlab load)")
    print(f"  validate_mesh                 {t_val * 1e3:7.1f} ms  "
          f"({t_val / t_pml_topo:.2f} x pymeshlab topo)")
    print(f"  repair_mesh (clean mesh)      {t_rep * 1e3:7.1f} ms")
    print(f"  repair_mesh (soup, reversed)  {t_rep_soup * 1e3:7.1f} ms")
    print(f"  open_mesh (load, validate, repair)    {t_open * 1e3:7.1f} ms")
    with tempfile.TemporaryDirectory() as tmp:
        for ext, p in _write_formats(mesh, Path(tmp)).items():
            t = best(lambda p=p: load_mesh(p))
            print(f"  load_mesh ({ext.upper()}{', binary' if ext != 'off' else ''})"
                  f"{'':{14 - len(ext) - (8 if ext != 'off' else 0)}}{t * 1e3:7.1f} ms")


def main(argv: list[str]) -> int:
    if not (DATA / "meshes").is_dir():
        print(f"skipped: {DATA} is absent")
        return 0
    for name in argv or DEFAULT:
        bench(name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
