"""The level-set (Reeb) graph of a geodesic distance and the trees made from it: candidate
components, persistence pruning of end points, the multi-source tree, joint merging (steps 4 and
5 of :mod:`.extract`).

References
----------
Chen, Wu, Lin, Su (2009), section III-A; Lazarus & Verroust (1999) "Level set diagrams of
polyhedral objects"; Edelsbrunner, Letscher, Zomorodian (2002) topological persistence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from geometry.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True)
class Reeb:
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


def reeb_graph(
    f: FloatArray,
    v: FloatArray,
    area: FloatArray,
    graph: sp.csr_array,
    body_idx: IntArray,
    band: float,
) -> Reeb:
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
    return Reeb(node_of, k, cen, wsum, fnode, fmax, nband, uk // k, uk % k, counts)


def single_source_tree(rb: Reeb) -> IntArray:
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


def multi_source_tree(
    rb: Reeb, end_comps: IntArray, root: int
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


@dataclass(frozen=True)
class Branch:
    """A leaf branch of a component tree: from its leaf down to where it joins the rest."""

    leaf: int  # the leaf component (the branch's tip)
    saddle: int  # the first ancestor with two or more alive children
    persistence: float  # the tip's distance minus the saddle's
    path: list[int]  # components from the leaf to the one just above the saddle


def leaf_branches(
    parent: IntArray, alive: BoolArray, fmax: FloatArray, fnode: FloatArray, root: int
) -> list[Branch]:
    """The alive tree's leaf branches, each walked up to its saddle; the trunk from the source
    (a leaf whose walk reaches the root without a fork) is not one."""
    k = parent.shape[0]
    n_child_alive = np.zeros(k, dtype=np.int64)
    np.add.at(n_child_alive, parent[alive & (parent >= 0)], 1)
    leaves = np.flatnonzero(alive & (n_child_alive == 0))
    out = []
    for leaf in leaves[leaves != root]:
        path = [int(leaf)]
        a = int(parent[leaf])
        while a >= 0 and a != root and n_child_alive[a] < 2:
            path.append(a)
            a = int(parent[a])
        if a < 0 or (a == root and n_child_alive[a] < 2):
            continue
        out.append(Branch(int(leaf), a, float(fmax[leaf] - fnode[a]), path))
    return out


def prune(
    parent: IntArray,
    fmax: FloatArray,
    fnode: FloatArray,
    root: int,
    tau: float,
    protect: BoolArray | None = None,
) -> tuple[IntArray, BoolArray]:
    """Persistence watershed on the component tree.

    Returns ``rep`` (each component -> the surviving component its vertices now belong to) and
    the ``alive`` mask.  A leaf branch whose persistence (its tip's distance minus its saddle's)
    is below ``tau`` merges into the saddle; among siblings all below ``tau`` the longest stays.
    Branches whose leaf is in ``protect`` stay whatever their persistence.
    """
    k = parent.shape[0]
    alive = np.ones(k, dtype=bool)
    rep = np.arange(k)
    kept = np.zeros(k, dtype=bool) if protect is None else protect
    while True:
        n_child_alive = np.zeros(k, dtype=np.int64)
        np.add.at(n_child_alive, parent[alive & (parent >= 0)], 1)
        branches: dict[int, list[Branch]] = {}
        for br in leaf_branches(parent, alive, fmax, fnode, root):
            branches.setdefault(br.saddle, []).append(br)
        changed = False
        for a, lst in branches.items():
            short = [br for br in lst if br.persistence < tau and not kept[br.leaf]]
            if not short:
                continue
            if len(short) == n_child_alive[a]:
                short.sort(key=lambda br: br.persistence)
                short = short[:-1]  # the longest of the siblings continues the limb
            for br in short:
                alive[br.path] = False
                rep[br.path] = a
                changed = True
        if not changed:
            break
    # resolve chains of representatives
    for _ in range(64):
        nxt = rep[rep]
        if np.array_equal(nxt, rep):
            break
        rep = nxt
    return rep, alive


def merge_close_joints(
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


@dataclass(frozen=True)
class Mirror:
    """A mirror plane of the body, perpendicular to a coordinate axis."""

    axis: int  # the side axis (0, 1 or 2)
    offset: float  # the plane's coordinate on it
    error: float  # mean distance from the mirrored samples to the samples, over the diagonal

    def reflect(self, points: FloatArray) -> FloatArray:
        q = np.array(points, dtype=np.float64, copy=True)
        q[..., self.axis] = 2.0 * self.offset - q[..., self.axis]
        return q


def mirror_plane(points: FloatArray, diag: float) -> Mirror:
    """The coordinate plane through the centroid that mirrors ``points`` best (characters are
    modelled left-right symmetric about a coordinate plane, see :mod:`geometry.orientation`)."""
    from geometry.orientation import _symmetry

    err = _symmetry(points, diag)
    axis = int(np.argmin(err))
    return Mirror(axis, float(points[:, axis].mean()), float(err[axis]))


def select_limbs(
    branches: list[Branch],
    tip: FloatArray,
    radius: FloatArray,
    tau: float,
    floor: float,
    mirror: Mirror | None,
    diag: float,
    elongation: float = 2.0,
) -> BoolArray:
    """Which leaf branches are limbs, decided per branch rather than by one threshold.

    A branch at least ``tau`` persistent is a limb, as before.  A shorter one is a limb when the
    body's mirror explains it: it has a mirror partner and the two together are at least
    ``3.2 floor`` persistent, each at least ``floor`` (ears, fins: both are kept), or it lies
    on the mirror plane, is at least ``2 floor`` persistent and long against its own
    thickness, its persistence at least ``elongation`` times the cross-section radius where
    it leaves the body (a snout, a dorsal fin, a tail fluke; a dome-shaped bump is about as
    tall as it is wide).  The mirror partner of a limb is kept down to ``floor``,
    so mirrored limbs are kept both or neither.  A short branch whose tip has another
    candidate's nearer than 2.5 times its length (fingers, toes side by side) is not kept
    this way.  Without a mirror (an asymmetric body) only ``tau`` counts.

    Parameters
    ----------
    branches : list of Branch
        Candidate leaf branches (of a watershed at ``floor``).
    tip : (k, 3) float array
        Position of each component (its centroid); a branch is placed by its leaf's.
    radius : (k,) float array
        Cross-section radius of each component.
    tau, floor : float
        Persistence of a limb by itself, and the least persistence considered (absolute).
    mirror : Mirror or None
    diag : float
        The mesh's bounding-box diagonal (tolerances are fractions of it).
    elongation : float

    Returns
    -------
    (len(branches),) bool array
    """
    n = len(branches)
    pers = np.array([b.persistence for b in branches])
    keep = pers >= tau
    if mirror is None or n == 0:
        return keep
    pos = tip[[b.leaf for b in branches]]
    side = np.abs(pos[:, mirror.axis] - mirror.offset)
    on_plane = side <= 0.02 * diag
    base = np.array([radius[b.path[-1]] for b in branches])
    d, partner = cKDTree(pos).query(mirror.reflect(pos), k=2)
    # the nearest mirrored tip that is another branch, within a few limb widths
    mate = np.where(partner[:, 0] == np.arange(n), partner[:, 1], partner[:, 0])
    dist = np.where(partner[:, 0] == np.arange(n), d[:, 1], d[:, 0])
    paired = (dist <= np.maximum(0.04 * diag, 2.0 * base)) & ~on_plane
    mutual = paired & paired[mate] & (mate[mate] == np.arange(n))
    # a pair stands on both its branches: each at least ``floor``, together as two of 1.6 floor
    # (a pair of eyes or a pair of wrinkles stays below that)
    pair_ok = mutual & (pers >= floor) & (pers[mate] >= floor) & (pers + pers[mate] >= 3.2 * floor)
    elongated = on_plane & (pers >= 2.0 * floor) & (pers >= elongation * base)
    # fingers and toes: short branches side by side, another tip nearer than 2.5 times the
    # branch's length; the hand or foot is the limb, the watershed keeps its longest branch
    near = cKDTree(pos).query(pos, k=2)[0][:, 1] if n > 1 else np.full(n, np.inf)
    alone = near >= 2.5 * pers
    rescue = np.zeros(n, dtype=bool)
    rescue |= pair_ok | elongated
    # a limb's mirror partner goes with it
    lead = mutual & keep
    rescue[mate[lead]] |= pers[mate[lead]] >= floor
    return keep | (rescue & alone)
