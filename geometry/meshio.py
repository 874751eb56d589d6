"""Reading triangle meshes from OBJ, PLY, STL, OFF and glTF/GLB files into arrays.

Every failure raises :class:`geometry.errors.MeshReadError` naming the file and the problem.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from geometry.errors import MeshReadError
from geometry.mesh import TriMesh

logger = logging.getLogger(__name__)

#: File endings :func:`load_mesh` reads.
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")


def load_mesh(path: str | Path) -> TriMesh:
    """Read a triangle mesh.

    Parameters
    ----------
    path : str or Path
        An ``.obj``, ``.ply``, ``.stl``, ``.off``, ``.gltf`` or ``.glb`` file.

    Returns
    -------
    TriMesh
        Vertices ``(n, 3) float64`` and faces ``(m, 3) int64`` as stored in the file
        (no welding, no repair: see :mod:`geometry.repair`).

    Raises
    ------
    MeshReadError
        If the file is missing, unreadable, of an unknown type, or holds no triangles.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshReadError(
            f"{path.name}: unknown mesh type {suffix or '(none)'}; "
            f"DualPose reads {', '.join(MESH_SUFFIXES)}"
        )
    if not path.is_file():
        raise MeshReadError(f"{path}: no such file")
    if suffix in (".gltf", ".glb"):
        from geometry.gltf_io import read_gltf_mesh

        mesh = read_gltf_mesh(path)
    else:
        mesh = _load_with_pymeshlab(path)
    if mesh.n_faces == 0:
        raise MeshReadError(f"{path.name}: the file holds no triangles")
    return mesh


def _load_with_pymeshlab(path: Path) -> TriMesh:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    try:
        ms.load_new_mesh(str(path))
    except pymeshlab.PyMeshLabException as exc:
        detail = " ".join(str(exc).split())
        raise MeshReadError(f"{path.name}: not a readable mesh ({detail})") from None
    m = ms.current_mesh()
    vertices = np.asarray(m.vertex_matrix(), dtype=np.float64)
    faces = np.asarray(m.face_matrix(), dtype=np.int64)
    return TriMesh(vertices, faces, path.stem)
