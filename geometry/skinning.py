"""Linear blend skinning and dual-quaternion skinning with a precompute/solve split.

Both methods move rest-pose (dress-pose) vertices with the per-joint matrices
``S_j = M_j D_j^-1`` of :func:`geometry.rig.skinning_matrices`.

- LBS: ``v' = sum_j w_j S_j v``.  By default a frame is one compiled pass over the vertices
  (:func:`geometry.kernels.lbs_kernel`) over fixed-width influence slots.  The sparse layouts
  stay as options: the precompute folds weights and homogeneous rest positions into one sparse
  ``(n, 4J)`` matrix ``A`` (``A[i, 4j+b] = w_ij vh_i[b]``); a frame is then one sparse product
  ``A @ S`` with the ``(4J, 3)`` stack of the transposed top rows of the ``S_j``.
- DQS (Kavan et al. 2007): each ``S_j`` becomes a unit dual quaternion; a vertex blends its joints'
  dual quaternions, each sign-aligned with the vertex's dominant joint (antipodality), normalizes
  and applies the result.  The signs depend on the frame but only through the pairs (dominant
  joint, other joint) that occur in the weights, so the blend is again one sparse product whose
  values are the weights times a per-frame gather of pair signs.

No Python loop over vertices or influences runs per frame.

References
----------
Chen, Wu, Lin, Su (2009), section IV: v' = sum_i w_i M_i D_i^-1 v.
Kavan, Collins, Zara, O'Sullivan (2007), "Skinning with Dual Quaternions", I3D.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from geometry import kernels
from geometry.errors import GeometryError
from geometry.rig import quat_multiply
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)


def _check_inputs(vertices: FloatArray, weights: sp.csr_array) -> tuple[FloatArray, sp.csr_array]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise GeometryError(f"vertices must be (n, 3), got {v.shape}")
    w = sp.csr_array(weights, dtype=np.float64)
    if w.shape[0] != v.shape[0]:
        raise GeometryError(
            f"the weights have {w.shape[0]} rows for {v.shape[0]} vertices; bind the skin again"
        )
    w = w.copy()
    w.sum_duplicates()
    w.eliminate_zeros()
    w.sort_indices()
    if np.any(w.data < 0):
        raise GeometryError("skin weights must be non-negative; bind the skin again")
    # Rows are renormalized: weights read from files sum to one only to ~1e-6, which would
    # break the exact rest pose.
    s = np.asarray(w.sum(axis=1)).ravel()
    counts = np.diff(w.indptr)
    w.data /= np.repeat(np.where(s > 0, s, 1.0), counts)
    return v, w


def _check_matrices(matrices: FloatArray, n_joints: int) -> FloatArray:
    m = np.asarray(matrices, dtype=np.float64)
    if m.shape != (n_joints, 4, 4):
        raise GeometryError(f"expected ({n_joints}, 4, 4) skinning matrices, got {m.shape}")
    return m


def padded_influences(weights: sp.csr_array) -> tuple[IntArray, FloatArray]:
    """Weights as fixed-width slots, largest first.

    Parameters
    ----------
    weights : (n, J) sparse

    Returns
    -------
    joints : (n, k) int64
        Joint of each slot (``k`` = the largest influence count); unused slots repeat the
        dominant joint.
    values : (n, k) float64
        Weight of each slot, 0 for unused slots.
    """
    w = sp.csr_array(weights, dtype=np.float64)
    n = w.shape[0]
    counts = np.diff(w.indptr)
    k = int(counts.max()) if n else 0
    k = max(k, 1)
    rows = np.repeat(np.arange(n), counts)
    # Order each row's entries by descending weight: sort by (row, -value).
    order = np.lexsort((-w.data, rows))
    slot = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
    joints = np.zeros((n, k), dtype=np.int64)
    values = np.zeros((n, k))
    joints[rows, slot] = w.indices[order]
    values[rows, slot] = w.data[order]
    # Unused slots point at the dominant joint so gathers stay in range and signs stay +1.
    unused = np.arange(k)[None, :] >= counts[:, None]
    joints[unused] = np.broadcast_to(joints[:, :1], joints.shape)[unused]
    return joints, values


@dataclass(frozen=True, eq=False)
class LbsData:
    """Precomputed linear blend skinning of one mesh and weight matrix.

    Attributes
    ----------
    blend : scipy.sparse.csr_array or None
        ``None`` for the default ``kernel`` layout.  ``(n, 4J)`` (``compact``): columns
        ``4j..4j+3`` hold ``w_ij vh_i`` (``vh`` the homogeneous rest position); a frame is
        its product with the ``(4J, 3)`` stack of :func:`stack_matrices`.  ``(3n, 12J)`` when
        precomputed ``stacked``: row ``3i+a``, column ``3(4j+b)+a`` holds ``w_ij vh_i[b]``; a
        frame is one mat-vec with the flattened stack.
    n_joints : int
    compact : bool
    rest : (n, 3) float64 or None
        ``kernel`` layout: the rest positions, with ``joints`` ``(n, k)`` int32 and ``values``
        ``(n, k)`` float64, the influence slots of :func:`padded_influences`.
    """

    blend: sp.csr_array | None
    n_joints: int
    compact: bool = True
    rest: FloatArray | None = None
    joints: IntArray | None = None
    values: FloatArray | None = None

    @property
    def n_vertices(self) -> int:
        if self.rest is not None:
            return int(self.rest.shape[0])
        assert self.blend is not None
        return int(self.blend.shape[0] // (1 if self.compact else 3))


#: Layouts of :func:`lbs_precompute`.
LBS_LAYOUTS = ("kernel", "compact", "stacked")


def lbs_precompute(
    vertices: FloatArray, weights: sp.csr_array, *, layout: str = "kernel"
) -> LbsData:
    """Precompute linear blend skinning.

    Parameters
    ----------
    vertices : (n, 3) float64
        Rest-pose positions.
    weights : (n, J) sparse
        Non-negative skin weights; each non-empty row is rescaled to sum to one.
    layout : str
        ``"kernel"`` (default): influence slots for the compiled pass
        (:func:`geometry.kernels.lbs_kernel`).  ``"compact"``: the ``(n, 4J)`` CSR;
        ``"stacked"``: the ``(3n, 12J)`` CSR (see :class:`LbsData`): one plain mat-vec per
        frame, with 3x the memory and a slower precompute.  Measured on a quiet 2-core machine
        (median per frame, 4 influences): compact 4.4 ms at 100k vertices and 44 ms at 1M,
        stacked 3.5 ms and 30 ms; ``tests/bench/bench_skinning.py`` and
        ``tests/bench/bench_scaling.py`` time the kernel beside them.

    Returns
    -------
    LbsData

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV.
    """
    if layout not in LBS_LAYOUTS:
        raise GeometryError(
            f"unknown LBS layout {layout!r}: choose one of {', '.join(LBS_LAYOUTS)}"
        )
    v, w = _check_inputs(vertices, weights)
    n, n_joints = w.shape
    if layout == "kernel":
        joints, values = padded_influences(w)
        rest, slots = v.copy(), joints.astype(np.int32)
        for a in (rest, slots, values):
            a.flags.writeable = False
        return LbsData(None, n_joints, rest=rest, joints=slots, values=values)
    counts = np.diff(w.indptr)
    rows = np.repeat(np.arange(n), counts)
    vh = np.hstack([v, np.ones((n, 1))])
    data = (w.data[:, None] * vh[rows]).ravel()
    cols = (4 * w.indices[:, None] + np.arange(4)[None, :]).ravel()
    indptr = np.concatenate([[0], np.cumsum(4 * counts)])
    blend = _csr_int32(data, cols, indptr, (n, 4 * n_joints))
    if layout == "compact":
        return LbsData(blend=blend, n_joints=n_joints, compact=True)
    # Row 3i+a repeats row i of the compact form with columns 3c+a (blend kron I3), so a frame
    # is one mat-vec with the flattened (4J, 3) stack of stack_matrices.  Three re-indexed
    # copies stacked, rows interleaved (scipy's kron, which sorts, took 12 s at 1M vertices).
    copies = [
        sp.csr_array((data, 3 * blend.indices + a, blend.indptr), shape=(n, 12 * n_joints))
        for a in range(3)
    ]
    perm = (np.arange(3)[None, :] * n + np.arange(n)[:, None]).ravel()
    big = sp.csr_array(sp.vstack(copies, format="csr")[perm])
    big = _csr_int32(big.data, big.indices, big.indptr, big.shape)
    return LbsData(blend=big, n_joints=n_joints, compact=False)


def _csr_int32(
    data: FloatArray, indices: IntArray, indptr: IntArray, shape: tuple[int, int]
) -> sp.csr_array:
    """A CSR matrix with 32-bit indices when they fit: less memory traffic per frame."""
    if indptr[-1] < np.iinfo(np.int32).max and shape[1] < np.iinfo(np.int32).max:
        indices = indices.astype(np.int32)
        indptr = indptr.astype(np.int32)
    return sp.csr_array((data, indices, indptr), shape=shape)


def stack_matrices(matrices: FloatArray) -> FloatArray:
    """``(4J, 3)`` stack ``S[4j+b, a] = matrices[j, a, b]`` that :func:`lbs_solve` multiplies by."""
    m = np.asarray(matrices, dtype=np.float64)
    return np.ascontiguousarray(m[:, :3, :].transpose(0, 2, 1).reshape(-1, 3))


def lbs_solve(data: LbsData, matrices: FloatArray) -> FloatArray:
    """Deform the mesh by linear blend skinning.

    Parameters
    ----------
    data : LbsData
    matrices : (J, 4, 4) float64
        ``M_j D_j^-1`` per joint (:func:`geometry.rig.skinning_matrices`).

    Returns
    -------
    (n, 3) float64
        Deformed positions.
    """
    m = _check_matrices(matrices, data.n_joints)
    if data.rest is not None:
        assert data.joints is not None and data.values is not None
        if kernels.ready():
            return kernels.lbs_kernel(data.rest, data.joints, data.values, m)
        return _slot_blend(data.rest, data.joints, data.values, m)
    assert data.blend is not None
    if data.compact:
        return np.asarray(data.blend @ stack_matrices(m))
    return np.asarray(data.blend @ stack_matrices(m).reshape(-1)).reshape(-1, 3)


def lbs_reference(vertices: FloatArray, weights: sp.csr_array, matrices: FloatArray) -> FloatArray:
    """The plain numpy form of LBS: a loop over influence slots (baseline and cross-check).

    Parameters
    ----------
    vertices : (n, 3) float64
    weights : (n, J) sparse
    matrices : (J, 4, 4) float64

    Returns
    -------
    (n, 3) float64
    """
    v, w = _check_inputs(vertices, weights)
    m = _check_matrices(matrices, w.shape[1])
    joints, values = padded_influences(w)
    return _slot_blend(v, joints, values, m)


def _slot_blend(
    v: FloatArray, joints: IntArray, values: FloatArray, m: FloatArray
) -> FloatArray:
    """``sum_k values[:, k] (M_joints[:, k] v)`` by a numpy loop over the slots."""
    out = np.zeros_like(v)
    for k in range(joints.shape[1]):
        mk = m[joints[:, k]]
        out += values[:, k, None] * (np.einsum("nab,nb->na", mk[:, :3, :3], v) + mk[:, :3, 3])
    return out


# --------------------------------------------------------------------------- dual quaternions


def matrices_to_dual_quaternions(matrices: FloatArray) -> FloatArray:
    """Unit dual quaternions of rigid ``(J, 4, 4)`` transforms.

    Returns
    -------
    (J, 8) float64
        Real part ``(x, y, z, w)`` then dual part ``(x, y, z, w)``: scipy's and glTF's order,
        as every quaternion in :mod:`geometry` (the real part is
        ``Rotation.from_matrix(R).as_quat()``, the dual part ``0.5 (t, 0) r`` by
        :func:`geometry.rig.quat_multiply`).  Any scale or shear in the matrices is dropped (DQS
        blends rigid motions only).
    """
    from scipy.spatial.transform import Rotation

    m = np.asarray(matrices, dtype=np.float64)
    # Project onto the nearest rotation so slightly non-orthogonal input stays well defined.
    u, _, vt = np.linalg.svd(m[:, :3, :3])
    r = u @ vt
    det = np.linalg.det(r)
    if np.any(det < 0):
        raise GeometryError("DQS needs rotations; a skinning matrix is a reflection")
    real = Rotation.from_matrix(r).as_quat()
    t = np.concatenate([m[:, :3, 3], np.zeros((m.shape[0], 1))], axis=1)
    dual = 0.5 * quat_multiply(t, real)
    return np.concatenate([real, dual], axis=1)


@dataclass(frozen=True, eq=False)
class DqsData:
    """Precomputed dual-quaternion skinning.

    Attributes
    ----------
    vertices : (n, 3) float64
        Rest positions.
    vertices_t : (3, n) float64
        The same, transposed (contiguous coordinate rows for the per-frame arithmetic).
    weights : (n, J) csr_array
        Canonical weights (sorted indices, no zeros).
    pair_a, pair_b : (P,) int64
        The distinct (dominant joint, joint) pairs that occur in the weights.
    entry_pair : (nnz,) int64
        Pair index of each stored weight.
    """

    vertices: FloatArray
    vertices_t: FloatArray
    weights: sp.csr_array
    pair_a: IntArray
    pair_b: IntArray
    entry_pair: IntArray

    @property
    def n_joints(self) -> int:
        return int(self.weights.shape[1])


def dqs_precompute(vertices: FloatArray, weights: sp.csr_array) -> DqsData:
    """Precompute dual-quaternion skinning.

    Parameters
    ----------
    vertices : (n, 3) float64
    weights : (n, J) sparse

    Returns
    -------
    DqsData

    References
    ----------
    Kavan et al. (2007), "Skinning with Dual Quaternions".
    """
    v, w = _check_inputs(vertices, weights)
    n, n_joints = w.shape
    counts = np.diff(w.indptr)
    rows = np.repeat(np.arange(n), counts)
    dominant = np.zeros(n, dtype=np.int64)
    if w.nnz:
        # argmax per row without a loop: the entry with the largest (row, value) in each row.
        order = np.lexsort((w.data, rows))
        last = np.cumsum(counts) - 1
        has = counts > 0
        dominant[has] = w.indices[order[last[has]]]
    key = dominant[rows] * n_joints + w.indices
    uniq, entry_pair = np.unique(key, return_inverse=True)
    v.flags.writeable = False
    vt = np.ascontiguousarray(v.T)
    vt.flags.writeable = False
    return DqsData(
        vertices=v,
        vertices_t=vt,
        weights=w,
        pair_a=(uniq // n_joints).astype(np.int64),
        pair_b=(uniq % n_joints).astype(np.int64),
        entry_pair=entry_pair.astype(np.int64).ravel(),
    )


def dqs_solve(data: DqsData, matrices: FloatArray) -> FloatArray:
    """Deform the mesh by dual-quaternion skinning.

    Parameters
    ----------
    data : DqsData
    matrices : (J, 4, 4) float64
        Rigid ``M_j D_j^-1`` per joint.

    Returns
    -------
    (n, 3) float64
    """
    m = _check_matrices(matrices, data.n_joints)
    dq = matrices_to_dual_quaternions(m)
    # Antipodality: flip a joint's quaternion when it lies in the other hemisphere from the
    # vertex's dominant joint, so the blend takes the short way round.
    sign = np.where(np.einsum("pi,pi->p", dq[data.pair_a, :4], dq[data.pair_b, :4]) < 0, -1.0, 1.0)
    w = data.weights
    signed = sp.csr_array((w.data * sign[data.entry_pair], w.indices, w.indptr), shape=w.shape)
    # Component-wise from here: (8, n) rows are contiguous, and explicit cross products avoid
    # np.cross's temporaries (it was half the frame time at 100k vertices).
    b = np.ascontiguousarray(np.asarray(signed @ dq).T)
    rx, ry, rz, rw = b[:4]
    norm2 = rw * rw + rx * rx + ry * ry + rz * rz
    if np.any(norm2 < 1e-24):
        raise GeometryError("DQS blend vanished at a vertex (opposite rotations of equal weight)")
    b *= 1.0 / np.sqrt(norm2)
    return apply_dual_quaternions(b, data.vertices_t)


def apply_dual_quaternions(blend: FloatArray, vertices_t: FloatArray) -> FloatArray:
    """Move points by unit dual quaternions, one per point.

    Parameters
    ----------
    blend : (8, n) float64 (or a transposed view of ``(n, 8)``)
        Unit dual quaternions ``(rx, ry, rz, rw, dx, dy, dz, dw)``: real part then dual part,
        each ``(x, y, z, w)`` as :func:`matrices_to_dual_quaternions` makes them (real part of
        unit length).
    vertices_t : (3, n) float64
        The rest points, coordinate rows.

    Returns
    -------
    (n, 3) float64

    References
    ----------
    Kavan et al. (2007), "Skinning with Dual Quaternions".
    """
    rx, ry, rz, rw, dx, dy, dz, dw = blend
    vx, vy, vz = vertices_t
    # Rotation of v by unit quaternion r: v + 2 rv x (rv x v + rw v).
    cx = ry * vz - rz * vy + rw * vx
    cy = rz * vx - rx * vz + rw * vy
    cz = rx * vy - ry * vx + rw * vz
    # Translation of a unit dual quaternion: 2 (rw dv - dw rv + rv x dv).
    out = np.empty((vx.shape[0], 3))
    out[:, 0] = vx + 2.0 * (ry * cz - rz * cy) + 2.0 * (rw * dx - dw * rx + ry * dz - rz * dy)
    out[:, 1] = vy + 2.0 * (rz * cx - rx * cz) + 2.0 * (rw * dy - dw * ry + rz * dx - rx * dz)
    out[:, 2] = vz + 2.0 * (rx * cy - ry * cx) + 2.0 * (rw * dz - dw * rz + rx * dy - ry * dx)
    return out


def hierarchy_signed_dual_quaternions(matrices: FloatArray, parents: IntArray) -> FloatArray:
    """Unit dual quaternions of rigid matrices, each in its parent's hemisphere.

    A blend of several joints' dual quaternions must take them with consistent signs (``q`` and
    ``-q`` are the same motion).  :func:`dqs_solve` aligns them per vertex with the vertex's
    dominant joint; aligning every joint with its parent instead gives one sign per joint for
    all vertices, so that blends can be made once per coarse vertex and interpolated (adjacent
    joints turn less than 180° relative to each other in any pose a body takes).

    Parameters
    ----------
    matrices : (J, 4, 4) float64
    parents : (J,) int64
        Parents before children, ``-1`` for roots.

    Returns
    -------
    (J, 8) float64
        Real part ``(x, y, z, w)`` then dual part ``(x, y, z, w)``, as
        :func:`matrices_to_dual_quaternions`.
    """
    dq = matrices_to_dual_quaternions(np.asarray(matrices, dtype=np.float64))
    q = dq[:, :4]
    par = np.asarray(parents, dtype=np.int64)
    # Each joint against its parent's unflipped quaternion at once; the flips then follow the
    # hierarchy (a flipped parent reverses its children's test) in a loop over plain floats.
    dots = np.einsum("ij,ij->i", q, q[np.maximum(par, 0)]).tolist()
    flip = [1.0] * len(dots)
    for j, p in enumerate(par.tolist()):
        if p >= 0 and flip[p] * dots[j] < 0.0:
            flip[j] = -1.0
    return dq * np.asarray(flip)[:, None]


#: Skinning methods of :func:`skin_precompute`.
SKINNING_METHODS = ("lbs", "dqs")


def skin_precompute(
    vertices: FloatArray, weights: sp.csr_array, *, method: str = "lbs"
) -> LbsData | DqsData:
    """Precompute LBS (``"lbs"``) or dual-quaternion skinning (``"dqs"``): the switch.

    Returns
    -------
    LbsData or DqsData
        For :func:`skin_solve`.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV; Kavan et al. (2007).
    """
    if method == "lbs":
        return lbs_precompute(vertices, weights)
    if method == "dqs":
        return dqs_precompute(vertices, weights)
    raise GeometryError(f"unknown skinning method {method!r}; use 'lbs' or 'dqs'")


def skin_solve(data: LbsData | DqsData, matrices: FloatArray) -> FloatArray:
    """Deformed ``(n, 3)`` positions for ``(J, 4, 4)`` skinning matrices, by the data's method."""
    if isinstance(data, DqsData):
        return dqs_solve(data, matrices)
    return lbs_solve(data, matrices)


def joint_weight_field(weights: sp.csr_array, joint: int) -> FloatArray:
    """``(n,)`` weight of one joint at every vertex (for a colour-mapped weight view)."""
    w = sp.csr_array(weights)
    if not 0 <= joint < w.shape[1]:
        raise GeometryError(f"joint {joint} is outside the rig's {w.shape[1]} joints")
    return np.asarray(w[:, [joint]].toarray()).ravel()


def vertex_influences(weights: sp.csr_array, vertex: int) -> tuple[IntArray, FloatArray]:
    """Joints ``(k,)`` and weights ``(k,)`` that move one vertex, largest first."""
    w = sp.csr_array(weights)
    if not 0 <= vertex < w.shape[0]:
        raise GeometryError(f"vertex {vertex} is outside the mesh's {w.shape[0]} vertices")
    lo, hi = w.indptr[vertex], w.indptr[vertex + 1]
    joints = w.indices[lo:hi].astype(np.int64)
    values = w.data[lo:hi].astype(np.float64)
    order = np.lexsort((joints, -values))
    return joints[order], values[order]
