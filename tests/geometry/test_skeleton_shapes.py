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


def eared_body(left: float = 0.15, right: float = 0.15, *, voxel: float = 0.025) -> TriMesh:
    """An ellipsoid body (radii 0.5, 0.5, 1.2 along x, y, z) with a thin tail to z = -2.2, two
    thin ears (radius 0.03) on its back at x = ±0.18, z = 0.8, reaching ``left`` / ``right``
    above the surface, and two low dome bumps (radius 0.08) that mirror nothing.

    Mirror plane x = 0; the true end points are the tail tip, the nose (z = 1.2) and the two
    ear tips.  Made by marching cubes over the union of the parts (pymeshlab).
    """

    def ear(x0: float, h: float) -> str:
        return (f"(sqrt((x-({x0}))^2+(y-min(max(y,0.25),{0.326 + h - 0.03}))^2+(z-0.8)^2)"
                "-0.03)")

    parts = [
        "(sqrt((x/0.5)^2+(y/0.5)^2+(z/1.2)^2)-1)*0.5",
        "(sqrt(x^2+y^2+(z-min(max(z,-2.2),-1.0))^2)-0.06)",
        ear(0.18, left),
        ear(-0.18, right),
        "(sqrt((x-0.47)^2+y^2+z^2)-0.08)",
        "(sqrt((x+0.2)^2+(y-0.43)^2+(z+0.5)^2)-0.08)",
    ]
    expr = parts[0]
    for p in parts[1:]:
        expr = f"min({expr},{p})"
    ms = pymeshlab.MeshSet()
    ms.create_implicit_surface(expr=expr, voxelsize=voxel, minx=-0.6, miny=-0.6, minz=-2.3,
                               maxx=0.6, maxy=0.6, maxz=1.3)
    m = ms.current_mesh()
    return TriMesh(m.vertex_matrix(), m.face_matrix().astype(np.int64), "eared")
