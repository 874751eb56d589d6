"""Skin binding adjustment: refit LBS weights so plain skinning reproduces smoothed key-poses.

After the user is happy with the smoothed key-poses, the correction is baked into the skin
weights: for every vertex, find non-negative weights summing to one, over at most four bones, that
make ``Σ_j w_j M_kj D_j⁻¹ v`` closest (least squares over all key-poses ``k``) to the smoothed
position.  An exported file then carries the correction to any engine that does plain LBS.

Each vertex is a tiny problem (``3K`` equations, a handful of candidate bones: the ones it already
has and their parents and children), solved with scipy's NNLS after eliminating the sum-to-one
constraint by a heavily weighted extra row; the matrices of all vertices are built at once, and
only vertices whose current residual is above a tolerance are refitted.

References
----------
Chen, Wu, Lin, Su (2009), section IV-C (skin binding adjustment by least squares); Mohr &
Gleicher (2003), "Building efficient, accurate character skins from examples".
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import nnls

from geometry.coarse_weights import prune_weights
from geometry.errors import GeometryError
from geometry.rig import Rig
from geometry.types import FloatArray, ProgressFn

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class RefitResult:
    """Refitted weights and how well plain LBS now matches the key-poses.

    Parameters
    ----------
    weights : (n, J) scipy.sparse.csr_array
        Non-negative, rows summing to one, at most ``max_influences`` per row.
    rms_before, rms_after : float
        Root-mean-square distance between LBS and the target key-poses over all vertices and
        poses, with the old and the new weights.
    max_before, max_after : float
        Largest such distance.
    refitted : int
        Number of vertices whose weights were refitted.
    """

    weights: sp.csr_array
    rms_before: float
    rms_after: float
    max_before: float
    max_after: float
    refitted: int


def _lbs_all(vertices: FloatArray, weights: sp.csr_array, mats: FloatArray) -> FloatArray:
    """``(K, n, 3)`` LBS of every pose (a reference implementation for the residuals)."""
    vh = np.hstack([vertices, np.ones((vertices.shape[0], 1))])
    out = np.zeros((mats.shape[0], vertices.shape[0], 3))
    w = sp.csc_array(weights)
    for j in range(w.shape[1]):
        lo, hi = w.indptr[j], w.indptr[j + 1]
        if lo == hi:
            continue
        rows = w.indices[lo:hi]
        moved = np.einsum("kab,nb->kna", mats[:, j, :3, :], vh[rows])
        out[:, rows] += w.data[lo:hi][None, :, None] * moved
    return out


def refit_weights(
    rest_vertices: FloatArray,
    weights: sp.csr_array,
    matrices: FloatArray,
    targets: FloatArray,
    *,
    rig: Rig | None = None,
    max_influences: int = 4,
    tolerance: float = 1e-6,
    progress: ProgressFn | None = None,
) -> RefitResult:
    """Refit skin weights to key-poses by per-vertex non-negative least squares.

    Parameters
    ----------
    rest_vertices : (n, 3) float64
    weights : (n, J) sparse
        Current weights.
    matrices : (K, J, 4, 4) float64
        Skinning matrices ``M_kj D_j⁻¹`` of the K key-poses.
    targets : (K, n, 3) float64
        The adjusted (smoothed) key-pose positions.
    rig : Rig, optional
        Adds each current bone's parent and children to the candidates.
    max_influences : int
        At most this many bones per vertex (4 for glTF and most engines).
    tolerance : float
        Vertices whose RMS residual is at most this fraction of the bbox diagonal keep their
        weights.
    progress : ProgressFn, optional
        May raise :class:`CancelledError` (nothing changes).

    Returns
    -------
    RefitResult

    Raises
    ------
    GeometryError
        On mismatched shapes or no key-pose.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-C.
    """
    v = np.asarray(rest_vertices, dtype=np.float64)
    w = sp.csr_array(weights, dtype=np.float64)
    mats = np.asarray(matrices, dtype=np.float64)
    tgt = np.asarray(targets, dtype=np.float64)
    n, n_joints = w.shape
    if mats.ndim != 4 or mats.shape[0] == 0 or mats.shape[1:] != (n_joints, 4, 4):
        raise GeometryError("refit needs at least one key-pose with one matrix per joint")
    k = mats.shape[0]
    if tgt.shape != (k, n, 3) or v.shape != (n, 3):
        raise GeometryError("the key-pose targets must have one position per vertex and pose")
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) or 1.0
    before = _lbs_all(v, w, mats)
    err = np.sqrt(((before - tgt) ** 2).sum(axis=2).mean(axis=0))  # (n,) RMS over poses
    todo = np.flatnonzero(err > tolerance * diag)

    # Candidate bones per vertex: current ones plus their parents and children.
    neighbours: list[set[int]] = [set() for _ in range(n_joints)]
    if rig is not None:
        for j, p in enumerate(rig.parents):
            if p >= 0:
                neighbours[j].add(int(p))
                neighbours[int(p)].add(j)
    new_rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    vh = np.hstack([v, np.ones((n, 1))])
    rho = 1e3
    for count, i in enumerate(todo):
        if progress is not None and count % 512 == 0:
            progress(count / max(todo.size, 1), "refitting skin weights")
        lo, hi = w.indptr[i], w.indptr[i + 1]
        cur = w.indices[lo:hi]
        cand = set(cur.tolist())
        for j in cur:
            cand |= neighbours[int(j)]
        c = np.array(sorted(cand), dtype=np.int64)
        # Columns: each candidate bone's motion of the vertex in every pose, stacked.
        a = np.einsum("kcab,b->kac", mats[:, c, :3, :], vh[i]).reshape(3 * k, c.size)
        b = tgt[:, i, :].reshape(3 * k)
        scale = max(float(np.abs(a).max()), 1e-12)
        aa = np.vstack([a, rho * scale * np.ones((1, c.size))])
        bb = np.concatenate([b, [rho * scale]])
        sol, _ = nnls(aa, bb)
        if np.count_nonzero(sol) > max_influences:
            top = np.argsort(-sol)[:max_influences]
            sol2, _ = nnls(aa[:, top], bb)
            sol = np.zeros_like(sol)
            sol[top] = sol2
        s = sol.sum()
        if s <= 0:
            continue
        sol = sol / s
        new_w = sol
        new_err = np.sqrt(((a @ new_w - b) ** 2).reshape(k, 3).sum(axis=1).mean())
        # Keep the old weights when the fit is not better (it can be, barely, after pruning).
        if new_err < err[i]:
            keep = new_w > 0
            new_rows[int(i)] = (c[keep], new_w[keep])
    rows, cols, vals = [], [], []
    for i in range(n):
        if i in new_rows:
            cc, ww = new_rows[i]
        else:
            lo, hi = w.indptr[i], w.indptr[i + 1]
            cc, ww = w.indices[lo:hi], w.data[lo:hi]
        rows.append(np.full(cc.size, i))
        cols.append(cc)
        vals.append(ww)
    out = sp.csr_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n_joints)
    )
    out = prune_weights(out, max_influences=max_influences)
    after = _lbs_all(v, out, mats)
    d0 = np.sqrt(((before - tgt) ** 2).sum(axis=2))
    d1 = np.sqrt(((after - tgt) ** 2).sum(axis=2))
    if progress is not None:
        progress(1.0, "refit done")
    res = RefitResult(
        out,
        float(np.sqrt((d0**2).mean())),
        float(np.sqrt((d1**2).mean())),
        float(d0.max()),
        float(d1.max()),
        len(new_rows),
    )
    logger.info("refit %d vertices: rms %.3g -> %.3g", res.refitted, res.rms_before, res.rms_after)
    return res
