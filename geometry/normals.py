"""Per-vertex normals, split into a precompute (connectivity) and a cheap per-frame solve.

A deforming character needs fresh normals every frame; ``vtkPolyDataNormals`` takes ~25 ms at
100k vertices here.  The operator below runs one compiled kernel (:mod:`geometry.kernels`):
the cross product of every face's edges, then at each vertex the sum of its faces' normals read
through a vertex -> face CSR in face order, and the normalization, split over the cores.  Its
reference (:meth:`NormalsOperator.reference`) is the numpy form: both edge vectors of every
face from one sparse product and the area-weighted sum at the vertices by a second one; its
incidence product scatters over the whole face array and grew 37x from 50k to 800k vertices.

References
----------
Chen, Wu, Lin, Su (2009), section IV: the deformed mesh (LBS, smoothing) is redrawn every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from geometry import kernels
from geometry.types import FloatArray, IntArray


def cross_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product over the last axis, broadcasting (written out: np.cross is several times
    slower on long ``(k, 3)`` arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def dot_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot product over the last axis: ``(..., 3)`` by ``(..., 3)`` gives ``(...)``."""
    return np.einsum("...i,...i->...", a, b)


def unit_rows(a: FloatArray) -> FloatArray:
    """The vectors of the last axis scaled to unit length; zero vectors stay zero."""
    length2 = dot_rows(a, a)
    # Zero vectors stay zero: 1/sqrt(tiny) times 0.
    inv = 1.0 / np.sqrt(np.maximum(length2, 1e-300))
    return a * inv[..., None]


#: The normal of a vertex that has none (in no face, or only in faces without area): a unit
#: vector, so that renderers and exporters that expect unit normals get one.
ISOLATED_NORMAL = (0.0, 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class NormalsOperator:
    """Sparse operators that give area-weighted unit vertex normals of one connectivity.

    Parameters
    ----------
    edges : (2m, n) scipy.sparse.csr_array
        Rows ``f`` and ``m + f`` give the edge vectors ``v1 - v0`` and ``v2 - v0`` of face ``f``.
    incidence : (n, m) scipy.sparse.csr_array
        Face -> vertex incidence.
    faces : (m, 3) int32
        The triangles, for the kernel.
    vf_indptr : (n + 1,) int64
    vf_faces : (3m,) int32
        The faces of each vertex in face order (CSR), for the kernel.
    """

    edges: sp.csr_array
    incidence: sp.csr_array
    faces: IntArray
    vf_indptr: IntArray
    vf_faces: IntArray

    @property
    def n_vertices(self) -> int:
        return int(self.incidence.shape[0])

    def __call__(self, vertices: FloatArray, *, fill: FloatArray = ISOLATED_NORMAL) -> FloatArray:
        """Unit normals ``(n, 3)`` of ``vertices`` ``(n, 3)``.

        A vertex without a normal (in no face, or only in faces without area, so that its
        area-weighted sum is zero) gets ``fill``: :data:`ISOLATED_NORMAL` by default.
        The numpy form until the kernels are compiled (:func:`geometry.kernels.ready`).
        """
        if not kernels.ready():
            return self.reference(vertices, fill=fill)
        return kernels.vertex_normals_kernel(
            vertices, self.faces, self.vf_indptr, self.vf_faces,
            np.asarray(fill, dtype=np.float64).reshape(3),
        )

    def reference(
        self, vertices: FloatArray, *, fill: FloatArray = ISOLATED_NORMAL
    ) -> FloatArray:
        """The numpy form of :meth:`__call__` (two sparse products): the kernel's cross-check."""
        e = self.edges @ np.asarray(vertices, dtype=np.float64)
        m = e.shape[0] // 2
        # The cross product's length is twice the face area: this weights by area for free.
        vn = self.incidence @ cross_rows(e[:m], e[m:])
        length2 = np.einsum("ij,ij->i", vn, vn)
        bad = length2 <= 1e-300
        vn[bad] = fill
        length2[bad] = 1.0
        vn /= np.sqrt(length2)[:, None]
        return vn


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
    inc = sp.csr_array(
        (np.ones(3 * m), (f.ravel(), np.repeat(np.arange(m), 3))), shape=(n_vertices, m)
    )
    rows = np.repeat(np.arange(2 * m), 2)
    cols = np.concatenate(
        [np.stack([f[:, 1], f[:, 0]], axis=1).ravel(), np.stack([f[:, 2], f[:, 0]], axis=1).ravel()]
    )
    edges = sp.csr_array((np.tile([1.0, -1.0], 2 * m), (rows, cols)), shape=(2 * m, n_vertices))
    # The vertex -> face CSR of the kernel, faces in increasing order within each vertex.
    flat = f.ravel()
    order = np.argsort(flat, kind="stable")
    vf_indptr = np.zeros(n_vertices + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n_vertices), out=vf_indptr[1:])
    vf_faces = (order // 3).astype(np.int32)
    return NormalsOperator(edges, inc, f.astype(np.int32), vf_indptr, vf_faces)


def vertex_normals(
    vertices: FloatArray, faces: IntArray, *, fill: FloatArray = ISOLATED_NORMAL
) -> FloatArray:
    """Area-weighted unit vertex normals (one-shot form of :func:`normals_precompute`).

    Parameters
    ----------
    vertices : (n, 3) float64
        Positions.
    faces : (m, 3) int64
        Triangles.
    fill : (3,) float64
        The normal of a vertex that has none: in no face (isolated), or only in faces without
        area.  Default :data:`ISOLATED_NORMAL`, ``(0, 0, 1)``; bone binding passes zeros, which
        its visibility test reads as "no normal" (:mod:`geometry.binding`).

    Returns
    -------
    (n, 3) float64
        Unit normals, and ``fill`` where there is none.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV.
    """
    return normals_precompute(faces, len(vertices))(vertices, fill=fill)
