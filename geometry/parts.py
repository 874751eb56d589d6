"""The connected parts of a mesh, and which part of a fine mesh each coarse vertex came from.

A character modelled in pieces simplifies piece by piece; binding the fine mesh to the coarse one
(:mod:`geometry.displacement`) and carrying weights to it (:mod:`geometry.coarse_weights`) keep
each piece to its own coarse faces through these labels.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry.types import FloatArray, IntArray


def vertex_parts(faces: IntArray, n_vertices: int) -> IntArray:
    """Connected part of each vertex, ``(n,)`` (``-1`` for a vertex no face uses)."""
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, dtype=np.int64)
    g = sp.csr_array(
        (np.ones(f.size, dtype=np.int8),
         (f.ravel(), np.roll(f, 1, axis=1).ravel())), shape=(n_vertices, n_vertices)
    )
    _, labels = connected_components(g, directed=False)
    labels = labels.astype(np.int64)
    used = np.zeros(n_vertices, dtype=bool)
    used[f.ravel()] = True
    labels[~used] = -1
    return labels


def matched_parts(
    fine_vertices: FloatArray,
    fine_faces: IntArray,
    coarse_vertices: FloatArray,
    coarse_faces: IntArray,
) -> tuple[IntArray, IntArray]:
    """The parts of a fine mesh, and for each coarse vertex the fine part it was made from.

    A character modelled in pieces (fingers, eyes, teeth, armour plates) simplifies piece by
    piece, and a fine vertex must follow its own piece's coarse faces, not the nearest ones,
    which on a hand are often the next finger's.  Each coarse part takes the fine part that
    most of its vertices are nearest to.

    Parameters
    ----------
    fine_vertices : (nf, 3) float64
    fine_faces : (mf, 3) int64
    coarse_vertices : (nc, 3) float64
    coarse_faces : (mc, 3) int64

    Returns
    -------
    fine_parts : (nf,) int64
        ``-1`` for a vertex no face uses.
    coarse_parts : (nc,) int64
        A label of ``fine_parts`` (``-1`` for a vertex no coarse face uses).
    """
    fine_parts = vertex_parts(fine_faces, fine_vertices.shape[0])
    own = vertex_parts(coarse_faces, coarse_vertices.shape[0])
    used = np.flatnonzero(fine_parts >= 0)
    out = np.full(coarse_vertices.shape[0], -1, dtype=np.int64)
    if used.size == 0:
        return fine_parts, out
    _, near = cKDTree(fine_vertices[used]).query(coarse_vertices)
    nearest_part = fine_parts[used[np.asarray(near, dtype=np.int64)]]
    bound = own >= 0
    if not np.any(bound):
        return fine_parts, out
    # Majority vote of each coarse part: count (coarse part, fine part) pairs.
    pairs = np.unique(np.stack([own[bound], nearest_part[bound]], axis=1), axis=0,
                      return_counts=True)
    (cp, fp), count = pairs[0].T, pairs[1]
    order = np.lexsort((-count, cp))
    first = np.ones(order.size, dtype=bool)
    first[1:] = cp[order][1:] != cp[order][:-1]
    vote = np.full(int(own.max()) + 1, -1, dtype=np.int64)
    vote[cp[order[first]]] = fp[order[first]]
    out[bound] = vote[own[bound]]
    return fine_parts, out


def part_groups(
    point_parts: IntArray | None, face_parts: IntArray | None, n_points: int, n_faces: int
) -> list[tuple[IntArray, IntArray]]:
    """``(points, faces)`` index pairs: each part's points with that part's faces.

    Points of a part that no face has (a piece lost in the simplification, or label ``-1``)
    go with every face.  Without parts: one group of everything.
    """
    every = np.arange(n_faces)
    if point_parts is None or face_parts is None:
        return [(np.arange(n_points), every)]
    p_order = np.argsort(point_parts, kind="stable")
    p_sorted = point_parts[p_order]
    f_order = np.argsort(face_parts, kind="stable")
    f_sorted = face_parts[f_order]
    labels, starts = np.unique(p_sorted, return_index=True)
    ends = np.append(starts[1:], p_sorted.size)
    f_lo = np.searchsorted(f_sorted, labels, side="left")
    f_hi = np.searchsorted(f_sorted, labels, side="right")
    groups = []
    orphans = []
    for label, a, b, lo, hi in zip(labels, starts, ends, f_lo, f_hi):
        pts = p_order[a:b]
        if label >= 0 and hi > lo:
            groups.append((pts, np.sort(f_order[lo:hi])))
        else:
            orphans.append(pts)
    if orphans:
        groups.append((np.sort(np.concatenate(orphans)), every))
    return groups
