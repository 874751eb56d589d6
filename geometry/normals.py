"""Per-vertex normals, split into a precompute (connectivity) and a cheap per-frame solve.

A deforming character needs fresh normals every frame; ``vtkPolyDataNormals`` takes ~25 ms at
100k vertices here, whereas a sparse face-to-vertex sum over the face normals is a few ms.

References
----------
Chen, Wu, Lin, Su (2009), section IV: the deformed mesh (LBS, smoothing) is redrawn every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from geometry.types import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class NormalsOperator:
    """Precomputed face-to-vertex incidence of a fixed connectivity.

    Parameters
    ----------
    faces : (m, 3) int64
        Triangles.
    incidence : (n, m) sparse csr float64
        1 where vertex i is a corner of face j.
    """

    faces: IntArray
    incidence: sp.csr_matrix

    def __call__(self, vertices: FloatArray) -> FloatArray:
        """Area-weighted unit vertex normals of ``vertices`` (n, 3); isolated vertices get +Z."""
        v = np.asarray(vertices, dtype=np.float64)
        f = self.faces
        # The cross product's length is twice the face area: this weights by area for free.
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        vn = self.incidence @ fn
        length = np.linalg.norm(vn, axis=1)
        bad = length <= 1e-300
        vn[bad] = (0.0, 0.0, 1.0)
        length[bad] = 1.0
        return vn / length[:, None]


def normals_precompute(faces: IntArray, n_vertices: int) -> NormalsOperator:
    """Build the operator that computes vertex normals for one connectivity.

    Parameters
    ----------
    faces : (m, 3) int64
        Triangles, indices below ``n_vertices``.
    n_vertices : int
        Number of vertices.

    Returns
    -------
    NormalsOperator
        Call it with ``(n, 3)`` positions to get ``(n, 3)`` unit normals.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV (per-frame redraw of the skinned mesh).
    """
    f = np.asarray(faces, dtype=np.int64)
    m = f.shape[0]
    rows = f.ravel()
    cols = np.repeat(np.arange(m, dtype=np.int64), 3)
    inc = sp.csr_matrix((np.ones(3 * m), (rows, cols)), shape=(n_vertices, m))
    return NormalsOperator(f, inc)


def vertex_normals(vertices: FloatArray, faces: IntArray) -> FloatArray:
    """Area-weighted unit vertex normals (one-shot form of :func:`normals_precompute`).

    Parameters
    ----------
    vertices : (n, 3) float64
        Positions.
    faces : (m, 3) int64
        Triangles.

    Returns
    -------
    (n, 3) float64
        Unit normals; vertices in no face get ``(0, 0, 1)``.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV.
    """
    return normals_precompute(faces, len(vertices))(vertices)
