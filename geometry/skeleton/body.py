"""The body a skeleton is extracted from: non-manifold faces dropped, long edges split, seams
welded, separate parts bridged, outward normals (steps 1 and 2 of :mod:`.extract`).

References
----------
Chen, Wu, Lin, Su (2009), section III-A (the mesh the skeleton is computed on).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.types import BoolArray, FloatArray, IntArray

#: Most vertices the long-edge refinement may make (see :func:`refine`): about 400 MB and 10 s
#: for the rest of the extraction.
REFINE_MAX_VERTICES = 400_000


@dataclass(frozen=True)
class Prepared:
    """The mesh as the extraction sees it: refined, welded, its parts bridged into one body."""

    vertices: FloatArray  # (N, 3) refined vertices; the first n_welded are the welded input
    faces: IntArray
    weld: IntArray  # (n_input,) input vertex -> welded index
    in_body: BoolArray  # (N,) vertex belongs to the skeletonized body
    graph: sp.csr_array  # (N, N) edge lengths incl. bridges between touching parts
    normals: FloatArray  # (N, 3) outward unit vertex normals (each part oriented by its volume)
    notes: tuple[str, ...]
    body_idx: IntArray  # (B,) indices of the body's vertices (where ``in_body``)


def unique_edges(faces: IntArray) -> IntArray:
    """``(E, 2)`` unique undirected edges, sorted (a sort of int keys: faster than np.unique)."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    if e.size == 0:
        return e
    mult = int(e.max()) + 1
    key = np.sort(e[:, 0] * mult + e[:, 1])
    keep = np.ones(key.shape[0], dtype=bool)
    keep[1:] = key[1:] != key[:-1]
    key = key[keep]
    return np.stack([key // mult, key % mult], axis=1)


def check_fit(mesh: TriMesh) -> None:
    if mesh.n_vertices == 0 or mesh.n_faces == 0:
        raise GeometryError("the mesh is empty: load a closed character mesh to skeletonize")
    v = mesh.vertices
    if not np.all(np.isfinite(v)):
        raise GeometryError("the mesh has non-finite vertex coordinates; repair it first")
    with np.errstate(over="ignore", invalid="ignore"):
        size = float(np.ptp(v, axis=0).max())
        if not np.isfinite(size * size * size):  # distances, areas, volumes would overflow
            raise GeometryError(
                f"the mesh is too large to measure (it spans {size:.3g} units): rescale it"
            )
    if mesh.faces.min() < 0 or mesh.faces.max() >= mesh.n_vertices:
        raise GeometryError("the mesh has faces referring to missing vertices")
    used = v[np.unique(mesh.faces)]
    if used.shape[0] < 4 or mesh.n_faces < 4:
        raise GeometryError(
            f"the mesh has only {mesh.n_faces} triangle(s): a skeleton needs a solid shape"
        )
    sv = np.linalg.svd(used - used.mean(axis=0), compute_uv=False)
    if sv[0] <= 0 or sv[2] / sv[0] < 1e-3:
        raise GeometryError(
            "the mesh is flat (no thickness): a skeleton needs a solid, closed shape"
        )


def weld_vertices(
    vertices: FloatArray, faces: IntArray, tol: float
) -> tuple[FloatArray, IntArray, IntArray]:
    keys = np.round(vertices / tol).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    # Keep first-occurrence order so the welded index of a vertex is stable.
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    weld = rank[inverse].astype(np.int64)
    new_v = vertices[first[order]]
    new_f = weld[faces]
    good = (
        (new_f[:, 0] != new_f[:, 1]) & (new_f[:, 1] != new_f[:, 2]) & (new_f[:, 2] != new_f[:, 0])
    )
    return new_v, new_f[good], weld


def long_edges(v: FloatArray, f: IntArray, max_edge: float) -> tuple[IntArray, int]:
    """The unique edges of ``f`` and how many of them are longer than ``max_edge``."""
    e = unique_edges(f)
    return e, int(np.count_nonzero(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) > max_edge))


def refine(vertices: FloatArray, faces: IntArray, max_edge: float) -> tuple[FloatArray, IntArray]:
    """Split the edges longer than ``max_edge``, one pass at a time, up to a vertex budget.

    A pass adds one vertex per long edge, so the count is known before it runs; a pass that
    would go past :data:`REFINE_MAX_VERTICES` is not run (a long thin face, like the cap of a
    many-sided prism, would otherwise be split into millions of vertices).
    """
    v, f = vertices, faces
    _, n_long = long_edges(v, f, max_edge)
    if n_long == 0:
        return vertices, faces
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces.astype(np.int32)))
    # Midpoint subdivision keeps the input vertices first, in order (checked), so the welded
    # indices stay valid in the refined mesh.
    while n_long and v.shape[0] + n_long <= REFINE_MAX_VERTICES:
        try:
            ms.meshing_surface_subdivision_midpoint(
                iterations=1, threshold=pymeshlab.PureValue(max_edge), selected=False
            )
        except pymeshlab.PyMeshLabException:
            # Non-manifold input: split every face 1-to-4 instead (same vertex order rule).
            return split_all(vertices, faces, max_edge)
        m = ms.current_mesh()
        v, f = m.vertex_matrix(), m.face_matrix().astype(np.int64)
        _, n_long = long_edges(v, f, max_edge)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def split_all(
    vertices: FloatArray, faces: IntArray, max_edge: float
) -> tuple[FloatArray, IntArray]:
    v, f = vertices, faces
    while True:
        e, n_long = long_edges(v, f, max_edge)
        # a pass adds one vertex per edge: stop before it goes past the budget
        if n_long == 0 or v.shape[0] + e.shape[0] > REFINE_MAX_VERTICES:
            break
        n = v.shape[0]
        key = e[:, 0] * n + e[:, 1]
        mid = n + np.arange(e.shape[0])

        def m_of(
            a: IntArray, b: IntArray, key: IntArray = key, mid: IntArray = mid, n: int = n
        ) -> IntArray:
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            return mid[np.searchsorted(key, lo * n + hi)]

        m01, m12, m20 = m_of(f[:, 0], f[:, 1]), m_of(f[:, 1], f[:, 2]), m_of(f[:, 2], f[:, 0])
        v = np.concatenate([v, 0.5 * (v[e[:, 0]] + v[e[:, 1]])])
        f = np.concatenate(
            [
                np.stack([f[:, 0], m01, m20], 1),
                np.stack([f[:, 1], m12, m01], 1),
                np.stack([f[:, 2], m20, m12], 1),
                np.stack([m01, m12, m20], 1),
            ]
        )
    return v, f


def manifold_faces(faces: IntArray) -> BoolArray:
    """Mask of the faces to keep so that no edge has more than two faces."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    n = int(faces.max()) + 1
    key = e[:, 0] * n + e[:, 1]
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    bad_edge = cnt[inv.reshape(-1)] > 2
    bad_face = bad_edge.reshape(3, -1).any(axis=0)
    return ~bad_face


def prepare_body(
    mesh: TriMesh, faces: IntArray, band: float, bridge_tol: float, attach_tol: float
) -> Prepared:
    """Refine, weld and bridge the repaired mesh into the body the skeleton is extracted from.

    Parameters
    ----------
    mesh : TriMesh
        The repaired mesh.
    faces : (F, 3) int array
        Its faces to use (those on manifold edges, see :func:`manifold_faces`).
    band : float
        Band width (absolute): edges longer than three quarters of it are split.
    bridge_tol, attach_tol : float
        Separate parts closer than these fractions of the diagonal are joined to the body by
        bridge edges (touching) or attached at their closest points (near); others are ignored.

    Returns
    -------
    Prepared
        The refined vertices and faces, weld map, body mask, edge graph, outward normals and
        notes on what was split, welded, joined and ignored.

    Raises
    ------
    GeometryError
        If long thin triangles stay longer than a band within :data:`REFINE_MAX_VERTICES`.
    """
    diag = mesh.bbox_diagonal
    notes: list[str] = []
    f0 = faces
    # Refine before welding: seams of coincident-but-distinct vertices stay manifold for the
    # subdivision, and the midpoints made on both sides of a seam weld together afterwards.
    v, f = refine(mesh.vertices, f0, 0.75 * band)
    _, left = long_edges(v, f, 0.75 * band)
    if left:
        raise GeometryError(
            f"the mesh has long, thin triangles: {left} edges stay longer than a band "
            f"({0.75 * band:.3g}) after splitting it to {v.shape[0]} vertices (at most "
            f"{REFINE_MAX_VERTICES}); remesh it with even triangles (isotropic remeshing) first"
        )
    if v.shape[0] > mesh.n_vertices:
        notes.append(f"split long edges: {mesh.n_vertices} -> {v.shape[0]} vertices")
    n_ref = v.shape[0]
    v, f, weld = weld_vertices(v, f, 1e-7 * diag)
    welded_input = mesh.n_vertices - np.unique(weld[: mesh.n_vertices]).size
    if welded_input:
        notes.append(f"welded {welded_input} duplicate vertices")
    del n_ref
    weld = weld[: mesh.n_vertices]
    e = unique_edges(f)
    n = v.shape[0]
    adj = sp.coo_array((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(n, n))
    n_comp, comp = csgraph.connected_components(adj, directed=False)
    referenced = np.zeros(n, dtype=bool)
    referenced[f.ravel()] = True
    # Part sizes by area: the body is the largest; parts touching the body (or a part already
    # joined to it) are bridged by short edges so geodesics and level sets flow through them.
    fa = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    area = np.bincount(comp[f[:, 0]], weights=fa, minlength=n_comp)
    body = np.zeros(n_comp, dtype=bool)
    body[int(np.argmax(area))] = True
    bridges: list[IntArray] = []
    tol = bridge_tol * diag
    if n_comp > 1:
        ref_idx = np.flatnonzero(referenced)
        tree = cKDTree(v[ref_idx])
        dist, nb = tree.query(v[ref_idx], k=8, distance_upper_bound=tol)
        ii = np.repeat(ref_idx, 8).reshape(-1, 8)
        ok = np.isfinite(dist)
        jj = np.where(ok, ref_idx[np.minimum(nb, ref_idx.size - 1)], -1)
        pairs = np.stack([ii[ok], jj[ok]], axis=1)
        pairs = pairs[comp[pairs[:, 0]] != comp[pairs[:, 1]]]
        changed = True
        while changed and pairs.size:
            changed = False
            ca, cb = comp[pairs[:, 0]], comp[pairs[:, 1]]
            link = body[ca] ^ body[cb]
            if np.any(link):
                new = np.unique(np.where(body[ca[link]], cb[link], ca[link]))
                body[new] = True
                changed = True
        if pairs.size:
            keep_p = body[comp[pairs[:, 0]]] & body[comp[pairs[:, 1]]]
            bridges.append(pairs[keep_p])
        n_touch = int(body.sum()) - 1
        # Second tier: parts a little apart (low-poly limbs stuck into a body, gaps of a few
        # percent) are attached at their closest points, nearest part first.
        far = attach_tol * diag
        rest = [c for c in np.flatnonzero(~body & (area > 0))]
        while rest:
            body_tree = cKDTree(v[body[comp] & referenced])
            body_ids = np.flatnonzero(body[comp] & referenced)
            best = None
            for c in rest:
                vi = np.flatnonzero((comp == c) & referenced)
                d, j = body_tree.query(v[vi])
                if best is None or d.min() < best[0]:
                    best = (float(d.min()), c, vi, d, j)
            if best is None or best[0] > far:
                break
            _, c, vi, d, j = best
            close = np.argsort(d)[: min(8, d.size)]
            close = close[d[close] <= max(far, 1e-12)]
            bridges.append(np.stack([vi[close], body_ids[j[close]]], axis=1))
            body[c] = True
            rest.remove(c)
        joined = int(body.sum()) - 1
        ignored = int(((~body) & (area > 0)).sum())
        notes.append(
            f"{n_comp} parts: body = largest part"
            + (f", {n_touch} touching part(s) joined" if n_touch else "")
            + (f", {joined - n_touch} near part(s) attached" if joined > n_touch else "")
            + (
                f", {ignored} separate part(s) ignored (mapped to the nearest limb)"
                if ignored
                else ""
            )
        )
    all_e = np.concatenate([e, *bridges]) if bridges else e
    w = np.linalg.norm(v[all_e[:, 0]] - v[all_e[:, 1]], axis=1)
    w = np.maximum(w, 1e-12 * diag)  # a zero weight would read as a missing edge
    graph = sp.csr_array(
        (
            np.concatenate([w, w]),
            (
                np.concatenate([all_e[:, 0], all_e[:, 1]]),
                np.concatenate([all_e[:, 1], all_e[:, 0]]),
            ),
        ),
        shape=(n, n),
    )
    in_body = body[comp] & referenced
    # Outward normals: a part with negative signed volume faces inward; flip it.
    a, bb, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    fn = np.cross(bb - a, c - a)
    vol = np.bincount(
        comp[f[:, 0]], weights=np.einsum("ij,ij->i", a, np.cross(bb, c)), minlength=n_comp
    )
    flip = vol[comp[f[:, 0]]] < 0
    fn[flip] *= -1
    if np.any(vol[body] < 0):
        notes.append("inward-facing part(s) found: treated as outward")
    vn = np.zeros_like(v)
    for j in range(3):
        np.add.at(vn, f[:, j], fn)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
    return Prepared(v, f, weld, in_body, graph, vn, tuple(notes), np.flatnonzero(in_body))


def vertex_areas(v: FloatArray, f: IntArray) -> FloatArray:
    fa = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return np.bincount(f.ravel(), weights=np.repeat(fa / 3.0, 3), minlength=v.shape[0])
