"""What both binding methods do to their weights last: prune, renormalize, fill the empty rows.

Every weight first loses :data:`RELATIVE_FLOOR` times its vertex's largest weight, then each
vertex keeps its ``max_influences`` largest, renormalized (:func:`prune`); a vertex left without
weight takes its neighbours' over the surface, or its nearest bone's (:func:`fill_empty`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from geometry.binding.segments import Bones, nearest_bones
from geometry.types import FloatArray, IntArray

#: Soft threshold of the final weights, as a fraction of each vertex's largest weight.
RELATIVE_FLOOR = 0.02
#: Weights below this are dropped (weights are O(1); in the final pruning, relative to the
#: vertex's largest).
WEIGHT_FLOOR = 1e-4


def vertex_adjacency(n: int, f: IntArray) -> sp.csr_array:
    """``(n, n)`` 0/1 symmetric vertex adjacency of a triangle mesh."""
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    a = sp.coo_array((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    a = a + a.T
    a.data[:] = 1.0
    return a


def prune(w: sp.csr_array, max_influences: int) -> sp.csr_array:
    """Drop tiny and excess weights per row (keep the largest), renormalize rows to one.

    Every weight first loses ``RELATIVE_FLOOR`` times its row's largest weight (clamped at 0):
    a soft threshold, continuous in the weights, that removes the long faint tails of heat
    diffusion (a hand keeping 0.1% of the upper arm would not move rigidly) without the seams
    a hard cut leaves.
    """
    w = sp.csr_array(w).copy()
    w.sum_duplicates()
    n0 = w.shape[0]
    counts0 = np.diff(w.indptr)
    row_max = np.zeros(n0)
    if w.nnz:
        np.maximum.at(row_max, np.repeat(np.arange(n0), counts0), w.data)
    w.data = np.maximum(w.data - RELATIVE_FLOOR * np.repeat(row_max, counts0), 0.0)
    w.data[w.data < WEIGHT_FLOOR * np.repeat(row_max, counts0)] = 0.0
    w.eliminate_zeros()
    n = w.shape[0]
    counts = np.diff(w.indptr)
    rows = np.repeat(np.arange(n), counts)
    order = np.lexsort((w.indices, -w.data, rows))  # deterministic ties: lower joint first
    rank = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
    keep = order[rank < max_influences]
    out = sp.csr_array((w.data[keep], (rows[keep], w.indices[keep])), shape=w.shape)
    s = np.asarray(out.sum(axis=1)).ravel()
    out = sp.csr_array(sp.diags_array(np.where(s > 0, 1.0 / np.where(s > 0, s, 1), 0.0)) @ out)
    out.sort_indices()
    return out


def fill_empty(
    w: sp.csr_array,
    adjacency: sp.csr_array,
    fallback: Callable[[IntArray], sp.csr_array],
) -> tuple[sp.csr_array, int]:
    """Give rows without weight their neighbours' average (repeatedly), else ``fallback``'s."""
    empty = np.asarray(w.sum(axis=1)).ravel() <= 0
    n_empty = int(empty.sum())
    if n_empty == 0:
        return w, 0
    w = sp.csr_array(w)
    for _ in range(64):
        if not np.any(empty):
            break
        grown = sp.csr_array(adjacency[np.flatnonzero(empty)] @ w)
        got = np.asarray(grown.sum(axis=1)).ravel() > 0
        if not np.any(got):
            break
        rows = np.flatnonzero(empty)[got]
        upd = sp.lil_array(w.shape)
        upd[rows] = grown[np.flatnonzero(got)]
        w = sp.csr_array(w + upd.tocsr())
        empty[rows] = False
    if np.any(empty):
        rows = np.flatnonzero(empty)
        upd = sp.lil_array(w.shape)
        upd[rows] = fallback(rows)
        w = sp.csr_array(w + upd.tocsr())
    return w, n_empty


def euclidean_fallback(p: FloatArray, bones: Bones, n_joints: int) -> sp.csr_array:
    idx, _, _ = nearest_bones(p, bones, 1)
    j = bones.joint[idx[:, 0]]
    rows = np.arange(p.shape[0])
    return sp.csr_array((np.ones(p.shape[0]), (rows, j)), shape=(p.shape[0], n_joints))
