"""Small rigs that tests of several packages share."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.mesh import TriMesh
from geometry.rig import Pose, Rig, frames_from_positions, skinning_matrices

#: a body (0-1-2) with two arms off joint 2 (3-4, 5-6)
T_POSITIONS = np.array(
    [[0, 0, 0], [0, 1, 0], [0, 2, 0], [1, 2, 0], [2, 2, 0], [-1, 2, 0], [-2, 2, 0]], float
)
T_PARENTS = np.array([-1, 0, 1, 2, 3, 2, 5])


def t_rig() -> Rig:
    """The T-shaped rig of :data:`T_POSITIONS` and :data:`T_PARENTS`, joints ``j0``..``j6``."""
    return Rig(tuple(f"j{i}" for i in range(7)), T_PARENTS, frames_from_positions(T_POSITIONS))


def dense_lbs(vertices: np.ndarray, weights: np.ndarray, skin: np.ndarray) -> np.ndarray:
    """Linear blend skinning written out densely, an oracle independent of
    :mod:`geometry.skinning`: ``(n, 3)`` vertices, ``(n, j)`` weights, ``(j, 4, 4)`` skinning
    matrices."""
    moved = np.einsum("jab,nb->nja", skin[:, :3, :3], vertices) + skin[None, :, :3, 3]
    return np.einsum("nj,nja->na", weights, moved)


def posed_lbs(vertices: np.ndarray, rig: Rig, pose: Pose) -> np.ndarray:
    """:func:`dense_lbs` of a rig's weights in a pose."""
    return dense_lbs(vertices, rig.weights.toarray(), skinning_matrices(rig, pose))


def rigged(shared_data: Path, stem: str) -> tuple[TriMesh, Rig]:
    """A mesh of the shared data and its RigNet rig: ``meshes/STEM.obj``, ``rigs/STEM_rig.txt``."""
    mesh = load_mesh(shared_data / "meshes" / f"{stem}.obj")
    return mesh, read_rignet(shared_data / "rigs" / f"{stem}_rig.txt", n_vertices=mesh.n_vertices)
