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
:func:`extract_skeleton` runs one function per step, each returning a small frozen record; its
parameters are a :class:`SkeletonOptions`.  The mesh preparation is in :mod:`.body`, the level
sets and trees in :mod:`.levelsets`, the chain geometry in :mod:`.chains`.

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
from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.polyline import arc_fractions, cumulative_length
from geometry.repair import RepairResult, repair_mesh
from geometry.skeleton.body import (
    REFINE_MAX_VERTICES,
    Prepared,
    check_fit,
    manifold_faces,
    prepare_body,
    vertex_areas,
)
from geometry.skeleton.chains import (
    axes_meeting_point,
    centre_chain,
    clean_chain,
    component_radius,
    connection_cuts,
    keep_inside,
    keep_inside_smooth,
    resample,
    smooth,
    thick_smooth,
)
from geometry.skeleton.graph import Linkage, NodeKind, Skeleton
from geometry.skeleton.levelsets import (
    Reeb,
    leaf_branches,
    merge_close_joints,
    mirror_plane,
    multi_source_tree,
    prune,
    reeb_graph,
    select_limbs,
    single_source_tree,
)
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

logger = logging.getLogger(__name__)

__all__ = ["REFINE_MAX_VERTICES", "STEPS", "SkeletonOptions", "extract_skeleton"]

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
class SkeletonOptions:
    """Parameters of :func:`extract_skeleton` (lengths are fractions of the bbox diagonal).

    Attributes
    ----------
    band_width : float
        Width of the geodesic level-set bands.
    end_persistence : float
        Minimum persistence of an end point (length of its limb from where it joins the rest).
        Smaller keeps more, shorter limbs.
    bridge_tol : float
        Separate parts closer than this to the body are joined to it.
    attach_tol : float
        Parts farther than ``bridge_tol`` but within this are attached to the body at their
        closest points; farther parts are ignored.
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
    end_reach : float
        How far an end point moves from its last level-set centroid towards the limb's tip
        vertex (0 = stay, 1 = on the surface).
    thickness_smoothing : float
        Width of the Gaussian smoothing of each linkage, in local inscribed radii (``0``: off).
    limb_floor : float
        Least persistence of a short limb that the body's mirror explains (see
        :func:`~geometry.skeleton.levelsets.select_limbs`): a mirrored pair (ears, fins) at
        least 1.6 times this on average, the mirror partner of a limb down to this, an
        elongated branch on the mirror plane (a snout) at least twice this.  ``0`` or above
        ``end_persistence``: the single threshold alone.  Off by default: at 0.01 the shark
        gains its fins and the camel and armadillo both ears, but the panda's score against
        its artist rig (which has no ear bones) drops from 0.0616 to 0.0745 CD-B2B
        (``tests/bench/bench_skeleton.py --limb-floor``).
    limb_elongation : float
        Persistence over cross-section radius that makes a short branch on the mirror plane a
        limb rather than a bump.
    max_mirror_error : float
        The body counts as mirror-symmetric when its mirror image lies this close to it (mean
        distance over the diagonal).
    """

    band_width: float = 0.015
    end_persistence: float = 0.04
    bridge_tol: float = 0.01
    attach_tol: float = 0.05
    bend_angle_deg: float = 30.0
    split_straight_limbs: bool = True
    joint_merge: float = 0.75
    multi_source: bool = True
    smooth_iterations: int = 20
    end_reach: float = 0.75
    thickness_smoothing: float = 2.0
    limb_floor: float = 0.0
    limb_elongation: float = 2.0
    max_mirror_error: float = 0.02


def _report(progress: ProgressFn | None, step: int, detail: str = "") -> None:
    if progress is not None:
        progress(step / len(STEPS), STEPS[step] + (f": {detail}" if detail else ""))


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


# --------------------------------------------------------------------------------------------
# Step results


@dataclass(frozen=True)
class _Repaired:
    repair: RepairResult  # the repaired mesh and its vertex map to the input
    faces: IntArray  # (F', 3) its faces on manifold edges
    notes: tuple[str, ...]


@dataclass(frozen=True)
class _Geodesics:
    source: int  # the diameter end the distance is measured from
    distance: FloatArray  # (N,) geodesic distance, inf outside the body


@dataclass(frozen=True)
class _EndPoints:
    tips: IntArray  # (E,) tip vertex of each end point, the source first
    n_extrema: int  # geodesic extrema before the watershed
    rep: IntArray  # (k,) component each pruned component is represented by
    alive: BoolArray  # (k,) component kept by the watershed


@dataclass(frozen=True)
class _Tree:
    rb: Reeb  # the level-set graph the tree is made of
    parent: IntArray  # (k,) parent component, -1 at the root
    rep: IntArray  # (k,) component each folded-away component is represented by
    alive: BoolArray  # (k,) component kept in the tree
    cen: FloatArray  # (k, 3) centroids (merged joints moved)
    radius: FloatArray  # (k,) cross-section radius
    root: int  # root component
    notes: tuple[str, ...]


@dataclass(frozen=True)
class _Topology:
    deg: IntArray  # (k,) degree of each component in the tree
    node_ids: IntArray  # (m,) components that are end points or joints
    node_index: IntArray  # (k,) component -> node, -1 for chain components
    chains: list[list[int]]  # component chains from node to node, root side first


@dataclass(frozen=True)
class _Links:
    points: list[FloatArray]  # (M_i, 3) refined points of each chain
    node_pos: FloatArray  # (m, 3) end point and joint positions
    notes: tuple[str, ...]


@dataclass(frozen=True)
class _Graph:
    nodes: FloatArray  # (n, 3) all nodes, connection points after the ends and joints
    kinds: IntArray  # (n,) NodeKind
    links: tuple[Linkage, ...]
    pieces: list[list[tuple[int, float, float]]]  # chain -> (linkage, s0, s1) arc fractions


# --------------------------------------------------------------------------------------------
# Steps


def _repair_step(mesh: TriMesh) -> _Repaired:
    """Step 1: repair, then keep the faces on manifold edges.

    The paper (Chen et al. 2009, section III-A) assumes a closed manifold mesh; real meshes are
    welded, oriented and hole-filled first (:func:`geometry.repair.repair_mesh`).
    """
    repaired = repair_mesh(mesh)
    check_fit(repaired.mesh)
    notes = [r.message for r in repaired.records]
    faces = repaired.mesh.faces
    keep = manifold_faces(faces)
    if not keep.all():
        notes.append(f"dropped {int((~keep).sum())} faces on non-manifold edges")
        faces = faces[keep]
    return _Repaired(repaired, faces, tuple(notes))


def _geodesics_step(prep: Prepared) -> _Geodesics:
    """Step 3: geodesic distance from a diameter end (a limb tip, never a saddle).

    The distance whose extrema are the paper's end points (Chen et al. 2009, section III-A),
    found by a double Dijkstra sweep over the body's edge graph.
    """
    body_idx = prep.body_idx
    d0 = csgraph.dijkstra(prep.graph, directed=False, indices=int(body_idx[0]))
    d0[~prep.in_body] = -1.0
    source = int(np.argmax(d0))
    f = csgraph.dijkstra(prep.graph, directed=False, indices=source)
    f[~prep.in_body] = np.inf
    if not np.all(np.isfinite(f[body_idx])):
        raise GeometryError("the mesh body is not connected; repair it before skeletonizing")
    return _Geodesics(source, f)


def _candidates_step(
    prep: Prepared, geo: _Geodesics, area: FloatArray, band: float
) -> tuple[Reeb, IntArray]:
    """Step 4: the candidate skeleton points, level-set components of the banded distance.

    They stand for the paper's candidate points (Chen et al. 2009, section III-A); each
    component's parent is an adjacent component one band nearer the source.

    Returns
    -------
    (Reeb, (k,) int array)
        The level-set graph and the parent of each component (-1 at the source's).
    """
    rb = reeb_graph(geo.distance, prep.vertices, area, prep.graph, prep.body_idx, band)
    parent = single_source_tree(rb)
    root_node = int(rb.node_of[geo.source])
    orphans = np.flatnonzero(parent < 0)
    orphans = orphans[orphans != root_node]
    if orphans.size:
        # Cannot happen for an exact distance field; guard against ties at band edges.
        tree = cKDTree(rb.cen)
        for o in orphans[np.argsort(rb.fnode[orphans])]:
            _, cands = tree.query(rb.cen[o], k=min(8, rb.k))
            cands = [c for c in np.atleast_1d(cands) if rb.fnode[c] < rb.fnode[o]]
            parent[o] = cands[0] if cands else root_node
    return rb, parent


def _end_points_step(
    prep: Prepared, geo: _Geodesics, rb: Reeb, parent: IntArray, opts: SkeletonOptions,
    diag: float,
) -> _EndPoints:
    """Step 5a: end points, the geodesic extrema a persistence watershed keeps.

    The paper's end points selected by a watershed with a threshold (Chen et al. 2009,
    section III-A); each kept limb's end is its farthest vertex from the source.  Branches
    shorter than the threshold are decided one by one (:func:`select_limbs`): mirrored pairs
    and elongated branches on the mirror plane stay, pairs both or neither.
    """
    k, body_idx, f = rb.k, prep.body_idx, geo.distance
    root_node = int(rb.node_of[geo.source])
    tau, floor = opts.end_persistence * diag, opts.limb_floor * diag
    protect = None
    if 0 < floor < tau:
        _, alive_lo = prune(parent, rb.fmax, rb.fnode, root_node, floor)
        cands = leaf_branches(parent, alive_lo, rb.fmax, rb.fnode, root_node)
        pts = prep.vertices[body_idx[:: max(1, body_idx.size // 20_000)]]
        mirror = mirror_plane(pts, diag)
        radius = component_radius(prep.vertices, rb.node_of, body_idx, rb.cen, k)
        keep = select_limbs(
            cands, rb.cen, radius, tau, floor,
            mirror if mirror.error <= opts.max_mirror_error else None, diag,
            opts.limb_elongation,
        )
        protect = np.zeros(k, dtype=bool)
        protect[[b.leaf for b, kp in zip(cands, keep) if kp]] = True
    rep, alive = prune(parent, rb.fmax, rb.fnode, root_node, tau, protect)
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
    tips = np.concatenate([[geo.source], tip_of[leaf_comps]]).astype(np.int64)
    return _EndPoints(tips, n_leaves_before + 1, rep, alive)


def _tree_step(
    prep: Prepared,
    geo: _Geodesics,
    rb: Reeb,
    parent: IntArray,
    ends: _EndPoints,
    area: FloatArray,
    band: float,
    opts: SkeletonOptions,
) -> _Tree:
    """Step 5b: the skeleton tree and its joint points.

    Joint points are where more than two links meet (Chen et al. 2009, section III-A).  With
    ``multi_source`` the level sets are rebuilt from the distance to the nearest end point,
    and a spanning tree cuts their cycles; joints closer than ``joint_merge`` radii merge.
    """
    tips = ends.tips
    if opts.multi_source and tips.size >= 2:
        # Second pass: distance to the nearest end point.  Every limb is swept from its own tip,
        # so its level sets are its cross-sections, and limbs meet where their fronts meet —
        # free of the tilt a single far source gives the body (a cow's legs seen from a hoof).
        f = csgraph.dijkstra(prep.graph, directed=False, indices=tips, min_only=True)
        f[~prep.in_body] = np.inf
        rb = reeb_graph(f, prep.vertices, area, prep.graph, prep.body_idx, band)
        root_node = int(rb.node_of[tips[0]])
        parent, rep, alive, n_cut = multi_source_tree(rb, rb.node_of[tips], root_node)
    else:
        root_node = int(rb.node_of[geo.source])
        rep, alive = ends.rep, ends.alive
        n_cut = int(rb.lo_u.shape[0] - (rb.k - 1))
    notes = []
    if n_cut > 0:
        notes.append(f"cut {n_cut} level-set merge(s) to make the skeleton a tree")
    radius = component_radius(prep.vertices, rb.node_of, prep.body_idx, rb.cen, rb.k)
    parent, rep, alive, cen, n_merged = merge_close_joints(
        parent, rep, alive, rb.cen, rb.wsum, radius, rb.fnode, opts.joint_merge
    )
    if n_merged:
        notes.append(f"merged {n_merged} joint(s) closer than {opts.joint_merge:g} limb radii")
    return _Tree(rb, parent, rep, alive, cen, radius, root_node, tuple(notes))


def _topology_step(tree: _Tree) -> _Topology:
    """Step 6a: the links' topology, chains of components from node to node.

    A link of the paper (Chen et al. 2009, section III-A) joins two end or joint points; here
    it is a chain of level-set components whose inner ones have degree two.

    Raises
    ------
    GeometryError
        If the tree has no chain (the shape is too small or too round).
    """
    k, parent, alive = tree.rb.k, tree.parent, tree.alive
    children: list[list[int]] = [[] for _ in range(k)]
    for c in np.flatnonzero(alive & (parent >= 0)):
        children[int(parent[c])].append(int(c))
    deg = np.array([len(children[i]) + (1 if parent[i] >= 0 else 0) for i in range(k)])
    is_node = alive & (deg != 2)
    node_ids = np.flatnonzero(is_node)
    node_index = np.full(k, -1, dtype=np.int64)
    node_index[node_ids] = np.arange(node_ids.size)
    chains: list[list[int]] = []
    stack = [tree.root]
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
    return _Topology(deg, node_ids, node_index, chains)


def _chain_params(tree: _Tree, topo: _Topology) -> tuple[IntArray, FloatArray]:
    """Chain and arc fraction of each inner chain component (``-1`` and ``0`` elsewhere)."""
    k = tree.rb.k
    comp_chain = np.full(k, -1, dtype=np.int64)
    comp_s = np.zeros(k)
    for ci, chain in enumerate(topo.chains):
        pts = tree.cen[chain]
        s = cumulative_length(pts)
        frac = s / s[-1] if s[-1] > 0 else np.linspace(0, 1, len(chain))
        inner = np.asarray(chain[1:-1], dtype=np.int64)
        comp_chain[inner] = ci
        comp_s[inner] = frac[1:-1]
    return comp_chain, comp_s


def _nodes_at_chain_ends(topo: _Topology, link_pts: list[FloatArray]) -> FloatArray:
    """Each end and joint at the mean of its chains' endpoints; the chains' ends snap to it."""
    acc = np.zeros((topo.node_ids.size, 3))
    cnt = np.zeros(topo.node_ids.size)
    for chain, pts in zip(topo.chains, link_pts):
        for nid, p in ((chain[0], pts[0]), (chain[-1], pts[-1])):
            acc[topo.node_index[nid]] += p
            cnt[topo.node_index[nid]] += 1
    node_pos = acc / np.maximum(cnt, 1)[:, None]
    for chain, pts in zip(topo.chains, link_pts):
        pts[0] = node_pos[topo.node_index[chain[0]]]
        pts[-1] = node_pos[topo.node_index[chain[-1]]]
    return node_pos


def _joints_at_axes(
    tree: _Tree, topo: _Topology, link_pts: list[FloatArray], node_pos: FloatArray, band: float
) -> None:
    """Move joints (in place) to where their limbs' axes meet, the chains' ends with them.

    A junction component's centroid leans towards the side the level sets reached first; the
    paper's joint points sit where the links meet (Chen et al. 2009, section III-A).
    """
    chains = topo.chains
    for jn in np.flatnonzero(topo.deg[topo.node_ids] >= 3):
        c = topo.node_ids[jn]
        r = max(float(tree.radius[c]), band)
        inc = [(i, ch[0] == c) for i, ch in enumerate(chains) if c in (ch[0], ch[-1])]
        new_pos = axes_meeting_point(
            node_pos[jn], [link_pts[i] if at_start else link_pts[i][::-1] for i, at_start in inc], r
        )
        delta = new_pos - node_pos[jn]
        node_pos[jn] = new_pos
        for i, at_start in inc:
            pts = link_pts[i] if at_start else link_pts[i][::-1]
            sa = cumulative_length(pts)
            fall = np.clip(1.0 - sa / (3.0 * r), 0.0, 1.0)
            if fall[-1] > 0:
                fall = 1.0 - sa / sa[-1] if sa[-1] > 0 else fall
            pts += fall[:, None] * delta  # a view of link_pts[i]: updates it in place


def _ends_to_tips(
    prep: Prepared,
    tree: _Tree,
    topo: _Topology,
    ends: _EndPoints,
    link_pts: list[FloatArray],
    node_pos: FloatArray,
    reach: float,
    spacing: float,
) -> None:
    """Extend (in place) each end point's chain ``reach`` of the way to its limb's tip.

    The last component's centroid sits about half a band inside the limb, and animation rigs
    put the end joint at the extremity, where the paper's end points are (Chen et al. 2009,
    section III-A).
    """
    end_tip = {int(tree.rb.node_of[t]): int(t) for t in ends.tips}
    for ci, chain in enumerate(topo.chains):
        for at_start in (True, False):
            c = chain[0] if at_start else chain[-1]
            if topo.deg[c] != 1 or c not in end_tip:
                continue
            pts = link_pts[ci] if not at_start else link_pts[ci][::-1]
            tip = prep.vertices[end_tip[c]]
            e = pts[-1] + reach * (tip - pts[-1])
            ext = resample(np.stack([pts[-1], e]), spacing)[1:]
            pts = np.concatenate([pts, ext])
            link_pts[ci] = pts if not at_start else pts[::-1].copy()
            node_pos[topo.node_index[c]] = e


def _links_step(
    prep: Prepared,
    tree: _Tree,
    topo: _Topology,
    ends: _EndPoints,
    opts: SkeletonOptions,
    band: float,
    diag: float,
) -> _Links:
    """Step 6b: the links' points, refined to follow the shape.

    Stands for the paper's snake (Chen et al. 2009, section III-A): a low-pass over each chain
    is its internal energy, centring in the cross-sections its external force; joints go where
    their limbs' axes meet, ends out to the tips, and points outside the surface move to the
    medial centre nearby.
    """
    v, body_idx, normals = prep.vertices, prep.body_idx, prep.normals
    spacing = 0.5 * band
    # Where level-set fronts meet, consecutive centroids can zig-zag across the body: a
    # low-pass over the resampled chain (the snake's internal energy) removes that ripple
    # and keeps bends longer than a few bands.
    link_pts = [
        smooth(resample(tree.cen[chain], spacing), opts.smooth_iterations) for chain in topo.chains
    ]
    if opts.thickness_smoothing > 0:
        surf_tree = cKDTree(v[body_idx])
        link_pts = [thick_smooth(p, surf_tree, opts.thickness_smoothing) for p in link_pts]
    # the centring needs the surface only at the chain's scale: a thinned copy is as good
    stride = max(1, body_idx.size // 20_000)
    thin = v[body_idx[::stride]]
    link_pts = [centre_chain(p, thin, band * max(1.0, np.sqrt(stride))) for p in link_pts]
    link_pts, n_moved = keep_inside_smooth(link_pts, v[body_idx], normals[body_idx], diag)
    node_pos = _nodes_at_chain_ends(topo, link_pts)
    _joints_at_axes(tree, topo, link_pts, node_pos, band)
    if opts.end_reach > 0:
        _ends_to_tips(prep, tree, topo, ends, link_pts, node_pos, opts.end_reach, spacing)
    link_pts, n_moved2 = keep_inside_smooth(link_pts, v[body_idx], normals[body_idx], diag)
    if n_moved2:
        node_pos = _nodes_at_chain_ends(topo, link_pts)
    link_pts = [clean_chain(p, spacing) for p in link_pts]
    # the cleaning's resampling can cut a thin limb's bend: put such points back inside (the
    # ends are nodes, placed already)
    cleaned, n_moved3 = keep_inside(link_pts, v[body_idx], normals[body_idx], diag)
    for old_pts, new_pts in zip(link_pts, cleaned):
        new_pts[0], new_pts[-1] = old_pts[0], old_pts[-1]
    notes = []
    if n_moved + n_moved2 + n_moved3:
        notes.append(
            f"{n_moved + n_moved2 + n_moved3} link point(s) outside the surface moved to "
            "medial centres"
        )
    return _Links(cleaned, node_pos, tuple(notes))


def _connection_points_step(
    tree: _Tree, topo: _Topology, links: _Links, opts: SkeletonOptions, diag: float
) -> _Graph:
    """Step 7: connection points at bends and along long straight limbs; the linkages.

    The paper's connection points (Chen et al. 2009, section III-A) cut each link at a bend
    sharper than ``bend_angle_deg`` and, on long straight limbs, at the narrowest cross-section
    near the middle (elbows, knees).
    """
    node_index = topo.node_index
    kinds = np.where(topo.deg[topo.node_ids] == 1, NodeKind.END, NodeKind.JOINT).astype(np.int64)
    linkages: list[Linkage] = []
    # piecewise map chain -> (linkage index, s0, s1) for correspondence
    pieces: list[list[tuple[int, float, float]]] = []
    nodes_list = [p for p in links.node_pos]
    kinds_list = [int(x) for x in kinds]
    for chain, pts in zip(topo.chains, links.points):
        cuts = connection_cuts(
            pts,
            chain,
            tree.cen,
            tree.radius,
            diag,
            np.deg2rad(opts.bend_angle_deg),
            opts.split_straight_limbs,
            NodeKind.END in (kinds_list[node_index[chain[-1]]], kinds_list[node_index[chain[0]]]),
        )
        s = cumulative_length(pts)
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
            linkages.append(Linkage(ends[j], ends[j + 1], sub))
            plist.append((len(linkages) - 1, s[bounds[j]] / total, s[bounds[j + 1]] / total))
        pieces.append(plist)
    nodes_arr = np.asarray(nodes_list, dtype=np.float64).reshape(-1, 3)
    kinds_arr = np.asarray(kinds_list, dtype=np.int64)
    return _Graph(nodes_arr, kinds_arr, tuple(linkages), pieces)


def _nearest_link(links: tuple[Linkage, ...], points: FloatArray) -> tuple[IntArray, FloatArray]:
    """The linkage and arc fraction of the linkage point nearest each of ``(P, 3)`` points."""
    samples = np.concatenate([lk.points for lk in links])
    s_link = np.concatenate([np.full(lk.points.shape[0], i) for i, lk in enumerate(links)])
    s_par = np.concatenate([arc_fractions(lk.points) for lk in links])
    _, idx = cKDTree(samples).query(points)
    return s_link[idx], s_par[idx]


def _correspondence_step(
    input_mesh: TriMesh,
    rep: _Repaired,
    prep: Prepared,
    tree: _Tree,
    topo: _Topology,
    graph: _Graph,
) -> tuple[IntArray, FloatArray]:
    """Step 8: every input vertex gets a linkage and an arc fraction along it.

    The mesh-skeleton correspondence the paper's deformation uses (Chen et al. 2009, section
    III-A): a vertex follows its level-set component's chain; vertices off the body (ignored
    parts, dropped by the repair) take the nearest linkage point.

    Returns
    -------
    ((n_input,) int array, (n_input,) float array)
        Linkage index and arc fraction (not yet clipped to [0, 1]) of each input vertex.
    """
    k, links, node_ids = tree.rb.k, graph.links, topo.node_ids
    comp_chain, comp_s = _chain_params(tree, topo)
    comp_link = np.full(k, -1, dtype=np.int64)
    comp_param = np.zeros(k)
    for ci, plist in enumerate(graph.pieces):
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
    body_idx, node_of = prep.body_idx, tree.rb.node_of
    vl_ref = np.full(prep.vertices.shape[0], -1, dtype=np.int64)
    vp_ref = np.zeros(prep.vertices.shape[0])
    vl_ref[body_idx] = comp_link[tree.rep][node_of[body_idx]]
    vp_ref[body_idx] = comp_param[tree.rep][node_of[body_idx]]
    vl = vl_ref[prep.weld]
    vp = vp_ref[prep.weld]
    missing = vl < 0
    if np.any(missing):
        vl[missing], vp[missing] = _nearest_link(links, rep.repair.mesh.vertices[missing])
    # back to the input's vertex indices (repair may weld or drop vertices)
    vmap = rep.repair.vertex_map
    vl_in = np.where(vmap >= 0, vl[np.maximum(vmap, 0)], -1)
    vp_in = np.where(vmap >= 0, vp[np.maximum(vmap, 0)], 0.0)
    if np.any(vmap < 0):
        vl_in[vmap < 0] = _nearest_link(links, input_mesh.vertices[vmap < 0])[0]
    return vl_in, vp_in


def _root(mesh: TriMesh, graph: _Graph) -> int:
    """The joint nearest the centre of mass (any node if there is no joint)."""
    com = _centre_of_mass(mesh)
    cand = np.flatnonzero(graph.kinds == NodeKind.JOINT)
    if cand.size == 0:
        cand = np.arange(graph.nodes.shape[0])
    return int(cand[np.argmin(np.linalg.norm(graph.nodes[cand] - com, axis=1))])


# --------------------------------------------------------------------------------------------


def extract_skeleton(
    mesh: TriMesh,
    options: SkeletonOptions | None = None,
    *,
    progress: ProgressFn | None = None,
    **overrides: float | bool | int,
) -> Skeleton:
    """Extract a curve skeleton (end points, joints, connection points, linkages).

    Parameters
    ----------
    mesh : TriMesh
        A closed (or nearly closed) character mesh; several parts and small holes are allowed.
    options : SkeletonOptions, optional
        The extraction's parameters (defaults: ``SkeletonOptions()``).
    progress : callable, optional
        ``progress(fraction, message)`` before each step; raise
        :class:`~geometry.errors.CancelledError` in it to cancel.
    **overrides
        Fields of :class:`SkeletonOptions` to replace in ``options``, by name
        (``extract_skeleton(mesh, end_persistence=0.02)``).

    Returns
    -------
    Skeleton
        Root = the joint nearest the centre of mass; ``vertex_linkage`` / ``vertex_param`` for
        every input vertex; ``notes`` say what was repaired, joined, ignored and pruned.

    Raises
    ------
    GeometryError
        If the mesh is empty, flat, or too small to have a skeleton.
    TypeError
        If an override is not a field of :class:`SkeletonOptions`.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-A.
    """
    opts = replace(options or SkeletonOptions(), **overrides)
    check_fit(mesh)
    _report(progress, 0)
    rep = _repair_step(mesh)
    repaired = rep.repair.mesh
    diag = repaired.bbox_diagonal
    band = opts.band_width * diag
    _report(progress, 1)
    prep = prepare_body(repaired, rep.faces, band, opts.bridge_tol, opts.attach_tol)
    _report(progress, 2)
    geo = _geodesics_step(prep)
    _report(progress, 3)
    area = vertex_areas(prep.vertices, prep.faces)
    area[area <= 0] = 1e-12 * diag * diag
    rb, parent = _candidates_step(prep, geo, area, band)
    _report(progress, 4)
    ends = _end_points_step(prep, geo, rb, parent, opts, diag)
    tree = _tree_step(prep, geo, rb, parent, ends, area, band, opts)
    _report(progress, 5)
    topo = _topology_step(tree)
    n_ends = int(np.sum(topo.deg[topo.node_ids] == 1))
    ends_note = (
        f"end points by persistence >= {opts.end_persistence:g} of the diagonal: "
        f"{n_ends} kept of {ends.n_extrema} geodesic extrema"
    )
    links = _links_step(prep, tree, topo, ends, opts, band, diag)
    _report(progress, 6)
    graph = _connection_points_step(tree, topo, links, opts, diag)
    _report(progress, 7)
    vl, vp = _correspondence_step(mesh, rep, prep, tree, topo, graph)
    root = _root(repaired, graph)
    notes = (*rep.notes, *prep.notes, *tree.notes, ends_note, *links.notes)
    logger.debug("skeleton: %d nodes, %d linkages; %s", len(graph.nodes), len(graph.links), notes)
    if progress is not None:
        progress(1.0, "done")
    return Skeleton(graph.nodes, graph.kinds, graph.links, root, vl, np.clip(vp, 0, 1), notes)
