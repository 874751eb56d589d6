"""Mesh repairs the later stages need, each optional and reported.

Welding, dropping degenerate/duplicate faces and unreferenced vertices, consistent and outward
orientation, and filling small holes.  Vertex order is kept (the first occurrence of a welded group
survives), and :attr:`RepairResult.vertex_map` tells where each original vertex went, so data
indexed to the file's vertices (a ground-truth rig, skin weights) can be carried over.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components

from geometry.mesh import TriMesh
from geometry.types import BoolArray, FloatArray, IntArray
from geometry.validate import (
    ZERO_AREA_RELATIVE,
    EdgeTopology,
    duplicate_faces,
    duplicate_vertex_map,
    edge_topology,
    face_areas,
    signed_volumes,
    weldable_vertices,
)

logger = logging.getLogger(__name__)

__all__ = ["RepairRecord", "RepairResult", "remap_vertex_data", "remap_vertex_weights",
           "repair_mesh"]


@dataclass(frozen=True)
class RepairRecord:
    """One repair that changed the mesh.

    Attributes
    ----------
    name : str
        ``"weld"``, ``"drop_degenerate"``, ``"drop_duplicate_faces"``, ``"drop_unreferenced"``,
        ``"orient"`` or ``"fill_holes"``.
    count : int
        How many vertices or faces it changed (welded vertices, dropped faces, flipped faces,
        filled holes ...).
    message : str
        A sentence for the user, e.g. ``"welded 388 duplicate vertices"``.
    """

    name: str
    count: int
    message: str


@dataclass(frozen=True, eq=False)
class RepairResult:
    """The repaired mesh and what was done.

    Attributes
    ----------
    mesh : TriMesh
        The repaired mesh (the input itself when nothing was done).
    records : tuple of RepairRecord
        One per repair that changed something, in the order they ran.
    vertex_map : (n_old,) int64
        New index of each input vertex; ``-1`` where it was dropped.  Welded vertices map to the
        vertex that absorbed them.
    """

    mesh: TriMesh
    records: tuple[RepairRecord, ...]
    vertex_map: IntArray


def _plural(count: int, one: str, many: str) -> str:
    return f"{count} {one if count == 1 else many}"


def repair_mesh(
    mesh: TriMesh,
    *,
    weld: bool = True,
    drop_degenerate: bool = True,
    drop_duplicate_faces: bool = True,
    drop_unreferenced: bool = True,
    orient: bool = True,
    fill_holes_max_edges: int = 30,
    weld_tolerance: float = 0.0,
) -> RepairResult:
    """Repair a mesh for the skeleton, skinning and smoothing stages.

    The repairs run in this order: weld, drop degenerate faces, drop duplicate faces, drop
    unreferenced vertices, orient consistently, fill holes, orient outward.

    Parameters
    ----------
    mesh : TriMesh
        The mesh as read; never modified.
    weld : bool
        Merge vertices at the same position (within ``weld_tolerance``); the lowest index of a
        group survives.
    drop_degenerate : bool
        Drop faces with a repeated vertex or zero area (after welding).
    drop_duplicate_faces : bool
        Drop faces that use the same three vertices as an earlier face (either orientation).
    drop_unreferenced : bool
        Drop vertices that belong to no face.
    orient : bool
        Flip faces so each edge-connected part is consistently oriented (flipping the fewest
        faces) and each closed part encloses positive volume.
    fill_holes_max_edges : int
        Close boundary loops of at most this many edges (pymeshlab's close-holes filter);
        ``0`` disables it.
    weld_tolerance : float
        Distance (in model units) within which vertices are welded; ``0`` welds exact equals.

    Returns
    -------
    RepairResult

    References
    ----------
    Chen et al. 2009, section III: the method assumes a closed, consistently oriented manifold.
    """
    n0 = mesh.n_vertices
    vertices = mesh.vertices
    faces = mesh.faces
    cached: list[tuple[IntArray, EdgeTopology]] = []

    def topo_of(f: IntArray) -> EdgeTopology:
        # each step replaces ``faces`` when it changes it, so identity tells a stale topology
        # (the cache holds the array itself, so its identity cannot be reused meanwhile)
        if not cached or cached[0][0] is not f:
            cached[:] = [(f, edge_topology(f, vertices.shape[0]))]
        return cached[0][1]
    records: list[RepairRecord] = []
    # representative of each original vertex (itself unless welded)
    rep = np.arange(n0, dtype=np.int64)

    if weld and n0:
        # only vertices on open edges (seams) or in no face: welding vertices inside a closed
        # surface never closes anything and makes non-manifold edges where parts touch
        rep = duplicate_vertex_map(vertices, weldable_vertices(mesh, topo_of(faces)),
                                   tolerance=weld_tolerance)
        n_welded = int((rep != np.arange(n0)).sum())
        if n_welded:
            faces = rep[faces]
            if weld_tolerance == 0:
                what = _plural(n_welded, "duplicate vertex", "duplicate vertices")
            else:
                what = _plural(n_welded, "vertex", "vertices") + f" within {weld_tolerance:g}"
            records.append(RepairRecord("weld", n_welded, f"welded {what}"))

    if drop_degenerate and faces.shape[0]:
        bad = _degenerate(vertices, faces, mesh.bbox_diagonal)
        k = int(bad.sum())
        if k:
            faces = faces[~bad]
            records.append(RepairRecord(
                "drop_degenerate", k,
                f"dropped {_plural(k, 'degenerate face', 'degenerate faces')} "
                "(zero area or a repeated vertex)"))

    if drop_duplicate_faces and faces.shape[0]:
        dup = duplicate_faces(faces)
        k = int(dup.sum())
        if k:
            faces = faces[~dup]
            records.append(RepairRecord(
                "drop_duplicate_faces", k,
                f"dropped {_plural(k, 'duplicate face', 'duplicate faces')}"))

    # compact: welded-away vertices always go; unreferenced ones when asked
    keep = rep == np.arange(n0)
    n_merged_away = int((~keep).sum())
    if drop_unreferenced:
        used = np.zeros(n0, dtype=bool)
        used[faces.reshape(-1)] = True
        k = int((keep & ~used).sum())
        if k:
            keep &= used
            records.append(RepairRecord(
                "drop_unreferenced", k,
                f"dropped {_plural(k, 'unreferenced vertex', 'unreferenced vertices')}"))
    new_index = np.full(n0, -1, dtype=np.int64)
    new_index[keep] = np.arange(int(keep.sum()))
    vertex_map = new_index[rep]
    if n_merged_away or not keep.all():
        vertices = vertices[keep]
        faces = new_index[faces]

    flipped = np.zeros(faces.shape[0], dtype=bool)
    if orient and faces.shape[0]:
        flipped ^= _consistent_flips(faces, topo_of(faces))
        faces = _apply_flips(faces, flipped)
    n_before_fill = faces.shape[0]

    if fill_holes_max_edges > 0 and faces.shape[0]:
        new_vertices, new_faces = _fill_holes(vertices, faces, fill_holes_max_edges,
                                              topo_of(faces))
        if new_faces.shape[0]:
            vertices = np.concatenate([vertices, new_vertices])
            holes = _count_loops(new_faces, vertices.shape[0])
            faces = np.concatenate([faces, new_faces])
            flipped = np.concatenate([flipped, np.zeros(new_faces.shape[0], dtype=bool)])
            records.append(RepairRecord(
                "fill_holes", holes,
                f"filled {_plural(holes, 'hole', 'holes')} with "
                f"{_plural(new_faces.shape[0], 'new face', 'new faces')}"))
            if orient:
                more = _consistent_flips(faces, topo_of(faces))
                faces = _apply_flips(faces, more)
                flipped ^= more

    if orient and faces.shape[0]:
        outward = _outward_flips(vertices, faces, topo_of(faces))
        faces = _apply_flips(faces, outward)
        flipped ^= outward
        # count input faces only: filled faces are new, whatever their final orientation
        k = int(flipped[:n_before_fill].sum())
        if k:
            records.append(RepairRecord(
                "orient", k,
                f"flipped {_plural(k, 'face', 'faces')} to orient the surface consistently "
                "and outward"))

    if not records:
        return RepairResult(mesh, (), _readonly(vertex_map))
    return RepairResult(TriMesh(vertices, faces, mesh.name), tuple(records),
                        _readonly(vertex_map))


def remap_vertex_data(data: np.ndarray, vertex_map: IntArray, n_new: int) -> np.ndarray:
    """Carry per-vertex data of the original mesh over to the repaired one.

    Parameters
    ----------
    data : (n_old, ...) array
        One row per original vertex.
    vertex_map : (n_old,) int64
        :attr:`RepairResult.vertex_map`.
    n_new : int
        Vertex count of the repaired mesh.

    Returns
    -------
    (n_new, ...) array
        The row of the first original vertex mapped to each new vertex (zeros for vertices the
        repair added, e.g. hole centres).

    References
    ----------
    Chen et al. 2009, section IV (skin weights indexed to the mesh vertices).
    """
    out = np.zeros((n_new, *data.shape[1:]), dtype=data.dtype)
    ok = vertex_map >= 0
    src = np.flatnonzero(ok)[::-1]  # reversed: the first occurrence is written last and wins
    out[vertex_map[src]] = data[src]
    return out


def remap_vertex_weights(
    weights: sp.csr_array, vertex_map: IntArray, faces: IntArray
) -> sp.csr_array:
    """Carry skin weights of the original mesh over to the repaired one.

    A kept vertex takes the row of the first original vertex mapped to it
    (:func:`remap_vertex_data`); a vertex the repair added (a hole's centre) takes the mean of
    the rows of the kept vertices it shares an edge with, so every row still sums to one.

    Parameters
    ----------
    weights : (n_old, J) scipy.sparse array
        Skin weights, rows summing to one.
    vertex_map : (n_old,) int64
        :attr:`RepairResult.vertex_map`.
    faces : (m, 3) int64
        The repaired mesh's faces; their largest index + 1 is its vertex count (or the mapped
        vertices', whichever is larger).

    Returns
    -------
    (n_new, J) scipy.sparse.csr_array

    References
    ----------
    Chen et al. 2009, section IV (skin weights indexed to the mesh vertices).
    """
    w = sp.csr_array(weights, dtype=np.float64)
    vmap = np.asarray(vertex_map, dtype=np.int64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n_new = int(max(f.max(initial=-1), vmap.max(initial=-1)) + 1)
    # source row of each new vertex, -1 for the added ones (remap_vertex_data's zeros)
    src = remap_vertex_data(np.arange(1, w.shape[0] + 1), vmap, n_new) - 1
    have = src >= 0
    pick = sp.csr_array((np.ones(int(have.sum())), (np.flatnonzero(have), src[have])),
                        shape=(n_new, w.shape[0]))
    out = sp.csr_array(pick @ w)
    if have.all():
        return out
    a, b = f[:, [0, 1, 2]].ravel(), f[:, [1, 2, 0]].ravel()
    adjacency = sp.csr_array((np.ones(2 * a.size), (np.r_[a, b], np.r_[b, a])),
                             shape=(n_new, n_new))
    added = sp.diags_array((~have).astype(np.float64))
    fill = added @ adjacency @ sp.diags_array(have.astype(np.float64)) @ out
    total = np.asarray(fill.sum(axis=1)).ravel()
    fill = sp.diags_array(1.0 / np.where(total > 0, total, 1.0)) @ fill
    return sp.csr_array(out + fill)


def _readonly(a: IntArray) -> IntArray:
    a = np.ascontiguousarray(a, dtype=np.int64)
    a.flags.writeable = False
    return a


def _degenerate(vertices: FloatArray, faces: IntArray, diag: float) -> BoolArray:
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (
        faces[:, 0] == faces[:, 2])
    with np.errstate(invalid="ignore", over="ignore"):
        area = face_areas(vertices, faces)
    return repeated | ~(area > ZERO_AREA_RELATIVE * diag * diag)


def _apply_flips(faces: IntArray, flip: BoolArray) -> IntArray:
    if not flip.any():
        return faces
    out = faces.copy()
    out[flip] = out[flip][:, [0, 2, 1]]
    return out


def _consistent_flips(faces: IntArray, topo: EdgeTopology) -> BoolArray:
    """Faces to flip so every edge-connected part is consistently oriented.

    A spanning forest of the face graph over two-face edges fixes each face's flip relative to
    its part's root (xor of same-direction relations along the tree path, found by pointer
    jumping); each part then keeps the majority orientation, so few flipped faces are corrected
    rather than the many.
    """
    m = faces.shape[0]
    two = topo.edge_count[topo.he_edge] == 2
    i = np.flatnonzero(two[:-1] & (topo.he_edge[1:] == topo.he_edge[:-1]))
    if i.size == 0 or not (topo.he_from[i] == topo.he_from[i + 1]).any():
        return np.zeros(m, dtype=bool)  # already consistent: nothing to propagate
    fa, fb = topo.he_face[i], topo.he_face[i + 1]
    # same direction along the shared edge -> the two faces disagree
    rel = (topo.he_from[i] == topo.he_from[i + 1]).astype(np.int8) + 1  # 1 agree, 2 disagree
    ok = fa != fb
    fa, fb, rel = fa[ok], fb[ok], rel[ok]
    # faces sharing two edges: keep one relation per pair so the lookup below is exact
    lo, hi = np.minimum(fa, fb), np.maximum(fa, fb)
    _, first = np.unique(lo * np.int64(m) + hi, return_index=True)
    fa, fb, rel = fa[first], fb[first], rel[first]
    _, part = connected_components(
        sp.coo_matrix((np.ones(fa.size, dtype=np.int8), (fa, fb)), shape=(m, m)).tocsr(),
        directed=False)
    roots = np.unique(part, return_index=True)[1]
    # a virtual node m links to one root face per part, so one BFS spans the forest
    src = np.concatenate([fa, fb, np.full(roots.size, m)])
    dst = np.concatenate([fb, fa, roots])
    val = np.concatenate([rel, rel, np.ones(roots.size, dtype=np.int8)])
    g = sp.csr_matrix((val, (src, dst)), shape=(m + 1, m + 1))
    _, pred = breadth_first_order(g, m, directed=True, return_predecessors=True)
    pred = pred.astype(np.int64)
    pred[m] = m
    pred[pred < 0] = m  # unreachable cannot happen (every part has a root); be safe
    parent = pred[:m]
    rel_to_parent = np.zeros(m + 1, dtype=bool)
    vals = np.asarray(g[parent, np.arange(m)]).ravel()
    rel_to_parent[:m] = vals == 2
    acc = rel_to_parent.copy()
    anc = pred.copy()
    while True:
        step = anc != m
        if not step.any():
            break
        acc[step] ^= acc[anc[step]]
        anc[step] = anc[anc[step]]
    flip = acc[:m]
    # keep each part's majority orientation
    n_part = int(part.max()) + 1
    flipped_share = np.bincount(part, weights=flip, minlength=n_part) / np.bincount(
        part, minlength=n_part)
    flip = flip ^ (flipped_share > 0.5)[part]
    return flip


def _outward_flips(vertices: FloatArray, faces: IntArray, topo: EdgeTopology) -> BoolArray:
    """Faces of closed edge-connected parts with negative signed volume (all their faces)."""
    m = faces.shape[0]
    two = topo.edge_count[topo.he_edge] == 2
    i = np.flatnonzero(two[:-1] & (topo.he_edge[1:] == topo.he_edge[:-1]))
    fa, fb = topo.he_face[i], topo.he_face[i + 1]
    _, part = connected_components(
        sp.coo_matrix((np.ones(fa.size, dtype=np.int8), (fa, fb)), shape=(m, m)).tocsr(),
        directed=False)
    n_part = int(part.max()) + 1
    open_part = np.zeros(n_part, dtype=bool)
    open_part[part[topo.he_face[~two]]] = True
    # an inconsistently oriented part has no meaningful volume sign
    bad_pair = topo.he_from[i] == topo.he_from[i + 1]
    open_part[part[fa[bad_pair]]] = True
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    vol = np.bincount(part, weights=signed_volumes(vertices, faces, 0.5 * (lo + hi)),
                      minlength=n_part)
    inverted = ~open_part & (vol < 0)
    return inverted[part]


def _count_loops(faces: IntArray, n_vertices: int) -> int:
    """Connected groups of a set of faces (the patches that filled the holes)."""
    rows = np.repeat(np.arange(faces.shape[0]), 3)
    m = faces.shape[0]
    g = sp.coo_matrix((np.ones(3 * m, dtype=np.int8), (rows, faces.reshape(-1) + m)),
                      shape=(m + n_vertices, m + n_vertices)).tocsr()
    _, lab = connected_components(g, directed=False)
    return int(np.unique(lab[:m]).size)


def _fill_holes(
    vertices: FloatArray, faces: IntArray, max_edges: int, topo: EdgeTopology
) -> tuple[FloatArray, IntArray]:
    """New vertices and faces closing boundary loops of at most ``max_edges`` edges.

    pymeshlab's close-holes filter (ear clipping with a self-intersection check) where it
    applies; it refuses meshes with non-manifold edges, so there each simple loop is closed by a
    fan around its centroid (one new vertex per hole).
    """
    none = (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    if not (topo.edge_count == 1).any():
        return none
    if (topo.edge_count > 2).any():
        # pymeshlab refuses such meshes, and after its refusal (an exception from inside the
        # filter) a later pymeshlab call was seen to crash the process: never ask it
        return _fan_fill(vertices, topo, max_edges)
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertices, faces))
    try:
        # every parameter every call: pymeshlab keeps filter parameters between calls
        ms.meshing_close_holes(
            maxholesize=int(max_edges),
            selected=False,
            newfaceselected=False,
            selfintersection=True,
            refinehole=False,
            refineholeedgelen=pymeshlab.PercentageValue(3.0),
        )
    except pymeshlab.PyMeshLabException as exc:
        logger.info("close-holes filter refused (%s); filling by centroid fans",
                    " ".join(str(exc).split()))
        return _fan_fill(vertices, topo, max_edges)
    out = ms.current_mesh()
    v2 = np.asarray(out.vertex_matrix(), dtype=np.float64)
    f2 = np.asarray(out.face_matrix(), dtype=np.int64)
    m = faces.shape[0]
    if v2.shape != vertices.shape or f2.shape[0] < m or not np.array_equal(f2[:m], faces):
        logger.warning("close-holes filter changed the existing mesh; filling by centroid fans")
        return _fan_fill(vertices, topo, max_edges)
    return none[0], f2[m:]


def _fan_fill(
    vertices: FloatArray, topo: EdgeTopology, max_edges: int
) -> tuple[FloatArray, IntArray]:
    """Close each simple boundary loop of at most ``max_edges`` edges by a centroid fan."""
    b = topo.edge_count[topo.he_edge] == 1
    src, dst = topo.he_from[b], topo.he_to[b]
    n = vertices.shape[0]
    out_deg = np.bincount(src, minlength=n)
    in_deg = np.bincount(dst, minlength=n)
    succ = np.full(n, -1, dtype=np.int64)
    succ[src] = dst
    simple = (out_deg == 1) & (in_deg == 1)
    seen = np.zeros(n, dtype=bool)
    centers: list[FloatArray] = []
    new_faces: list[IntArray] = []
    # one pass per boundary vertex at most: holes are few and small
    for start in src[simple[src]]:
        if seen[start]:
            continue
        loop = [int(start)]
        seen[start] = True
        ok = True
        while True:
            nxt = int(succ[loop[-1]])
            if nxt == start:
                break
            if nxt < 0 or seen[nxt] or not simple[nxt] or len(loop) > max_edges:
                ok = False
                break
            seen[nxt] = True
            loop.append(nxt)
        if not ok or len(loop) < 3 or len(loop) > max_edges:
            continue
        ring = np.asarray(loop, dtype=np.int64)
        c = n + len(centers)
        centers.append(vertices[ring].mean(axis=0))
        # faces around the hole run ring[i] -> ring[i+1]; the patch must run the other way
        new_faces.append(np.stack([np.roll(ring, -1), ring, np.full(ring.size, c)], axis=1))
    if not new_faces:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.asarray(centers), np.concatenate(new_faces)
