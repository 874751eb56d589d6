"""Bone heat (``method="heat"`` of :func:`geometry.binding.bind_skin`, Baran & Popović 2007).

Each bindable joint's weights solve ``(K + M H) w_b = M H p_b``, with the cotangent stiffness
``K`` (intrinsically mollified so degenerate triangles keep finite cotangents), lumped mass
``M``, ``H_ii = 1 / d_i^2`` for the nearest visible bone at distance ``d_i`` and ``p_b`` its
indicator (``c = HEAT_SHARPNESS`` = 3, sharper than Pinocchio's 1, matches the artist weights
better).  The matrix is the same for all bones: one sparse LU (``MMD_AT_PLUS_A`` ordering,
symmetric mode).  By linearity, bones far apart (in the joint tree and in limb radii) share one
right-hand side, and each vertex gives a shared solution to the group's bone nearest to it: 17
solves instead of 59 on the human GT rig, 41 instead of 119 on scorpion_100k's extracted rig;
the mean per-vertex L1 difference to one solve per bone was at most 0.015 on those and the six
GT rigs, though a few vertices where two far bones both reach can differ more
(``HEAT_GROUP_SEPARATION = 0`` solves per bone, exactly).

Above :data:`geometry.binding.HEAT_DIRECT_FACES` faces the heat is solved on a simplified copy
of the mesh (see :mod:`geometry.binding`).

References
----------
Baran, Popović (2007), "Automatic Rigging and Animation of 3D Characters", section 4 (bone heat).
Sharp, Crane (2020), "A Laplacian for Nonmanifold Triangle Meshes" (intrinsic mollification).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import shortest_path
from scipy.spatial import cKDTree

from geometry.binding.segments import (
    NO_NORMAL,
    Bones,
    bones_touching,
    clear_nearest,
    closest_on_segments,
    nearest_bones,
    report,
    visible,
)
from geometry.binding.weights import WEIGHT_FLOOR
from geometry.errors import GeometryError
from geometry.normals import vertex_normals
from geometry.rig import Rig
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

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


def heat_weights(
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
    """Bone-heat weights: one sparse LU, one solve per group of far-apart bones.

    The arguments and the result are those of :func:`geometry.binding.domain.domain_weights`,
    plus ``comp``, ``(n,)`` int64: the connected part of each vertex.
    """
    n = v.shape[0]
    t0 = time.perf_counter()
    normals = vertex_normals(v, f, fill=NO_NORMAL)
    tree = cKDTree(v[used])
    surf, surf_n = v[used], normals[used]
    cand, dist, par = nearest_bones(v, bones, ATTRIBUTION_CANDIDATES)
    timings["nearest bones"] = time.perf_counter() - t0
    report(progress, 0.15, "visibility")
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
        clear = clear_nearest(cand[todo], dist[todo], k, touching)
        vis = visible(v[todo], normals[todo], q, tree, surf, surf_n, clear)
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
    report(progress, 0.35, "factorizing")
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
    report(progress, 0.6, "solving")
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
        d, _ = closest_on_segments(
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
