"""Skeleton serialization (JSON-ready dicts) and conversion to a joint hierarchy (:class:`Rig`).

References
----------
Chen, Wu, Lin, Su (2009), section III-A (the skeleton graph); the RigNet text format for export
(Xu et al. 2020).
"""

from __future__ import annotations

import logging
from collections import deque
from typing import Any

import numpy as np

from geometry.errors import GeometryError
from geometry.polyline import cumulative_length, points_at
from geometry.rig import MAX_COORDINATE, Rig, frames_from_positions
from geometry.skeleton.graph import Linkage, NodeKind, Skeleton
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

FORMAT = "dualpose-skeleton"
VERSION = 1


def skeleton_to_dict(skeleton: Skeleton) -> dict[str, Any]:
    """A JSON-ready dict of a skeleton (lists of floats and ints only).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-A.
    """
    return {
        "format": FORMAT,
        "version": VERSION,
        "nodes": skeleton.nodes.tolist(),
        "kinds": [NodeKind(int(k)).name.lower() for k in skeleton.kinds],
        "root": int(skeleton.root),
        "linkages": [
            {"start": int(lk.start), "end": int(lk.end), "points": lk.points.tolist()}
            for lk in skeleton.linkages
        ],
        "vertex_linkage": skeleton.vertex_linkage.tolist(),
        "vertex_param": [round(float(x), 6) for x in skeleton.vertex_param],
        "notes": list(skeleton.notes),
    }


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _fail(msg: str) -> GeometryError:
    return GeometryError(f"not a valid skeleton file: {msg}")


def _check_header(data: Any) -> None:
    """The top level is an object of this format, in a version this program reads."""
    if not isinstance(data, dict):
        raise _fail("the top level must be an object")
    if data.get("format") != FORMAT:
        raise _fail(f"'format' must be {FORMAT!r}")
    if not isinstance(data.get("version"), int) or data["version"] > VERSION:
        raise _fail(f"unsupported version {data.get('version')!r} (this program reads {VERSION})")


def _nodes_and_kinds(data: dict[str, Any]) -> tuple[FloatArray, np.ndarray]:
    """``(k, 3)`` node positions and ``(k,)`` :class:`NodeKind` values."""
    try:
        nodes = np.asarray(data["nodes"], dtype=np.float64).reshape(-1, 3)
    except (KeyError, ValueError, TypeError):
        raise _fail("'nodes' must be a list of [x, y, z]") from None
    names = {k.name.lower(): int(k) for k in NodeKind}
    kinds_raw = data.get("kinds")
    if not isinstance(kinds_raw, list) or len(kinds_raw) != nodes.shape[0]:
        raise _fail("'kinds' must list one of end/joint/connection per node")
    try:
        kinds = np.array([names[k] if isinstance(k, str) else int(NodeKind(k)) for k in kinds_raw])
    except (KeyError, ValueError):
        raise _fail("'kinds' holds an unknown node kind") from None
    return nodes, kinds


def _linkages(data: dict[str, Any]) -> list[Linkage]:
    """The linkages: node indices and at least two points each."""
    links = []
    raw_links = data.get("linkages")
    if not isinstance(raw_links, list):
        raise _fail("'linkages' must be a list")
    for i, lk in enumerate(raw_links):
        if not isinstance(lk, dict) or not all(_is_int(lk.get(k)) for k in ("start", "end")):
            raise _fail(f"linkage {i} must be an object with node indices 'start' and 'end'")
        try:
            points = np.asarray(lk["points"], float)
        except (KeyError, TypeError, ValueError):
            points = np.zeros(0)
        if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] != 3:
            raise _fail(f"linkage {i} needs 'points': a list of at least two [x, y, z]")
        links.append(Linkage(lk["start"], lk["end"], points))
    return links


def _vertex_correspondence(data: dict[str, Any]) -> tuple[np.ndarray, FloatArray]:
    """``vertex_linkage`` and ``vertex_param`` as flat arrays (empty when absent)."""
    try:
        vl = np.asarray(data.get("vertex_linkage", []), dtype=np.int64).reshape(-1)
        vp = np.asarray(data.get("vertex_param", []), dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise _fail("'vertex_linkage'/'vertex_param' must be lists of numbers") from None
    return vl, vp


def _check_numbers(nodes: FloatArray, links: list[Linkage], vp: FloatArray) -> None:
    """Coordinates finite and within :data:`geometry.rig.MAX_COORDINATE`, params finite."""
    coords = [nodes, *(lk.points for lk in links)]
    if not all(np.all(np.isfinite(c)) for c in coords):
        raise _fail("coordinates must be finite")
    if not all(np.all(np.abs(c) <= MAX_COORDINATE) for c in coords):
        raise _fail(f"coordinates are too large (at most {MAX_COORDINATE:g})")
    if not np.all(np.isfinite(vp)):
        raise _fail("'vertex_param' must be finite numbers")


def skeleton_from_dict(data: Any) -> Skeleton:
    """Rebuild a skeleton from :func:`skeleton_to_dict` output, validating every field.

    Raises
    ------
    GeometryError
        Naming the first field that is missing or malformed.
    """
    _check_header(data)
    nodes, kinds = _nodes_and_kinds(data)
    links = _linkages(data)
    root = data.get("root")
    if not _is_int(root):
        raise _fail("'root' must be a node index")
    vl, vp = _vertex_correspondence(data)
    _check_numbers(nodes, links, vp)
    notes = data.get("notes", [])
    if not isinstance(notes, list):
        raise _fail("'notes' must be a list")
    try:
        return Skeleton(nodes, kinds, tuple(links), root, vl, vp, tuple(str(n) for n in notes))
    except GeometryError as exc:
        raise _fail(str(exc)) from None


def _chain_points(points: FloatArray, spacing: float | None) -> FloatArray:
    """Interior points of a chain chosen as joints: about one per ``spacing`` of length."""
    if spacing is None or spacing <= 0:
        return np.zeros((0, 3))
    s = cumulative_length(points)
    n_bones = int(np.ceil(s[-1] / spacing - 1e-9)) if s[-1] > 0 else 1
    if n_bones < 2:
        return np.zeros((0, 3))
    t = np.linspace(0, s[-1], n_bones + 1)[1:-1]
    return points_at(points, s, t)


def skeleton_to_rig(skeleton: Skeleton, *, joint_spacing: float | None = None) -> Rig:
    """A joint hierarchy from a skeleton, rooted at ``skeleton.root``.

    Parameters
    ----------
    skeleton : Skeleton
    joint_spacing : float, optional
        Also make joints along each linkage about this far apart (bones then follow the
        linkage's bends).  Default: a twentieth of the skeleton's bounding-box diagonal;
        ``0`` gives the nodes only.

    Returns
    -------
    Rig
        Joints ``node{i}`` at every node reachable from the root and ``link{l}_{j}`` along the
        linkages, identity rotations, no weights.  Linkages that would close a cycle are left out.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-A/IV (skeleton -> joints).
    """
    if skeleton.n_nodes == 0:
        raise GeometryError("the skeleton is empty")
    if joint_spacing is None:
        pts = np.concatenate([skeleton.nodes, *[lk.points for lk in skeleton.linkages]])
        joint_spacing = float(np.linalg.norm(pts.max(0) - pts.min(0))) / 20.0
    names: list[str] = []
    parents: list[int] = []
    pos: list[FloatArray] = []
    node_joint = {}
    adj: dict[int, list[int]] = {i: [] for i in range(skeleton.n_nodes)}
    for li, lk in enumerate(skeleton.linkages):
        adj[lk.start].append(li)
        adj[lk.end].append(li)
    root = int(skeleton.root)
    names.append(f"node{root}")
    parents.append(-1)
    pos.append(skeleton.nodes[root])
    node_joint[root] = 0
    used = set()
    queue = deque([root])
    skipped = 0
    while queue:
        a = queue.popleft()
        for li in adj[a]:
            if li in used:
                continue
            used.add(li)
            lk = skeleton.linkages[li]
            b = lk.end if lk.start == a else lk.start
            if b in node_joint:
                skipped += 1
                continue
            chain = lk.points if lk.start == a else lk.points[::-1]
            par = node_joint[a]
            for j, p in enumerate(_chain_points(chain, joint_spacing)):
                names.append(f"link{li}_{j}")
                parents.append(par)
                pos.append(p)
                par = len(names) - 1
            names.append(f"node{b}")
            parents.append(par)
            pos.append(skeleton.nodes[b])
            node_joint[b] = len(names) - 1
            queue.append(b)
    if skipped:
        logger.info("skeleton_to_rig: %d linkage(s) closing cycles left out", skipped)
    return Rig(tuple(names), np.asarray(parents), frames_from_positions(np.asarray(pos)))
