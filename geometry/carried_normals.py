"""Fine normals carried by the coarse mesh: rest normals turned with the coarse surface.

Each coarse vertex has a frame (its normal and a tangent towards a fixed neighbour); the
rotation of that frame from rest to pose, blended at a fine vertex by the coarse-to-fine
interpolation (:func:`geometry.displacement.interpolation_matrix`), turns the fine vertex's rest
normal.  Cheaper than recomputing the fine normals from the fine faces; exact under a rigid
motion, an approximation where the coarse surface stretches (``tests/bench/bench_dualres.py``
reports the angle to the exact normals).

References
----------
Chen, Wu, Lin, Su (2009), section IV-D (the fine mesh follows the coarse one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from geometry.displacement import DisplacementMap, interpolation_matrix
from geometry.normals import cross_rows, dot_rows, unit_rows
from geometry.types import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class CarriedNormals:
    """Fine normals as rest normals rotated with the coarse surface around them.

    Parameters
    ----------
    rest_normals : (nf, 3) float64
        Fine unit normals in the pose the binding was made in.
    blend : (nf, nc) scipy.sparse.csr_array
        Barycentric weights of each fine vertex's coarse face (MLS vertices: 1 at their
        plane's centre vertex).
    reference : (nc,) int64
        A neighbour of each coarse vertex that fixes its tangent direction.
    rest_frames : (nc, 3, 3) float64
        Orthonormal frames (rows: tangent, bitangent, normal) of the coarse vertices at rest.
    """

    rest_normals: FloatArray
    blend: sp.csr_array
    reference: IntArray
    rest_frames: FloatArray


def _vertex_frames(
    cv: FloatArray, cn: FloatArray, reference: IntArray
) -> FloatArray:
    t = cv[reference] - cv
    t = t - dot_rows(t, cn)[:, None] * cn
    t = unit_rows(t)
    return np.stack([t, cross_rows(cn, t), cn], axis=1)


def carried_normals_precompute(
    dmap: DisplacementMap, fine_rest_normals: FloatArray, coarse_rest_vertices: FloatArray
) -> CarriedNormals:
    """Precompute :func:`carried_normals` for a binding.

    Parameters
    ----------
    dmap : DisplacementMap
    fine_rest_normals : (nf, 3) float64
    coarse_rest_vertices : (nc, 3) float64
        The coarse mesh the binding was made against.

    Returns
    -------
    CarriedNormals
    """
    cv = np.asarray(coarse_rest_vertices, dtype=np.float64)
    cn = dmap.normals(cv)
    f = dmap.coarse_faces
    # Each coarse vertex's reference neighbour fixes its tangent: the neighbour whose edge is
    # most perpendicular to the normal (an edge along the normal would give an unstable frame).
    corner = f.ravel()
    nxt = np.roll(f, -1, axis=1).ravel()
    e = cv[nxt] - cv[corner]
    tangential = e - dot_rows(e, cn[corner])[:, None] * cn[corner]
    score = dot_rows(tangential, tangential) / np.maximum(dot_rows(e, e), 1e-300)
    order = np.lexsort((-score, corner))
    first = np.ones(order.size, dtype=bool)
    first[1:] = corner[order][1:] != corner[order][:-1]
    reference = np.arange(dmap.n_coarse, dtype=np.int64)
    reference[corner[order[first]]] = nxt[order[first]]
    return CarriedNormals(
        np.ascontiguousarray(fine_rest_normals, dtype=np.float64),
        interpolation_matrix(dmap),
        reference,
        _vertex_frames(cv, cn, reference),
    )


def carried_normals(
    data: CarriedNormals, coarse_vertices: FloatArray, coarse_normals: FloatArray
) -> FloatArray:
    """Approximate fine normals: the rest normals turned by the blended coarse-vertex rotations.

    Cheaper than recomputing the fine normals from the fine faces (a product with a
    ``(nf, nc)`` matrix of three entries per row instead of two with ``(2mf, nf)`` and
    ``(nf, mf)``); exact under a rigid motion, an approximation where the coarse surface
    stretches (the benchmark reports the angle to the exact normals).

    Parameters
    ----------
    data : CarriedNormals
    coarse_vertices, coarse_normals : (nc, 3) float64
        The posed (smoothed) coarse mesh and its unit vertex normals.

    Returns
    -------
    (nf, 3) float64
        Unit normals.
    """
    return carried_apply(data, data.blend @ carried_rotations(data, coarse_vertices,
                                                                  coarse_normals))


def carried_rotations(
    data: CarriedNormals, coarse_vertices: FloatArray, coarse_normals: FloatArray
) -> FloatArray:
    """The rotation of each coarse vertex's frame from rest to pose, ``(nc, 9)`` row-major.

    Blended at the fine vertices (``data.blend @ rotations``, possibly stacked with other
    coarse fields into one product) and applied by :func:`carried_apply`.
    """
    # The posed frame (rows t, b, n) on coordinate rows, as _vertex_frames makes it; then
    # R = F_posedᵀ F_rest = t_p t_rᵀ + b_p b_rᵀ + n_p n_rᵀ maps a rest vector to the posed one,
    # entry by entry (three times faster than building the frames and a batched matmul).
    cv = np.ascontiguousarray(np.asarray(coarse_vertices, dtype=np.float64).T)
    n = np.ascontiguousarray(np.asarray(coarse_normals, dtype=np.float64).T)
    t = np.take(cv, data.reference, axis=1) - cv
    t -= (t * n).sum(axis=0) * n
    t *= 1.0 / np.sqrt(np.maximum((t * t).sum(axis=0), 1e-300))
    b = np.stack([n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2],
                  n[0] * t[1] - n[1] * t[0]])
    rest = data.rest_frames
    out = np.empty((cv.shape[1], 9))
    for i in range(3):
        for j in range(3):
            out[:, 3 * i + j] = (t[i] * rest[:, 0, j] + b[i] * rest[:, 1, j]
                                 + n[i] * rest[:, 2, j])
    return out


def carried_apply(data: CarriedNormals, blended: FloatArray) -> FloatArray:
    """Unit fine normals from the blended rotations ``(nf, 9)`` of :func:`carried_rotations`."""
    m = blended
    r = data.rest_normals
    n = np.empty_like(r)
    # (M r) written out: einsum over (nf, 3, 3) is several times slower here.
    n[:, 0] = m[:, 0] * r[:, 0] + m[:, 1] * r[:, 1] + m[:, 2] * r[:, 2]
    n[:, 1] = m[:, 3] * r[:, 0] + m[:, 4] * r[:, 1] + m[:, 5] * r[:, 2]
    n[:, 2] = m[:, 6] * r[:, 0] + m[:, 7] * r[:, 1] + m[:, 8] * r[:, 2]
    return unit_rows(n)
