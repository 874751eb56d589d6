"""Skeleton-constrained simplification of the character into the coarse mesh of the dual structure.

The paper's cost is ``Q' = w1 Q + w2 S + w3 E``: the quadric error plus a term for the distance
to the skeleton and one for the distance to the skeleton's end points (DeCoro & Rusinkiewicz), so
that thin limbs and limb tips survive a strong reduction.

Choice (measured, see ``tests/bench/bench_dualres.py``): we run pymeshlab's quadric edge collapse
with per-vertex quality weighting, and feed the S and E terms as that quality.  Reading vcglib,
``qualityweight=True`` multiplies each vertex quadric by ``1 + 99 q²`` (q the quality rescaled
to ``[0, 1]``), which is a *multiplicative* weighting of the QEM, not the paper's additive terms,
and it does nothing on flat regions (zero quadric) unless ``planarquadric=True`` adds a small planar
quadric to every face — so we always set it.  Why not the additive form: pymeshlab cannot take
extra additive costs, so ``w2 S + w3 E`` would need our own QEM, a priority queue of edge
collapses updated one collapse at a time (~50k collapses for 100k faces) in Python, where the
C++ filter does the whole reduction in 1.2-1.7 s.  The multiplicative form has the effect the
paper wants — collapses near the skeleton (thin limbs) and near its ends (tips) cost up to 100
times more — and the limb check below verifies the result instead of trusting the weights.
Measured at 5 % of the faces (100k -> 4998): on scorpion_100k (8 legs, pincers) the worst limb
tip lost 0.49 of its thickness with the skeleton terms and 1.07 with the plain QEM (Hausdorff
distance 0.0074 against 0.0092 of the diagonal); on lucy_100k the tips are 0.47 against 0.58, at
the price of a larger global Hausdorff distance (0.017 against 0.013: the error budget moves from
the limbs to the robe).  On m2m_trex an automatic target grown from 500 faces until every limb
tip survives needed 1686 faces with the plain QEM and 1124 with the skeleton terms.

Characters modelled in pieces: m2m_human_male is 61 of them (every finger segment, knuckle
and eye), and one reduction of the whole mesh to 2000 faces left most finger pieces as 4-vertex
tetrahedra, which carry neither the skin weights nor the fine vertices bound to them (a bent
finger folded 51-60 faces under dual resolution, DQS 0-10).  So after the global reduction
each piece left with fewer than :data:`PART_MIN_FACES` faces is reduced again on its own to that
many (or kept whole): 5303 faces for the mannequin instead of 2000, and no finger fold.  The
global reduction stays, so the large pieces get the faces where their shape needs them.

Speed, 100k faces -> 5k (profile): the skeleton quality 0.025 s, the transfer into pymeshlab
0.012 s, the filter 1.2-1.7 s (90 % of the time), the Hausdorff report 0.09 s, the limb check
0.02 s.  ``preservenormal`` (vcglib's check that a collapse flips no face normal) cost 20-28 %
of the filter time for no measured gain: the coarse faces facing away from the fine surface were
as few without it on eight characters (e.g. 26 against 27 of 4998 on lucy_100k, 1 of 2000 on
armadillo_29k either way), and the limb tips and Hausdorff distances above are those without
it, so it is off.  The bench prints the time against pymeshlab's QEM with its default
parameters in the same run: ours / it came out between 1.0 and 1.7 in runs here (1.7 s against
1.0 s for lucy_100k at load 0.3; the machine is shared, so absolute times vary by 1.5x with the
load).

References
----------
Chen, Wu, Lin, Su (2009), section IV-D; Garland & Heckbert (1997), "Surface simplification using
quadric error metrics"; DeCoro & Rusinkiewicz (2005), "Pose-independent simplification of
articulated meshes".
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from geometry.closest import closest_points
from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.rig import Rig
from geometry.types import FloatArray, IntArray, ProgressFn

logger = logging.getLogger(__name__)

#: A limb counts as collapsed when fine vertices at its tip lie farther from the coarse surface
#: than this many times the tip's own thickness.
LIMB_TOLERANCE = 1.5


@dataclass(frozen=True, eq=False)
class SimplifyResult:
    """A coarse mesh and how well it keeps the fine one.

    Parameters
    ----------
    coarse : TriMesh
    hausdorff : float
        Largest distance of a fine vertex to the coarse surface.
    mean_distance : float
        Mean distance of the fine vertices to the coarse surface.
    limb_errors : (e,) float64
        Per skeleton end: largest distance of the fine tip vertices to the coarse surface over the
        tip's thickness (``> LIMB_TOLERANCE``: collapsed).
    """

    coarse: TriMesh
    hausdorff: float
    mean_distance: float
    limb_errors: FloatArray


#: The default coarse size, as a fraction of the faces: the top of the paper's 2-5 %.  Thin
#: parts of a large scan need it: lucy_100k's thinnest limb (its joint patch holds 95 of 50k
#: fine vertices) bent 120° lost 69 % of its volume under dual resolution at 3 % (2998 faces)
#: and 5.5 % at 5 % (4998; LBS: 32 %).  A mesh under 40k faces gets the 2000-face floor anyway.
DEFAULT_FRACTION = 0.05

#: Fewest coarse faces of the default size (see :func:`default_target`).
MIN_COARSE_FACES = 2000


def default_target(n_faces: int, *, fraction: float = DEFAULT_FRACTION,
                   floor: int = MIN_COARSE_FACES) -> int:
    """A coarse size: ``fraction`` of the faces, at least ``floor`` faces, at most half of them.

    The floor matters for low-poly characters: at 500 faces a 7k-face mannequin's hands and feet
    are a few triangles each, the coarse Taubin then shrinks them and the fine detail rides on
    long offsets (measured in ``tests/bench/bench_dualres.py``).
    """
    return int(min(max(round(fraction * n_faces), floor), n_faces // 2))


def skeleton_quality(
    vertices: FloatArray,
    skeleton_points: FloatArray,
    end_points: FloatArray,
    *,
    w_skeleton: float = 1.0,
    w_ends: float = 1.0,
) -> FloatArray:
    """Per-vertex importance from the skeleton: the S and E terms of ``Q'``.

    Parameters
    ----------
    vertices : (n, 3) float64
    skeleton_points : (p, 3) float64
        Samples along the skeleton curves.
    end_points : (e, 3) float64
        Skeleton end points (limb tips); may be empty.
    w_skeleton, w_ends : float
        ``w2`` and ``w3``.

    Returns
    -------
    (n,) float64
        ``w2 S + w3 E`` with ``S = 1 - d_skel / max d_skel`` (near the skeleton: a thin limb) and
        ``E = exp(-(d_end / σ)²)``, σ a tenth of the largest skeleton distance.
    """
    v = np.asarray(vertices, dtype=np.float64)
    sk = np.asarray(skeleton_points, dtype=np.float64).reshape(-1, 3)
    if sk.shape[0] == 0:
        raise GeometryError("the skeleton has no points: extract the skeleton first")
    d_s, _ = cKDTree(sk).query(v)
    d_max = max(float(d_s.max()), 1e-300)
    q = w_skeleton * (1.0 - d_s / d_max)
    ends = np.asarray(end_points, dtype=np.float64).reshape(-1, 3)
    if ends.shape[0]:
        d_e, _ = cKDTree(ends).query(v)
        sigma = 0.1 * d_max
        q = q + w_ends * np.exp(-((d_e / sigma) ** 2))
    return q


def surface_distance(
    points: FloatArray, vertices: FloatArray, faces: IntArray, *, candidates: int = 8
) -> FloatArray:
    """Distance of points to a triangle mesh (k nearest face centroids, exact projection).

    Parameters
    ----------
    points : (k, 3) float64
    vertices : (n, 3) float64
    faces : (m, 3) int64
    candidates : int

    Returns
    -------
    (k,) float64
    """
    return closest_points(points, vertices, faces, candidates=candidates)[2]


def limb_errors(
    fine: TriMesh,
    coarse: TriMesh,
    end_points: FloatArray,
    *,
    tip_vertices: int = 24,
) -> FloatArray:
    """How much of each limb tip the coarse mesh lost, in units of the tip's thickness.

    Parameters
    ----------
    fine, coarse : TriMesh
    end_points : (e, 3) float64
    tip_vertices : int
        Fine vertices nearest each end that make up its tip.

    Returns
    -------
    (e,) float64
        ``max_i dist(tip_i, coarse) / thickness`` with ``thickness`` the median distance of the tip
        vertices to the end point (at least 0.1% of the bbox diagonal).
    """
    ends = np.asarray(end_points, dtype=np.float64).reshape(-1, 3)
    if ends.shape[0] == 0:
        return np.zeros(0)
    k = int(min(tip_vertices, fine.n_vertices))
    dist, idx = cKDTree(fine.vertices).query(ends, k=k)
    dist = np.asarray(dist).reshape(-1, k)
    idx = np.asarray(idx).reshape(-1, k)
    thick = np.maximum(np.median(dist, axis=1), 1e-3 * fine.bbox_diagonal)
    d = surface_distance(fine.vertices[idx.ravel()], coarse.vertices, coarse.faces)
    return d.reshape(-1, k).max(axis=1) / thick


#: A part of a character modelled in pieces (a finger segment, an eye) keeps at least this
#: many faces (or all of its own): a global reduction turns small pieces into tetrahedra,
#: which can carry neither the skin's weights nor the fine vertices bound to them.
PART_MIN_FACES = 64

#: The faces those small parts may add, at most, as a multiple of the target.
PART_EXTRA = 2.0


def _qem(
    mesh: TriMesh, target: int, quality: FloatArray | None
) -> TriMesh:
    """The quadric reduction; for a mesh in several pieces, no piece ends up too small.

    The whole mesh is reduced together (the quadric error spends the faces where the shape
    needs them); then every part left with fewer than :data:`PART_MIN_FACES` faces (or fewer
    than its own, for a smaller part) is reduced on its own to that many instead, the larger
    parts first, for at most :data:`PART_EXTRA` times ``target`` extra faces in all.
    """
    from geometry.parts import matched_parts

    coarse = _qem_part(mesh, target, quality)
    fine_parts, coarse_parts = matched_parts(mesh.vertices, mesh.faces, coarse.vertices,
                                             coarse.faces)
    n_parts = int(fine_parts.max()) + 1
    if n_parts <= 1:
        return coarse
    have = np.bincount(coarse_parts[coarse.faces[:, 0]], minlength=n_parts)
    counts = np.bincount(fine_parts[mesh.faces[:, 0]], minlength=n_parts)
    want = np.minimum(counts, PART_MIN_FACES)
    redo = np.flatnonzero(have < want)
    # The larger pieces first (fingers before specks of scan debris), and no more extra faces
    # than twice the target (the mannequin's 58 small pieces need 1.65 times): a scan in
    # thousands of specks is not made a copy of itself.
    redo = redo[np.argsort(-counts[redo], kind="stable")]
    redo = redo[np.cumsum(want[redo] - have[redo]) <= PART_EXTRA * target]
    if redo.size == 0:
        return coarse
    keep = ~np.isin(coarse_parts[coarse.faces[:, 0]], redo)
    used, inverse = np.unique(coarse.faces[keep], return_inverse=True)
    pieces = [TriMesh(coarse.vertices[used], inverse.reshape(-1, 3).astype(np.int64))]
    face_part = fine_parts[mesh.faces[:, 0]]
    by_part = np.argsort(face_part, kind="stable")
    starts = np.searchsorted(face_part[by_part], redo, side="left")
    stops = np.searchsorted(face_part[by_part], redo, side="right")
    for p, a, b in zip(redo, starts, stops):
        faces_of = by_part[a:b]
        used, inverse = np.unique(mesh.faces[faces_of], return_inverse=True)
        part = TriMesh(mesh.vertices[used], inverse.reshape(-1, 3).astype(np.int64))
        q = None if quality is None else quality[used]
        if q is not None and np.ptp(q) <= 0:
            # vcglib rescales by (max - min): a constant quality would give NaN quadrics.
            q = None
        pieces.append(part if want[p] >= part.n_faces else _qem_part(part, int(want[p]), q))
    offsets = np.cumsum([0] + [p.n_vertices for p in pieces])
    logger.info("%d small parts reduced on their own to %d faces or fewer", redo.size,
                PART_MIN_FACES)
    return TriMesh(
        np.vstack([p.vertices for p in pieces]),
        np.vstack([p.faces + o for p, o in zip(pieces, offsets)]),
        coarse.name,
    )


def _qem_part(
    mesh: TriMesh, target: int, quality: FloatArray | None
) -> TriMesh:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    if quality is None:
        m = pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces)
    else:
        m = pymeshlab.Mesh(
            vertex_matrix=mesh.vertices, face_matrix=mesh.faces, v_scalar_array=quality
        )
    ms.add_mesh(m)
    # Every parameter, every time: pymeshlab keeps filter parameters between calls.
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(target),
        targetperc=0.0,
        qualitythr=0.3,
        preserveboundary=True,
        boundaryweight=1.0,
        # Off: 20-28 % of the filter's time for no measured gain (see the module notes).
        preservenormal=False,
        preservetopology=True,
        optimalplacement=True,
        planarquadric=True,
        planarweight=0.001,
        qualityweight=quality is not None,
        autoclean=True,
        selected=False,
    )
    out = ms.current_mesh()
    return TriMesh(
        np.array(out.vertex_matrix(), dtype=np.float64),
        np.array(out.face_matrix(), dtype=np.int64),
        (mesh.name + "_coarse") if mesh.name else "coarse",
    )


def simplify_with_skeleton(
    mesh: TriMesh,
    skeleton_points: FloatArray,
    end_points: FloatArray,
    *,
    target_faces: int | None = None,
    w_skeleton: float = 1.0,
    w_ends: float = 1.0,
    use_skeleton: bool = True,
    check_limbs: bool = True,
    progress: ProgressFn | None = None,
) -> SimplifyResult:
    """Simplify a character to a coarse mesh that keeps every limb.

    Parameters
    ----------
    mesh : TriMesh
        The fine mesh.
    skeleton_points : (p, 3) float64
        Samples along the skeleton curves (any skeleton: extracted linkages or rig bones).
    end_points : (e, 3) float64
        The skeleton's end points (limb tips).
    target_faces : int, optional
        Coarse face count.  Default: :func:`default_target`, grown (×1.5, up to 25% of the faces)
        until every limb survives.  An explicit target is used as given.  Either way, a mesh
        in several pieces gets more when a piece would keep fewer than
        :data:`PART_MIN_FACES` faces (it keeps that many, or all of its own).
    w_skeleton, w_ends : float
        ``w2`` and ``w3`` of the cost (``w1 = 1``).
    use_skeleton : bool
        False runs the plain QEM (for comparison).
    check_limbs : bool
        Measure the limb tips and raise when one collapsed.
    progress : ProgressFn, optional
        May raise :class:`CancelledError` to abort (nothing is changed).

    Returns
    -------
    SimplifyResult

    Raises
    ------
    GeometryError
        "target too small to keep the limbs" when a limb collapsed at the requested target, or
        when the target is not smaller than the mesh.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-D.
    """
    if mesh.n_faces < 8:
        raise GeometryError("the mesh is too small to simplify")
    if target_faces is not None and not 4 <= target_faces < mesh.n_faces:
        raise GeometryError(
            f"the coarse target must lie between 4 and {mesh.n_faces - 1} faces, got {target_faces}"
        )
    quality = (
        skeleton_quality(mesh.vertices, skeleton_points, end_points,
                         w_skeleton=w_skeleton, w_ends=w_ends)
        if use_skeleton
        else None
    )
    if quality is not None and np.ptp(quality) <= 0:
        # vcglib rescales by (max - min): a constant quality would give NaN quadrics.
        quality = None
    auto = target_faces is None
    target = default_target(mesh.n_faces) if auto else int(target_faces)
    target = min(target, mesh.n_faces - 1)
    limit = max(target, int(0.25 * mesh.n_faces))
    attempt = 0
    while True:
        if progress is not None:
            progress(min(0.9, 0.2 * attempt), f"simplifying to {target} faces")
        coarse = _qem(mesh, target, quality)
        errs = (
            limb_errors(mesh, coarse, end_points)
            if check_limbs
            else np.zeros(np.asarray(end_points).reshape(-1, 3).shape[0])
        )
        bad = np.flatnonzero(errs > LIMB_TOLERANCE)
        if bad.size == 0:
            break
        if not auto or target >= limit:
            raise GeometryError(
                f"target too small to keep the limbs: at {target} faces {bad.size} limb tip(s) "
                f"collapsed (worst {errs.max():.1f}x its thickness); raise the coarse size"
            )
        target = min(limit, int(target * 1.5))
        attempt += 1
    # Four candidate faces suffice for a report figure (the limb check above uses eight).
    d = surface_distance(mesh.vertices, coarse.vertices, coarse.faces, candidates=4)
    if progress is not None:
        progress(1.0, "simplification done")
    logger.info("coarse mesh %d faces (from %d), hausdorff %.3g", coarse.n_faces, mesh.n_faces,
                d.max())
    return SimplifyResult(coarse, float(d.max()), float(d.mean()), errs)


def rig_skeleton_points(rig: Rig, *, per_bone: int = 8) -> tuple[FloatArray, FloatArray]:
    """Skeleton samples and end points of a rig's bones, for :func:`simplify_with_skeleton`.

    Bones from a joint that carries no skin weight (a ground-plane root, IK helpers) are left
    out; ends are the leaf joints.

    Parameters
    ----------
    rig : Rig
    per_bone : int

    Returns
    -------
    points : (p, 3) float64
    ends : (e, 3) float64
    """
    pos = rig.positions
    if rig.weights is not None:
        used = np.asarray(rig.weights.sum(axis=0)).ravel() > 0
    else:
        used = np.ones(rig.n_joints, dtype=bool)
    t = np.linspace(0.0, 1.0, per_bone)[:, None]
    pts = [pos[used]]
    for j in range(rig.n_joints):
        p = int(rig.parents[j])
        if p >= 0 and used[p]:
            pts.append(pos[p] + t * (pos[j] - pos[p]))
    has_child = np.zeros(rig.n_joints, dtype=bool)
    has_child[rig.parents[rig.parents >= 0]] = True
    leaf = ~has_child & ((rig.parents >= 0) & used[np.maximum(rig.parents, 0)])
    return np.concatenate(pts), pos[leaf]
