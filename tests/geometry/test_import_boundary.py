"""geometry is importable on its own: no Qt, VTK or pyvista module gets loaded by it."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.conftest import REPO

FORBIDDEN = ("PySide6", "shiboken6", "vtk", "vtkmodules", "pyvista", "pyvistaqt", "superqt",
             "app", "widgets")


def test_geometry_import_loads_no_gui_module() -> None:
    code = (
        "import sys, json, pkgutil, importlib, geometry\n"
        "for m in pkgutil.walk_packages(geometry.__path__, 'geometry.'):\n"
        "    importlib.import_module(m.name)\n"
        "print(json.dumps(sorted({k.split('.')[0] for k in sys.modules})))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
    )
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert "geometry" in loaded and "numpy" in loaded
    assert loaded.isdisjoint(FORBIDDEN), sorted(loaded & set(FORBIDDEN))
