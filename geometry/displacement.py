"""The fine mesh stored as a displacement map over the coarse mesh, and rebuilt from it.

Each fine vertex ``x`` is bound to a coarse face ``(a, b, c)`` with vertex normals
``(n_a, n_b, n_c)`` as ``(face, u, v, d)`` such that

    x = (1-u-v) a + u b + v c + d · normalize((1-u-v) n_a + u n_b + v n_c).

Taking the closest point's barycentrics and the offset along the interpolated normal does not
satisfy this equation exactly (errors ~1e-3 of the bbox diagonal for a 4k-face coarse mesh), so
``(u, v, d)`` are solved for with a few Newton steps, starting from the exact closest point on the
nearest face (k-d tree on face centroids, exact projection onto the k candidate triangles).  A
vertex whose solution lies on no candidate face (outside every triangle) is bound to its nearest
coarse vertex through a moving-least-squares plane fitted to that vertex's coarse neighbourhood
with Gaussian weights, in the plane's local frame.  Both bindings are exact at the bind pose.

The rebuild is one CSR product ``B @ [V_c | N_c]`` (barycentrics times positions and normals),
a normalization and an axpy, plus the few MLS frames.

References
----------
Chen, Wu, Lin, Su (2009), section IV-D (displacement map from the coarse to the fine mesh, MLS
hyperplane for vertices that project onto no face); D. Levin (1998), "The approximation power of
moving least-squares".
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry.errors import GeometryError
from geometry.normals import NormalsOperator, cross_rows, normals_precompute
from geometry.types import FloatArray, IntArray, ProgressFn

logger = logging.getLogger(__name__)

#: How far outside a triangle (in barycentric units) a Newton solution may land and still count
#: as projecting onto that face.  A little slack keeps vertices over an edge on a face instead of
#: sending them to the MLS fallback; the rebuild formula is exact for any (u, v).
OUTSIDE_TOLERANCE = 0.05

#: Candidate faces of the first binding round (most vertices settle on the nearest one or two).
FIRST_CANDIDATES = 4


@dataclass(frozen=True, eq=False)
class DisplacementMap:
    """A fine mesh bound to a coarse one.

    Parameters
    ----------
    n_fine, n_coarse : int
    coarse_faces : (mc, 3) int64
    face : (nf,) int64
        Coarse face of each fine vertex, ``-1`` for vertices bound through an MLS plane.
    bary : (nf, 3) float64
        Barycentric coordinates ``(1-u-v, u, v)`` on that face (zeros for MLS vertices).
    offset : (nf,) float64
        ``d``, the signed distance along the interpolated unit normal.
    blend : (nf, nc) scipy.sparse.csr_array
        Row ``i`` holds ``bary[i]`` at the face's corners.
    normals : NormalsOperator
        Normal operators of the coarse mesh.
    mls_vertices : (q,) int64
        Fine vertices bound through an MLS plane.
    mls_anchor : (q,) int64
        Index into ``mls_centres`` of each of them.
    mls_centres : (a,) int64
        Coarse vertices the MLS planes are fitted at.
    mls_weights : (a, nc) scipy.sparse.csr_array
        Gaussian weights of each plane's neighbourhood, rows summing to one.
    mls_reference : (a,) int64
        A neighbour of each centre that fixes the in-plane axis.
    mls_local : (q, 3) float64
        Coordinates of the MLS vertices in their plane's frame (tangent, bitangent, normal).
    mls_closest : (q, 3) csr_array, optional
        Barycentric weights of each MLS vertex's closest point on the coarse faces of its part
        (rows over the coarse vertices, ``(q, nc)``): what the interpolation of coarse fields
        uses for them, continuous over the surface where the nearest plane centre jumps.
    """

    n_fine: int
    n_coarse: int
    coarse_faces: IntArray
    face: IntArray
    bary: FloatArray
    offset: FloatArray
    blend: sp.csr_array
    normals: NormalsOperator
    mls_vertices: IntArray
    mls_anchor: IntArray
    mls_centres: IntArray
    mls_weights: sp.csr_array
    mls_reference: IntArray
    mls_local: FloatArray
    mls_closest: sp.csr_array | None = None

    @property
    def n_mls(self) -> int:
        return int(self.mls_vertices.size)


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.einsum("...i,...i->...", a, b)


def _normalize(a: FloatArray) -> FloatArray:
    length2 = _dot(a, a)
    # Zero vectors stay zero: 1/sqrt(tiny) times 0.
    inv = 1.0 / np.sqrt(np.maximum(length2, 1e-300))
    return a * inv[..., None]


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
    d1 = _dot(ab, ap)
    d2 = _dot(ac, ap)
    bp = p - b
    d3 = _dot(ab, bp)
    d4 = _dot(ac, bp)
    cp = p - c
    d5 = _dot(ab, cp)
    d6 = _dot(ac, cp)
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
    dist = np.sqrt(_dot(pp - q, pp - q)).reshape(-1, k)
    best = np.argmin(dist, axis=1)
    rows = np.arange(p.shape[0])
    # Round-off can leave a barycentric at -1e-17: weights made from them must stay >= 0.
    b = np.clip(bary.reshape(-1, k, 3)[rows, best], 0.0, None)
    b /= np.maximum(b.sum(axis=1, keepdims=True), 1e-300)
    face = cand[rows, best]
    return (face if face_ids is None else face_ids[face]), b, dist[rows, best]


def _solve3(jac: FloatArray, rhs: FloatArray) -> FloatArray:
    """Solve many 3x3 systems by Cramer's rule (faster than batched LAPACK for tiny systems)."""
    c0, c1, c2 = jac[:, :, 0], jac[:, :, 1], jac[:, :, 2]
    x12 = cross_rows(c1, c2)
    det = _dot(c0, x12)
    safe = np.where(np.abs(det) > 1e-300, det, 1.0)
    x0 = _dot(rhs, x12) / safe
    x1 = _dot(c0, cross_rows(rhs, c2)) / safe
    x2 = _dot(c0, cross_rows(c1, rhs)) / safe
    out = np.stack([x0, x1, x2], axis=1)
    out[np.abs(det) <= 1e-300] = 0.0
    return out


def _newton(
    x: FloatArray,
    a: FloatArray,
    b: FloatArray,
    c: FloatArray,
    na: FloatArray,
    nb: FloatArray,
    nc: FloatArray,
    uv: FloatArray,
    *,
    steps: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Solve ``a + u e1 + v e2 + d n̂(u, v) = x`` for ``(u, v, d)`` row by row."""
    e1 = b - a
    e2 = c - a
    dn1 = nb - na
    dn2 = nc - na
    u = uv[:, 0].copy()
    v = uv[:, 1].copy()
    base = a + u[:, None] * e1 + v[:, None] * e2
    n = na + u[:, None] * dn1 + v[:, None] * dn2
    d = _dot(x - base, _normalize(n))
    for _ in range(steps):
        n = na + u[:, None] * dn1 + v[:, None] * dn2
        ln = np.sqrt(_dot(n, n))
        ln = np.where(ln > 1e-300, ln, 1.0)
        nh = n / ln[:, None]
        f = a + u[:, None] * e1 + v[:, None] * e2 + d[:, None] * nh - x
        # d n̂ / du = (I - n̂ n̂ᵀ) (n_b - n_a) / |n|
        g1 = (dn1 - _dot(nh, dn1)[:, None] * nh) / ln[:, None]
        g2 = (dn2 - _dot(nh, dn2)[:, None] * nh) / ln[:, None]
        jac = np.stack([e1 + d[:, None] * g1, e2 + d[:, None] * g2, nh], axis=2)
        delta = _solve3(jac, -f)
        # Damp wild steps (a vertex far outside its face): they are rejected afterwards anyway.
        delta[:, :2] = np.clip(delta[:, :2], -1.0, 1.0)
        u += delta[:, 0]
        v += delta[:, 1]
        d += delta[:, 2]
    n = na + u[:, None] * dn1 + v[:, None] * dn2
    res = a + u[:, None] * e1 + v[:, None] * e2 + d[:, None] * _normalize(n) - x
    return np.stack([u, v], axis=1), d, np.sqrt(_dot(res, res))


# --------------------------------------------------------------------------------------------
# parts
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# binding
# --------------------------------------------------------------------------------------------


def _bind_round(
    x: FloatArray,
    cv: FloatArray,
    cf: IntArray,
    cn: FloatArray,
    tree: cKDTree,
    pending: IntArray,
    k: int,
    skip: int,
    face: IntArray,
    uv: FloatArray,
    off: FloatArray,
    *,
    newton_steps: int,
    res_tol: float,
    face_ids: IntArray,
) -> IntArray:
    """Try the ``k`` nearest faces (by centroid) of each pending vertex, nearest first, except
    the ``skip`` nearest already tried; fill ``face``/``uv``/``off``; return the still pending.

    ``cf`` and ``tree`` hold one part's faces; ``face_ids`` numbers them in the whole mesh."""
    xs = x[pending]
    _, cand = tree.query(xs, k=k)
    cand = np.asarray(cand, dtype=np.int64).reshape(pending.size, k)[:, skip:]
    kk = cand.shape[1]
    if kk == 0:
        return pending
    # Exact closest point over the candidates, all at once.
    tri = cf[cand.ravel()]
    xp = np.repeat(xs, kk, axis=0)
    q, bary_all = closest_point_on_triangles(xp, cv[tri[:, 0]], cv[tri[:, 1]], cv[tri[:, 2]])
    dist = np.sqrt(_dot(xp - q, xp - q)).reshape(-1, kk)
    order = np.argsort(dist, axis=1, kind="stable")
    bary_all = bary_all.reshape(-1, kk, 3)
    local = np.arange(pending.size)
    for rank in range(kk):
        if local.size == 0:
            break
        col = order[local, rank]
        fi = cand[local, col]
        b0 = bary_all[local, col]
        t = cf[fi]
        sol, d, res = _newton(
            xs[local], cv[t[:, 0]], cv[t[:, 1]], cv[t[:, 2]],
            cn[t[:, 0]], cn[t[:, 1]], cn[t[:, 2]], b0[:, 1:], steps=newton_steps,
        )
        w0 = 1.0 - sol[:, 0] - sol[:, 1]
        inside = (
            (np.minimum(np.minimum(sol[:, 0], sol[:, 1]), w0) >= -OUTSIDE_TOLERANCE)
            & np.isfinite(res)
            & (res <= res_tol)
        )
        ok = pending[local[inside]]
        face[ok] = face_ids[fi[inside]]
        uv[ok] = sol[inside]
        off[ok] = d[inside]
        local = local[~inside]
    return pending[local]


def displacement_bind(
    fine_vertices: FloatArray,
    coarse_vertices: FloatArray,
    coarse_faces: IntArray,
    *,
    candidates: int = 16,
    newton_steps: int = 6,
    mls_neighbours: int = 10,
    fine_parts: IntArray | None = None,
    coarse_parts: IntArray | None = None,
    progress: ProgressFn | None = None,
) -> DisplacementMap:
    """Bind every fine vertex to the coarse mesh.

    Parameters
    ----------
    fine_vertices : (nf, 3) float64
        The fine mesh in the pose the binding is made in (usually the rest pose).
    coarse_vertices : (nc, 3) float64
        The coarse mesh in the same pose.
    coarse_faces : (mc, 3) int64
    candidates : int
        Number of nearest face centroids whose triangles are tried for a vertex that none of the
        first ``FIRST_CANDIDATES`` takes.
    newton_steps : int
        Newton iterations of the ``(u, v, d)`` solve (quadratic convergence: 4-6 reach round-off).
    mls_neighbours : int
        Coarse vertices in each MLS plane's neighbourhood.
    fine_parts : (nf,) int64, optional
    coarse_parts : (nc,) int64, optional
        Part labels (:func:`matched_parts`): a fine vertex binds only to the coarse faces (and
        MLS planes) of its own part, or to any face when its part has none.  Without them,
        to the nearest faces of the whole coarse mesh.
    progress : ProgressFn, optional
        ``progress(fraction, message)``; it may raise :class:`CancelledError`.

    Returns
    -------
    DisplacementMap

    Raises
    ------
    GeometryError
        If the coarse mesh is empty or the arrays have wrong shapes.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-D; Levin (1998).
    """
    x = np.ascontiguousarray(fine_vertices, dtype=np.float64)
    cv = np.ascontiguousarray(coarse_vertices, dtype=np.float64)
    cf = np.ascontiguousarray(coarse_faces, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] != 3 or cv.ndim != 2 or cv.shape[1] != 3:
        raise GeometryError("fine and coarse vertices must have shape (n, 3)")
    if cf.ndim != 2 or cf.shape[1] != 3 or cf.shape[0] == 0:
        raise GeometryError("the coarse mesh has no faces: simplify to a larger target")
    nf, nc = x.shape[0], cv.shape[0]
    if progress is not None:
        progress(0.0, "binding the fine mesh to the coarse mesh")
    inc = normals_precompute(cf, nc)
    cn = inc(cv)
    centroids = cv[cf].mean(axis=1)
    face = np.full(nf, -1, dtype=np.int64)
    uv = np.zeros((nf, 2))
    off = np.zeros(nf)
    # Converged means round-off level relative to the coarse mesh's size.
    res_tol = 1e-10 * float(np.linalg.norm(np.ptp(cv, axis=0)) or 1.0)
    coarse_face_parts = None if coarse_parts is None else np.asarray(coarse_parts)[cf[:, 0]]
    groups = part_groups(
        None if fine_parts is None else np.asarray(fine_parts, dtype=np.int64),
        coarse_face_parts, nf, cf.shape[0],
    )
    unbound: list[IntArray] = []
    nearest = np.zeros(nf, dtype=np.int64)
    closest_face = np.zeros(nf, dtype=np.int64)
    closest_bary = np.zeros((nf, 3))
    vertex_trees: dict[int, tuple[cKDTree, IntArray]] = {}
    done = 0
    for g_i, (members, faces_of) in enumerate(groups):
        part_faces = cf[faces_of]
        tree = cKDTree(centroids[faces_of])
        pending = members
        # Two rounds: a few candidate faces settle almost every vertex; the rest (concave
        # spots, long offsets) try many more.  Projecting every vertex on many faces would
        # cost most of the binding time.
        rounds = sorted({int(min(FIRST_CANDIDATES, candidates, faces_of.size)),
                         int(min(candidates, faces_of.size))})
        tried = 0
        for k in rounds:
            if pending.size == 0:
                break
            pending = _bind_round(
                x, cv, part_faces, cn, tree, pending, k, tried, face, uv, off,
                newton_steps=newton_steps, res_tol=res_tol, face_ids=faces_of,
            )
            tried = k
        if pending.size:
            # The MLS plane of a vertex no face takes is fitted at the nearest coarse vertex
            # of its own part, over that part's vertices.
            ids = np.unique(part_faces)
            vtree = cKDTree(cv[ids])
            _, near = vtree.query(x[pending], k=1)
            nearest[pending] = ids[np.asarray(near, dtype=np.int64)]
            vertex_trees[g_i] = (vtree, ids)
            unbound.append(pending)
            closest_face[pending], closest_bary[pending], _ = closest_points(
                x[pending], cv, part_faces, candidates=candidates, tree=tree,
                face_ids=faces_of)
        done += members.size
        if progress is not None:
            progress(0.3 + 0.5 * done / nf, "solving the displacement offsets")
    bound = np.flatnonzero(face >= 0)
    bary = np.zeros((nf, 3))
    bary[bound, 0] = 1.0 - uv[bound, 0] - uv[bound, 1]
    bary[bound, 1] = uv[bound, 0]
    bary[bound, 2] = uv[bound, 1]
    blend = sp.csr_array(
        (bary[bound].ravel(), (np.repeat(bound, 3), cf[face[bound]].ravel())), shape=(nf, nc)
    )

    # MLS fallback for the rest.
    mls_v = np.sort(np.concatenate(unbound)) if unbound else np.zeros(0, dtype=np.int64)
    centres_of = np.zeros(0, dtype=np.int64)
    anchor = np.zeros(0, dtype=np.int64)
    local = np.zeros((0, 3))
    weights = sp.csr_array((0, nc))
    reference = np.zeros(0, dtype=np.int64)
    closest = sp.csr_array((0, nc))
    if mls_v.size:
        closest = sp.csr_array(
            (closest_bary[mls_v].ravel(),
             (np.repeat(np.arange(mls_v.size), 3), cf[closest_face[mls_v]].ravel())),
            shape=(mls_v.size, nc),
        )
        centres_of, anchor = np.unique(nearest[mls_v], return_inverse=True)
        weights, reference = _mls_setup(cv, centres_of, vertex_trees.values(), mls_neighbours)
        origin, frame = _mls_frames(weights, reference, cv, cn[centres_of])
        rel = x[mls_v] - origin[anchor]
        local = np.einsum("kij,kj->ki", frame[anchor], rel)
        logger.info("%d of %d fine vertices bound through MLS planes", mls_v.size, nf)
    dm = DisplacementMap(
        nf, nc, cf.copy(), face, bary, off, blend, inc,
        mls_v.astype(np.int64), anchor.astype(np.int64), centres_of, weights, reference, local,
        closest,
    )
    for arr in (dm.coarse_faces, dm.face, dm.bary, dm.offset, dm.mls_vertices, dm.mls_anchor,
                dm.mls_centres, dm.mls_reference, dm.mls_local):
        arr.flags.writeable = False
    if progress is not None:
        progress(1.0, "binding done")
    return dm


def _mls_setup(
    cv: FloatArray, centres: IntArray, trees: Iterable[tuple[cKDTree, IntArray]], k: int
) -> tuple[sp.csr_array, IntArray]:
    """Gaussian neighbourhood weights ``(a, nc)`` of each centre among its own part's coarse
    vertices (``trees``: a k-d tree over each part's vertices and their indices), and the
    nearest other vertex of each centre."""
    rows: list[IntArray] = []
    cols: list[IntArray] = []
    vals: list[FloatArray] = []
    reference = centres.copy()
    done = np.zeros(centres.size, dtype=bool)
    for tree, ids in trees:
        # A centre two groups share takes the first one's neighbourhood (parts come before
        # the group of vertices whose part has no face).
        mine = np.flatnonzero(np.isin(centres, ids) & ~done)
        if mine.size == 0:
            continue
        done[mine] = True
        kk = int(min(k, ids.size))
        dist, nb = tree.query(cv[centres[mine]], k=kk)
        dist = np.asarray(dist).reshape(mine.size, kk)
        nb = ids[np.asarray(nb, dtype=np.int64).reshape(mine.size, kk)]
        # Gaussian weights with the width set by the neighbourhood's own spread (Levin's θ).
        h = np.maximum(dist[:, -1:], 1e-12)
        w = np.exp(-((dist / h) ** 2) * 2.0)
        w /= w.sum(axis=1, keepdims=True)
        rows.append(np.repeat(mine, kk))
        cols.append(nb.ravel())
        vals.append(w.ravel())
        # The nearest other vertex fixes the tangent direction; it moves with the mesh.
        reference[mine] = nb[:, 1] if kk > 1 else nb[:, 0]
    weights = sp.csr_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(centres.size, cv.shape[0]),
    )
    return weights, reference


def _mls_frames(
    weights: sp.csr_array, reference: IntArray, cv: FloatArray, centre_normals: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Origin ``(a, 3)`` and orthonormal frames ``(a, 3, 3)`` (rows t1, t2, n) of MLS planes."""
    origin = weights @ cv
    w = weights.tocoo()
    rel = cv[w.col] - origin[w.row]
    cov = np.zeros((origin.shape[0], 3, 3))
    np.add.at(cov, w.row, w.data[:, None, None] * rel[:, :, None] * rel[:, None, :])
    _, vecs = np.linalg.eigh(cov)
    n = vecs[:, :, 0]
    # Orient the plane with the surface normal there (eigenvectors have no sign).
    flip = _dot(n, centre_normals) < 0
    n[flip] *= -1.0
    t = cv[reference] - origin
    t = t - _dot(t, n)[:, None] * n
    t = _normalize(t)
    degenerate = _dot(t, t) < 0.5
    if np.any(degenerate):
        alt = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
        t2 = alt - _dot(alt, n)[:, None] * n
        t[degenerate] = _normalize(t2)[degenerate]
    b = cross_rows(n, t)
    return origin, np.stack([t, b, n], axis=1)


# --------------------------------------------------------------------------------------------
# rebuild
# --------------------------------------------------------------------------------------------


def displacement_rebuild(
    dmap: DisplacementMap,
    coarse_vertices: FloatArray,
    *,
    coarse_normals: FloatArray | None = None,
) -> FloatArray:
    """Rebuild the fine vertices from (deformed) coarse vertices.

    Parameters
    ----------
    dmap : DisplacementMap
        From :func:`displacement_bind`.
    coarse_vertices : (nc, 3) float64
    coarse_normals : (nc, 3) float64, optional
        Unit vertex normals of the coarse mesh if already computed (area-weighted, as
        :class:`geometry.normals.NormalsOperator` makes them); computed here otherwise.

    Returns
    -------
    (nf, 3) float64

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-D.
    """
    cv = np.asarray(coarse_vertices, dtype=np.float64)
    if cv.shape != (dmap.n_coarse, 3):
        raise GeometryError(f"expected ({dmap.n_coarse}, 3) coarse vertices, got {cv.shape}")
    cn = (
        dmap.normals(cv)
        if coarse_normals is None
        else coarse_normals
    )
    both = dmap.blend @ np.hstack([cv, cn])
    n = both[:, 3:]
    length = np.sqrt(_dot(n, n))
    scale = np.divide(dmap.offset, length, out=np.zeros_like(length), where=length > 0)
    # A fresh contiguous array: later gathers (normals) on a strided view are much slower.
    out = both[:, :3] + scale[:, None] * n
    if dmap.n_mls:
        origin, frame = _mls_frames(dmap.mls_weights, dmap.mls_reference, cv, cn[dmap.mls_centres])
        out[dmap.mls_vertices] = origin[dmap.mls_anchor] + np.einsum(
            "kji,kj->ki", frame[dmap.mls_anchor], dmap.mls_local
        )
    return out


# --------------------------------------------------------------------------------------------
# normals carried by the coarse mesh
# --------------------------------------------------------------------------------------------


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
    t = t - _dot(t, cn)[:, None] * cn
    t = _normalize(t)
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
    tangential = e - _dot(e, cn[corner])[:, None] * cn[corner]
    score = _dot(tangential, tangential) / np.maximum(_dot(e, e), 1e-300)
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


def interpolation_matrix(dmap: DisplacementMap) -> sp.csr_array:
    """Per-vertex fields of the coarse mesh interpolated at the fine vertices.

    Parameters
    ----------
    dmap : DisplacementMap

    Returns
    -------
    (nf, nc) scipy.sparse.csr_array
        Row ``i``: the barycentric weights of fine vertex ``i`` on its coarse face, or for a
        vertex bound through an MLS plane those of its closest point on its part's coarse
        faces (a binding made before these were kept: 1 at the plane's centre); rows sum to
        one (a partition of unity, so a constant field is reproduced exactly).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-D.
    """
    blend = dmap.blend
    if dmap.n_mls and dmap.mls_closest is not None:
        c = dmap.mls_closest.tocoo()
        extra = sp.csr_array(
            (c.data, (dmap.mls_vertices[c.row], c.col)), shape=blend.shape
        )
        blend = sp.csr_array(blend + extra)
    elif dmap.n_mls:
        extra = sp.csr_array(
            (np.ones(dmap.n_mls), (dmap.mls_vertices, dmap.mls_centres[dmap.mls_anchor])),
            shape=blend.shape,
        )
        blend = sp.csr_array(blend + extra)
    blend = sp.csr_array(blend)
    blend.sort_indices()
    return blend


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
    return _normalize(n)

