"""Editing a skeleton: move, delete, merge, split, re-root.  Each returns a new :class:`Skeleton`.

These are the adjustments the paper's system lets the user make after automatic extraction;
they are cheap (no mesh work) so a GUI can call them on every edit and keep the old value for
undo.  Node kinds are recomputed from the degrees after a change of topology (degree 1 -> end,
more than 2 -> joint, 2 -> connection; only a node made by :func:`split_linkage` keeps the kind
asked for), and the vertex correspondence is carried over.

References
----------
Chen, Wu, Lin, Su (2009), section III-A (user adjustment of the extracted skeleton).
"""

from __future__ import annotations

import numpy as np

from geometry.errors import GeometryError
from geometry.polyline import cumulative_length
from geometry.skeleton.graph import Linkage, NodeKind, Skeleton
from geometry.types import FloatArray, IntArray


def _check_node(sk: Skeleton, i: int) -> int:
    if not 0 <= int(i) < sk.n_nodes:
        raise GeometryError(f"node {i} does not exist (the skeleton has {sk.n_nodes})")
    return int(i)


def _check_link(sk: Skeleton, li: int) -> int:
    if not 0 <= int(li) < len(sk.linkages):
        raise GeometryError(f"linkage {li} does not exist (the skeleton has {len(sk.linkages)})")
    return int(li)


def _kinds_from_degree(n: int, links: tuple[Linkage, ...], old: IntArray) -> IntArray:
    deg = np.zeros(n, dtype=np.int64)
    for lk in links:
        deg[lk.start] += 1
        deg[lk.end] += 1
    kinds = old.copy()
    kinds[deg == 1] = NodeKind.END
    kinds[deg > 2] = NodeKind.JOINT
    # a node of degree 2 is a connection point (a joint is where more than two links meet)
    kinds[deg == 2] = NodeKind.CONNECTION
    return kinds


def _arc(points: FloatArray) -> FloatArray:
    s = cumulative_length(points)
    return s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, points.shape[0])


def _rebuild(
    sk: Skeleton,
    nodes: FloatArray,
    links: list[Linkage],
    root: int,
    link_map: IntArray,
    vparam: FloatArray | None = None,
    keep_kinds: IntArray | None = None,
) -> Skeleton:
    """New skeleton; ``link_map[old linkage] -> new linkage or -1``; drops isolated nodes."""
    n = nodes.shape[0]
    used = np.zeros(n, dtype=bool)
    for lk in links:
        used[[lk.start, lk.end]] = True
    if not used.any():
        raise GeometryError("the edit would leave the skeleton without any linkage")
    new_index = np.cumsum(used) - 1
    old_kinds = keep_kinds if keep_kinds is not None else sk.kinds
    if not used[root]:
        # the root went away: the nearest remaining node takes its place
        cand = np.flatnonzero(used)
        root = int(cand[np.argmin(np.linalg.norm(nodes[cand] - nodes[root], axis=1))])
    new_links = tuple(
        Linkage(int(new_index[lk.start]), int(new_index[lk.end]), lk.points) for lk in links
    )
    kinds = _kinds_from_degree(int(used.sum()), new_links, np.asarray(old_kinds)[used])
    vl = sk.vertex_linkage
    vp = sk.vertex_param if vparam is None else vparam
    if vl.size:
        vl = np.where(vl >= 0, link_map[np.maximum(vl, 0)], -1)
    return Skeleton(nodes[used], kinds, new_links, int(new_index[root]), vl, vp, sk.notes)


def move_node(skeleton: Skeleton, node: int, position: FloatArray) -> Skeleton:
    """Move a node; its linkages bend along, each point shifted in proportion to its arc
    distance from the other end."""
    i = _check_node(skeleton, node)
    p = np.asarray(position, dtype=np.float64).reshape(3)
    delta = p - skeleton.nodes[i]
    nodes = skeleton.nodes.copy()
    nodes[i] = p
    links = []
    for lk in skeleton.linkages:
        pts = lk.points.copy()
        s = _arc(pts)
        if lk.start == i:
            pts += (1.0 - s)[:, None] * delta
        if lk.end == i:
            pts += s[:, None] * delta
        links.append(Linkage(lk.start, lk.end, pts))
    return Skeleton(
        nodes,
        skeleton.kinds,
        tuple(links),
        skeleton.root,
        skeleton.vertex_linkage,
        skeleton.vertex_param,
        skeleton.notes,
    )


def delete_linkage(skeleton: Skeleton, linkage: int) -> Skeleton:
    """Remove one linkage (nodes left without linkages go too).  Its vertices get ``-1``."""
    li = _check_link(skeleton, linkage)
    links = [lk for j, lk in enumerate(skeleton.linkages) if j != li]
    link_map = np.arange(len(skeleton.linkages)) - (np.arange(len(skeleton.linkages)) > li)
    link_map[li] = -1
    return _rebuild(skeleton, skeleton.nodes, links, skeleton.root, link_map)


def _join(a: Linkage, b: Linkage, node: int) -> tuple[Linkage, bool, bool]:
    """Join two linkages meeting at ``node``; returns it and whether each was reversed."""
    pa = a.points if a.end == node else a.points[::-1]
    pb = b.points if b.start == node else b.points[::-1]
    start = a.start if a.end == node else a.end
    end = b.end if b.start == node else b.start
    return Linkage(start, end, np.concatenate([pa, pb[1:]])), a.end != node, b.start != node


def delete_node(skeleton: Skeleton, node: int) -> Skeleton:
    """Remove a node.  A node on a chain (two linkages) dissolves: its linkages are joined.
    Otherwise the node and all its linkages are removed."""
    i = _check_node(skeleton, node)
    inc = [j for j, lk in enumerate(skeleton.linkages) if i in (lk.start, lk.end)]
    n_links = len(skeleton.linkages)
    if len(inc) == 2 and all(skeleton.linkages[j].start != skeleton.linkages[j].end for j in inc):
        a, b = (skeleton.linkages[j] for j in inc)
        joined, rev_a, rev_b = _join(a, b, i)
        la, lb = a.length, b.length
        total = max(la + lb, 1e-300)
        keep = [j for j in range(n_links) if j not in inc]
        links = [skeleton.linkages[j] for j in keep] + [joined]
        link_map = np.full(n_links, -1)
        link_map[keep] = np.arange(len(keep))
        link_map[inc] = len(keep)
        vp = skeleton.vertex_param.copy()
        vl = skeleton.vertex_linkage
        if vl.size:
            ma, mb = vl == inc[0], vl == inc[1]
            ta = np.where(rev_a, 1.0 - vp[ma], vp[ma])
            tb = np.where(rev_b, 1.0 - vp[mb], vp[mb])
            vp[ma] = ta * la / total
            vp[mb] = (la + tb * lb) / total
        root = skeleton.root
        if root == i:
            root = joined.start
        return _rebuild(skeleton, skeleton.nodes, links, root, link_map, vp)
    keep = [j for j in range(n_links) if j not in inc]
    link_map = np.full(n_links, -1)
    link_map[keep] = np.arange(len(keep))
    return _rebuild(
        skeleton, skeleton.nodes, [skeleton.linkages[j] for j in keep], skeleton.root, link_map
    )


def merge_nodes(skeleton: Skeleton, keep: int, other: int) -> Skeleton:
    """Merge node ``other`` into ``keep`` (placed at their midpoint).  Linkages between the
    two are removed; the others are re-attached, their end points moved to the new place."""
    a, b = _check_node(skeleton, keep), _check_node(skeleton, other)
    if a == b:
        raise GeometryError("cannot merge a node with itself")
    mid = 0.5 * (skeleton.nodes[a] + skeleton.nodes[b])
    moved = move_node(move_node(skeleton, a, mid), b, mid)
    n_links = len(skeleton.linkages)
    links, keep_idx = [], []
    for j, lk in enumerate(moved.linkages):
        if {lk.start, lk.end} == {a, b}:
            continue
        s = a if lk.start == b else lk.start
        e = a if lk.end == b else lk.end
        links.append(Linkage(s, e, lk.points))
        keep_idx.append(j)
    link_map = np.full(n_links, -1)
    link_map[keep_idx] = np.arange(len(keep_idx))
    root = a if skeleton.root == b else skeleton.root
    return _rebuild(moved, moved.nodes, links, root, link_map)


def split_linkage(
    skeleton: Skeleton, linkage: int, param: float = 0.5, *, kind: NodeKind = NodeKind.JOINT
) -> Skeleton:
    """Split a linkage at arc fraction ``param`` with a new node (of ``kind``, default a joint
    the user can attach to; a degree-2 node keeps the kind it is given)."""
    li = _check_link(skeleton, linkage)
    if not 0.0 < param < 1.0:
        raise GeometryError("a linkage is split at a fraction strictly between 0 and 1")
    lk = skeleton.linkages[li]
    s = _arc(lk.points)
    j = int(np.searchsorted(s, param))
    t = (param - s[j - 1]) / max(s[j] - s[j - 1], 1e-300)
    p = lk.points[j - 1] + t * (lk.points[j] - lk.points[j - 1])
    first = np.concatenate([lk.points[:j], p[None]])
    second = np.concatenate([p[None], lk.points[j:]])
    nodes = np.concatenate([skeleton.nodes, p[None]])
    new = nodes.shape[0] - 1
    links = list(skeleton.linkages)
    links[li] = Linkage(lk.start, new, first)
    links.append(Linkage(new, lk.end, second))
    n_links = len(skeleton.linkages)
    vp = skeleton.vertex_param.copy()
    vl = skeleton.vertex_linkage.copy()
    if vl.size:
        m = vl == li
        after = m & (vp > param)
        vp[m & ~after] = vp[m & ~after] / param
        vp[after] = (vp[after] - param) / (1.0 - param)
        vl[after] = n_links
    kinds = np.concatenate([skeleton.kinds, [int(kind)]])
    out = Skeleton(nodes, kinds, tuple(links), skeleton.root, vl, np.clip(vp, 0, 1), skeleton.notes)
    # recompute kinds of the old nodes only (the new one keeps the requested kind)
    k2 = _kinds_from_degree(out.n_nodes, out.linkages, out.kinds)
    k2[new] = int(kind)
    return Skeleton(out.nodes, k2, out.linkages, out.root, vl, out.vertex_param, out.notes)


def set_root(skeleton: Skeleton, node: int) -> Skeleton:
    """The same skeleton rooted at another node."""
    return skeleton.with_root(_check_node(skeleton, node))
