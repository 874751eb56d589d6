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


def prune(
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
