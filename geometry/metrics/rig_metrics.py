"""Quality metrics of a skeleton or rig against a ground-truth rig, plus topology and centredness.

Chamfer distances as RigNet defines them, computed after scaling so that the mesh's longest
bounding-box side is 1:

* **CD-J2J**: mean over predicted joints of the distance to the nearest GT joint, and over GT
  joints to the nearest predicted joint, averaged;
* **CD-J2B**: the same from joints to the other skeleton's bones (segments);
* **CD-B2B**: the same between points sampled along both sets of bones.

Bones are sampled as RigNet's evaluation does (``sample_bone`` in its utilities): a bone of
length ``L`` (in the normalized frame) gets ``n = round(L / 0.005)`` intervals, points at
``i L / n`` for ``i = 0 .. n`` (both ends; a bone shorter than half a step gives its start
only), and the points of all bones are pooled, so a joint shared by several bones counts once
per bone.

The prediction is scored as it is: every joint and every bone, with or without weights, so a
skeleton scores the same before and after it is bound.  On the ground-truth side only the
helpers of the artist's rig are left out when it has weights: a bone counts when its parent
joint carries weight (in the head-to-tail convention the bone from a joint to its child is the
part that joint's weight moves), and a joint counts when it carries weight or ends such a bone.
So a root on the floor and IK dummies (no weight, or children of joints without weight) go,
and the weightless tip that ends a finger, toe or fin bone stays.

The metrics block is :func:`rig_metrics`; :func:`topology_metrics` and :func:`inside_fraction`
describe a prediction alone.  Further blocks (e.g. skinning metrics) go beside them and are merged
by the caller into one report.

References
----------
Xu, Zhou, Kalogerakis, Landreth, Singh (2020), "RigNet: Neural Rigging for Articulated
Characters", section 6 (CD-J2J, CD-J2B, CD-B2B); Jacobson, Kavan, Sorkine-Hornung (2013),
generalized winding numbers.  Used to score the skeleton of Chen, Wu, Lin, Su (2009), III-A.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_array, csgraph
from scipy.spatial import cKDTree

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.picking import segment_distances
from geometry.rig import Rig
from geometry.skeleton.graph import Skeleton
from geometry.types import BoolArray, FloatArray, IntArray

logger = logging.getLogger(__name__)

#: bone sampling step of CD-B2B, in units of the normalized mesh (longest side 1).
BONE_STEP = 0.005


@dataclass(frozen=True)
class Bones:
    """Joints and bone segments of a rig or skeleton, in one coordinate frame.

    Parameters
    ----------
    joints : (J, 3) float64
    segments : (B, 2, 3) float64
        Start and end of each bone.
    edges : (B, 2) int64
        Joint indices of each bone (for topology figures); ``-1`` where a bone end is a chain
        point rather than a joint.
    """

    joints: FloatArray
    segments: FloatArray
    edges: IntArray


def bones_of(item: Rig | Skeleton, *, skip_helpers: bool = False) -> Bones:
    """Joints and bones of a :class:`Rig` (parent-child segments) or :class:`Skeleton`.

    For a skeleton the joints are its nodes and the bones the segments of its linkage chains.
    With ``skip_helpers`` and a rig that has weights, only the bones whose parent joint carries
    weight are kept, and the joints that carry weight or end one of those bones (see the
    module's notes: a floor root and IK dummies go, weightless tips stay).
    """
    if isinstance(item, Skeleton):
        segs = [np.stack([lk.points[:-1], lk.points[1:]], axis=1) for lk in item.linkages]
        seg = np.concatenate(segs) if segs else np.zeros((0, 2, 3))
        return Bones(item.nodes.copy(), seg, item.edges())
    pos = item.positions
    child = np.flatnonzero(item.parents >= 0)
    keep = np.ones(item.n_joints, dtype=bool)
    if skip_helpers and item.weights is not None:
        weighted = np.asarray(abs(item.weights).sum(axis=0)).reshape(-1) > 0
        child = child[weighted[item.parents[child]]]
        keep = weighted.copy()
        keep[child] = True
    edges = np.stack([item.parents[child], child], axis=1) if child.size else np.zeros((0, 2), int)
    new = np.cumsum(keep) - 1
    return Bones(
        pos[keep],
        np.stack([pos[edges[:, 0]], pos[edges[:, 1]]], axis=1)
        if edges.size
        else np.zeros((0, 2, 3)),
        new[edges].astype(np.int64),
    )


def _point_segment_distance(p: FloatArray, seg: FloatArray) -> FloatArray:
    """``(P,)`` distance of each point to the nearest of the segments ``(S, 2, 3)``."""
    if seg.shape[0] == 0:
        raise GeometryError("a skeleton with no bones cannot be scored")
    a, b = seg[:, 0], seg[:, 1]
    return np.array([segment_distances(q, a, b)[0].min() for q in p], dtype=np.float64)


def sample_bones(segments: FloatArray, step: float) -> FloatArray:
    """Points about every ``step`` along each segment, both ends included, as RigNet samples.

    ``round(L / step)`` equal intervals per segment of length ``L``; a segment shorter than
    half a step gives its start only.
    """
    if segments.shape[0] == 0:
        return np.zeros((0, 3))
    length = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    n = np.rint(length / step).astype(int) + 1
    seg_id = np.repeat(np.arange(segments.shape[0]), n)
    start = np.concatenate([[0], np.cumsum(n)[:-1]])
    t = (np.arange(n.sum()) - np.repeat(start, n)) / np.maximum(np.repeat(n - 1, n), 1)
    a, b = segments[seg_id, 0], segments[seg_id, 1]
    return a + t[:, None] * (b - a)


def mesh_scale(mesh: TriMesh) -> float:
    """Factor that makes the mesh's longest bounding-box side 1."""
    lo, hi = mesh.bounds
    side = float((hi - lo).max())
    if side <= 0:
        raise GeometryError("the mesh has no extent; cannot normalize the metrics")
    return 1.0 / side


def rig_metrics(pred: Rig | Skeleton, gt: Rig | Skeleton, mesh: TriMesh) -> dict[str, float]:
    """CD-J2J, CD-J2B, CD-B2B of a prediction against a ground truth, mesh longest side = 1.

    Returns
    -------
    dict
        ``cd_j2j``, ``cd_j2b``, ``cd_b2b`` (floats) and the counts ``pred_joints`` (all of
        them) and ``gt_joints`` (GT joints actually used: without the helpers).

    References
    ----------
    Xu et al. (2020), RigNet, section 6.
    """
    s = mesh_scale(mesh)
    # The prediction as it is; the ground truth without its helpers (see the module's notes).
    p = bones_of(pred)
    g = bones_of(gt, skip_helpers=True)
    if p.joints.shape[0] == 0 or g.joints.shape[0] == 0:
        raise GeometryError("both skeletons need at least one joint to be compared")
    pj, gj = p.joints * s, g.joints * s
    ps, gs = p.segments * s, g.segments * s
    j2j = 0.5 * (cKDTree(gj).query(pj)[0].mean() + cKDTree(pj).query(gj)[0].mean())
    j2b = 0.5 * (_point_segment_distance(pj, gs).mean() + _point_segment_distance(gj, ps).mean())
    pb, gb = sample_bones(ps, BONE_STEP), sample_bones(gs, BONE_STEP)
    b2b = 0.5 * (cKDTree(gb).query(pb)[0].mean() + cKDTree(pb).query(gb)[0].mean())
    return {
        "cd_j2j": float(j2j),
        "cd_j2b": float(j2b),
        "cd_b2b": float(b2b),
        "pred_joints": int(pj.shape[0]),
        "gt_joints": int(gj.shape[0]),
    }


def topology_metrics(item: Rig | Skeleton) -> dict[str, int | bool]:
    """Graph figures: ``is_tree``, ``components``, ``cycles``, ``end_points``, ``joints``.

    ``end_points`` counts nodes of degree 1, ``joints`` nodes of degree > 2; ``cycles`` is the
    cycle rank ``E - V + C``.
    """
    if isinstance(item, Skeleton):
        n, edges = item.n_nodes, item.edges()
    else:
        n = item.n_joints
        c = np.flatnonzero(item.parents >= 0)
        edges = np.stack([item.parents[c], c], axis=1) if c.size else np.zeros((0, 2), int)
    deg = np.bincount(edges.ravel(), minlength=n) if edges.size else np.zeros(n, int)
    if n:
        g = coo_array((np.ones(edges.shape[0]), (edges[:, 0], edges[:, 1])), shape=(n, n))
        n_comp = int(csgraph.connected_components(g, directed=False)[0])
    else:
        n_comp = 0
    cycles = int(edges.shape[0] - n + n_comp)
    return {
        "is_tree": bool(n_comp == 1 and cycles == 0),
        "components": n_comp,
        "cycles": cycles,
        "end_points": int(np.sum(deg == 1)),
        "joints": int(np.sum(deg > 2)),
    }


def winding_number(mesh: TriMesh, points: FloatArray) -> FloatArray:
    """Generalized winding number of the mesh at each point, ``(P,)`` (vectorized, chunked).

    Orientation-agnostic use: take ``abs``; about 1 inside a closed surface, 0 outside.
    """
    v, f = mesh.vertices, mesh.faces
    a0, b0, c0 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    out = np.zeros(points.shape[0])
    step = max(1, 1_000_000 // max(f.shape[0], 1))
    for i in range(0, points.shape[0], step):
        q = points[i : i + step, None, :]
        a, b, c = a0[None] - q, b0[None] - q, c0[None] - q
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("pfj,pfj->pf", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("pfj,pfj->pf", a, b) * lc
            + np.einsum("pfj,pfj->pf", b, c) * la
            + np.einsum("pfj,pfj->pf", c, a) * lb
        )
        out[i : i + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
    return out


def inside_fraction(
    item: Rig | Skeleton, mesh: TriMesh, *, max_samples: int = 400
) -> tuple[float, BoolArray]:
    """Fraction of points sampled along the skeleton's bones that lie inside the mesh.

    Inside = ``|winding number| > 0.5``, so inward-facing meshes count the same.  At most
    ``max_samples`` evenly spread samples are tested.

    Returns
    -------
    fraction : float
    inside : (S,) bool
        Per sample.
    """
    b = bones_of(item)
    segs = b.segments
    total = float(np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1).sum()) if segs.size else 0.0
    if total <= 0:
        pts = b.joints
    else:
        pts = sample_bones(segs, total / max_samples)
        if pts.shape[0] > max_samples:
            pts = pts[np.linspace(0, pts.shape[0] - 1, max_samples).astype(int)]
    inside = np.abs(winding_number(mesh, pts)) > 0.5
    return float(inside.mean()) if inside.size else 0.0, inside
