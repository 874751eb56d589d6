"""Exact closest points on triangles and on triangle meshes.

:func:`closest_points` tries the faces nearest by centroid (a k-d tree) and projects exactly onto
each (:func:`closest_point_on_triangles`, Ericson's Voronoi-region test).  Used to bind the fine
mesh to the coarse one (:mod:`geometry.displacement`), to carry weights between meshes
(:mod:`geometry.coarse_weights`, :mod:`geometry.binding`) and by the simplification's checks
(:mod:`geometry.simplify`).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from geometry.normals import dot_rows
from geometry.types import FloatArray, IntArray


def closest_point_on_triangles(
    p: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Exact closest points on triangles, row by row (Ericson's Voronoi-region test).

    Parameters
    ----------
    p, a, b, c : (k, 3) float64
        Query points and triangle corners.

    Returns
    -------
    point : (k, 3) float64
    bary : (k, 3) float64
        Barycentric coordinates of ``point`` with respect to ``(a, b, c)``.
    """
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = dot_rows(ab, ap)
    d2 = dot_rows(ac, ap)
    bp = p - b
    d3 = dot_rows(ab, bp)
    d4 = dot_rows(ac, bp)
    cp = p - c
    d5 = dot_rows(ab, cp)
    d6 = dot_rows(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 1.0 / 3.0)
        w = np.where(denom != 0, vc / denom, 1.0 / 3.0)
        # Later assignments win: apply Ericson's regions in reverse order of his tests.
        e_bc = d4 - d3
        e_cb = d5 - d6
        m = (va <= 0) & (e_bc >= 0) & (e_cb >= 0)
        t = e_bc / (e_bc + e_cb)
        v = np.where(m, 1.0 - t, v)
        w = np.where(m, t, w)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t = d2 / (d2 - d6)
        v = np.where(m, 0.0, v)
        w = np.where(m, t, w)
        m = (d6 >= 0) & (d5 <= d6)
        v = np.where(m, 0.0, v)
        w = np.where(m, 1.0, w)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t = d1 / (d1 - d3)
        v = np.where(m, t, v)
        w = np.where(m, 0.0, w)
        m = (d3 >= 0) & (d4 <= d3)
        v = np.where(m, 1.0, v)
        w = np.where(m, 0.0, w)
        m = (d1 <= 0) & (d2 <= 0)
        v = np.where(m, 0.0, v)
        w = np.where(m, 0.0, w)
    v = np.nan_to_num(v, nan=1.0 / 3.0)
    w = np.nan_to_num(w, nan=1.0 / 3.0)
    point = a + v[:, None] * ab + w[:, None] * ac
    bary = np.stack([1.0 - v - w, v, w], axis=1)
    return point, bary


def closest_points(
    points: FloatArray,
    vertices: FloatArray,
    faces: IntArray,
    *,
    candidates: int = 8,
    tree: cKDTree | None = None,
    face_ids: IntArray | None = None,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Closest point of each point on a triangle mesh, among the faces nearest by centroid.

    Parameters
    ----------
    points : (k, 3) float64
    vertices : (n, 3) float64
    faces : (m, 3) int64
    candidates : int
        Faces tried per point (the nearest by centroid); exact projection onto each.
    tree : cKDTree, optional
        Over the centroids of ``faces``, when the caller has one.
    face_ids : (m,) int64, optional
        Numbers of ``faces`` in a larger mesh (``faces`` being one part of it).

    Returns
    -------
    face : (k,) int64
        The face of each closest point (numbered by ``face_ids`` when given).
    bary : (k, 3) float64
        Its barycentrics on that face, non-negative and summing to one.
    distance : (k,) float64
    """
    p = np.asarray(points, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if tree is None:
        tree = cKDTree(v[f].mean(axis=1))
    k = int(min(candidates, f.shape[0]))
    _, cand = tree.query(p, k=k)
    cand = np.asarray(cand, dtype=np.int64).reshape(p.shape[0], k)
    tri = f[cand.ravel()]
    pp = np.repeat(p, k, axis=0)
    q, bary = closest_point_on_triangles(pp, v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]])
    dist = np.sqrt(dot_rows(pp - q, pp - q)).reshape(-1, k)
    best = np.argmin(dist, axis=1)
    rows = np.arange(p.shape[0])
    # Round-off can leave a barycentric at -1e-17: weights made from them must stay >= 0.
    b = np.clip(bary.reshape(-1, k, 3)[rows, best], 0.0, None)
    b /= np.maximum(b.sum(axis=1, keepdims=True), 1e-300)
    face = cand[rows, best]
    return (face if face_ids is None else face_ids[face]), b, dist[rows, best]
