"""Automatic skin binding: the paper's domain-ball binding and Pinocchio's bone heat.

Both methods bind a mesh to the *bones* of a rig: the segments from a joint to each of its
children (a vertex bound to segment ``j -> c`` moves with joint ``j``).  Joints that may carry
weight are chosen by ``bindable`` (default: every joint with a bone of non-zero length); a leaf
joint marked bindable gets a short bone continuing its parent bone.

The methods live in :mod:`geometry.binding.domain` (``method="domain"``, the default: the
paper's section IV-A) and :mod:`geometry.binding.heat` (``method="heat"``, Baran & Popović 2007);
both start from the bone segments and the visibility test of :mod:`geometry.binding.segments`
and end in the weight post-processing of :mod:`geometry.binding.weights`.  This module checks
the input, runs one method and reports what it did (:class:`BindResult`).

Bone heat's sparse LU grows in fill and time faster than the mesh and depends on its structure,
so above :data:`HEAT_DIRECT_FACES` faces it is solved on a copy simplified to that many faces by
:func:`geometry.simplify.simplify_with_skeleton` (the limbs kept) and each vertex takes the
barycentric blend of the weights at its closest point there: the factorized system stays bounded
whatever the mesh.  Measured by ``tests/bench/bench_heat.py`` (lucy_100k subdivided and reduced,
46 joints) at 1M faces: 29 s and 1.1 GB (the simplification is 24 s of it), against 23 s and 1.5
GB factorizing the whole mesh (domain binding 10 s); on m2m_human_male subdivided three times
(880k faces) 37 s and 1.0 GB against 39 s and 1.6 GB, on a regular 1M-face torus 38 s and 1.1 GB
against 33 s and 1.9 GB.  The mean per-vertex L1 difference to the direct solve was 0.03 on lucy
at 400k faces.
A rig may have at most :data:`MAX_JOINTS` joints (per method).

Both methods return weights that are non-negative, sum to one per vertex, and have at most
``max_influences`` entries per row (the smallest pruned, the rest renormalized).  No vertex is
left unweighted silently: a vertex with no weight takes its neighbours' (or its nearest bone's)
and the count is reported in :class:`BindResult.notes` and the log.

References
----------
Chen, Wu, Lin, Su (2009), section IV-A (domain balls, E = C_topology + λ C_geometry).
Baran, Popović (2007), "Automatic Rigging and Animation of 3D Characters", section 4 (bone heat).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from geometry.binding.domain import domain_weights
from geometry.binding.heat import heat_weights
from geometry.binding.segments import report, rig_bones
from geometry.binding.weights import euclidean_fallback, fill_empty, prune, vertex_adjacency
from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.rig import Rig
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

logger = logging.getLogger(__name__)

METHODS = ("domain", "heat")
#: A joint farther than this many bbox diagonals outside the mesh's box is a misplaced rig.
OUTSIDE_LIMIT = 0.25
#: Most joints a rig may have, per method.  Memory grows with the square of the joints
#: (joint-to-joint tables), measured on m2m_fox (833 vertices): domain binding 262 MB and 5 s
#: at 2007 joints; bone heat 215 MB and 10 s at 327 joints, 1.9 GB and 69 s at 967.  Animation
#: rigs have tens to a few hundred joints.
MAX_JOINTS: dict[str, int] = {"domain": 2000, "heat": 400}
#: Largest mesh (in faces) whose heat system is factorized directly.  The sparse LU grows
#: faster than the mesh (measured by ``tests/bench/bench_heat.py``): a larger mesh is solved on
#: a copy simplified to this many faces (:func:`geometry.simplify.simplify_with_skeleton`,
#: which keeps the limbs) and each vertex takes the weights of its closest point there.
HEAT_DIRECT_FACES = 200_000
#: Vertices projected at once onto the simplified mesh.
CARRY_CHUNK = 65_536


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


def _oriented_outward(v: FloatArray, f: IntArray) -> IntArray:
    """Faces flipped when the mesh's signed volume is negative (inward-facing normals)."""
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum()
    return f[:, ::-1].copy() if vol < 0 else f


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
    report(progress, 0.0, "preparing")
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
        w = heat_weights(v, f, rig, bones, used, comp, timings, notes, progress)
    else:
        w = domain_weights(v, f, rig, bones, used, timings, notes, progress)
    report(progress, 0.9, "finishing")
    t0 = time.perf_counter()
    w = prune(w, max_influences)
    w, filled = fill_empty(
        w, adjacency, lambda rows: euclidean_fallback(v[rows], bones, rig.n_joints)
    )
    if filled:
        w = prune(w, max_influences)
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
    report(progress, 1.0, "done")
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
    from geometry.closest import closest_points
    from geometry.simplify import rig_skeleton_points, simplify_with_skeleton

    t_all = time.perf_counter()
    report(progress, 0.0, f"simplifying to {HEAT_DIRECT_FACES} faces")
    t0 = time.perf_counter()
    points, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, points, ends, target_faces=HEAT_DIRECT_FACES,
                                    check_limbs=False).coarse
    t_simplify = time.perf_counter() - t0

    def inner_progress(fraction: float, message: str) -> None:
        report(progress, 0.1 + 0.8 * fraction, message)

    inner = _bind(coarse, rig, "heat", max_influences, bindable, inner_progress)
    report(progress, 0.9, "carrying the weights to every vertex")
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
    w = prune(carry @ inner.weights, max_influences)
    timings = {f"coarse {k}": t for k, t in inner.timings.items()}
    timings.update({"simplify": t_simplify, "carry": time.perf_counter() - t0})
    timings["total"] = time.perf_counter() - t_all
    notes = (
        f"bone heat solved on the mesh simplified to {coarse.n_faces} faces (it has "
        f"{mesh.n_faces}); every vertex takes the weights of its closest point there",
        *inner.notes,
    )
    logger.info("%s", notes[0])
    report(progress, 1.0, "done")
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
