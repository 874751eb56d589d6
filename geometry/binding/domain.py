"""Domain binding (``method="domain"`` of :func:`geometry.binding.bind_skin`).

Our reading of section IV-A of the paper:

1. *Domain balls*: each bone is sampled densely; the ball at a sample has the radius of the
   largest empty ball there (distance to the nearest vertex).  Their union is the control surface.
2. *Covering range*: a vertex is covered by a bone when it lies within ``(1 + COVER_MARGIN)``
   ball radii of the bone *and* it sees the bone (outward normal pointing away, the segment
   from the vertex to the bone staying inside the surface — the visibility test shared with
   bone heat); a face is covered by a bone that covers at least two of its corners.
3. *Cost*: ``E(f, b) = C_topology(f, b) + λ C_geometry(f, b)``.  ``C_topology`` is the
   *normalized geodesic distance* from face ``f`` to bone ``b``'s covering range: Dijkstra over the
   face adjacency graph with edge lengths divided by the local ball radius (so one unit is about
   one limb thickness everywhere), bounded at ``TOPOLOGY_LIMIT`` units.  ``C_geometry`` is the
   distance of ``f`` from ``b``'s control surface in ball radii, ``|d(f, b) - r_b| / r_b``.  Each
   face binds to its cheapest bone.  Because the topology term walks on the surface, an inner
   thigh face cannot bind to the other leg and an arm face cannot bind to the torso through the
   armpit: those bones are near in space but far along the surface.
4. *Vertices take weights from their bound faces* (area-weighted vote), then are *blended across
   joints*: around a joint, weight moves from the parent bone to the child bone with a smoothstep
   of the signed distance to the joint's bisector plane, over a band of ``BLEND_WIDTH`` ball
   radii (capped at ``BLEND_CAP`` times the shorter bone).  Both sides of a joint use the same
   function of the same plane, so the weights are continuous where the face labels change.
   One Jacobi step of the uniform surface Laplacian then softens the seams between labels of
   bones that meet at a branching joint (it never crosses between separate parts).
5. The final weights get a soft threshold (each loses ``RELATIVE_FLOOR`` times its vertex's
   largest weight) and are pruned to ``max_influences`` and renormalized (both methods).

The constants were set on the six GT rigs of ``../shared/data/rigs`` (benchmark
``tests/bench/bench_binding.py``).

A face out of reach of every covering range takes the label of the nearest bound face on its
own part of the surface; a separate part with no bound face at all (an eye, a button, a shell
of clothing outside the balls) binds to its nearest bones by Euclidean distance, and the result
says so.

References
----------
Chen, Wu, Lin, Su (2009), section IV-A (domain balls, E = C_topology + λ C_geometry).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from geometry.binding.segments import (
    NO_NORMAL,
    Bones,
    bones_touching,
    clear_nearest,
    closest_on_segments,
    nearest_bones,
    report,
    visible,
)
from geometry.binding.weights import WEIGHT_FLOOR, vertex_adjacency
from geometry.normals import vertex_normals
from geometry.rig import Rig
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

# The values were set on the six GT rigs (tests/bench/bench_binding.py).
#: A vertex is covered by a bone within this many ball radii beyond the ball.
COVER_MARGIN = 0.35
#: Normalized geodesic search radius of the topology term (in ball radii).
TOPOLOGY_LIMIT = 4.0
#: λ of E = C_topology + λ C_geometry.
GEOMETRY_WEIGHT = 1.0
#: Half-width of the blend band across a joint, in ball radii at the joint ...
BLEND_WIDTH = 2.0
#: ... capped at this fraction of the shorter of the two bones.
BLEND_CAP = 1.0
#: Surface smoothing steps after the joint blend.
SMOOTH_STEPS = 1


def _ball_radii(bones: Bones, tree: cKDTree, samples: int = 16) -> tuple[FloatArray, FloatArray]:
    """Domain-ball radii ``(S, samples)`` along each bone and their parameters ``(samples,)``."""
    ts = np.linspace(0.0, 1.0, samples)
    pts = bones.start[:, None, :] + ts[None, :, None] * (bones.end - bones.start)[:, None, :]
    r, _ = tree.query(pts.reshape(-1, 3), workers=-1)
    return r.reshape(bones.n, samples), ts


def _interp_radius(radii: FloatArray, ts: FloatArray, bone: IntArray, t: FloatArray) -> FloatArray:
    x = t * (ts.size - 1)
    i0 = np.clip(np.floor(x).astype(np.int64), 0, ts.size - 2)
    a = x - i0
    return (1 - a) * radii[bone, i0] + a * radii[bone, i0 + 1]


def _face_adjacency(f: IntArray, n_vertices: int) -> tuple[IntArray, IntArray]:
    """Pairs of faces sharing an edge (each pair once)."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    face = np.tile(np.arange(f.shape[0]), 3)
    key = e[:, 0] * np.int64(n_vertices) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, face = key[order], face[order]
    same = np.flatnonzero(key[1:] == key[:-1])
    # Non-manifold edges pair consecutive faces along the run, which keeps the graph connected.
    return face[same], face[same + 1]


def domain_weights(
    v: FloatArray,
    f: IntArray,
    rig: Rig,
    bones: Bones,
    used: BoolArray,
    timings: dict[str, float],
    notes: list[str],
    progress: ProgressFn | None,
) -> sp.csr_array:
    """Domain-binding weights: faces bound by ``E = C_topology + λ C_geometry``, blended across
    joints (see the module notes).

    Parameters
    ----------
    v : (n, 3) float64
    f : (m, 3) int64
        Faces oriented outward.
    rig : Rig
    bones : Bones
        The segments to bind to (:func:`geometry.binding.segments.rig_bones`).
    used : (n,) bool
        Vertices some face uses.
    timings : dict of str -> float
        Seconds per step, filled in.
    notes : list of str
        What a user should know, appended to.
    progress : ProgressFn, optional

    Returns
    -------
    (n, J) scipy.sparse.csr_array
        Raw weights, before :func:`geometry.binding.weights.prune`.
    """
    n, m = v.shape[0], f.shape[0]
    t0 = time.perf_counter()
    tree = cKDTree(v[used])
    radii, ts = _ball_radii(bones, tree)
    radii = np.maximum(radii, 1e-6 * max(float(np.ptp(v[used], axis=0).max()), 1e-300))
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area2 = np.linalg.norm(fn, axis=1)
    fn = np.where(area2[:, None] > 0, fn / np.maximum(area2[:, None], 1e-300), 0.0)
    cen = v[f].mean(axis=1)
    # Nearest bones and covering are found at the vertices (half as many as faces); a face is
    # covered by a bone that covers at least two of its corners.
    n_cand = min(4, bones.n)
    vidx = np.flatnonzero(used)
    cand = np.zeros((n, n_cand), dtype=np.int64)
    dist = np.zeros((n, n_cand))
    par = np.zeros((n, n_cand))
    cand[vidx], dist[vidx], par[vidx] = nearest_bones(v[vidx], bones, n_cand)
    r_at = _interp_radius(radii, ts, cand, par)
    timings["domain balls"] = time.perf_counter() - t0
    report(progress, 0.2, "covering ranges")
    t0 = time.perf_counter()
    vnorm = vertex_normals(v, f, fill=NO_NORMAL)
    touching = bones_touching(bones)
    covered_v = np.zeros(cand.shape, dtype=bool)
    within = (dist <= (1.0 + COVER_MARGIN) * r_at) & used[:, None]
    for k in range(n_cand):
        idx = np.flatnonzero(within[:, k])
        if idx.size == 0:
            continue
        b = cand[idx, k]
        q = bones.start[b] + par[idx, k, None] * (bones.end[b] - bones.start[b])
        clear = clear_nearest(cand[idx], dist[idx], k, touching)
        covered_v[idx, k] = visible(v[idx], vnorm[idx], q, tree, v[used], vnorm[used], clear)
    corner_face = np.repeat(np.arange(m), 3 * n_cand)
    corner_bone = cand[f].reshape(-1)
    corner_cov = covered_v[f].reshape(-1)
    key = corner_face[corner_cov] * np.int64(bones.n) + corner_bone[corner_cov]
    uniq, count = np.unique(key, return_counts=True)
    seed_key = uniq[count >= 2]
    seed_face, seed_bone = seed_key // bones.n, seed_key % bones.n
    timings["covering"] = time.perf_counter() - t0
    report(progress, 0.4, "geodesic costs")
    t0 = time.perf_counter()
    fa, fb = _face_adjacency(f, n)
    # Local thickness: the ball radius of the nearest bone, averaged over the face's corners.
    rho = np.maximum(r_at[f, 0].mean(axis=1), 1e-12)
    length = np.linalg.norm(cen[fa] - cen[fb], axis=1) / (0.5 * (rho[fa] + rho[fb]))
    length = np.maximum(length, 1e-9)  # csgraph treats explicit zeros as missing edges
    # Both directions stored, searched as directed: csgraph would otherwise build the
    # transpose on every one of the per-bone searches.
    graph = sp.coo_array(
        (np.concatenate([length, length]), (np.concatenate([fa, fb]), np.concatenate([fb, fa]))),
        shape=(m, m),
    ).tocsr()
    best_cost = np.full(m, np.inf)
    best_bone = np.full(m, -1, dtype=np.int64)
    order = np.argsort(seed_bone, kind="stable")
    seed_face, seed_bone = seed_face[order], seed_bone[order]
    bounds = np.searchsorted(seed_bone, np.arange(bones.n + 1))
    for s in range(bones.n):
        seeds = seed_face[bounds[s] : bounds[s + 1]]
        if seeds.size == 0:
            continue
        geo = dijkstra(graph, directed=True, indices=seeds, min_only=True, limit=TOPOLOGY_LIMIT)
        reach = np.flatnonzero(np.isfinite(geo))
        # C_geometry of bone s at the reached faces (exact, not only for the candidates).
        d, t = closest_on_segments(
            cen[reach], Bones(bones.start[s : s + 1], bones.end[s : s + 1], bones.joint[s : s + 1])
        )
        r = _interp_radius(radii, ts, np.full(reach.size, s), t[:, 0])
        cost = geo[reach] + GEOMETRY_WEIGHT * np.abs(d[:, 0] - r) / r
        better = cost < best_cost[reach]
        best_cost[reach[better]] = cost[better]
        best_bone[reach[better]] = s
        report(progress, 0.4 + 0.4 * (s + 1) / bones.n, "geodesic costs")
    timings["topology (geodesic)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    unbound = best_bone < 0
    if np.any(unbound):
        # Faces out of reach of every covering range: grow the labels over the surface
        # (unbounded multi-source Dijkstra from the bound faces), then by distance for faces on
        # parts that hold no bound face at all.
        src = np.flatnonzero(~unbound)
        if src.size:
            _, _, origin = dijkstra(
                graph, directed=True, indices=src, min_only=True, return_predecessors=True
            )
            grow = unbound & (origin >= 0)
            best_bone[grow] = best_bone[origin[grow]]
        rest = best_bone < 0
        if np.any(rest):
            # Nearest by plain distance: ball radii mean little on a part the balls miss.
            best_bone[rest] = nearest_bones(cen[rest], bones, 1)[0][:, 0]
            _, lab = connected_components(graph, directed=False)
            parts = np.unique(lab[rest]).size
            notes.append(
                f"{parts} separate parts ({int(rest.sum())} faces) touch no bone's domain; "
                "bound to their nearest bones by distance"
            )
    # Vertices take weights from their bound faces (area-weighted vote).
    fw = np.repeat(area2, 3)
    vote = sp.coo_array((fw, (f.ravel(), np.repeat(best_bone, 3))), shape=(n, bones.n)).tocsr()
    vote.sum_duplicates()
    seg = _row_argmax(vote)
    w = _blend_across_joints(v, rig, bones, seg, radii, used)
    if SMOOTH_STEPS:
        # A few Jacobi steps of the uniform Laplacian on the surface: spreads influences over
        # label seams (branching joints) without crossing between parts.
        adj = vertex_adjacency(n, f)
        deg = np.asarray(adj.sum(axis=1)).ravel()
        step = sp.csr_array(sp.diags_array(0.5 / np.maximum(deg, 1)) @ adj)
        for _ in range(int(SMOOTH_STEPS)):
            w = sp.csr_array(0.5 * w + step @ w)
            w.data[w.data < WEIGHT_FLOOR] = 0.0
            w.eliminate_zeros()
    timings["blend"] = time.perf_counter() - t0
    return w


def _row_argmax(m: sp.csr_array) -> IntArray:
    """Column of each row's largest entry (ties: lowest column; empty rows: 0), vectorized."""
    n = m.shape[0]
    counts = np.diff(m.indptr)
    rows = np.repeat(np.arange(n), counts)
    order = np.lexsort((m.indices, -m.data, rows))
    out = np.zeros(n, dtype=np.int64)
    has = counts > 0
    out[has] = m.indices[order[m.indptr[:-1][has]]]
    return out


def _smoothstep(x: FloatArray) -> FloatArray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _blend_across_joints(
    v: FloatArray, rig: Rig, bones: Bones, seg: IntArray, radii: FloatArray, used: BoolArray
) -> sp.csr_array:
    """Weights from each vertex's bone, blended with the neighbouring bones near its two joints."""
    n = v.shape[0]
    pos = rig.positions
    bindable = np.zeros(rig.n_joints, dtype=bool)
    bindable[bones.joint] = True
    length = np.linalg.norm(bones.end - bones.start, axis=1)
    direction = (bones.end - bones.start) / np.maximum(length[:, None], 1e-300)
    # Bones starting at each joint (children side) and the bone ending at it (parent side).
    starts_at: dict[int, list[int]] = {}
    for s, j in enumerate(bones.joint):
        starts_at.setdefault(int(j), []).append(s)
    rows_list, cols_list, vals_list = [], [], []
    j_own = bones.joint[seg]
    w_own = np.ones(n)

    # Start side: blend with the parent joint's bone that ends here.
    parent = rig.parents[j_own]
    ok = (parent >= 0) & used
    ok[ok] = bindable[parent[ok]]
    # The parent's bone ending at this joint's position.
    parent_bone = np.full(n, -1, dtype=np.int64)
    end_key = {}
    for s in range(bones.n):
        end_key.setdefault((int(bones.joint[s]), tuple(np.round(bones.end[s], 12))), s)
    for j in np.unique(j_own[ok]):
        pj = int(rig.parents[j])
        pb = end_key.get((pj, tuple(np.round(pos[j], 12))), -1)
        parent_bone[ok & (j_own == j)] = pb
    ok &= parent_bone >= 0
    idx = np.flatnonzero(ok)
    if idx.size:
        s, pb = seg[idx], parent_bone[idx]
        normal = direction[s] + direction[pb]
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        joint_pos = bones.start[s]
        x = np.einsum("ij,ij->i", v[idx] - joint_pos, normal)
        h = np.minimum(BLEND_WIDTH * radii[s, 0], BLEND_CAP * np.minimum(length[s], length[pb]))
        g = _smoothstep(0.5 + 0.5 * x / np.maximum(h, 1e-300))
        w_par = 1.0 - g
        w_own[idx] -= w_par
        rows_list.append(idx)
        cols_list.append(bones.joint[pb])
        vals_list.append(w_par)

    # End side: blend with the joint at the bone's end (if it has bones of its own).
    end_joint = np.full(bones.n, -1, dtype=np.int64)
    for c in np.flatnonzero(rig.parents >= 0):
        j = int(rig.parents[c])
        for s in starts_at.get(j, []):
            if np.allclose(bones.end[s], pos[c], rtol=0, atol=1e-12 * max(length[s], 1e-300)):
                end_joint[s] = c
    ej = end_joint[seg]
    ok = (ej >= 0) & used
    ok[ok] = bindable[ej[ok]]
    idx = np.flatnonzero(ok)
    if idx.size:
        # The child bone nearest the vertex among those starting at the end joint.
        child_bone = np.full(idx.size, -1, dtype=np.int64)
        for c in np.unique(ej[idx]):
            sel = np.flatnonzero(ej[idx] == c)
            kids = np.array(starts_at[int(c)], dtype=np.int64)
            d, _ = closest_on_segments(
                v[idx[sel]], Bones(bones.start[kids], bones.end[kids], bones.joint[kids])
            )
            child_bone[sel] = kids[np.argmin(d, axis=1)]
        s = seg[idx]
        normal = direction[s] + direction[child_bone]
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        x = np.einsum("ij,ij->i", v[idx] - bones.end[s], normal)
        h = np.minimum(
            BLEND_WIDTH * radii[child_bone, 0],
            BLEND_CAP * np.minimum(length[s], length[child_bone]),
        )
        g = _smoothstep(0.5 + 0.5 * x / np.maximum(h, 1e-300))
        w_own[idx] -= g
        rows_list.append(idx)
        cols_list.append(ej[idx])
        vals_list.append(g)
    rows_list.append(np.arange(n))
    cols_list.append(j_own)
    vals_list.append(np.maximum(w_own, 0.0))
    w = sp.coo_array(
        (np.concatenate(vals_list), (np.concatenate(rows_list), np.concatenate(cols_list))),
        shape=(n, rig.n_joints),
    ).tocsr()
    w.sum_duplicates()
    w.data[~np.repeat(used, np.diff(w.indptr))] = 0.0
    w.eliminate_zeros()
    return w
