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

from geometry.closest import closest_point_on_triangles, closest_points
from geometry.errors import GeometryError
from geometry.normals import NormalsOperator, cross_rows, dot_rows, normals_precompute, unit_rows
from geometry.parts import part_groups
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


def _solve3(jac: FloatArray, rhs: FloatArray) -> FloatArray:
    """Solve many 3x3 systems by Cramer's rule (faster than batched LAPACK for tiny systems)."""
    c0, c1, c2 = jac[:, :, 0], jac[:, :, 1], jac[:, :, 2]
    x12 = cross_rows(c1, c2)
    det = dot_rows(c0, x12)
    safe = np.where(np.abs(det) > 1e-300, det, 1.0)
    x0 = dot_rows(rhs, x12) / safe
    x1 = dot_rows(c0, cross_rows(rhs, c2)) / safe
    x2 = dot_rows(c0, cross_rows(c1, rhs)) / safe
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
    d = dot_rows(x - base, unit_rows(n))
    for _ in range(steps):
        n = na + u[:, None] * dn1 + v[:, None] * dn2
        ln = np.sqrt(dot_rows(n, n))
        ln = np.where(ln > 1e-300, ln, 1.0)
        nh = n / ln[:, None]
        f = a + u[:, None] * e1 + v[:, None] * e2 + d[:, None] * nh - x
        # d n̂ / du = (I - n̂ n̂ᵀ) (n_b - n_a) / |n|
        g1 = (dn1 - dot_rows(nh, dn1)[:, None] * nh) / ln[:, None]
        g2 = (dn2 - dot_rows(nh, dn2)[:, None] * nh) / ln[:, None]
        jac = np.stack([e1 + d[:, None] * g1, e2 + d[:, None] * g2, nh], axis=2)
        delta = _solve3(jac, -f)
        # Damp wild steps (a vertex far outside its face): they are rejected afterwards anyway.
        delta[:, :2] = np.clip(delta[:, :2], -1.0, 1.0)
        u += delta[:, 0]
        v += delta[:, 1]
        d += delta[:, 2]
    n = na + u[:, None] * dn1 + v[:, None] * dn2
    res = a + u[:, None] * e1 + v[:, None] * e2 + d[:, None] * unit_rows(n) - x
    return np.stack([u, v], axis=1), d, np.sqrt(dot_rows(res, res))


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
    dist = np.sqrt(dot_rows(xp - q, xp - q)).reshape(-1, kk)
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
    bary, blend = _face_blend(face, uv, cf, nc)
    mls_v, anchor, centres_of, weights, reference, local, closest = _mls_binding(
        x, cv, cf, cn, unbound, nearest, closest_face, closest_bary, vertex_trees,
        mls_neighbours,
    )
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


def _face_blend(
    face: IntArray, uv: FloatArray, cf: IntArray, nc: int
) -> tuple[FloatArray, sp.csr_array]:
    """Barycentrics ``(nf, 3)`` of the vertices bound to a face (zeros for the others) and the
    ``(nf, nc)`` blend matrix holding them at the face's corners."""
    nf = face.size
    bound = np.flatnonzero(face >= 0)
    bary = np.zeros((nf, 3))
    bary[bound, 0] = 1.0 - uv[bound, 0] - uv[bound, 1]
    bary[bound, 1] = uv[bound, 0]
    bary[bound, 2] = uv[bound, 1]
    blend = sp.csr_array(
        (bary[bound].ravel(), (np.repeat(bound, 3), cf[face[bound]].ravel())), shape=(nf, nc)
    )
    return bary, blend


def _mls_binding(
    x: FloatArray,
    cv: FloatArray,
    cf: IntArray,
    cn: FloatArray,
    unbound: list[IntArray],
    nearest: IntArray,
    closest_face: IntArray,
    closest_bary: FloatArray,
    vertex_trees: dict[int, tuple[cKDTree, IntArray]],
    mls_neighbours: int,
) -> tuple[IntArray, IntArray, IntArray, sp.csr_array, IntArray, FloatArray, sp.csr_array]:
    """The MLS fallback for the fine vertices no face takes (``unbound``, by part group).

    Returns the :class:`DisplacementMap` fields ``mls_vertices``, ``mls_anchor``,
    ``mls_centres``, ``mls_weights``, ``mls_reference``, ``mls_local`` and ``mls_closest``
    (empty when every vertex is bound to a face).
    """
    nc = cv.shape[0]
    mls_v = np.sort(np.concatenate(unbound)) if unbound else np.zeros(0, dtype=np.int64)
    if mls_v.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return (mls_v, empty, empty.copy(), sp.csr_array((0, nc)), empty.copy(),
                np.zeros((0, 3)), sp.csr_array((0, nc)))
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
    logger.info("%d of %d fine vertices bound through MLS planes", mls_v.size, x.shape[0])
    return mls_v, anchor, centres_of, weights, reference, local, closest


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
    flip = dot_rows(n, centre_normals) < 0
    n[flip] *= -1.0
    t = cv[reference] - origin
    t = t - dot_rows(t, n)[:, None] * n
    t = unit_rows(t)
    degenerate = dot_rows(t, t) < 0.5
    if np.any(degenerate):
        alt = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
        t2 = alt - dot_rows(alt, n)[:, None] * n
        t[degenerate] = unit_rows(t2)[degenerate]
    b = cross_rows(n, t)
    return origin, np.stack([t, b, n], axis=1)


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
    length = np.sqrt(dot_rows(n, n))
    scale = np.divide(dmap.offset, length, out=np.zeros_like(length), where=length > 0)
    # A fresh contiguous array: later gathers (normals) on a strided view are much slower.
    out = both[:, :3] + scale[:, None] * n
    if dmap.n_mls:
        origin, frame = _mls_frames(dmap.mls_weights, dmap.mls_reference, cv, cn[dmap.mls_centres])
        out[dmap.mls_vertices] = origin[dmap.mls_anchor] + np.einsum(
            "kji,kj->ki", frame[dmap.mls_anchor], dmap.mls_local
        )
    return out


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
