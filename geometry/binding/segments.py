"""The bone segments a mesh binds to, and which of them a point of the surface sees.

Shared by both binding methods (:mod:`geometry.binding.domain`, :mod:`geometry.binding.heat`):
a rig's bindable joints and their segments (:func:`rig_bones`), each point's nearest segments
(:func:`nearest_bones`) and the visibility test (:func:`visible`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from geometry.errors import GeometryError
from geometry.rig import Rig
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

#: Another limb's bone within this factor of a candidate's distance makes the visibility
#: test sample the segment (see visible).
CLEAR_RATIO = 2.5
#: The normal :func:`visible` reads as "none" (a vertex without faces with area has no side
#: to see a bone from): its normal test passes, and a sample nearest it counts as inside
NO_NORMAL = (0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class Bones:
    """The bone segments of a rig that carry skin weight.

    Attributes
    ----------
    start, end : (S, 3) float64
    joint : (S,) int64
        Joint that moves each segment (its weight column).
    """

    start: FloatArray
    end: FloatArray
    joint: IntArray

    @property
    def n(self) -> int:
        return int(self.joint.size)


def bindable_joints(rig: Rig) -> BoolArray:
    """Joints that carry weight by default: those with a child at a non-zero distance."""
    pos = rig.positions
    scale = max(float(np.ptp(pos, axis=0).max(initial=0.0)), 1e-300)
    out = np.zeros(rig.n_joints, dtype=bool)
    has_parent = rig.parents >= 0
    child = np.flatnonzero(has_parent)
    seg = np.linalg.norm(pos[child] - pos[rig.parents[child]], axis=1)
    out[rig.parents[child][seg > 1e-9 * scale]] = True
    return out


def rig_bones(rig: Rig, bindable: BoolArray | None = None) -> Bones:
    """Bone segments of the bindable joints.

    A bindable joint with children gets one segment per child at a non-zero distance; a bindable
    joint without (a leaf, or only coincident children) gets a short segment continuing its
    parent's bone by a quarter of its length (a point segment for a lone root).
    """
    mask = bindable_joints(rig) if bindable is None else np.asarray(bindable, dtype=bool)
    if mask.shape != (rig.n_joints,):
        raise GeometryError(f"bindable mask has shape {mask.shape} for {rig.n_joints} joints")
    pos = rig.positions
    scale = max(float(np.ptp(pos, axis=0).max(initial=0.0)), 1e-300)
    starts, ends, joints = [], [], []
    has_seg = np.zeros(rig.n_joints, dtype=bool)
    for c in np.flatnonzero(rig.parents >= 0):
        j = int(rig.parents[c])
        if mask[j] and np.linalg.norm(pos[c] - pos[j]) > 1e-9 * scale:
            starts.append(pos[j])
            ends.append(pos[c])
            joints.append(j)
            has_seg[j] = True
    for j in np.flatnonzero(mask & ~has_seg):
        p = int(rig.parents[j])
        ext = 0.25 * (pos[j] - pos[p]) if p >= 0 else np.zeros(3)
        starts.append(pos[j])
        ends.append(pos[j] + ext)
        joints.append(int(j))
    if not joints:
        raise GeometryError(
            "the rig has no bones to bind to; extract a skeleton (Rig > Extract Skeleton) first"
        )
    return Bones(np.array(starts), np.array(ends), np.array(joints, dtype=np.int64))


def report(progress: ProgressFn | None, fraction: float, message: str) -> None:
    if progress is not None:
        progress(float(fraction), message)


def closest_on_segments(p: FloatArray, bones: Bones) -> tuple[FloatArray, FloatArray]:
    """Distance ``(n, S)`` and parameter ``(n, S)`` of the closest point of each bone."""
    a = bones.start
    ab = bones.end - bones.start
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(((p @ ab.T) - np.einsum("ij,ij->i", a, ab)[None, :]) / ab2[None, :], 0.0, 1.0)
    d2 = np.zeros(t.shape)
    for c in range(3):
        d2 += (p[:, c, None] - (a[None, :, c] + t * ab[None, :, c])) ** 2
    return np.sqrt(d2), t


def nearest_bones(p: FloatArray, bones: Bones, k: int) -> tuple[IntArray, FloatArray, FloatArray]:
    """The ``k`` nearest bones of each point: indices, distances, parameters ``(n, k)``.

    Candidates come from a k-d tree over samples of the bones (the bones owning the nearest
    few samples); distances to the candidates are exact.  Checking all bones per point costs
    ``n * S`` and was the slowest step at 100k vertices.  A row with fewer distinct candidates
    than ``k`` repeats its nearest bone.
    """
    n = p.shape[0]
    k = min(k, bones.n)
    # Samples spaced evenly over all bones (2 to 16 per bone), so a long bone near the point
    # does not crowd every other bone out of the nearest samples.
    length = np.linalg.norm(bones.end - bones.start, axis=1)
    spacing = max(float(length.sum()) / (6.0 * bones.n), 1e-300)
    per = np.clip(np.ceil(length / spacing).astype(np.int64) + 1, 2, 16)
    owner = np.repeat(np.arange(bones.n), per)
    ts = np.concatenate([np.linspace(0.0, 1.0, c) for c in per])
    samples = bones.start[owner] + ts[:, None] * (bones.end - bones.start)[owner]
    n_query = min(owner.size, max(3 * k, 12))
    _, near = cKDTree(samples).query(p, k=n_query, workers=-1)
    cand = owner[np.asarray(near).reshape(n, n_query)]
    cand.sort(axis=1)
    a = bones.start[cand]
    ab = bones.end[cand] - a
    ab2 = np.maximum(np.einsum("nkc,nkc->nk", ab, ab), 1e-300)
    t = np.clip(np.einsum("nkc,nkc->nk", p[:, None, :] - a, ab) / ab2, 0.0, 1.0)
    d = np.linalg.norm(p[:, None, :] - (a + t[..., None] * ab), axis=2)
    # Each bone once per row: duplicates (sorted, so adjacent) are pushed to the end.
    dup = np.zeros(cand.shape, dtype=bool)
    dup[:, 1:] = cand[:, 1:] == cand[:, :-1]
    d_rank = np.where(dup, np.inf, d)
    order = np.argsort(d_rank, axis=1, kind="stable")[:, :k]
    idx = np.take_along_axis(cand, order, axis=1)
    dist = np.take_along_axis(d, order, axis=1)
    par = np.take_along_axis(t, order, axis=1)
    # Rows with fewer distinct candidates than k repeat their nearest bone.
    short = np.take_along_axis(dup, order, axis=1)
    if np.any(short):
        idx = np.where(short, idx[:, :1], idx)
        dist = np.where(short, dist[:, :1], dist)
        par = np.where(short, par[:, :1], par)
    return idx, dist, par


def visible(
    p: FloatArray,
    normal: FloatArray,
    q: FloatArray,
    tree: cKDTree,
    surf: FloatArray,
    surf_normal: FloatArray,
    clear: BoolArray | None = None,
) -> BoolArray:
    """Whether each point ``p`` sees its bone point ``q`` from inside the surface.

    The bone must lie behind the surface (``(p - q) . n > 0``) and the samples of the segment
    ``p -> q`` must be inside: each sample's nearest surface vertex must face away from it.  A
    ray-mesh intersection would be exact; this local test needs only one k-d tree query per
    sample and catches the cases that matter for binding (a bone seen through the gap between
    two limbs).  Points marked ``clear`` (their bone is much nearer than any other) get the
    normal test only: a bone seen across a gap between limbs lies in front of the surface,
    which the normal test already rejects, and the sample test was most of the binding time.
    """
    d = p - q
    ok = np.einsum("ij,ij->i", d, normal) > -1e-12 * np.linalg.norm(d, axis=1)
    ok |= np.linalg.norm(normal, axis=1) == 0
    test = ok if clear is None else ok & ~clear
    for frac in (0.25, 0.5, 0.75):
        idx = np.flatnonzero(test)
        if idx.size == 0:
            break
        s = p[idx] + frac * (q[idx] - p[idx])
        _, near = tree.query(s, workers=-1)
        inside = np.einsum("ij,ij->i", s - surf[near], surf_normal[near]) <= 0
        ok[idx[~inside]] = False
        test[idx[~inside]] = False
    return ok


def clear_nearest(cand: IntArray, dist: FloatArray, k: int, touching: BoolArray) -> BoolArray:
    """Rows whose ``k``-th candidate bone has no rival (see :func:`visible`).

    A rival is another candidate within ``CLEAR_RATIO`` times the distance of the ``k``-th that
    does not touch it: bones meeting at a joint are seen alike, so only a bone of another limb
    makes the inside-sample test worth its cost.
    """
    if dist.shape[1] < 2:
        return np.ones(dist.shape[0], dtype=bool)
    others = np.delete(np.arange(dist.shape[1]), k)
    near = dist[:, others] <= CLEAR_RATIO * dist[:, k : k + 1]
    rival = near & ~touching[cand[:, k : k + 1], cand[:, others]]
    return ~np.any(rival, axis=1)


def bones_touching(bones: Bones) -> BoolArray:
    """``(S, S)`` whether two bones share an end point (or are the same bone)."""
    ends = np.concatenate([bones.start, bones.end])
    scale = max(float(np.ptp(ends, axis=0).max(initial=0.0)), 1e-300)
    tol = 1e-9 * scale
    out = np.eye(bones.n, dtype=bool)
    for a in (bones.start, bones.end):
        for b in (bones.start, bones.end):
            out |= np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2) <= tol
    return out
