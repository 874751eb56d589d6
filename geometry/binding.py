"""Automatic skin binding: the paper's domain-ball binding and Pinocchio's bone heat.

Both methods bind a mesh to the *bones* of a rig: the segments from a joint to each of its
children (a vertex bound to segment ``j -> c`` moves with joint ``j``).  Joints that may carry
weight are chosen by ``bindable`` (default: every joint with a bone of non-zero length); a leaf
joint marked bindable gets a short bone continuing its parent bone.

**Domain binding** (``method="domain"``), our reading of section IV-A:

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

**Bone heat** (``method="heat"``, Baran & Popović 2007): ``(K + M H) w_b = M H p_b`` per bindable
joint, with the cotangent stiffness ``K`` (intrinsically mollified so degenerate triangles keep
finite cotangents), lumped mass ``M``, ``H_ii = 1 / d_i^2`` for the nearest visible bone at
distance ``d_i`` and ``p_b`` its indicator (``c = HEAT_SHARPNESS`` = 3, sharper than Pinocchio's
1, matches the artist weights better).  The matrix is the same for all bones: one sparse LU
(``MMD_AT_PLUS_A`` ordering, symmetric mode).  By linearity, bones far apart (in the joint tree
and in limb radii) share one right-hand side, and each vertex gives a shared solution to the
group's bone nearest to it: 17 solves instead of 59 on the human GT rig, 41 instead of 119 on
scorpion_100k's extracted rig; the mean per-vertex L1 difference to one solve per bone was at
most 0.015 on those and the six GT rigs, though a few vertices where two far bones both reach
can differ more (``HEAT_GROUP_SEPARATION = 0`` solves per bone, exactly).

The LU's fill and time grow faster than the mesh and depend on its structure, so above
:data:`HEAT_DIRECT_FACES` faces the heat is solved on a copy simplified to that many faces by
:func:`geometry.simplify.simplify_with_skeleton` (the limbs kept) and each vertex takes the
barycentric blend of the weights at its closest point there: the factorized system stays
bounded whatever the mesh.  Measured by ``tests/bench/bench_heat.py`` (lucy_100k subdivided and
reduced, 46 joints) at 1M faces: 29 s and 1.1 GB (the simplification is 24 s of it), against
23 s and 1.5 GB factorizing the whole mesh (domain binding 10 s); on m2m_human_male subdivided
three times (880k faces) 37 s and 1.0 GB against 39 s and 1.6 GB, on a regular 1M-face torus
38 s and 1.1 GB against 33 s and 1.9 GB.  The mean per-vertex L1 difference to the direct solve
was 0.03 on lucy at 400k faces.
A rig may have at most :data:`MAX_JOINTS` joints (per method).

Both methods return weights that are non-negative, sum to one per vertex, and have at most
``max_influences`` entries per row (the smallest pruned, the rest renormalized).  No vertex is
left unweighted silently: a vertex with no weight takes its neighbours' (or its nearest bone's)
and the count is reported in :class:`BindResult.notes` and the log.

References
----------
Chen, Wu, Lin, Su (2009), section IV-A (domain balls, E = C_topology + λ C_geometry).
Baran, Popović (2007), "Automatic Rigging and Animation of 3D Characters", section 4 (bone heat).
Sharp, Crane (2020), "A Laplacian for Nonmanifold Triangle Meshes" (intrinsic mollification).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components, dijkstra, shortest_path
from scipy.spatial import cKDTree

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.normals import vertex_normals
from geometry.rig import Rig
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

logger = logging.getLogger(__name__)

METHODS = ("domain", "heat")

# Domain binding.  The values were set on the six GT rigs (tests/bench/bench_binding.py).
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

# Bone heat.
#: Pinocchio's c in H = c / d^2: larger gives more local (sharper) weights.
HEAT_SHARPNESS = 3.0
#: Bones solved together in one heat solve are at least this many joint-tree hops apart
#: (0: one solve per bone, exact but about three times slower).
HEAT_GROUP_SEPARATION = 6
#: ... and at least this many limb radii apart in space (bone to bone).
HEAT_GROUP_RADII = 8.0
#: Nearest bones looked at per vertex (visibility tries the first 3; the heat-group
#: attribution looks at all of them).
ATTRIBUTION_CANDIDATES = 4
#: Precision of the heat factorization and solves (float32 was not faster here).
HEAT_DTYPE = np.float64
#: Largest mesh (in faces) whose heat system is factorized directly.  The sparse LU grows
#: faster than the mesh (measured by ``tests/bench/bench_heat.py``): a larger mesh is solved on
#: a copy simplified to this many faces (:func:`geometry.simplify.simplify_with_skeleton`,
#: which keeps the limbs) and each vertex takes the weights of its closest point there.
HEAT_DIRECT_FACES = 200_000
#: Vertices projected at once onto the simplified mesh.
CARRY_CHUNK = 65_536

# Both.
#: A joint farther than this many bbox diagonals outside the mesh's box is a misplaced rig.
OUTSIDE_LIMIT = 0.25
#: Most joints a rig may have, per method.  Memory grows with the square of the joints
#: (joint-to-joint tables), measured on m2m_fox (833 vertices): domain binding 262 MB and 5 s
#: at 2007 joints; bone heat 215 MB and 10 s at 327 joints, 1.9 GB and 69 s at 967.  Animation
#: rigs have tens to a few hundred joints.
MAX_JOINTS: dict[str, int] = {"domain": 2000, "heat": 400}
#: Another limb's bone within this factor of a candidate's distance makes the visibility
#: test sample the segment (see _visible).
CLEAR_RATIO = 2.5
#: Soft threshold of the final weights, as a fraction of each vertex's largest weight.
RELATIVE_FLOOR = 0.02
#: Weights below this are dropped (weights are O(1); in the final pruning, relative to the
#: vertex's largest).
WEIGHT_FLOOR = 1e-4
#: The normal :func:`_visible` reads as "none" (a vertex without faces with area has no side
#: to see a bone from): its normal test passes, and a sample nearest it counts as inside
NO_NORMAL = (0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class BindResult:
    """Weights plus what the binding did.

    Attributes
    ----------
    weights : (n, J) scipy.sparse.csr_array
    method : str
    timings : dict of str -> float
        Seconds per step and ``"total"``; for bone heat also ``"solves"``, the number of
        right-hand sides solved.
    notes : tuple of str
        What a user should know (separate parts bound by distance, vertices filled in ...).
    filled_vertices : int
        Vertices that got no weight from the method and took their neighbours'.
    """

    weights: sp.csr_array
    method: str
    timings: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    filled_vertices: int = 0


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


# --------------------------------------------------------------------------- mesh helpers


def _report(progress: ProgressFn | None, fraction: float, message: str) -> None:
    if progress is not None:
        progress(float(fraction), message)


def _edge_lengths(v: FloatArray, f: IntArray) -> FloatArray:
    """``(m, 3)`` length of the edge opposite each corner."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return np.stack(
        [
            np.linalg.norm(b - c, axis=1),
            np.linalg.norm(c - a, axis=1),
            np.linalg.norm(a - b, axis=1),
        ],
        axis=1,
    )


def mollified_cotangents(v: FloatArray, f: IntArray) -> tuple[FloatArray, FloatArray]:
    """Cotangents of each corner and triangle areas, from intrinsically mollified edge lengths.

    Degenerate triangles (zero area, collinear or repeated vertices) get every edge lengthened by
    the smallest ``eps`` that makes all triangle inequalities hold with margin ``delta`` (Sharp &
    Crane 2020), so cotangents stay finite and the Laplacian stays positive semi-definite in
    practice.

    Returns
    -------
    cot : (m, 3) float64
    area : (m,) float64
    """
    lengths = _edge_lengths(v, f)
    mean = float(lengths.mean()) if lengths.size else 1.0
    delta = 1e-4 * max(mean, 1e-300)
    slack = lengths.sum(axis=1, keepdims=True) - 2.0 * lengths  # l_j + l_k - l_i
    eps = max(0.0, float(delta - slack.min())) if slack.size else 0.0
    lengths = lengths + eps
    l2 = lengths**2
    s = 0.5 * lengths.sum(axis=1)
    heron = s * (s - lengths[:, 0]) * (s - lengths[:, 1]) * (s - lengths[:, 2])
    area = np.sqrt(np.maximum(heron, 0.0))
    area = np.maximum(area, 1e-30 * max(mean, 1e-300) ** 2)
    # cot of the angle opposite edge i: (l_j^2 + l_k^2 - l_i^2) / (4 A).
    cot = (l2.sum(axis=1, keepdims=True) - 2.0 * l2) / (4.0 * area[:, None])
    return cot, area


def cotangent_stiffness(v: FloatArray, f: IntArray) -> tuple[sp.csc_array, FloatArray]:
    """Cotangent stiffness ``K`` (PSD, ``(n, n)`` CSC) and lumped (barycentric) vertex masses."""
    n = v.shape[0]
    cot, area = mollified_cotangents(v, f)
    i = f[:, [1, 2, 0]].ravel()
    j = f[:, [2, 0, 1]].ravel()
    w = 0.5 * cot.ravel()
    off = sp.coo_array((-w, (i, j)), shape=(n, n))
    off = off + off.T
    diag = -np.asarray(off.sum(axis=1)).ravel()
    k = (off + sp.diags_array(diag)).tocsc()
    mass = np.bincount(f.ravel(), weights=np.repeat(area / 3.0, 3), minlength=n)
    return k, mass


def vertex_adjacency(n: int, f: IntArray) -> sp.csr_array:
    """``(n, n)`` 0/1 symmetric vertex adjacency of a triangle mesh."""
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    a = sp.coo_array((np.ones(i.size), (i, j)), shape=(n, n)).tocsr()
    a = a + a.T
    a.data[:] = 1.0
    return a


def _oriented_outward(v: FloatArray, f: IntArray) -> IntArray:
    """Faces flipped when the mesh's signed volume is negative (inward-facing normals)."""
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum()
    return f[:, ::-1].copy() if vol < 0 else f


def _closest_on_segments(p: FloatArray, bones: Bones) -> tuple[FloatArray, FloatArray]:
    """Distance ``(n, S)`` and parameter ``(n, S)`` of the closest point of each bone."""
    a = bones.start
    ab = bones.end - bones.start
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(((p @ ab.T) - np.einsum("ij,ij->i", a, ab)[None, :]) / ab2[None, :], 0.0, 1.0)
    d2 = np.zeros(t.shape)
    for c in range(3):
        d2 += (p[:, c, None] - (a[None, :, c] + t * ab[None, :, c])) ** 2
    return np.sqrt(d2), t


def _nearest_bones(p: FloatArray, bones: Bones, k: int) -> tuple[IntArray, FloatArray, FloatArray]:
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


def _visible(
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


def _clear_nearest(cand: IntArray, dist: FloatArray, k: int, touching: BoolArray) -> BoolArray:
    """Rows whose ``k``-th candidate bone has no rival (see :func:`_visible`).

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


# --------------------------------------------------------------------------- validation


def _validate(mesh: TriMesh, rig: Rig | None, method: str, max_influences: int) -> None:
    if rig is None:
        raise GeometryError(
            "no skeleton to bind to: extract a skeleton (Rig > Extract Skeleton) or load a rig"
        )
    if method not in METHODS:
        raise GeometryError(f"unknown binding method {method!r}; use one of {', '.join(METHODS)}")
    if max_influences < 1:
        raise GeometryError(f"max_influences must be at least 1, got {max_influences}")
    if mesh.n_vertices == 0 or mesh.n_faces == 0:
        raise GeometryError("the mesh is empty; load a mesh before binding")
    if rig.n_joints == 0:
        raise GeometryError("the rig has no joints; extract a skeleton first")
    if rig.n_joints > MAX_JOINTS[method]:
        raise GeometryError(
            f"the rig has {rig.n_joints} joints, more than {method} binding handles "
            f"({MAX_JOINTS[method]}); use a rig with fewer joints (fewer bones per linkage)"
            + (f" or domain binding (up to {MAX_JOINTS['domain']})" if method == "heat" else "")
        )
    if not np.all(np.isfinite(rig.positions)):
        raise GeometryError("the rig has joints at non-finite positions")
    lo, hi = mesh.bounds
    diag = max(mesh.bbox_diagonal, 1e-300)
    outside = np.linalg.norm(
        np.maximum(lo - rig.positions, 0) + np.maximum(rig.positions - hi, 0), axis=1
    )
    far = outside > OUTSIDE_LIMIT * diag
    if far.mean() > 0.5 or outside.max() > 2.0 * diag:
        worst = int(np.argmax(outside))
        raise GeometryError(
            f"the skeleton is outside the mesh: {int(far.sum())} of {rig.n_joints} joints are "
            f"more than {OUTSIDE_LIMIT:g} bbox diagonals from its box (joint {rig.names[worst]!r} "
            f"is {outside[worst] / diag:.2f} diagonals away); re-extract the skeleton or check "
            "that rig and mesh use the same units and axes"
        )


# --------------------------------------------------------------------------- finishing


def _prune(w: sp.csr_array, max_influences: int) -> sp.csr_array:
    """Drop tiny and excess weights per row (keep the largest), renormalize rows to one.

    Every weight first loses ``RELATIVE_FLOOR`` times its row's largest weight (clamped at 0):
    a soft threshold, continuous in the weights, that removes the long faint tails of heat
    diffusion (a hand keeping 0.1% of the upper arm would not move rigidly) without the seams
    a hard cut leaves.
    """
    w = sp.csr_array(w).copy()
    w.sum_duplicates()
    n0 = w.shape[0]
    counts0 = np.diff(w.indptr)
    row_max = np.zeros(n0)
    if w.nnz:
        np.maximum.at(row_max, np.repeat(np.arange(n0), counts0), w.data)
    w.data = np.maximum(w.data - RELATIVE_FLOOR * np.repeat(row_max, counts0), 0.0)
    w.data[w.data < WEIGHT_FLOOR * np.repeat(row_max, counts0)] = 0.0
    w.eliminate_zeros()
    n = w.shape[0]
    counts = np.diff(w.indptr)
    rows = np.repeat(np.arange(n), counts)
    order = np.lexsort((w.indices, -w.data, rows))  # deterministic ties: lower joint first
    rank = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
    keep = order[rank < max_influences]
    out = sp.csr_array((w.data[keep], (rows[keep], w.indices[keep])), shape=w.shape)
    s = np.asarray(out.sum(axis=1)).ravel()
    out = sp.csr_array(sp.diags_array(np.where(s > 0, 1.0 / np.where(s > 0, s, 1), 0.0)) @ out)
    out.sort_indices()
    return out


def _fill_empty(
    w: sp.csr_array,
    adjacency: sp.csr_array,
    fallback: Callable[[IntArray], sp.csr_array],
) -> tuple[sp.csr_array, int]:
    """Give rows without weight their neighbours' average (repeatedly), else ``fallback``'s."""
    empty = np.asarray(w.sum(axis=1)).ravel() <= 0
    n_empty = int(empty.sum())
    if n_empty == 0:
        return w, 0
    w = sp.csr_array(w)
    for _ in range(64):
        if not np.any(empty):
            break
        grown = sp.csr_array(adjacency[np.flatnonzero(empty)] @ w)
        got = np.asarray(grown.sum(axis=1)).ravel() > 0
        if not np.any(got):
            break
        rows = np.flatnonzero(empty)[got]
        upd = sp.lil_array(w.shape)
        upd[rows] = grown[np.flatnonzero(got)]
        w = sp.csr_array(w + upd.tocsr())
        empty[rows] = False
    if np.any(empty):
        rows = np.flatnonzero(empty)
        upd = sp.lil_array(w.shape)
        upd[rows] = fallback(rows)
        w = sp.csr_array(w + upd.tocsr())
    return w, n_empty


def _euclidean_fallback(p: FloatArray, bones: Bones, n_joints: int) -> sp.csr_array:
    idx, _, _ = _nearest_bones(p, bones, 1)
    j = bones.joint[idx[:, 0]]
    rows = np.arange(p.shape[0])
    return sp.csr_array((np.ones(p.shape[0]), (rows, j)), shape=(p.shape[0], n_joints))


# --------------------------------------------------------------------------- bone heat


def _heat(
    v: FloatArray,
    f: IntArray,
    rig: Rig,
    bones: Bones,
    used: BoolArray,
    comp: IntArray,
    timings: dict[str, float],
    notes: list[str],
    progress: ProgressFn | None,
) -> sp.csr_array:
    n = v.shape[0]
    t0 = time.perf_counter()
    normals = vertex_normals(v, f, fill=NO_NORMAL)
    tree = cKDTree(v[used])
    surf, surf_n = v[used], normals[used]
    cand, dist, par = _nearest_bones(v, bones, ATTRIBUTION_CANDIDATES)
    timings["nearest bones"] = time.perf_counter() - t0
    _report(progress, 0.15, "visibility")
    t0 = time.perf_counter()
    chosen = np.full(n, -1, dtype=np.int64)
    chosen_d = np.zeros(n)
    touching = bones_touching(bones)
    todo = np.flatnonzero(used)
    for k in range(min(3, cand.shape[1])):
        if todo.size == 0:
            break
        b = cand[todo, k]
        q = bones.start[b] + par[todo, k, None] * (bones.end[b] - bones.start[b])
        clear = _clear_nearest(cand[todo], dist[todo], k, touching)
        vis = _visible(v[todo], normals[todo], q, tree, surf, surf_n, clear)
        chosen[todo[vis]] = b[vis]
        chosen_d[todo[vis]] = dist[todo[vis], k]
        todo = todo[~vis]
    # A component where no vertex sees a bone would make the system singular: give it its
    # nearest bones regardless of visibility.
    has = np.zeros(int(comp.max()) + 1, dtype=bool)
    has[comp[chosen >= 0]] = True
    blind = used & ~has[comp]
    if np.any(blind):
        chosen[blind] = cand[blind, 0]
        chosen_d[blind] = dist[blind, 0]
        notes.append(
            f"{int(np.unique(comp[blind]).size)} separate parts ({int(blind.sum())} vertices) "
            "see no bone from inside; bound to their nearest bones by distance"
        )
    timings["visibility"] = time.perf_counter() - t0
    _report(progress, 0.35, "factorizing")
    t0 = time.perf_counter()
    k_mat, mass = cotangent_stiffness(v, f)
    scale = np.median(chosen_d[chosen >= 0]) if np.any(chosen >= 0) else 1.0
    # Pinocchio's H = 1/d^2 (c = 1); the floor keeps a vertex on a bone from dominating.
    h = np.zeros(n)
    sel = chosen >= 0
    h[sel] = HEAT_SHARPNESS / np.maximum(chosen_d[sel], 1e-3 * scale) ** 2
    idx = np.flatnonzero(used)
    a = (k_mat + sp.diags_array(mass * h)).tocsc()[idx][:, idx]
    a = sp.csc_array(a, dtype=HEAT_DTYPE)
    try:
        lu = spla.splu(
            a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
    except RuntimeError as exc:
        raise GeometryError(
            f"the bone-heat system could not be factorized ({exc}); try method 'domain' or "
            "repair the mesh"
        ) from None
    timings["factorize"] = time.perf_counter() - t0
    _report(progress, 0.6, "solving")
    t0 = time.perf_counter()
    cols = np.unique(bones.joint)
    own = np.where(chosen >= 0, bones.joint[np.maximum(chosen, 0)], bones.joint[cand[:, 0]])
    groups, member = _heat_groups(rig, bones, cols, HEAT_GROUP_SEPARATION, tree)
    rhs = np.zeros((idx.size, len(groups)))
    loc = np.flatnonzero(sel[idx])
    group_of = np.full(rig.n_joints, -1)
    for g, members in enumerate(groups):
        group_of[members] = g
    rhs[loc, group_of[own[idx[loc]]]] = (mass * h)[idx[loc]]
    x = lu.solve(rhs.astype(HEAT_DTYPE)).astype(np.float64)
    if not np.all(np.isfinite(x)):
        raise GeometryError("the bone-heat solve gave non-finite weights; repair the mesh")
    timings["solve"] = time.perf_counter() - t0
    timings["solves"] = float(len(groups))
    x[x < WEIGHT_FLOOR] = 0.0
    rr, cc = np.nonzero(x)
    # A group's solution is the sum of its bones' weights (linearity); each vertex gives it to
    # the group's bone nearest in space among the vertex's nearest bones, else to the member
    # nearest in the joint tree to the vertex's own bone (then the value is faint anyway).
    vr = idx[rr]
    cand_group = group_of[bones.joint[cand[vr]]]
    match = cand_group == cc[:, None]
    first = np.argmax(match, axis=1)
    found = match[np.arange(rr.size), first]
    joint = np.where(found, bones.joint[cand[vr, first]], member[cc, own[vr]])
    # Entries whose vertex has no candidate in the group: the group's nearest bone, exactly.
    miss = np.flatnonzero(~found)
    for g in np.unique(cc[miss]):
        e = miss[cc[miss] == g]
        segs = np.flatnonzero(np.isin(bones.joint, groups[g]))
        d, _ = _closest_on_segments(
            v[vr[e]], Bones(bones.start[segs], bones.end[segs], bones.joint[segs])
        )
        joint[e] = bones.joint[segs[np.argmin(d, axis=1)]]
    return sp.csr_array((x[rr, cc], (idx[rr], joint)), shape=(n, rig.n_joints))


def _heat_groups(
    rig: Rig, bones: Bones, cols: IntArray, separation: int, tree: cKDTree
) -> tuple[list[IntArray], IntArray]:
    """Joints grouped for shared heat solves: members far apart in the tree and in space.

    One heat solve per group instead of per bone: by linearity a group's solution is the sum
    of its members' weights.  The heat of a bone fades along the surface over a few limb
    radii (``H = c / d^2`` screens it at a length of about ``d / sqrt(c)``), so members at least
    ``HEAT_GROUP_RADII`` radii apart (bone to bone, the larger radius of the two) and
    ``separation`` joint-tree hops apart barely overlap, and a vertex can tell them apart by
    which member is near it.  ``separation <= 0`` gives one group per joint (the exact
    per-bone solve).

    Returns
    -------
    groups : list of (g_k,) int64
    member : (G, J) int64
        For each group and each joint, the group's member nearest to that joint in the tree.
    """
    n = rig.n_joints
    child = np.flatnonzero(rig.parents >= 0)
    tree_graph = sp.coo_array((np.ones(child.size), (child, rig.parents[child])), shape=(n, n))
    hops = shortest_path(tree_graph, directed=False, unweighted=True)
    # Bone-to-bone distance between joints (over all their bones), from 8 samples per bone;
    # a joint's radius is the largest domain-ball radius along its bones.
    ts = np.linspace(0.0, 1.0, 8)
    pts = bones.start[:, None, :] + ts[None, :, None] * (bones.end - bones.start)[:, None, :]
    flat = pts.reshape(-1, 3)
    owner = np.repeat(bones.joint, ts.size)
    d = np.sqrt(((flat[:, None, :] - flat[None, :, :]) ** 2).sum(axis=2))
    jd = np.full((n, n), np.inf)
    np.minimum.at(jd, (owner[:, None], owner[None, :]), d)
    radius = np.zeros(n)
    np.maximum.at(radius, owner, tree.query(flat, workers=-1)[0])
    reach = HEAT_GROUP_RADII * radius
    groups: list[list[int]] = []
    for j in cols:
        for g in groups:
            far_tree = np.all(hops[j, g] >= separation)
            far_space = np.all(jd[j, g] >= np.maximum(reach[j], reach[g]))
            if separation > 0 and far_tree and far_space:
                g.append(int(j))
                break
        else:
            groups.append([int(j)])
    arrays = [np.array(g, dtype=np.int64) for g in groups]
    member = np.empty((len(arrays), n), dtype=np.int64)
    for k, g in enumerate(arrays):
        # Unreachable joints (another root's tree) get inf hops; argmin then picks the first.
        member[k] = g[np.argmin(hops[g], axis=0)]
    return arrays, member


# --------------------------------------------------------------------------- domain binding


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


def _domain(
    v: FloatArray,
    f: IntArray,
    rig: Rig,
    bones: Bones,
    used: BoolArray,
    timings: dict[str, float],
    notes: list[str],
    progress: ProgressFn | None,
) -> sp.csr_array:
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
    cand[vidx], dist[vidx], par[vidx] = _nearest_bones(v[vidx], bones, n_cand)
    r_at = _interp_radius(radii, ts, cand, par)
    timings["domain balls"] = time.perf_counter() - t0
    _report(progress, 0.2, "covering ranges")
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
        clear = _clear_nearest(cand[idx], dist[idx], k, touching)
        covered_v[idx, k] = _visible(v[idx], vnorm[idx], q, tree, v[used], vnorm[used], clear)
    corner_face = np.repeat(np.arange(m), 3 * n_cand)
    corner_bone = cand[f].reshape(-1)
    corner_cov = covered_v[f].reshape(-1)
    key = corner_face[corner_cov] * np.int64(bones.n) + corner_bone[corner_cov]
    uniq, count = np.unique(key, return_counts=True)
    seed_key = uniq[count >= 2]
    seed_face, seed_bone = seed_key // bones.n, seed_key % bones.n
    timings["covering"] = time.perf_counter() - t0
    _report(progress, 0.4, "geodesic costs")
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
        d, t = _closest_on_segments(
            cen[reach], Bones(bones.start[s : s + 1], bones.end[s : s + 1], bones.joint[s : s + 1])
        )
        r = _interp_radius(radii, ts, np.full(reach.size, s), t[:, 0])
        cost = geo[reach] + GEOMETRY_WEIGHT * np.abs(d[:, 0] - r) / r
        better = cost < best_cost[reach]
        best_cost[reach[better]] = cost[better]
        best_bone[reach[better]] = s
        _report(progress, 0.4 + 0.4 * (s + 1) / bones.n, "geodesic costs")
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
            best_bone[rest] = _nearest_bones(cen[rest], bones, 1)[0][:, 0]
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
            d, _ = _closest_on_segments(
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


# --------------------------------------------------------------------------- public API


def bind_skin_result(
    mesh: TriMesh,
    rig: Rig | None,
    *,
    method: str = "domain",
    max_influences: int = 4,
    bindable: BoolArray | None = None,
    progress: ProgressFn | None = None,
) -> BindResult:
    """Bind a mesh to a rig and say what was done (see :func:`bind_skin`).

    Returns
    -------
    BindResult
    """
    _validate(mesh, rig, method, max_influences)
    assert rig is not None
    if method == "heat" and mesh.n_faces > HEAT_DIRECT_FACES:
        return _heat_on_simplified(mesh, rig, max_influences, bindable, progress)
    return _bind(mesh, rig, method, max_influences, bindable, progress)


def _bind(
    mesh: TriMesh,
    rig: Rig,
    method: str,
    max_influences: int,
    bindable: BoolArray | None,
    progress: ProgressFn | None,
) -> BindResult:
    """:func:`bind_skin_result` on the mesh itself (the input is valid)."""
    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    notes: list[str] = []
    _report(progress, 0.0, "preparing")
    t0 = time.perf_counter()
    v = mesh.vertices
    f = _oriented_outward(v, mesh.faces)
    n = v.shape[0]
    bones = rig_bones(rig, bindable)
    used = np.zeros(n, dtype=bool)
    used[f.ravel()] = True
    adjacency = vertex_adjacency(n, f)
    _, comp = connected_components(adjacency, directed=False)
    n_parts = int(np.unique(comp[used]).size)
    if n_parts > 1:
        notes.append(f"the mesh has {n_parts} separate parts; each is bound on its own surface")
    timings["prepare"] = time.perf_counter() - t0
    if method == "heat":
        w = _heat(v, f, rig, bones, used, comp, timings, notes, progress)
    else:
        w = _domain(v, f, rig, bones, used, timings, notes, progress)
    _report(progress, 0.9, "finishing")
    t0 = time.perf_counter()
    w = _prune(w, max_influences)
    w, filled = _fill_empty(
        w, adjacency, lambda rows: _euclidean_fallback(v[rows], bones, rig.n_joints)
    )
    if filled:
        w = _prune(w, max_influences)
    unused = int((~used).sum())
    if filled:
        notes.append(
            f"{filled} vertices got no weight from {method} binding and took their neighbours' "
            "or nearest bone's" + (f" ({unused} of them belong to no triangle)" if unused else "")
        )
    timings["finish"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    for note in notes:
        logger.info("%s", note)
    logger.info(
        "%s binding of %d vertices to %d bones: %.2f s", method, n, bones.n, timings["total"]
    )
    _report(progress, 1.0, "done")
    return BindResult(w, method, timings, tuple(notes), filled)


def _heat_on_simplified(
    mesh: TriMesh,
    rig: Rig,
    max_influences: int,
    bindable: BoolArray | None,
    progress: ProgressFn | None,
) -> BindResult:
    """Bone heat on the mesh simplified to :data:`HEAT_DIRECT_FACES`, carried to every vertex.

    Each vertex takes the barycentric blend of the weights at its closest point on the
    simplified surface (then pruned and renormalized as usual).
    """
    from geometry.displacement import closest_points
    from geometry.simplify import rig_skeleton_points, simplify_with_skeleton

    t_all = time.perf_counter()
    _report(progress, 0.0, f"simplifying to {HEAT_DIRECT_FACES} faces")
    t0 = time.perf_counter()
    points, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, points, ends, target_faces=HEAT_DIRECT_FACES,
                                    check_limbs=False).coarse
    t_simplify = time.perf_counter() - t0

    def inner_progress(fraction: float, message: str) -> None:
        _report(progress, 0.1 + 0.8 * fraction, message)

    inner = _bind(coarse, rig, "heat", max_influences, bindable, inner_progress)
    _report(progress, 0.9, "carrying the weights to every vertex")
    t0 = time.perf_counter()
    n = mesh.n_vertices
    tree = cKDTree(coarse.vertices[coarse.faces].mean(axis=1))
    face, bary = np.empty(n, dtype=np.int64), np.empty((n, 3))
    for a in range(0, n, CARRY_CHUNK):  # by chunks: the candidate arrays are 8 per vertex
        b = min(n, a + CARRY_CHUNK)
        face[a:b], bary[a:b], _ = closest_points(mesh.vertices[a:b], coarse.vertices,
                                                 coarse.faces, tree=tree)
    carry = sp.csr_array(
        (bary.ravel(), (np.repeat(np.arange(n), 3), coarse.faces[face].ravel())),
        shape=(n, coarse.n_vertices),
    )
    w = _prune(carry @ inner.weights, max_influences)
    timings = {f"coarse {k}": t for k, t in inner.timings.items()}
    timings.update({"simplify": t_simplify, "carry": time.perf_counter() - t0})
    timings["total"] = time.perf_counter() - t_all
    notes = (
        f"bone heat solved on the mesh simplified to {coarse.n_faces} faces (it has "
        f"{mesh.n_faces}); every vertex takes the weights of its closest point there",
        *inner.notes,
    )
    logger.info("%s", notes[0])
    _report(progress, 1.0, "done")
    return BindResult(w, "heat", timings, notes, inner.filled_vertices)


def bind_skin(
    mesh: TriMesh,
    rig: Rig | None,
    *,
    method: str = "domain",
    max_influences: int = 4,
    bindable: BoolArray | None = None,
    progress: ProgressFn | None = None,
) -> sp.csr_array:
    """Skin weights of a mesh for a rig.

    Parameters
    ----------
    mesh : TriMesh
    rig : Rig
        The skeleton's joints in the rest (dress) pose.  ``None`` raises a clear error.
    method : {"domain", "heat"}
        The paper's domain-ball binding (default) or Pinocchio's bone heat.
    max_influences : int
        Most joints per vertex; the smallest are pruned and the rest renormalized.
    bindable : (J,) bool, optional
        Joints that may carry weight (default :func:`bindable_joints`).  For a ground-truth rig,
        pass the joints that carry weight there (a root on the floor carries none).
    progress : ProgressFn, optional
        ``progress(fraction, message)``; raise :class:`geometry.errors.CancelledError` in it to
        cancel (nothing is changed).

    Returns
    -------
    (n, J) scipy.sparse.csr_array
        Non-negative, rows summing to one, at most ``max_influences`` entries per row.
        Deterministic for the same input.

    Raises
    ------
    GeometryError
        No rig, an empty mesh, a rig outside the mesh, an unknown method, or a mesh whose
        system cannot be solved.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-A; Baran, Popović (2007), section 4.
    """
    result = bind_skin_result(
        mesh,
        rig,
        method=method,
        max_influences=max_influences,
        bindable=bindable,
        progress=progress,
    )
    # This entry point returns only the weights, so what the binding had to work around goes
    # to the log (bind_skin_result hands the notes to the caller instead).
    for note in result.notes:
        logger.warning("%s", note)
    return result.weights
