"""Automatic curve-skeleton extraction from a character mesh.

The paper's structure is kept — end points are geodesic extrema selected by a watershed with a
persistence threshold, joint points are where more than two links meet, connection points are
centred in the shape and links are refined to follow it — but the core that produces them is a
*geodesic level-set (Reeb) graph* rather than the paper's Voronoi candidates, domain balls,
repulsive force field and snake.

Why this core
-------------
* Voronoi/medial candidates and force fields are fragile on real meshes (noise spikes, thin fins,
  inward-facing or open pieces).  Laplacian contraction (Au et al. 2008), as measured on these
  meshes: the cotangent Laplacian blows up, the contraction must be stopped by hand
  (area ratio ~0.01) and the connectivity surgery is slow in Python.  Level sets of a geodesic
  distance need none of that: Dijkstra runs and connected-components passes, all in scipy and
  linear in the mesh size.
* The graph does not depend on orientation; the normals used to keep points inside are
  oriented per part by its signed volume, so inward-facing meshes work as they are.
* Holes only open a ring; they do not create medial sheets or spurious cycles.
* Each level-set component of a tube is a ring around it: its centroid lies on the tube's axis
  even when the ring is tilted, which gives the "connection points centred in the shape".

Steps (each reported to ``progress``)
-------------------------------------
1. *Repair*: :func:`geometry.repair.repair_mesh` (weld, orient, fill small holes), faces on
   non-manifold edges dropped; separate parts (eyes, teeth, limbs modelled as separate pieces)
   are bridged into the body when they touch it (within ``bridge_tol``), others ignored.
2. *Refine*: edges longer than half a band are split (low-poly meshes) so bands are rings.
3. *Geodesics*: Dijkstra on the edge graph from a diameter end (a limb tip found by a double
   sweep).
4. *Reeb graph*: bands of width ``band_width`` of the distance, split into connected components;
   components are the graph's nodes, edges between components of adjacent bands its arcs.
5. *End points*: the leaves of that tree are the maxima of the geodesic distance; the watershed
   merges a basin into its neighbour when its persistence (tip distance minus the distance of
   the saddle where it joins) is below ``end_persistence``; the longest branch survives.
   Second pass (``multi_source``): the Reeb graph of the distance to the *nearest* end point, so
   each limb is swept from its own tip and limbs meet where their fronts meet (a single far
   source tilts the level sets across a thick body: a cow seen from one hoof).  A minimum
   spanning tree cuts cycles (handles, touching limbs); leaves that are not end points (caps
   around maxima of the distance) are folded away.  Joints closer than ``joint_merge`` limb
   radii are merged (the level sets reach the branches of one junction a little apart).
6. *Links*: chains of component centroids between ends and joints, low-pass smoothed (the
   snake's internal energy), pulled to the centre of their cross-sections (its external
   force); joints go where their limbs' axes meet, ends out to the limb's tip; points that end
   up outside the surface move to the shrinking-ball medial centre nearby.
7. *Connection points*: at bends (turning angle over a window) and, on long straight limbs, at
   the narrowest cross-section near the middle (elbows, knees).
8. *Correspondence*: every vertex gets the linkage and arc fraction of its component.

References
----------
Chen, Wu, Lin, Su (2009), section III-A; Lazarus & Verroust (1999) "Level set diagrams of
polyhedral objects"; Edelsbrunner, Letscher, Zomorodian (2002) topological persistence.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.repair import repair_mesh
from geometry.skeleton.graph import Linkage, NodeKind, Skeleton
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

logger = logging.getLogger(__name__)

#: Most vertices the long-edge refinement may make (see :func:`_refine`): about 400 MB and 10 s
#: for the rest of the extraction.
REFINE_MAX_VERTICES = 400_000

#: Names of the steps, in the order they are reported to ``progress``.
STEPS: tuple[str, ...] = (
    "repair",
    "refine",
    "geodesics",
    "reeb graph",
    "end points",
    "links",
    "connection points",
    "correspondence",
)


@dataclass(frozen=True)
class _Prepared:
    vertices: FloatArray  # (N, 3) refined vertices; the first n_welded are the welded input
    faces: IntArray
    weld: IntArray  # (n_input,) input vertex -> welded index
    in_body: BoolArray  # (N,) vertex belongs to the skeletonized body
    graph: sp.csr_array  # (N, N) edge lengths incl. bridges between touching parts
    normals: FloatArray  # (N, 3) outward unit vertex normals (each part oriented by its volume)
    notes: tuple[str, ...]


def _report(progress: ProgressFn | None, step: int, detail: str = "") -> None:
    if progress is not None:
        progress(step / len(STEPS), STEPS[step] + (f": {detail}" if detail else ""))


def _unique_edges(faces: IntArray) -> IntArray:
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


def _check_fit(mesh: TriMesh) -> None:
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


def _weld(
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


def _long_edges(v: FloatArray, f: IntArray, max_edge: float) -> tuple[IntArray, int]:
    """The unique edges of ``f`` and how many of them are longer than ``max_edge``."""
    e = _unique_edges(f)
    return e, int(np.count_nonzero(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) > max_edge))


def _refine(vertices: FloatArray, faces: IntArray, max_edge: float) -> tuple[FloatArray, IntArray]:
    """Split the edges longer than ``max_edge``, one pass at a time, up to a vertex budget.

    A pass adds one vertex per long edge, so the count is known before it runs; a pass that
    would go past :data:`REFINE_MAX_VERTICES` is not run (a long thin face, like the cap of a
    many-sided prism, would otherwise be split into millions of vertices).
    """
    v, f = vertices, faces
    _, n_long = _long_edges(v, f, max_edge)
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
            return _split_all(vertices, faces, max_edge)
        m = ms.current_mesh()
        v, f = m.vertex_matrix(), m.face_matrix().astype(np.int64)
        _, n_long = _long_edges(v, f, max_edge)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def _split_all(
    vertices: FloatArray, faces: IntArray, max_edge: float
) -> tuple[FloatArray, IntArray]:
    v, f = vertices, faces
    while True:
        e, n_long = _long_edges(v, f, max_edge)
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


def _manifold_faces(faces: IntArray) -> BoolArray:
    """Mask of the faces to keep so that no edge has more than two faces."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    n = int(faces.max()) + 1
    key = e[:, 0] * n + e[:, 1]
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    bad_edge = cnt[inv.reshape(-1)] > 2
    bad_face = bad_edge.reshape(3, -1).any(axis=0)
    return ~bad_face


def _prepare(
    mesh: TriMesh, band: float, bridge_tol: float, attach_tol: float, progress: ProgressFn | None
) -> _Prepared:
    diag = mesh.bbox_diagonal
    notes: list[str] = []
    f0 = mesh.faces
    keep = _manifold_faces(f0)
    if not keep.all():
        notes.append(f"dropped {int((~keep).sum())} faces on non-manifold edges")
        f0 = f0[keep]
    _report(progress, 1)
    # Refine before welding: seams of coincident-but-distinct vertices stay manifold for the
    # subdivision, and the midpoints made on both sides of a seam weld together afterwards.
    v, f = _refine(mesh.vertices, f0, 0.75 * band)
    _, left = _long_edges(v, f, 0.75 * band)
    if left:
        raise GeometryError(
            f"the mesh has long, thin triangles: {left} edges stay longer than a band "
            f"({0.75 * band:.3g}) after splitting it to {v.shape[0]} vertices (at most "
            f"{REFINE_MAX_VERTICES}); remesh it with even triangles (isotropic remeshing) first"
        )
    if v.shape[0] > mesh.n_vertices:
        notes.append(f"split long edges: {mesh.n_vertices} -> {v.shape[0]} vertices")
    n_ref = v.shape[0]
    v, f, weld = _weld(v, f, 1e-7 * diag)
    welded_input = mesh.n_vertices - np.unique(weld[: mesh.n_vertices]).size
    if welded_input:
        notes.append(f"welded {welded_input} duplicate vertices")
    del n_ref
    weld = weld[: mesh.n_vertices]
    e = _unique_edges(f)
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
    return _Prepared(v, f, weld, in_body, graph, vn, tuple(notes))


def _vertex_areas(v: FloatArray, f: IntArray) -> FloatArray:
    fa = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return np.bincount(f.ravel(), weights=np.repeat(fa / 3.0, 3), minlength=v.shape[0])


def _centre_of_mass(mesh: TriMesh) -> FloatArray:
    v, f = mesh.vertices, mesh.faces
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    total = vol.sum()
    scale = mesh.bbox_diagonal**3
    if abs(total) > 1e-6 * scale:
        return ((a + b + c) / 4.0 * vol[:, None]).sum(axis=0) / total
    # Open or badly oriented: fall back to the surface centroid.
    fa = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    return ((a + b + c) / 3.0 * fa[:, None]).sum(axis=0) / max(fa.sum(), 1e-300)


def _resample(points: FloatArray, spacing: float) -> FloatArray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return points[[0, -1]]
    m = max(2, int(np.ceil(s[-1] / spacing)) + 1)
    t = np.linspace(0.0, s[-1], m)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def _smooth(points: FloatArray, iterations: int) -> FloatArray:
    p = points.copy()
    for _ in range(iterations):
        if p.shape[0] < 3:
            break
        p[1:-1] = 0.5 * p[1:-1] + 0.25 * (p[:-2] + p[2:])
    return p


def extract_skeleton(
    mesh: TriMesh,
    *,
    band_width: float = 0.015,
    end_persistence: float = 0.04,
    bridge_tol: float = 0.01,
    attach_tol: float = 0.05,
    bend_angle_deg: float = 30.0,
    split_straight_limbs: bool = True,
    joint_merge: float = 0.75,
    multi_source: bool = True,
    smooth_iterations: int = 20,
    end_reach: float = 0.75,
    thickness_smoothing: float = 2.0,
    progress: ProgressFn | None = None,
) -> Skeleton:
    """Extract a curve skeleton (end points, joints, connection points, linkages).

    Parameters
    ----------
    mesh : TriMesh
        A closed (or nearly closed) character mesh; several parts and small holes are allowed.
    band_width : float
        Width of the geodesic level-set bands, as a fraction of the bounding-box diagonal.
    end_persistence : float
        Minimum persistence of an end point (length of its limb from where it joins the rest),
        as a fraction of the bounding-box diagonal.  Smaller keeps more, shorter limbs.
    bridge_tol : float
        Separate parts closer than this (fraction of the diagonal) to the body are joined to it.
    attach_tol : float
        Parts farther than ``bridge_tol`` but within this (fraction of the diagonal) are
        attached to the body at their closest points; farther parts are ignored.
    bend_angle_deg : float
        A bend of a linkage sharper than this (over a window of a few limb widths) becomes a
        connection point.
    split_straight_limbs : bool
        Add a connection point at the narrowest cross-section near the middle of long limbs
        (elbows, knees) that have no bend.
    joint_merge : float
        Two joints linked by a chain shorter than this many cross-section radii become one
        (level sets reach the branches of one junction a little apart); ``0`` disables it.
    multi_source : bool
        Build the final graph from the distance to the nearest end point (second pass) rather
        than from the single far source that found the end points.
    smooth_iterations : int
        Laplacian smoothing passes over each linkage chain (half-band spacing).
    thickness_smoothing : float
        Width of the Gaussian smoothing of each linkage, in local inscribed radii (``0``: off).
    end_reach : float
        How far an end point moves from its last level-set centroid towards the limb's tip
        vertex (0 = stay, 1 = on the surface).
    progress : callable, optional
        ``progress(fraction, message)`` before each step; raise
        :class:`~geometry.errors.CancelledError` in it to cancel.

    Returns
    -------
    Skeleton
        Root = the joint nearest the centre of mass; ``vertex_linkage`` / ``vertex_param`` for
        every input vertex; ``notes`` say what was repaired, joined, ignored and pruned.

    Raises
    ------
    GeometryError
        If the mesh is empty, flat, or too small to have a skeleton.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-A.
    """
    _check_fit(mesh)
    input_mesh = mesh
    _report(progress, 0)
    repaired = repair_mesh(mesh)
    mesh = repaired.mesh
    _check_fit(mesh)
    diag = mesh.bbox_diagonal
    band = band_width * diag
    prep = _prepare(mesh, band, bridge_tol, attach_tol, progress)
    v, graph = prep.vertices, prep.graph
    n = v.shape[0]
    notes = [r.message for r in repaired.records] + list(prep.notes)
    body_idx = np.flatnonzero(prep.in_body)

    # --- geodesics from a diameter end (double sweep): a limb tip, never a saddle.
    _report(progress, 2)
    d0 = csgraph.dijkstra(graph, directed=False, indices=int(body_idx[0]))
    d0[~prep.in_body] = -1.0
    source = int(np.argmax(d0))
    f = csgraph.dijkstra(graph, directed=False, indices=source)
    f[~prep.in_body] = np.inf
    if not np.all(np.isfinite(f[body_idx])):
        raise GeometryError("the mesh body is not connected; repair it before skeletonizing")

    # --- Reeb graph of the banded distance.
    _report(progress, 3)
    area = _vertex_areas(v, prep.faces)
    area[area <= 0] = 1e-12 * diag * diag
    rb = _reeb(f, v, area, graph, body_idx, band)
    k = rb.k
    parent = _single_source_tree(rb)
    root_node = int(rb.node_of[source])
    orphans = np.flatnonzero(parent < 0)
    orphans = orphans[orphans != root_node]
    if orphans.size:
        # Cannot happen for an exact distance field; guard against ties at band edges.
        tree = cKDTree(rb.cen)
        for o in orphans[np.argsort(rb.fnode[orphans])]:
            _, cands = tree.query(rb.cen[o], k=min(8, k))
            cands = [c for c in np.atleast_1d(cands) if rb.fnode[c] < rb.fnode[o]]
            parent[o] = cands[0] if cands else root_node

    # --- end points: persistence-based watershed on the tree of components.
    _report(progress, 4)
    rep, alive = _prune(parent, rb.fmax, rb.fnode, root_node, end_persistence * diag)
    n_leaves_before = int(np.sum(np.bincount(parent[parent >= 0], minlength=k) == 0))
    n_child = np.bincount(parent[alive & (parent >= 0)], minlength=k)
    leaf_comps = np.flatnonzero(alive & (n_child == 0))
    leaf_comps = leaf_comps[leaf_comps != root_node]
    # the tip of each kept limb: its farthest vertex from the source
    order = np.lexsort((f[body_idx], rb.node_of[body_idx]))
    last = np.ones(order.size, dtype=bool)
    last[:-1] = rb.node_of[body_idx][order][1:] != rb.node_of[body_idx][order][:-1]
    tip_of = np.full(k, -1, dtype=np.int64)
    tip_of[rb.node_of[body_idx][order][last]] = body_idx[order][last]
    tips = np.concatenate([[source], tip_of[leaf_comps]]).astype(np.int64)

    if multi_source and tips.size >= 2:
        # Second pass: distance to the nearest end point.  Every limb is swept from its own tip,
        # so its level sets are its cross-sections, and limbs meet where their fronts meet —
        # free of the tilt a single far source gives the body (a cow's legs seen from a hoof).
        f = csgraph.dijkstra(graph, directed=False, indices=tips, min_only=True)
        f[~prep.in_body] = np.inf
        rb = _reeb(f, v, area, graph, body_idx, band)
        k = rb.k
        parent, rep, alive, n_cut = _multi_source_tree(
            rb, rb.node_of[tips], int(rb.node_of[tips[0]])
        )
        root_node = int(rb.node_of[tips[0]])
    else:
        n_cut = int(rb.lo_u.shape[0] - (k - 1))
    if n_cut > 0:
        notes.append(f"cut {n_cut} level-set merge(s) to make the skeleton a tree")
    node_of, cen, wsum, fnode = rb.node_of, rb.cen, rb.wsum, rb.fnode
    radius = _component_radius(v, node_of, body_idx, cen, k)
    parent, rep, alive, cen, n_merged = _merge_close_joints(
        parent, rep, alive, cen, wsum, radius, fnode, joint_merge
    )
    if n_merged:
        notes.append(f"merged {n_merged} joint(s) closer than {joint_merge:g} limb radii")

    # --- links between ends and joints.
    _report(progress, 5)
    children: list[list[int]] = [[] for _ in range(k)]
    for c in np.flatnonzero(alive & (parent >= 0)):
        children[int(parent[c])].append(int(c))
    deg = np.array([len(children[i]) + (1 if parent[i] >= 0 else 0) for i in range(k)])
    is_node = alive & (deg != 2)
    node_ids = np.flatnonzero(is_node)
    node_index = np.full(k, -1, dtype=np.int64)
    node_index[node_ids] = np.arange(node_ids.size)
    n_ends = int(np.sum(deg[node_ids] == 1))
    notes.append(
        f"end points by persistence >= {end_persistence:g} of the diagonal: "
        f"{n_ends} kept of {n_leaves_before + 1} geodesic extrema"
    )
    chains: list[list[int]] = []
    stack = [root_node]
    while stack:
        s = stack.pop()
        for c in children[s]:
            chain = [s, c]
            while not is_node[chain[-1]]:
                chain.append(children[chain[-1]][0])
            chains.append(chain)
            stack.append(chain[-1])
    if not chains:
        raise GeometryError("no skeleton could be found: the shape is too small or too round")
    spacing = 0.5 * band
    link_pts: list[FloatArray] = []
    comp_chain = np.full(k, -1, dtype=np.int64)
    comp_s = np.zeros(k)
    for ci, chain in enumerate(chains):
        pts = cen[chain]
        # Arc fraction of each chain component along the raw chain (correspondence).
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        frac = s / s[-1] if s[-1] > 0 else np.linspace(0, 1, len(chain))
        inner = np.asarray(chain[1:-1], dtype=np.int64)
        comp_chain[inner] = ci
        comp_s[inner] = frac[1:-1]
        # Where level-set fronts meet, consecutive centroids can zig-zag across the body: a
        # low-pass over the resampled chain (the snake's internal energy) removes that ripple
        # and keeps bends longer than a few bands.
        link_pts.append(_smooth(_resample(pts, spacing), smooth_iterations))
    if thickness_smoothing > 0:
        surf_tree = cKDTree(v[body_idx])
        link_pts = [_thick_smooth(p, surf_tree, thickness_smoothing) for p in link_pts]
    # the centring needs the surface only at the chain's scale: a thinned copy is as good
    stride = max(1, body_idx.size // 20_000)
    thin = v[body_idx[::stride]]
    link_pts = [_centre_chain(p, thin, band * max(1.0, np.sqrt(stride))) for p in link_pts]
    link_pts, n_moved = _keep_inside_smooth(link_pts, v[body_idx], prep.normals[body_idx], diag)
    # Nodes sit on the chains' ends: an end/joint is the mean of its chains' endpoints.
    node_pos = cen[node_ids].copy()
    acc = np.zeros_like(node_pos)
    cnt = np.zeros(node_ids.size)
    for chain, pts in zip(chains, link_pts):
        for nid, p in ((chain[0], pts[0]), (chain[-1], pts[-1])):
            acc[node_index[nid]] += p
            cnt[node_index[nid]] += 1
    node_pos = acc / np.maximum(cnt, 1)[:, None]
    for chain, pts in zip(chains, link_pts):
        pts[0] = node_pos[node_index[chain[0]]]
        pts[-1] = node_pos[node_index[chain[-1]]]
    # Joints at the meeting point of their limbs' axes rather than at a junction component's
    # centroid, which leans towards the side the level sets reached first.
    for jn in np.flatnonzero(deg[node_ids] >= 3):
        c = node_ids[jn]
        r = max(float(radius[c]), band)
        inc = [(i, ch[0] == c) for i, ch in enumerate(chains) if c in (ch[0], ch[-1])]
        new_pos = _axes_meeting_point(
            node_pos[jn], [link_pts[i] if at_start else link_pts[i][::-1] for i, at_start in inc], r
        )
        delta = new_pos - node_pos[jn]
        node_pos[jn] = new_pos
        for i, at_start in inc:
            pts = link_pts[i] if at_start else link_pts[i][::-1]
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            sa = np.concatenate([[0.0], np.cumsum(seg)])
            fall = np.clip(1.0 - sa / (3.0 * r), 0.0, 1.0)
            if fall[-1] > 0:
                fall = 1.0 - sa / sa[-1] if sa[-1] > 0 else fall
            pts += fall[:, None] * delta  # a view of link_pts[i]: updates it in place
    # End points out to their limb's tip: the last component's centroid sits about half a
    # band inside it, and animation rigs put the end joint at the extremity.
    if end_reach > 0:
        end_tip = {int(rb.node_of[t]): int(t) for t in tips}
        for ci, chain in enumerate(chains):
            for at_start in (True, False):
                c = chain[0] if at_start else chain[-1]
                if deg[c] != 1 or c not in end_tip:
                    continue
                pts = link_pts[ci] if not at_start else link_pts[ci][::-1]
                tip = v[end_tip[c]]
                e = pts[-1] + end_reach * (tip - pts[-1])
                ext = _resample(np.stack([pts[-1], e]), spacing)[1:]
                pts = np.concatenate([pts, ext])
                link_pts[ci] = pts if not at_start else pts[::-1].copy()
                node_pos[node_index[c]] = e
    link_pts, n_moved2 = _keep_inside_smooth(link_pts, v[body_idx], prep.normals[body_idx], diag)
    if n_moved2:
        acc[:] = 0.0
        for chain, pts in zip(chains, link_pts):
            acc[node_index[chain[0]]] += pts[0]
            acc[node_index[chain[-1]]] += pts[-1]
        node_pos = acc / np.maximum(cnt, 1)[:, None]
        for chain, pts in zip(chains, link_pts):
            pts[0] = node_pos[node_index[chain[0]]]
            pts[-1] = node_pos[node_index[chain[-1]]]
    kinds = np.where(deg[node_ids] == 1, NodeKind.END, NodeKind.JOINT).astype(np.int64)

    link_pts = [_clean_chain(p, spacing) for p in link_pts]
    # the cleaning's resampling can cut a thin limb's bend: put such points back inside (the
    # ends are nodes, placed already)
    cleaned, n_moved3 = _keep_inside(link_pts, v[body_idx], prep.normals[body_idx], diag)
    for old_pts, new_pts in zip(link_pts, cleaned):
        new_pts[0], new_pts[-1] = old_pts[0], old_pts[-1]
    link_pts = cleaned
    if n_moved + n_moved2 + n_moved3:
        notes.append(
            f"{n_moved + n_moved2 + n_moved3} link point(s) outside the surface moved to "
            "medial centres"
        )

    # --- connection points at bends and along long straight limbs.
    _report(progress, 6)
    links: list[Linkage] = []
    # piecewise map chain -> (linkage index, s0, s1) for correspondence
    pieces: list[list[tuple[int, float, float]]] = []
    nodes_list = [p for p in node_pos]
    kinds_list = [int(x) for x in kinds]
    for chain, pts in zip(chains, link_pts):
        cuts = _connection_cuts(
            pts,
            chain,
            cen,
            radius,
            diag,
            np.deg2rad(bend_angle_deg),
            split_straight_limbs,
            NodeKind.END in (kinds_list[node_index[chain[-1]]], kinds_list[node_index[chain[0]]]),
        )
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        total = s[-1] if s[-1] > 0 else 1.0
        bounds = [0, *cuts, pts.shape[0] - 1]
        ends = [int(node_index[chain[0]])]
        for c in cuts:
            nodes_list.append(pts[c].copy())
            kinds_list.append(int(NodeKind.CONNECTION))
            ends.append(len(nodes_list) - 1)
        ends.append(int(node_index[chain[-1]]))
        plist = []
        for j in range(len(bounds) - 1):
            sub = pts[bounds[j] : bounds[j + 1] + 1]
            if sub.shape[0] < 2:
                sub = pts[[bounds[j], bounds[j + 1]]]
            links.append(Linkage(ends[j], ends[j + 1], sub))
            plist.append((len(links) - 1, s[bounds[j]] / total, s[bounds[j + 1]] / total))
        pieces.append(plist)
    nodes_arr = np.asarray(nodes_list, dtype=np.float64).reshape(-1, 3)
    kinds_arr = np.asarray(kinds_list, dtype=np.int64)

    # --- correspondence: vertex -> component -> chain (or node) -> linkage and arc fraction.
    _report(progress, 7)
    comp_link = np.full(k, -1, dtype=np.int64)
    comp_param = np.zeros(k)
    for ci, plist in enumerate(pieces):
        members = np.flatnonzero(comp_chain == ci)
        sv = comp_s[members]
        for li, s0, s1 in plist:
            sel = (sv >= s0) & (sv <= s1)
            comp_link[members[sel]] = li
            comp_param[members[sel]] = (sv[sel] - s0) / max(s1 - s0, 1e-12)
    # nodes: the linkage that arrives at them from the root side, else the first leaving one
    for li, lk in enumerate(links):
        for nid, t in ((lk.end, 1.0), (lk.start, 0.0)):
            if nid < node_ids.size:
                c = node_ids[nid]
                if comp_link[c] < 0:
                    comp_link[c], comp_param[c] = li, t
    comp_link_r = comp_link[rep]
    comp_param_r = comp_param[rep]
    vl_ref = np.full(n, -1, dtype=np.int64)
    vp_ref = np.zeros(n)
    vl_ref[body_idx] = comp_link_r[node_of[body_idx]]
    vp_ref[body_idx] = comp_param_r[node_of[body_idx]]
    vl = vl_ref[prep.weld]
    vp = vp_ref[prep.weld]
    missing = vl < 0
    if np.any(missing):
        samples, s_link, s_par = [], [], []
        for li, lk in enumerate(links):
            seg = np.linalg.norm(np.diff(lk.points, axis=0), axis=1)
            s = np.concatenate([[0.0], np.cumsum(seg)])
            samples.append(lk.points)
            s_link.append(np.full(lk.points.shape[0], li))
            s_par.append(s / s[-1] if s[-1] > 0 else np.zeros_like(s))
        tree = cKDTree(np.concatenate(samples))
        _, idx = tree.query(mesh.vertices[missing])
        vl[missing] = np.concatenate(s_link)[idx]
        vp[missing] = np.concatenate(s_par)[idx]
    # back to the input's vertex indices (repair may weld or drop vertices)
    vmap = repaired.vertex_map
    vl_in = np.where(vmap >= 0, vl[np.maximum(vmap, 0)], -1)
    vp_in = np.where(vmap >= 0, vp[np.maximum(vmap, 0)], 0.0)
    if np.any(vmap < 0):
        samples = np.concatenate([lk.points for lk in links])
        s_link = np.concatenate([np.full(lk.points.shape[0], i) for i, lk in enumerate(links)])
        _, idx = cKDTree(samples).query(input_mesh.vertices[vmap < 0])
        vl_in[vmap < 0] = s_link[idx]
    vl, vp = vl_in, vp_in

    com = _centre_of_mass(mesh)
    cand = np.flatnonzero(kinds_arr == NodeKind.JOINT)
    if cand.size == 0:
        cand = np.arange(nodes_arr.shape[0])
    root = int(cand[np.argmin(np.linalg.norm(nodes_arr[cand] - com, axis=1))])
    logger.debug("skeleton: %d nodes, %d linkages; %s", nodes_arr.shape[0], len(links), notes)
    if progress is not None:
        progress(1.0, "done")
    return Skeleton(nodes_arr, kinds_arr, tuple(links), root, vl, np.clip(vp, 0, 1), tuple(notes))


@dataclass(frozen=True)
class _Reeb:
    node_of: IntArray  # (N,) component of each vertex, -1 outside the body
    k: int
    cen: FloatArray  # (k, 3) area-weighted centroids
    wsum: FloatArray  # (k,) areas
    fnode: FloatArray  # (k,) mean distance
    fmax: FloatArray  # (k,) largest distance
    nband: IntArray  # (k,) band index
    lo_u: IntArray  # adjacent component pairs (lower band, higher band) ...
    hi_u: IntArray
    counts: IntArray  # ... and how many mesh edges join them


def _reeb(
    f: FloatArray,
    v: FloatArray,
    area: FloatArray,
    graph: sp.csr_array,
    body_idx: IntArray,
    band: float,
) -> _Reeb:
    """Band the distance ``f`` and split each band into connected components."""
    n = v.shape[0]
    b = np.full(n, -1, dtype=np.int64)
    b[body_idx] = np.floor(f[body_idx] / band).astype(np.int64)
    gc = graph.tocoo()
    ei, ej = gc.row, gc.col
    ok = (b[ei] >= 0) & (b[ej] >= 0)
    ei, ej = ei[ok], ej[ok]
    same = b[ei] == b[ej]
    intra = sp.coo_array((np.ones(int(same.sum())), (ei[same], ej[same])), shape=(n, n))
    _, label = csgraph.connected_components(intra, directed=False)
    _, label_b = np.unique(label[body_idx], return_inverse=True)
    node_of = np.full(n, -1, dtype=np.int64)
    node_of[body_idx] = label_b.reshape(-1)
    k = int(node_of.max()) + 1
    nb = node_of[body_idx]
    ab = area[body_idx]
    wsum = np.bincount(nb, weights=ab, minlength=k)
    cen = (
        np.stack(
            [np.bincount(nb, weights=ab * v[body_idx, c], minlength=k) for c in range(3)], axis=1
        )
        / wsum[:, None]
    )
    fnode = np.bincount(nb, weights=ab * f[body_idx], minlength=k) / wsum
    fmax = np.full(k, -np.inf)
    np.maximum.at(fmax, nb, f[body_idx])
    nband = np.zeros(k, dtype=np.int64)
    nband[nb] = b[body_idx]
    cross = ~same
    a_n, b_n = node_of[ei[cross]], node_of[ej[cross]]
    lower = nband[a_n] < nband[b_n]
    lo = np.where(lower, a_n, b_n)
    hi = np.where(lower, b_n, a_n)
    uk, counts = np.unique(lo * k + hi, return_counts=True)
    return _Reeb(node_of, k, cen, wsum, fnode, fmax, nband, uk // k, uk % k, counts)


def _single_source_tree(rb: _Reeb) -> IntArray:
    """Each component's parent: the lower-band neighbour it shares most edges with.

    The other lower neighbours are merges — the arcs that close cycles (handles, touching
    limbs) — and are cut.
    """
    k, lo_u, hi_u, counts = rb.k, rb.lo_u, rb.hi_u, rb.counts
    parent = np.full(k, -1, dtype=np.int64)
    best_band = np.full(k, -1, dtype=np.int64)
    np.maximum.at(best_band, hi_u, rb.nband[lo_u])
    cand = rb.nband[lo_u] == best_band[hi_u]
    order = np.lexsort((-counts[cand], hi_u[cand]))
    hc, lc = hi_u[cand][order], lo_u[cand][order]
    firsts = np.ones(hc.shape[0], dtype=bool)
    firsts[1:] = hc[1:] != hc[:-1]
    parent[hc[firsts]] = lc[firsts]
    return parent


def _multi_source_tree(
    rb: _Reeb, end_comps: IntArray, root: int
) -> tuple[IntArray, IntArray, BoolArray, int]:
    """Tree of the components of a distance to several ends, rooted at ``root``.

    A minimum spanning tree of the component adjacency (centroid distances) cuts cycles;
    leaves that are not ends (caps around maxima of the distance, e.g. the middle of a back
    where fronts meet) are folded into their neighbours until only ends are leaves.

    Returns ``parent``, ``rep`` (component -> surviving component), ``alive``, cycles cut.
    """
    k = rb.k
    w = np.linalg.norm(rb.cen[rb.lo_u] - rb.cen[rb.hi_u], axis=1) + 1e-12
    g = sp.coo_array((w, (rb.lo_u, rb.hi_u)), shape=(k, k)).tocsr()
    # scipy < 1.16's spanning tree takes 32-bit indices only.
    g = sp.csr_array((g.data, g.indices.astype(np.int32), g.indptr.astype(np.int32)), shape=g.shape)
    mst = csgraph.minimum_spanning_tree(g)
    n_cut = int(rb.lo_u.shape[0] - mst.nnz)
    mst = (mst + mst.T).tocsr()
    indptr, indices = mst.indptr, mst.indices
    is_end = np.zeros(k, dtype=bool)
    is_end[end_comps] = True
    alive = np.ones(k, dtype=bool)
    rep = np.arange(k)
    deg = np.diff(indptr).astype(np.int64)
    stack = [int(c) for c in np.flatnonzero((deg <= 1) & ~is_end)]
    while stack:
        c = stack.pop()
        if not alive[c] or is_end[c] or deg[c] > 1:
            continue
        nbrs = [int(x) for x in indices[indptr[c] : indptr[c + 1]] if alive[x]]
        alive[c] = False
        if nbrs:
            rep[c] = nbrs[0]
            deg[nbrs[0]] -= 1
            if deg[nbrs[0]] <= 1 and not is_end[nbrs[0]]:
                stack.append(nbrs[0])
    for _ in range(64):
        nxt = rep[rep]
        if np.array_equal(nxt, rep):
            break
        rep = nxt
    parent = np.full(k, -1, dtype=np.int64)
    order, pred = csgraph.breadth_first_order(mst, root, directed=False, return_predecessors=True)
    del order
    has = (pred >= 0) & alive
    parent[has] = pred[has]
    unreached = alive & (pred < 0)
    unreached[root] = False
    alive[unreached] = False  # disconnected from the root (cannot happen on a connected body)
    return parent, rep, alive, n_cut


def _prune(
    parent: IntArray, fmax: FloatArray, fnode: FloatArray, root: int, tau: float
) -> tuple[IntArray, BoolArray]:
    """Persistence watershed on the component tree.

    Returns ``rep`` (each component -> the surviving component its vertices now belong to) and
    the ``alive`` mask.  A leaf branch whose persistence (its tip's distance minus its saddle's)
    is below ``tau`` merges into the saddle; among siblings all below ``tau`` the longest stays.
    """
    k = parent.shape[0]
    alive = np.ones(k, dtype=bool)
    rep = np.arange(k)
    n_child = np.bincount(parent[parent >= 0], minlength=k)
    # tip distance of the subtree, propagated leaf -> root in decreasing distance order
    order = np.argsort(-fnode)
    while True:
        n_child_alive = np.zeros(k, dtype=np.int64)
        ap = parent[alive & (parent >= 0)]
        np.add.at(n_child_alive, ap, 1)
        leaves = np.flatnonzero(alive & (n_child_alive == 0))
        leaves = leaves[leaves != root]
        # walk each leaf up to its saddle (first ancestor with >= 2 alive children)
        branches: dict[int, list[tuple[float, list[int]]]] = {}
        for leaf in leaves:
            path = [int(leaf)]
            a = int(parent[leaf])
            while a >= 0 and a != root and n_child_alive[a] < 2:
                path.append(a)
                a = int(parent[a])
            if a < 0 or (a == root and n_child_alive[a] < 2):
                continue  # the trunk from the source: never pruned
            pers = float(fmax[leaf] - fnode[a])
            branches.setdefault(a, []).append((pers, path))
        changed = False
        for a, lst in branches.items():
            short = [(p, path) for p, path in lst if p < tau]
            if not short:
                continue
            if len(short) == n_child_alive[a]:
                short.sort(key=lambda t: t[0])
                short = short[:-1]  # the longest of the siblings continues the limb
            for _, path in short:
                alive[path] = False
                rep[path] = a
                changed = True
        if not changed:
            break
    del n_child, order
    # resolve chains of representatives
    for _ in range(64):
        nxt = rep[rep]
        if np.array_equal(nxt, rep):
            break
        rep = nxt
    return rep, alive


def _merge_close_joints(
    parent: IntArray,
    rep: IntArray,
    alive: BoolArray,
    cen: FloatArray,
    wsum: FloatArray,
    radius: FloatArray,
    fnode: FloatArray,
    factor: float,
) -> tuple[IntArray, IntArray, BoolArray, FloatArray, int]:
    """Contract short joint-to-joint chains of the component tree into one joint."""
    parent, rep, alive, cen = parent.copy(), rep.copy(), alive.copy(), cen.copy()
    wsum = wsum.copy()
    k = parent.shape[0]
    merged = 0
    if factor <= 0:
        return parent, rep, alive, cen, 0
    while True:
        n_child = np.zeros(k, dtype=np.int64)
        np.add.at(n_child, parent[alive & (parent >= 0)], 1)
        deg = n_child + (parent >= 0)
        junctions = np.flatnonzero(alive & (deg >= 3))
        done = False
        for b in junctions[np.argsort(-fnode[junctions])]:
            path = [int(b)]
            a = int(parent[b])
            length = float(np.linalg.norm(cen[b] - cen[a])) if a >= 0 else np.inf
            while a >= 0 and deg[a] == 2:
                path.append(a)
                nxt = int(parent[a])
                if nxt < 0:
                    break
                length += float(np.linalg.norm(cen[a] - cen[nxt]))
                a = nxt
            if a < 0 or deg[a] < 3:
                continue
            if length >= factor * max(radius[a], radius[b]):
                continue
            group = [a, *path]
            w = wsum[group]
            cen[a] = (cen[group] * w[:, None]).sum(axis=0) / w.sum()
            wsum[a] = w.sum()
            kids = np.flatnonzero(alive & (parent == b))
            parent[kids] = a
            alive[path] = False
            rep[path] = a
            rep[np.isin(rep, path)] = a
            merged += 1
            done = True
            break
        if not done:
            break
    return parent, rep, alive, cen, merged


def _axes_meeting_point(x0: FloatArray, chains: list[FloatArray], r: float) -> FloatArray:
    """Least-squares meeting point of lines fitted to each chain's first part (from ``r`` to
    ``4 r`` along it), pulled weakly towards ``x0`` so parallel limbs stay put along them."""
    a = 0.1 * len(chains) * np.eye(3)
    b = a @ x0
    for pts in chains:
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        sel = (s >= r) & (s <= 4.0 * r)
        if sel.sum() < 2:
            continue
        q = pts[sel]
        m = q.mean(axis=0)
        d = np.linalg.svd(q - m, full_matrices=False)[2][0]
        p = np.eye(3) - np.outer(d, d)
        a += p
        b += p @ m
    x = np.linalg.solve(a, b)
    if np.linalg.norm(x - x0) > 2.0 * r:
        return x0
    return x


def _component_radius(
    v: FloatArray, node_of: IntArray, body_idx: IntArray, cen: FloatArray, k: int
) -> FloatArray:
    d = np.linalg.norm(v[body_idx] - cen[node_of[body_idx]], axis=1)
    cnt = np.bincount(node_of[body_idx], minlength=k)
    return np.bincount(node_of[body_idx], weights=d, minlength=k) / np.maximum(cnt, 1)


def _centre_chain(points: FloatArray, surface: FloatArray, band: float) -> FloatArray:
    """Pull interior chain points towards the centre of their cross-section.

    The external force of the paper's snake: each point moves, perpendicular to the chain, by
    the mean offset of the surface points around it within its cross-section slab.
    """
    if points.shape[0] < 3:
        return points
    p = points.copy()
    tree = cKDTree(surface)
    t = np.gradient(p, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    dist, _ = tree.query(p[1:-1])
    radius = np.maximum(dist * 1.6, band)
    for i, (q, r) in enumerate(zip(p[1:-1], radius), start=1):
        idx = tree.query_ball_point(q, r)
        if len(idx) < 6:
            continue
        s = surface[idx] - q
        along = s @ t[i]
        slab = np.abs(along) < 0.5 * band
        if slab.sum() < 6:
            continue
        off = s[slab].mean(axis=0)
        off -= (off @ t[i]) * t[i]
        if np.linalg.norm(off) < 0.5 * r:
            p[i] = q + 0.5 * off
    return _smooth(p, 2)


def _thick_smooth(points: FloatArray, tree: cKDTree, factor: float) -> FloatArray:
    """Gaussian smoothing along the chain with a width set by the local thickness.

    Where fronts of the level sets meet inside a thick body the centroid chain wanders by up
    to the body's radius; a kernel of ``factor`` times the inscribed radius removes that and
    leaves a thin limb's bends (small radius, small kernel) as they are.
    """
    m = points.shape[0]
    if m < 4:
        return points
    r, _ = tree.query(points)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    sigma = np.maximum(factor * r, 1e-12)
    w = np.exp(-0.5 * ((s[:, None] - s[None, :]) / sigma[:, None]) ** 2)
    sm = (w @ points) / w.sum(axis=1, keepdims=True)
    # fade out near the ends, where the kernel is one-sided and would pull them inwards
    alpha = np.clip(np.minimum(s, s[-1] - s) / (2.0 * sigma), 0.0, 1.0)[:, None]
    return points + alpha * (sm - points)


def _clean_chain(points: FloatArray, spacing: float) -> FloatArray:
    """Drop repeated points and spikes (a point where the chain turns back by more than
    120 degrees), then resample evenly; the two ends stay where they are."""
    p = points
    for _ in range(8):
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        keep = np.ones(p.shape[0], dtype=bool)
        keep[1:-1] = seg[:-1] > 1e-9 * max(float(seg.sum()), 1e-300)
        p = p[keep]
        if p.shape[0] < 3:
            break
        d = np.diff(p, axis=0)
        d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        cos = np.einsum("ij,ij->i", d[1:], d[:-1])
        spikes = np.flatnonzero(cos < -0.5) + 1
        if spikes.size == 0:
            break
        keep = np.ones(p.shape[0], dtype=bool)
        keep[spikes[::2]] = False  # every other one: neighbouring spikes are one fold
        p = p[keep]
    if p.shape[0] < 2:
        p = points[[0, -1]]
    out = _smooth(_resample(p, spacing), 2)
    out[0], out[-1] = points[0], points[-1]
    return out


def _keep_inside(
    links: list[FloatArray], surface: FloatArray, normals: FloatArray, diag: float
) -> tuple[list[FloatArray], int]:
    """Move chain points that lie outside the surface to the medial ball centre nearby.

    Outside = on the outer side of the nearest vertex's normal.  The replacement is the centre
    of the largest ball touching the surface at that vertex and empty of other vertices (the
    shrinking-ball construction, Ma, Bae, Choi 2012), which is inside and centred.
    """
    tree = cKDTree(surface)
    pts = np.concatenate(links)
    _, near = tree.query(pts)
    out = np.einsum("ij,ij->i", pts - surface[near], normals[near]) > 0
    if not np.any(out):
        return links, 0
    q = surface[near[out]]
    n = normals[near[out]]
    r = np.full(q.shape[0], 0.25 * diag)
    for _ in range(24):
        c = q - n * r[:, None]
        d, x = tree.query(c)
        xs = surface[x]
        dq = q - xs
        den = 2.0 * np.einsum("ij,ij->i", dq, n)
        shrink = (d < r * (1 - 1e-6)) & (den > 1e-12 * diag) & (x != near[out])
        if not np.any(shrink):
            break
        r_new = np.einsum("ij,ij->i", dq, dq) / np.where(den > 0, den, 1.0)
        r = np.where(shrink, np.minimum(r, r_new), r)
    pts = pts.copy()
    pts[np.flatnonzero(out)] = q - n * r[:, None]
    split = np.cumsum([p.shape[0] for p in links])[:-1]
    return [p.copy() for p in np.split(pts, split)], int(out.sum())


def _keep_inside_smooth(
    links: list[FloatArray], surface: FloatArray, normals: FloatArray, diag: float
) -> tuple[list[FloatArray], int]:
    """:func:`_keep_inside`, then smoothing that moved points into the chain, a few rounds
    (a lone point moved to a medial centre would make a spike)."""
    total = 0
    for _ in range(4):
        links, moved = _keep_inside(links, surface, normals, diag)
        total += moved
        if not moved:
            break
        links = [_smooth(p, 4) for p in links]
    links, moved = _keep_inside(links, surface, normals, diag)
    return links, total + moved


def _connection_cuts(
    pts: FloatArray,
    chain: list[int],
    cen: FloatArray,
    radius: FloatArray,
    diag: float,
    angle: float,
    split_straight: bool,
    to_end: bool,
) -> list[int]:
    m = pts.shape[0]
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    length = s[-1]
    if m < 7 or length < 0.08 * diag:
        return []
    # window: a few limb widths, from the cross-section radius along the chain
    r_chain = np.interp(
        np.linspace(0, 1, m), np.linspace(0, 1, len(chain)), radius[np.asarray(chain)]
    )
    win = max(0.03 * diag, float(np.median(r_chain)) * 1.5)
    cuts: list[int] = []
    ang = np.zeros(m)
    for i in range(1, m - 1):
        lo = np.searchsorted(s, s[i] - win)
        hi = np.searchsorted(s, s[i] + win, side="right") - 1
        if lo >= i or hi <= i:
            continue
        a, b = pts[i] - pts[lo], pts[hi] - pts[i]
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na > 0 and nb > 0:
            ang[i] = np.arccos(np.clip(a @ b / (na * nb), -1, 1))
    margin = 0.8 * win
    ok = (s > margin) & (s < length - margin)
    cand = np.flatnonzero(ok & (ang > angle))
    while cand.size:
        i = int(cand[np.argmax(ang[cand])])
        cuts.append(i)
        cand = cand[np.abs(s[cand] - s[i]) > 2 * win]
    in_middle = [c for c in cuts if 0.3 * length < s[c] < 0.7 * length]
    if split_straight and not in_middle and to_end and length > 0.2 * diag:
        # elbow / knee on a long limb with no bend in its middle (a bend at a wrist or ankle
        # does not count)
        # (a knee is narrower than the thigh above and the calf below it: take the local
        # minimum of the cross-section radius nearest the middle, else the middle itself)
        mid = np.flatnonzero((s > 0.3 * length) & (s < 0.7 * length))
        mid = mid[[all(abs(s[m] - s[c]) > win for c in cuts) for m in mid]] if cuts else mid
        if mid.size:
            r = np.convolve(r_chain, np.ones(5) / 5.0, mode="same")
            lm = mid[(mid > 2) & (mid < m - 3)]
            lm = lm[(r[lm] <= r[lm - 2]) & (r[lm] <= r[lm + 2])]
            pick = lm if lm.size else mid
            cuts.append(int(pick[np.argmin(np.abs(s[pick] - 0.5 * length))]))
    return sorted(cuts)
