"""Skin weights of the coarse mesh of ``DUAL_RESOLUTION`` (:mod:`geometry.deform`): the fine
weights transferred to it, fitted through the coarse-to-fine interpolation, averaged over it,
and pruned to a few influences per vertex.

References
----------
Chen, Wu, Lin, Su (2009), section IV-D (the coarse mesh is skinned by the same skeleton).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry.closest import closest_points
from geometry.mesh import TriMesh
from geometry.parts import part_groups
from geometry.types import FloatArray, IntArray


def transfer_weights(
    mesh: TriMesh, weights: sp.csr_array, points: FloatArray, *, max_influences: int = 4,
    parts: tuple[IntArray, IntArray] | None = None,
) -> sp.csr_array:
    """Skin weights at arbitrary points: interpolated at their closest point on the mesh.

    Parameters
    ----------
    mesh : TriMesh
        The mesh that carries ``weights``.
    weights : (n, J) sparse
    points : (k, 3) float64
        E.g. the coarse mesh's vertices.
    max_influences : int
        Keep the largest this many per point, renormalized to sum to one.
    parts : ((n,) int64, (k,) int64), optional
        Part labels of the mesh's vertices and of the points
        (:func:`geometry.parts.matched_parts`): a point takes its weights from the faces
        of its own part (a coarse finger from its finger, not the next one).

    Returns
    -------
    (k, J) scipy.sparse.csr_array

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-D (the coarse mesh is skinned with the fine mesh's rig).
    """
    w = sp.csr_array(weights, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    f = mesh.faces
    v = mesh.vertices
    face = np.zeros(p.shape[0], dtype=np.int64)
    b = np.zeros((p.shape[0], 3))
    groups = part_groups(None if parts is None else parts[1],
                         None if parts is None else parts[0][f[:, 0]], p.shape[0], f.shape[0])
    for members, faces_of in groups:
        face[members], b[members], _ = closest_points(p[members], v, f[faces_of],
                                                      face_ids=faces_of)
    rows = np.arange(p.shape[0])
    interp = sp.csr_array(
        (b.ravel(), (np.repeat(rows, 3), f[face].ravel())), shape=(p.shape[0], v.shape[0])
    )
    out = sp.csr_array(interp @ w)
    empty = np.flatnonzero(np.asarray(out.sum(axis=1)).ravel() <= 0)
    weighted = np.flatnonzero(np.diff(w.indptr) > 0)
    if empty.size and weighted.size:
        # A point whose closest face carries no weight (vertices a hole filling added, say,
        # that the rig file does not know) takes the nearest weighted vertex's: an empty row
        # would have no skin at all (a zero dual quaternion).
        _, near = cKDTree(v[weighted]).query(p[empty])
        fill = sp.csr_array(
            (np.ones(empty.size), (empty, weighted[np.asarray(near, dtype=np.int64)])),
            shape=(p.shape[0], v.shape[0]),
        )
        out = sp.csr_array(out + fill @ w)
    return prune_weights(out, max_influences=max_influences)


def fit_coarse_weights(
    interp: sp.csr_array,
    fine_weights: sp.csr_array,
    initial: sp.csr_array,
    *,
    stiffness: float = 30.0,
    min_weight: float = 0.02,
    max_influences: int = 4,
) -> sp.csr_array:
    """Coarse skin weights whose interpolation at the fine vertices follows the fine weights.

    Minimizes ``|interp C - fine_weights|² + stiffness |C - initial|²`` (one sparse
    factorization, all joints at once), then drops weights below ``min_weight`` and keeps the
    ``max_influences`` largest, renormalized.

    Parameters
    ----------
    interp : (nf, nc) sparse
        The coarse-to-fine interpolation (:func:`geometry.displacement.interpolation_matrix`).
    fine_weights : (nf, J) sparse
    initial : (nc, J) sparse
        E.g. :func:`transfer_weights` at the coarse vertices; the fit stays near them.
    stiffness : float
        Against the fine-vertex residual; the diagonal of ``interpᵀ interp`` is about the
        number of fine vertices per coarse vertex times a barycentric squared (~1-5).
    min_weight : float
        Fitted weights below this (and the negative ones) are dropped: tiny weights on joints
        far away turn with those joints and tear the skin in poses that turn them much.
    max_influences : int

    Returns
    -------
    (nc, J) scipy.sparse.csr_array
        Non-negative, rows summing to one (a row that loses every weight keeps ``initial``'s).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-D (the coarse mesh is skinned with the fine mesh's rig).
    """
    from scipy.sparse.linalg import splu

    p = sp.csr_array(interp, dtype=np.float64)
    c0 = sp.csr_array(initial, dtype=np.float64).toarray()
    nc = p.shape[1]
    a = sp.csc_array(p.T @ p + stiffness * sp.eye_array(nc))
    rhs = (p.T @ sp.csr_array(fine_weights, dtype=np.float64)).toarray() + stiffness * c0
    c = splu(a).solve(rhs)
    c[c < min_weight] = 0.0
    sums = c.sum(axis=1, keepdims=True)
    c = np.divide(c, sums, out=c0, where=sums > 0)
    return prune_weights(sp.csr_array(c), max_influences=max_influences)


#: Uniform averaging steps over the coarse mesh applied to the fitted coarse weights
#: (:func:`smooth_weights`), and the influences each coarse vertex keeps afterwards.
COARSE_WEIGHT_STEPS = 2
COARSE_INFLUENCES = 8


def smooth_weights(
    faces: IntArray, weights: sp.csr_array, *, steps: int = COARSE_WEIGHT_STEPS,
    max_influences: int = COARSE_INFLUENCES,
) -> sp.csr_array:
    """Skin weights averaged ``steps`` times over each vertex and its edge neighbours.

    The fine mesh is skinned with the coarse weights interpolated over the coarse triangles,
    which is continuous but kinked along every coarse edge; where the fine weights switch
    bones within a fine edge (an automatic binding often does, away from the joints too) the
    coarse weights fall from one bone to the next across one coarse edge, and the kinks bend
    the fine surface there in a pose: its detail bends with it (the armadillo's neck lost
    0.37 of its differential coordinates against full Taubin's 0.47).  Two averaging steps
    spread each switch over a few coarse edges: 0.23 there, and the sharpest creases of the
    benchmark's joints went from 78° to 46° on average.

    Parameters
    ----------
    faces : (m, 3) int64
        The mesh that carries the weights.
    weights : (n, J) sparse
    steps : int
    max_influences : int
        The averaging spreads influences; the largest this many are kept, renormalized.

    Returns
    -------
    (n, J) scipy.sparse.csr_array
        Non-negative, rows summing to one.
    """
    w = sp.csr_array(weights, dtype=np.float64)
    if steps <= 0:
        return w
    from geometry.smoothing import mesh_edges

    n = w.shape[0]
    e = mesh_edges(faces, n)
    adj = sp.csr_array(
        (np.ones(2 * len(e)), (e.ravel(), e[:, ::-1].ravel())), shape=(n, n)
    ) + sp.eye_array(n, format="csr")
    average = sp.csr_array(sp.diags_array(1.0 / np.asarray(adj.sum(axis=1)).ravel()) @ adj)
    for _ in range(steps):
        w = sp.csr_array(average @ w)
    return prune_weights(w, max_influences=max_influences)


def prune_weights(weights: sp.csr_array, *, max_influences: int = 4) -> sp.csr_array:
    """Keep the ``max_influences`` largest weights of each row, renormalized to sum to one."""
    w = sp.csr_array(weights, dtype=np.float64)
    w.data = np.clip(w.data, 0.0, None)
    w.eliminate_zeros()
    n, j = w.shape
    counts = np.diff(w.indptr)
    rows = np.repeat(np.arange(n), counts)
    order = np.lexsort((-w.data, rows))
    rank = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
    keep_sorted = rank < max_influences
    keep = order[keep_sorted]
    r = rows[keep]
    out = sp.csr_array((w.data[keep], (r, w.indices[keep])), shape=(n, j))
    sums = np.asarray(out.sum(axis=1)).ravel()
    scale = np.divide(1.0, sums, out=np.zeros_like(sums), where=sums > 0)
    return sp.csr_array(sp.diags_array(scale) @ out)
