"""Validation report of a triangle mesh: topology, defects and measures, all vectorized.

The later stages (skeleton extraction, skin binding, smoothing) assume a closed, consistently and
outward oriented 2-manifold; this report says how far a loaded mesh is from that, in numbers and in
sentences a user can act on.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.types import BoolArray, FloatArray, IntArray

__all__ = [
    "EdgeTopology",
    "ValidationReport",
    "duplicate_faces",
    "duplicate_vertex_map",
    "edge_topology",
    "validate_mesh",
    "weldable_vertices",
]

#: A face whose area is at most this times the squared bounding-box diagonal counts as zero area.
ZERO_AREA_RELATIVE = 1e-14


@dataclass(frozen=True)
class ValidationReport:
    """What :func:`validate_mesh` found.

    Counts are plain ints; ``None`` marks a value that is not defined for this mesh (e.g. genus of
    an open or non-manifold surface).  Components are vertex-connected (faces sharing a vertex
    belong to one part), as in pymeshlab's topological measures.

    Attributes
    ----------
    n_vertices, n_faces, n_edges : int
        Counts (edges are undirected and unique, over faces without a repeated index).
    n_components : int
        Connected parts made of faces.
    component_sizes : tuple of int
        Faces in each part, largest first.
    n_boundary_edges : int
        Edges with exactly one face.
    n_holes : int
        Boundary loops (connected sets of boundary edges).
    n_nonmanifold_edges : int
        Edges with more than two faces.
    n_nonmanifold_vertices : int
        Vertices whose faces form more than one fan (e.g. two cones touching at their tips).
    n_degenerate_faces : int
        Faces with a repeated vertex index or zero area.
    n_duplicate_faces : int
        Extra copies of faces that use the same three vertices as another face.
    n_duplicate_vertices : int
        Extra copies of vertices at exactly the same position as another vertex.
    n_weldable_vertices : int
        Those of them that lie on open edges (seams) or in no face, which welding merges
        (coincident vertices inside closed surfaces are left apart).
    n_unreferenced_vertices : int
        Vertices that belong to no face.
    n_nonfinite_vertices : int
        Vertices with a NaN or infinite coordinate.
    bbox_min, bbox_max : tuple of 3 float
        Corners of the bounding box of the finite vertices.
    bbox_diagonal : float
        Its length.
    watertight : bool
        Every edge has exactly two faces (and there is at least one face).
    consistently_oriented : bool
        Every two-face edge is traversed in opposite directions by its faces.
    n_inconsistent_edges : int
        Two-face edges traversed in the same direction by both faces.
    n_closed_components : int
        Parts with no boundary or non-manifold edge.
    n_inverted_components : int
        Closed parts with negative signed volume (inside out).
    outward : bool or None
        Every closed part has positive signed volume; ``None`` without closed parts.
    signed_volume : float
        Sum over faces of the signed tetrahedron volumes (meaningful for closed parts).
    volume : float or None
        Enclosed volume when the mesh is watertight and consistently oriented.
    surface_area : float
        Sum of face areas.
    genus : int or None
        Total genus (sum over parts) of a watertight 2-manifold, from Euler's formula assuming it
        is orientable; ``None`` otherwise.
    euler_characteristic : int
        ``V - E + F`` over referenced vertices.
    """

    n_vertices: int
    n_faces: int
    n_edges: int
    n_components: int
    component_sizes: tuple[int, ...]
    n_boundary_edges: int
    n_holes: int
    n_nonmanifold_edges: int
    n_nonmanifold_vertices: int
    n_degenerate_faces: int
    n_duplicate_faces: int
    n_duplicate_vertices: int
    n_weldable_vertices: int
    n_unreferenced_vertices: int
    n_nonfinite_vertices: int
    bbox_min: tuple[float, float, float]
    bbox_max: tuple[float, float, float]
    bbox_diagonal: float
    watertight: bool
    consistently_oriented: bool
    n_inconsistent_edges: int
    n_closed_components: int
    n_inverted_components: int
    outward: bool | None
    signed_volume: float
    volume: float | None
    surface_area: float
    genus: int | None
    euler_characteristic: int

    def to_dict(self) -> dict[str, Any]:
        """All fields as JSON-ready plain types (tuples become lists)."""
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        d["problems"] = self.problems()
        return d

    @property
    def is_clean(self) -> bool:
        """No problem worth telling the user about."""
        return not self.problems()

    def problems(self) -> list[str]:
        """Plain sentences, one per problem, each saying what to do; empty for a clean mesh."""
        out: list[str] = []
        if self.n_faces == 0:
            out.append("The mesh has no faces: open a triangle mesh, not a point cloud.")
            return out
        if self.n_nonfinite_vertices:
            out.append(
                f"{_n(self.n_nonfinite_vertices, 'vertex has', 'vertices have')} NaN or infinite "
                "coordinates: fix the mesh in a modeling tool and export it again."
            )
        if self.n_boundary_edges:
            out.append(
                f"The surface is not closed: {_n(self.n_holes, 'hole', 'holes')} "
                f"({_n(self.n_boundary_edges, 'boundary edge', 'boundary edges')}). Repair fills "
                "small holes; close larger ones in a modeling tool."
            )
        if self.n_nonmanifold_edges:
            out.append(
                f"{_n(self.n_nonmanifold_edges, 'edge is', 'edges are')} shared by more than two "
                "faces (non-manifold): fix them in a modeling tool (e.g. MeshLab's 'Repair "
                "non-manifold edges')."
            )
        if self.n_nonmanifold_vertices:
            out.append(
                f"{_n(self.n_nonmanifold_vertices, 'vertex joins', 'vertices join')} surface "
                "pieces that touch only at a point (non-manifold): separate or merge them in a "
                "modeling tool."
            )
        if self.n_degenerate_faces:
            out.append(
                f"{_n(self.n_degenerate_faces, 'face has', 'faces have')} zero area or a repeated "
                "vertex: repair drops them."
            )
        if self.n_duplicate_faces:
            out.append(
                f"{_n(self.n_duplicate_faces, 'face duplicates', 'faces duplicate')} another face: "
                "repair drops them."
            )
        if self.n_weldable_vertices:
            out.append(
                f"{_n(self.n_weldable_vertices, 'vertex', 'vertices')} on open edges "
                f"{'sits' if self.n_weldable_vertices == 1 else 'sit'} exactly on another "
                "vertex (split seams): repair welds them."
            )
        if self.n_unreferenced_vertices:
            out.append(
                f"{_n(self.n_unreferenced_vertices, 'vertex belongs', 'vertices belong')} to no "
                "face: repair drops them."
            )
        if not self.consistently_oriented:
            out.append(
                "Faces are not consistently oriented "
                f"({_n(self.n_inconsistent_edges, 'edge', 'edges')} where neighbouring faces "
                "disagree): repair re-orients them."
            )
        if self.n_inverted_components:
            out.append(
                f"{_n(self.n_inverted_components, 'closed part is', 'closed parts are')} inside "
                "out (normals point inward): repair flips them."
            )
        if self.n_components > 1:
            out.append(
                f"The mesh is made of {self.n_components} separate parts (largest: "
                f"{self.component_sizes[0]} of {self.n_faces} faces): the skeleton and skinning "
                "work best on one connected surface; join the parts in a modeling tool if posing "
                "looks wrong."
            )
        return out

    def summary(self) -> str:
        """One line for a status bar."""
        parts = [
            f"{self.n_vertices:,} vertices",
            f"{self.n_faces:,} faces",
            _n(self.n_components, "part", "parts"),
        ]
        if self.watertight:
            parts.append("closed" + (f", genus {self.genus}" if self.genus is not None else ""))
        elif self.n_holes:
            parts.append(f"open ({_n(self.n_holes, 'hole', 'holes')})")
        if self.n_nonmanifold_edges or self.n_nonmanifold_vertices:
            parts.append("non-manifold")
        k = len(self.problems())
        parts.append("no problems" if k == 0 else _n(k, "problem", "problems"))
        return " · ".join(parts)


def _n(count: int, one: str, many: str) -> str:
    return f"{count} {one if count == 1 else many}"


@dataclass(frozen=True, eq=False)
class EdgeTopology:
    """Half-edges of a mesh grouped by undirected edge (shared by validation and repair).

    Attributes
    ----------
    he_face : (h,) int64
        Face of each half-edge, in edge-sorted order.
    he_from, he_to : (h,) int64
        Its vertices (``from -> to`` in the face's winding).
    he_edge : (h,) int64
        Index of its undirected edge, ``0 .. n_edges-1``.
    edge_count : (n_edges,) int64
        Faces per edge.
    edges : (n_edges, 2) int64
        Vertices of each edge, smaller index first.
    he_corner : (h,) int64
        Corner ``3 * face + k`` of ``he_from`` (its position ``k`` in the face).
    """

    he_face: IntArray
    he_from: IntArray
    he_to: IntArray
    he_edge: IntArray
    edge_count: IntArray
    edges: IntArray
    he_corner: IntArray


def edge_topology(faces: IntArray, n_vertices: int) -> EdgeTopology:
    """Group the half-edges of ``faces`` by undirected edge.

    Faces with a repeated index still contribute their proper edges; their self-edges are left
    out.

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int

    Returns
    -------
    EdgeTopology

    References
    ----------
    Chen et al. 2009, section III: the mesh connectivity every later stage walks.
    """
    m = faces.shape[0]
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    f = np.repeat(np.arange(m, dtype=np.int64), 3)
    c = np.arange(3 * m, dtype=np.int64)
    keep = a != b
    a, b, f, c = a[keep], b[keep], f[keep], c[keep]
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    key = lo * np.int64(n_vertices) + hi
    order = np.argsort(key, kind="stable")
    key = key[order]
    new = np.ones(key.size, dtype=bool)
    new[1:] = key[1:] != key[:-1]
    he_edge = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    counts = np.diff(np.append(starts, key.size))
    edges = np.stack([lo[order][starts], hi[order][starts]], axis=1)
    return EdgeTopology(f[order], a[order], b[order], he_edge, counts, edges, c[order])


def face_areas(vertices: FloatArray, faces: IntArray) -> FloatArray:
    """Area of each face, ``(m,)``."""
    p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
    return 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)


def signed_volumes(vertices: FloatArray, faces: IntArray, center: FloatArray) -> FloatArray:
    """Signed volume of the tetrahedron (center, face) of each face, ``(m,)``."""
    p0, p1, p2 = (vertices[faces[:, k]] - center for k in range(3))
    return np.einsum("ij,ij->i", p0, np.cross(p1, p2)) / 6.0


def face_components(faces: IntArray, n_vertices: int) -> tuple[int, IntArray]:
    """Vertex-connected parts: their number and the part of each face, ``(m,)``."""
    m = faces.shape[0]
    if m == 0:
        return 0, np.zeros(0, dtype=np.int64)
    # bipartite face-vertex graph: parts of faces that share a vertex
    rows = np.repeat(np.arange(m), 3)
    g = sp.coo_matrix((np.ones(3 * m, dtype=np.int8), (rows, faces.reshape(-1) + m)),
                      shape=(m + n_vertices, m + n_vertices)).tocsr()
    _, labels = connected_components(g, directed=False)
    face_label = labels[:m]
    uniq, face_label = np.unique(face_label, return_inverse=True)
    return int(uniq.size), face_label.astype(np.int64)


def duplicate_vertex_map(
    vertices: FloatArray, candidates: BoolArray | None = None, *, tolerance: float = 0.0
) -> IntArray:
    """The vertex each vertex is welded into (itself when it is not welded).

    Coincident vertices form groups; within a group, the ``candidates`` and the first other
    vertex merge into the lowest-index one of them, and the remaining non-candidates stay apart.
    With candidates = vertices on open edges, a seam split closes up (also where it meets a
    vertex inside a surface), while two closed surfaces touching at a point stay separate.

    Parameters
    ----------
    vertices : (n, 3) float64
    candidates : (n,) bool, optional
        Vertices that may always merge; default all.
    tolerance : float
        Vertices closer than this are coincident (``0``: exactly equal positions).

    Returns
    -------
    (n,) int64
        ``rep[i] == i`` for every vertex that survives; others give the survivor's index.

    References
    ----------
    Chen et al. 2009, section III (input mesh preparation).
    """
    n = vertices.shape[0]
    rep = np.arange(n, dtype=np.int64)
    idx = np.flatnonzero(np.isfinite(vertices).all(axis=1))
    if idx.size < 2:
        return rep
    if tolerance <= 0:
        pts = vertices[idx]
        order = np.lexsort(pts.T[::-1])
        s = pts[order]
        new = np.ones(order.size, dtype=bool)
        new[1:] = np.any(s[1:] != s[:-1], axis=1)
        group = np.empty(idx.size, dtype=np.int64)
        group[order] = np.cumsum(new) - 1
    else:
        from scipy.spatial import cKDTree

        pairs = cKDTree(vertices[idx]).query_pairs(tolerance, output_type="ndarray")
        if pairs.size == 0:
            return rep
        g = sp.coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                          shape=(idx.size, idx.size))
        _, group = connected_components(g.tocsr(), directed=False)
    n_groups = int(group.max()) + 1
    big = np.iinfo(np.int64).max
    cand = np.ones(idx.size, dtype=bool) if candidates is None else candidates[idx]
    first_other = np.full(n_groups, big)
    np.minimum.at(first_other, group[~cand], idx[~cand])
    merge = cand | (idx == first_other[group])
    target = np.full(n_groups, big)
    np.minimum.at(target, group[merge], idx[merge])
    rep[idx[merge]] = target[group[merge]]
    return rep


def weldable_vertices(mesh: TriMesh, topo: EdgeTopology | None = None) -> BoolArray:
    """Vertices on a boundary edge or in no face: the ones welding can safely merge, ``(n,)``."""
    topo = topo if topo is not None else edge_topology(mesh.faces, mesh.n_vertices)
    out = np.ones(mesh.n_vertices, dtype=bool)
    out[mesh.faces.reshape(-1)] = False
    out[topo.edges[topo.edge_count == 1].reshape(-1)] = True
    return out


def duplicate_faces(faces: IntArray) -> BoolArray:
    """Faces that use the same three vertices as an earlier face (either orientation), ``(m,)``.

    References
    ----------
    Chen et al. 2009, section III (input mesh preparation).
    """
    m = faces.shape[0]
    dup = np.zeros(m, dtype=bool)
    if m < 2:
        return dup
    s = np.sort(faces, axis=1)
    top = int(s[:, 2].max()) + 1
    if top < 2**21:
        # one int64 key per face sorts several times faster than a 3-column lexsort
        key = (s[:, 0] * top + s[:, 1]) * top + s[:, 2]
        order = np.argsort(key, kind="stable")
        k = key[order]
        same = np.zeros(m, dtype=bool)
        same[1:] = k[1:] == k[:-1]
    else:
        order = np.lexsort(s.T[::-1])
        ss = s[order]
        same = np.zeros(m, dtype=bool)
        same[1:] = np.all(ss[1:] == ss[:-1], axis=1)
    # stable order: within a group of equal faces all but the first are duplicates
    dup[order[same]] = True
    return dup


def _count_row_duplicates(rows: np.ndarray) -> int:
    if rows.shape[0] < 2:
        return 0
    order = np.lexsort(rows.T[::-1])
    s = rows[order]
    return int(np.all(s[1:] == s[:-1], axis=1).sum())


def _nonmanifold_vertices(faces: IntArray, topo: EdgeTopology, n_vertices: int) -> int:
    """Vertices whose incident corners form more than one edge-connected fan."""
    m = faces.shape[0]
    if m == 0:
        return 0
    # corners of a half-edge: its start is he_corner, its end the next corner of the same face
    start = topo.he_corner
    end = 3 * (start // 3) + (start % 3 + 1) % 3
    same = topo.he_edge[1:] == topo.he_edge[:-1]
    i = np.flatnonzero(same)
    j = i + 1
    # pair the corners of the same vertex: equal direction -> start with start, else crossed
    parallel = topo.he_from[i] == topo.he_from[j]
    src = np.concatenate([start[i], end[i]])
    dst = np.concatenate([np.where(parallel, start[j], end[j]),
                          np.where(parallel, end[j], start[j])])
    g = sp.coo_matrix((np.ones(src.size, dtype=np.int8), (src, dst)), shape=(3 * m, 3 * m))
    _, labels = connected_components(g.tocsr(), directed=False)
    # corners of faces with a repeated index are left out: such a face is no part of a fan
    ok = np.repeat((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
                   & (faces[:, 0] != faces[:, 2]), 3)
    fan = np.unique(faces.reshape(-1)[ok] * np.int64(3 * m) + labels[ok])
    fans_per_vertex = np.bincount(fan // (3 * m), minlength=n_vertices)
    return int((fans_per_vertex > 1).sum())


def validate_mesh(mesh: TriMesh) -> ValidationReport:
    """Check a mesh for everything the later stages rely on.

    Parameters
    ----------
    mesh : TriMesh
        Any mesh whose faces index its vertices; NaN/inf positions are counted (a mesh from
        :func:`geometry.io.meshio.load_mesh` has none).

    Returns
    -------
    ValidationReport

    Raises
    ------
    GeometryError
        If a face refers to a vertex the mesh does not have.

    Notes
    -----
    Runs in O(m log m) with numpy sorts and ``scipy.sparse.csgraph`` (about 0.2 s at 100k faces).

    References
    ----------
    Chen et al. 2009, section III: the input is a closed manifold character mesh.
    """
    # Coordinates near the float limit (which load_mesh refuses) overflow in norms and areas:
    # they count as degenerate, without a RuntimeWarning line on the way.
    with np.errstate(over="ignore", invalid="ignore"):
        return _validate(mesh)


def _validate(mesh: TriMesh) -> ValidationReport:
    v = mesh.vertices
    f = mesh.faces
    n, m = mesh.n_vertices, mesh.n_faces
    if m and (f.min() < 0 or f.max() >= n):
        raise GeometryError(
            f"the mesh's faces refer to vertex {int(f.max()) if f.max() >= n else int(f.min())} "
            f"but it has {n} vertices; it cannot be validated"
        )
    finite = np.isfinite(v).all(axis=1)
    n_nonfinite = int((~finite).sum())
    vf = v[finite]
    if vf.shape[0]:
        lo, hi = vf.min(axis=0), vf.max(axis=0)
    else:
        lo = hi = np.zeros(3)
    diag = float(np.linalg.norm(hi - lo))
    center = 0.5 * (lo + hi)

    referenced = np.zeros(n, dtype=bool)
    referenced[f.reshape(-1)] = True
    n_unref = int(n - referenced.sum())

    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    with np.errstate(invalid="ignore", over="ignore"):
        areas = face_areas(v, f) if m else np.zeros(0)
        vols = signed_volumes(v, f, center) if m else np.zeros(0)
    zero = ~(areas > ZERO_AREA_RELATIVE * diag * diag)
    n_degenerate = int((repeated | zero).sum())
    n_dup_faces = int(duplicate_faces(f).sum())
    n_dup_vertices = _count_row_duplicates(vf)

    topo = edge_topology(f, n)
    weld_rep = duplicate_vertex_map(v, weldable_vertices(mesh, topo))
    n_weldable = int((weld_rep != np.arange(n)).sum())
    n_edges = int(topo.edge_count.size)
    n_boundary = int((topo.edge_count == 1).sum())
    n_nm_edges = int((topo.edge_count > 2).sum())

    # orientation: a two-face edge is consistent when its half-edges run opposite ways
    two = topo.edge_count[topo.he_edge] == 2
    first_of_pair = np.flatnonzero(two[:-1] & (topo.he_edge[1:] == topo.he_edge[:-1]))
    n_inconsistent = int(
        (topo.he_from[first_of_pair] == topo.he_from[first_of_pair + 1]).sum()
    )

    # holes: connected sets of boundary edges
    bedges = topo.edges[topo.edge_count == 1]
    if n_boundary:
        g = sp.coo_matrix((np.ones(n_boundary, dtype=np.int8), (bedges[:, 0], bedges[:, 1])),
                          shape=(n, n)).tocsr()
        _, blab = connected_components(g, directed=False)
        n_holes = int(np.unique(blab[bedges[:, 0]]).size)
    else:
        n_holes = 0

    n_comp, face_label = face_components(f, n)
    sizes = np.sort(np.bincount(face_label, minlength=n_comp))[::-1] if n_comp else np.zeros(0)

    # closed parts: no boundary or non-manifold edge
    open_he = topo.edge_count[topo.he_edge] != 2
    open_comp = np.zeros(n_comp, dtype=bool)
    open_comp[face_label[topo.he_face[open_he]]] = True
    comp_vol = np.bincount(face_label, weights=np.nan_to_num(vols), minlength=n_comp)
    closed = ~open_comp
    n_closed = int(closed.sum())
    n_inverted = int((closed & (comp_vol < 0)).sum())
    outward = bool(n_inverted == 0 and (comp_vol[closed] > 0).all()) if n_closed else None

    watertight = bool(m > 0 and n_boundary == 0 and n_nm_edges == 0)
    oriented = n_inconsistent == 0
    n_nm_vertices = _nonmanifold_vertices(f, topo, n) if m else 0
    n_ref = int(referenced.sum())
    euler = n_ref - n_edges + m
    genus = None
    # Euler's formula needs a closed 2-manifold, not a consistent orientation (as pymeshlab)
    if watertight and n_nm_vertices == 0 and not repeated.any():
        twice = 2 * n_comp - euler
        genus = twice // 2 if twice % 2 == 0 else None
    signed_volume = float(np.nansum(vols))
    volume = signed_volume if (watertight and oriented) else None

    return ValidationReport(
        n_vertices=n,
        n_faces=m,
        n_edges=n_edges,
        n_components=n_comp,
        component_sizes=tuple(int(s) for s in sizes),
        n_boundary_edges=n_boundary,
        n_holes=n_holes,
        n_nonmanifold_edges=n_nm_edges,
        n_nonmanifold_vertices=n_nm_vertices,
        n_degenerate_faces=n_degenerate,
        n_duplicate_faces=n_dup_faces,
        n_duplicate_vertices=n_dup_vertices,
        n_weldable_vertices=n_weldable,
        n_unreferenced_vertices=n_unref,
        n_nonfinite_vertices=n_nonfinite,
        bbox_min=(float(lo[0]), float(lo[1]), float(lo[2])),
        bbox_max=(float(hi[0]), float(hi[1]), float(hi[2])),
        bbox_diagonal=diag,
        watertight=watertight,
        consistently_oriented=oriented,
        n_inconsistent_edges=n_inconsistent,
        n_closed_components=n_closed,
        n_inverted_components=n_inverted,
        outward=outward,
        signed_volume=signed_volume,
        volume=volume,
        surface_area=float(np.nansum(areas)),
        genus=genus,
        euler_characteristic=int(euler),
    )
