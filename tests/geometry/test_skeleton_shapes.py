"""Synthetic shapes with a known skeleton, built by the skeleton tests (and checks of them)."""

from __future__ import annotations

import numpy as np
import pymeshlab

from geometry.mesh import TriMesh


def plus_mesh(arm: float = 1.0, half_width: float = 0.15, *, edge: float = 0.04) -> TriMesh:
    """A closed plus-shaped figure: four square tubes of ``half_width`` meeting at the origin.

    The arms run along ±x and ±y to ``arm``; the true skeleton has 4 end points near
    ``(±arm, 0, 0)``, ``(0, ±arm, 0)`` and one joint at the origin.  The extruded polygon is
    remeshed isotropically to edges of about ``edge``, like a scanned or modelled surface.
    """
    a, L = half_width, arm
    poly = np.array(
        [
            (L, -a),
            (L, a),
            (a, a),
            (a, L),
            (-a, L),
            (-a, a),
            (-L, a),
            (-L, -a),
            (-a, -a),
            (-a, -L),
            (a, -L),
            (a, -a),
        ]
    )  # counter-clockwise
    n = poly.shape[0]
    top = np.column_stack([poly, np.full(n, a)])
    bot = np.column_stack([poly, np.full(n, -a)])
    v = np.vstack([bot, top, [[0, 0, -a], [0, 0, a]]])
    cb, ct = 2 * n, 2 * n + 1
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(ct, n + i, n + j), (cb, j, i), (i, j, n + j), (i, n + j, n + i)]
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=np.array(faces, dtype=np.int32)))
    ms.meshing_isotropic_explicit_remeshing(
        iterations=6, targetlen=pymeshlab.PureValue(edge), featuredeg=30.0, adaptive=False
    )
    m = ms.current_mesh()
    return TriMesh(m.vertex_matrix(), m.face_matrix().astype(np.int64), "plus")


def test_plus_mesh_is_closed_with_the_prism_volume() -> None:
    m = plus_mesh()
    e = np.sort(np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]), 1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert np.all(counts == 2)  # watertight
    a, b, c = (m.vertices[m.faces[:, k]] for k in range(3))
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6
    # plus area = 4 arms (L - a) * 2a + centre (2a)^2, times the thickness 2a
    expected = (4 * (1.0 - 0.15) * 0.3 + 0.3**2) * 0.3
    assert abs(vol - expected) < 0.01 * expected
