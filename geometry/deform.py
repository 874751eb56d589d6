"""The per-frame deformation pipeline: pose -> skin -> smooth -> rebuild -> normals.

Four methods, so the user (and the benchmark) can compare:

- ``LBS``: linear blend skinning of the fine mesh;
- ``DQS``: dual-quaternion skinning of the fine mesh;
- ``TAUBIN_FULL``: LBS of the fine mesh, then Taubin smoothing of the whole fine mesh;
- ``DUAL_RESOLUTION`` (the paper): skin the coarse mesh, Taubin on the coarse mesh only, the
  fine mesh made from it.

Everything that depends only on the rest pose (skinning blend matrices, Laplacian patterns, the
displacement binding, normal incidences) is built once by :func:`deform_precompute`;
:func:`deform_solve` is sparse products and gathers.

The coarse mesh is smoothed against its own smoothed rest shape (the same Taubin filter applied
to the unposed coarse mesh), so that the rest pose reproduces the fine mesh exactly and only
what the pose changes gets smoothed.  After the smoothing, each coarse vertex can be pulled back
to its reference distance from its bone (``keep_radius``, the paper's domain-surface constraint
with the rest radius profile), which restores the volume Taubin takes from a bent or twisted
joint.

How the fine mesh follows the smoothed coarse mesh (``DeformSettings.rebuild``), measured with
``tests/bench/bench_dualres.py`` over 6 characters x 4 poses (elbow 90°, knee 120°, twist 90°,
neck; the joint patch's mean |volume change|, its mean sharpest new crease, the detail error
of the one-rings one bone moves rigidly; see :mod:`geometry.metrics.deform_metrics`).  LBS: 25.8 %,
113°, detail 0.013; full-resolution Taubin with the radius constraint: 18.5 %, 110°, 0.386:

- ``"displacement"``, the paper's rebuild: each fine vertex at its barycentric point of the
  smoothed coarse face plus its offset along the interpolated normal.  With LBS 23.8 %, with
  DQS 18.0 %, detail 0.045.  It loses *more* volume than LBS at bent joints (the armadillo's
  knee at 120°: LBS -25 %, this -97 %): a coarse triangle spanning the joint carries its fine
  vertices along its chord, which shortens as the joint bends, and the offsets along the
  converging normals of the folded coarse surface cross each other.  Neither the coarse
  weights nor the number of Taubin iterations explains it; a finer coarse mesh reduces it.
- ``"correction"`` (default): the fine mesh is skinned itself and the coarse mesh's smoothing
  correction (smoothed minus skinned coarse vertex, less its rest offset turned with the pose)
  is interpolated onto it, delta-mush style.  The fine skin is the coarse mesh's skin
  interpolated (weights = the coarse weights blended by the displacement map's barycentrics),
  with dual quaternions (``skinning="dqs"``), so the fine mesh creases where the coarse one
  does, not where the fine weights change; blending dual quaternions moves the skin on arcs
  rather than chords.  The coarse weights are fitted so that their interpolation follows the
  fine weights (:func:`fit_coarse_weights`), then averaged over the coarse mesh so that a
  seam of the fine weights does not kink the fine surface along a coarse edge
  (:func:`smooth_weights`).  After the smoothing the coarse mesh is pulled
  towards its rest radius about the bones (:func:`radius_apply`, in part: see
  :data:`SKIN_RADIUS_SHARE`, :data:`SMOOTH_RADIUS_SHARE`, :data:`RADIUS_WITH_VOLUME`) and
  each joint's patch gets back its rest volume (``keep_volume``, :mod:`geometry.volume`):
  6.0 %, 46°, detail 0.038 (without the averaging 6.9 %, 78°, 0.049); without the volume step
  10.7 %; with LBS instead of DQS 20.0 %.

  Because the blend is linear in the weights it is made per coarse vertex and carried to the
  fine mesh by the same product as the correction and the normal frames, in float32 and in
  blocks of 16k fine vertices that stay in the cache: 11.6-12.5 ms a frame at 110k fine /
  5660 coarse vertices and 10 iterations on a quiet machine (16-18 ms under load), 5.5x
  faster than full-resolution Taubin timed in the same bursts; of it the coarse level takes
  about 5 ms (Taubin 2.1, the volume step 1.0) and the fine level 6.5.  The benchmark prints
  the poses still below one of its quality floors.  The fine level, the vertex normals, LBS and the
  Taubin steps now run as compiled kernels (:mod:`geometry.kernels`); ``tests/bench/
  bench_scaling.py`` times them against these numpy forms (``deform_solve(...,
  reference=True)``) in the same run: at 100k vertices under a load average of 4.5 on the 2
  cores, 16.3 against 19.3 ms a frame, at 1M 72 against 88 ms.

The fine normals of ``DUAL_RESOLUTION`` are by default the rest normals turned with the coarse
surface (``carried_normals``): exact under rigid motion, within 0.5-1° for 99% of the vertices
of a 110k-vertex character at a 90° elbow (the rest: where the skinned surface folds).

References
----------
Chen, Wu, Lin, Su (2009), sections IV (skinning), IV-B (smoothing), IV-D (dual resolution);
Kavan et al. (2007), "Skinning with Dual Quaternions"; Mancewicz et al. (2014), "Delta Mush".
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry import kernels
from geometry.carried_normals import (
    CarriedNormals,
    carried_normals,
    carried_normals_precompute,
    carried_rotations,
)
from geometry.coarse_weights import COARSE_INFLUENCES as COARSE_INFLUENCES
from geometry.coarse_weights import COARSE_WEIGHT_STEPS as COARSE_WEIGHT_STEPS
from geometry.coarse_weights import fit_coarse_weights, smooth_weights, transfer_weights
from geometry.coarse_weights import prune_weights as prune_weights
from geometry.displacement import (
    DisplacementMap,
    displacement_bind,
    displacement_rebuild,
    interpolation_matrix,
)
from geometry.errors import GeometryError
from geometry.fine_level import fine_block, quaternion_matrices
from geometry.mesh import TriMesh
from geometry.normals import NormalsOperator, normals_precompute
from geometry.parts import matched_parts
from geometry.radius import (
    SKIN_RADIUS_SHARE,
    SMOOTH_RADIUS_SHARE,
    RadiusConstraint,
    radius_apply,
    radius_precompute,
    restrict_radius,
    segment_distance,
)
from geometry.reference import (
    ReferenceConstraint,
    ReferenceData,
    reference_precompute,
    reference_solve,
)
from geometry.rig import Pose, Rig, skinning_matrices
from geometry.skinning import apply_dual_quaternions, hierarchy_signed_dual_quaternions
from geometry.smoothing import (
    NO_VERTEX,
    PAPER_LAMBDA,
    PAPER_MU,
    TaubinData,
    check_parameters,
    taubin_precompute,
    taubin_solve,
)
from geometry.types import FloatArray, IntArray, ProgressFn
from geometry.volume import VolumeConstraint, volume_apply, volume_precompute

logger = logging.getLogger(__name__)

#: ``skin(matrices (J, 4, 4)) -> (n, 3)`` positions.
SkinFn = Callable[[FloatArray], FloatArray]
#: ``factory(rest_vertices (n, 3), weights (n, J) csr, kind "lbs" | "dqs") -> SkinFn``.
SkinFactory = Callable[[FloatArray, sp.csr_array, str], SkinFn]


class Method(str, Enum):
    """How a pose becomes a fine mesh."""

    LBS = "lbs"
    DQS = "dqs"
    TAUBIN_FULL = "taubin_full"
    DUAL_RESOLUTION = "dual_resolution"


@dataclass(frozen=True)
class DeformSettings:
    """Options of the per-frame pipeline.

    Parameters
    ----------
    method : Method
    iterations : int
        Taubin λ/μ pairs per frame.
    lam, mu : float
        Taubin steps (paper: 0.5, -0.526).
    keep_radius : float
        After smoothing, pull each smoothed vertex this fraction of the way back to its rest
        distance from its bone (0: plain Taubin; 1: the full radius).  This is the paper's
        domain-surface constraint with the rest pose's radius profile: Taubin rounds a bent
        elbow off and a twist pinches a wrist, both lose volume that this restores.
    carried_normals : bool
        ``DUAL_RESOLUTION`` only: turn the rest normals of the fine mesh with the coarse
        surface (:func:`geometry.carried_normals.carried_normals`, faster, approximate where the
        coarse mesh stretches) instead of recomputing them from the fine faces.
    rebuild : str
        ``DUAL_RESOLUTION`` only: how the fine mesh follows the smoothed coarse mesh.
        ``"correction"`` (default): the fine mesh is skinned itself and the coarse mesh's
        smoothing correction is interpolated onto it; ``"displacement"``: the paper's rebuild
        through the displacement map (offsets along the coarse normals).  See the module notes
        for the measured difference.
    skinning : str
        ``DUAL_RESOLUTION`` only: ``"dqs"`` (default) or ``"lbs"``, the skinning of the coarse
        mesh (and of the fine mesh with ``rebuild="correction"``).
    keep_volume : float
        ``DUAL_RESOLUTION`` only: share of each joint patch's volume change that the coarse
        mesh undoes after the smoothing (:mod:`geometry.volume`; 0: none, 1: all of it).
    """

    method: Method = Method.DUAL_RESOLUTION
    iterations: int = 10
    lam: float = PAPER_LAMBDA
    mu: float = PAPER_MU
    keep_radius: float = 1.0
    carried_normals: bool = True
    rebuild: str = "correction"
    skinning: str = "dqs"
    keep_volume: float = 1.0

    def __post_init__(self) -> None:
        check_parameters(self.lam, self.mu, self.iterations)
        if not 0.0 <= self.keep_radius <= 1.0:
            raise GeometryError(f"keep_radius must lie in [0, 1], got {self.keep_radius}")
        if not 0.0 <= self.keep_volume <= 1.0:
            raise GeometryError(f"keep_volume must lie in [0, 1], got {self.keep_volume}")
        if self.rebuild not in REBUILDS:
            raise GeometryError(
                f"unknown rebuild {self.rebuild!r}: choose one of {', '.join(REBUILDS)}"
            )
        if self.skinning not in ("lbs", "dqs"):
            raise GeometryError(f"unknown skinning {self.skinning!r}: choose 'lbs' or 'dqs'")


#: Precision of the per-frame fine-level arithmetic of ``rebuild="correction"``.
FINE_DTYPE: type = np.float32

#: ``DUAL_RESOLUTION`` with the volume held (``keep_volume > 0``): the radius constraint
#: pulls only this share of the way, since the volume step (:mod:`geometry.volume`) sets how
#: much the joint keeps and the radius profile is only to shape it.  Both at full strength
#: inflated twists (the trex's +14 %, the armadillo's +14 %).
RADIUS_WITH_VOLUME = 0.5

#: Fine vertices per block of the fine-level arithmetic (the block's temporaries stay in the cache).
FINE_BLOCK = 16384

#: How ``DUAL_RESOLUTION`` makes the fine mesh (:attr:`DeformSettings.rebuild`).
REBUILDS = ("correction", "displacement")


def default_skin_factory(vertices: FloatArray, weights: sp.csr_array, kind: str) -> SkinFn:
    """Skinning from :mod:`geometry.skinning` (LBS or DQS)."""
    from geometry import skinning

    if kind == "lbs":
        lbs = skinning.lbs_precompute(vertices, weights)
        return lambda m: skinning.lbs_solve(lbs, m)
    if kind == "dqs":
        dqs = skinning.dqs_precompute(vertices, weights)
        return lambda m: skinning.dqs_solve(dqs, m)
    raise GeometryError(f"unknown skinning kind {kind!r}")



@dataclass(frozen=True, eq=False)
class DeformData:
    """Everything the per-frame path needs, built once.

    Parameters
    ----------
    fine, coarse : TriMesh
        Rest meshes (``coarse`` may be ``None`` for methods that do not use it).
    rig : Rig
    settings : DeformSettings
    coarse_weights : (nc, J) csr_array or None
    dmap : DisplacementMap or None
    """

    fine: TriMesh
    rig: Rig
    settings: DeformSettings
    coarse: TriMesh | None
    coarse_weights: sp.csr_array | None
    dmap: DisplacementMap | None
    skin_fine: SkinFn = field(repr=False)
    skin_coarse: SkinFn | None = field(repr=False)
    taubin: TaubinData | None = field(repr=False)
    fine_normals: NormalsOperator = field(repr=False)
    radius: RadiusConstraint | None = field(default=None, repr=False)
    carried: CarriedNormals | None = field(default=None, repr=False)
    #: reference-curve constraints, applied after the smoothing (on the mesh that is smoothed)
    references: tuple[ReferenceData, ...] = field(default=(), repr=False)
    #: ``DUAL_RESOLUTION`` with a region: per fine vertex, how much of the rebuilt mesh (1) or
    #: of the fine LBS (0) is shown, so that the skin outside the region is exactly LBS's
    fine_region: FloatArray | None = field(default=None, repr=False)
    #: ``rebuild="correction"``: the coarse-to-fine interpolation ``(nf, nc)`` (float32, in
    #: blocks of rows ``(start, stop, matrix)``), the
    #: rest smoothing offsets ``(nc, 3)`` (smoothed minus unsmoothed rest coarse mesh), and the
    #: fine rest positions and normals as float32 coordinate rows ``(3, nf)``
    interp: tuple[tuple[int, int, sp.csr_array], ...] | None = field(default=None, repr=False)
    rest_delta: FloatArray | None = field(default=None, repr=False)
    fine_rows: FloatArray | None = field(default=None, repr=False)
    normal_rows: FloatArray | None = field(default=None, repr=False)
    #: ``DUAL_RESOLUTION``: the joint patches whose volume the coarse mesh keeps
    volume: VolumeConstraint | None = field(default=None, repr=False)
    #: ``rebuild="correction"``: the whole interpolation as CSR arrays (indptr, indices,
    #: data) for the compiled fine level (:func:`geometry.kernels.fine_level_kernel`)
    interp_csr: tuple[IntArray, IntArray, FloatArray] | None = field(default=None, repr=False)


@dataclass(frozen=True, eq=False)
class DeformResult:
    """One frame.

    Parameters
    ----------
    vertices : (n, 3) float64
        Fine positions.
    normals : (n, 3) float64
        Fine unit vertex normals.
    coarse_vertices : (nc, 3) float64 or None
        The smoothed coarse mesh (``DUAL_RESOLUTION`` only), e.g. to draw while dragging; with
        ``rebuild="correction"`` with its rest detail given back (at rest: the coarse mesh).
    """

    vertices: FloatArray
    normals: FloatArray
    coarse_vertices: FloatArray | None = None


def _region(region: FloatArray | None, fine: TriMesh) -> FloatArray | None:
    if region is None:
        return None
    r = np.asarray(region, dtype=np.float64)
    if r.shape != (fine.n_vertices,):
        raise GeometryError(f"the smoothing region needs one value per vertex ({fine.n_vertices})")
    if not np.any(r > 0):
        raise GeometryError(NO_VERTEX)
    return r


def deform_precompute(
    fine: TriMesh,
    rig: Rig,
    *,
    settings: DeformSettings | None = None,
    coarse: TriMesh | None = None,
    dmap: DisplacementMap | None = None,
    coarse_weights: sp.csr_array | None = None,
    region: FloatArray | None = None,
    references: tuple[ReferenceConstraint, ...] | list[ReferenceConstraint] = (),
    skin_factory: SkinFactory | None = None,
    progress: ProgressFn | None = None,
) -> DeformData:
    """Build the per-frame pipeline of one character and method.

    Parameters
    ----------
    fine : TriMesh
        The character in its rest pose.
    rig : Rig
        With skin weights for the fine mesh's vertices.
    settings : DeformSettings, optional
    coarse : TriMesh, optional
        The skeleton-constrained coarse mesh (:func:`geometry.simplify.simplify_with_skeleton`);
        required for ``DUAL_RESOLUTION``.
    dmap : DisplacementMap, optional
        A binding of ``fine`` to ``coarse``; by default one is made against the smoothed rest
        coarse mesh (see the module notes).
    coarse_weights : (nc, J) sparse, optional
        Default: the fine weights interpolated at the coarse vertices (:func:`transfer_weights`).
    region : (n,) float64, optional
        Smoothing strength per fine vertex in ``[0, 1]`` (e.g. joints or a user selection with
        a fall-off from :func:`geometry.smoothing.region_falloff`); the coarse mesh takes the
        strength of its nearest fine vertex.  Default: smooth everywhere.  Outside the region
        the skin is LBS's (the radius constraint, too, acts on the region only; with
        ``DUAL_RESOLUTION`` the fine mesh blends from the rebuilt mesh to the fine LBS by the
        region's strength).
    references : sequence of ReferenceConstraint
        Reference-curve constraints (:mod:`geometry.reference`), held after the smoothing on
        the smoothed mesh (the coarse mesh with ``DUAL_RESOLUTION``, the fine one with
        ``TAUBIN_FULL``); the skinning-only methods ignore them.
    skin_factory : SkinFactory, optional
        Default: :func:`default_skin_factory` (:mod:`geometry.skinning`).
    progress : ProgressFn, optional
        May raise :class:`CancelledError`.

    Returns
    -------
    DeformData

    Raises
    ------
    GeometryError
        If the rig has no weights for the mesh, ``DUAL_RESOLUTION`` is asked without a coarse
        mesh, or the region holds no vertex.

    References
    ----------
    Chen, Wu, Lin, Su (2009), sections IV, IV-B, IV-D.
    """
    s = settings or DeformSettings()
    if rig.weights is None or rig.weights.shape[0] != fine.n_vertices:
        raise GeometryError("the rig has no skin weights for this mesh: bind the skin first")
    factory = skin_factory or default_skin_factory
    if progress is not None:
        progress(0.0, "preparing the deformation")
    # The compiled kernels (geometry.kernels) are made here, in the precompute, which the
    # application runs in a worker thread: the frames then never wait for a compile.
    kernels.warm_up()
    kind = "dqs" if s.method == Method.DQS else "lbs"
    skin_fine = factory(fine.vertices, rig.weights, kind)
    if s.method == Method.TAUBIN_FULL:
        built = _build_taubin_full(fine, rig, s, region, references)
    elif s.method == Method.DUAL_RESOLUTION:
        built = _build_dual_resolution(
            fine, rig, s, coarse, dmap, coarse_weights, region, references, factory, progress
        )
    else:
        built = _Built(bound_to=fine.vertices)
    inc = normals_precompute(fine.faces, fine.n_vertices)
    carried, normal_rows = _carried_normals(built, s, inc(fine.vertices))
    if progress is not None:
        progress(1.0, "deformation ready")
    return DeformData(
        fine, rig, s, coarse, built.coarse_weights, built.dmap, skin_fine, built.skin_coarse,
        built.taubin, inc, built.radius, carried, built.references, built.fine_region,
        built.interp, built.rest_delta, built.fine_rows, normal_rows, built.volume,
        built.interp_csr,
    )


@dataclass(frozen=True, eq=False)
class _Built:
    """What a method's builder adds to :class:`DeformData` (``None``: the method has none)."""

    bound_to: FloatArray  # (nc or n, 3) the rest shape the carried normals turn from
    taubin: TaubinData | None = None
    skin_coarse: SkinFn | None = None
    coarse_weights: sp.csr_array | None = None
    dmap: DisplacementMap | None = None
    radius: RadiusConstraint | None = None
    references: tuple[ReferenceData, ...] = ()
    fine_region: FloatArray | None = None
    interp: tuple[tuple[int, int, sp.csr_array], ...] | None = None
    rest_delta: FloatArray | None = None
    fine_rows: FloatArray | None = None
    volume: VolumeConstraint | None = None
    interp_csr: tuple[IntArray, IntArray, FloatArray] | None = None


def _build_taubin_full(
    fine: TriMesh,
    rig: Rig,
    s: DeformSettings,
    region: FloatArray | None,
    references: Sequence[ReferenceConstraint],
) -> _Built:
    """``TAUBIN_FULL``: Taubin smoothing of the skinned fine mesh, its radius constraint and
    reference curves (Chen et al. 2009, section IV-B, at full resolution)."""
    taubin = taubin_precompute(fine.faces, fine.n_vertices, weights=_region(region, fine))
    radius = None
    if s.keep_radius > 0:
        radius = radius_precompute(fine.vertices, rig.weights, rig, strength=s.keep_radius)
        if region is not None:
            radius = restrict_radius(radius, taubin.active)
    refs = tuple(reference_precompute(fine.vertices, fine.faces, rig, c) for c in references)
    return _Built(fine.vertices, taubin=taubin, radius=radius, references=refs)


def _dual_coarse_weights(
    fine: TriMesh,
    rig: Rig,
    coarse: TriMesh,
    coarse_weights: sp.csr_array | None,
    parts: tuple[IntArray, IntArray],
) -> sp.csr_array:
    """The coarse mesh's weights: given, or the fine weights transferred (part to part)."""
    cw = (
        transfer_weights(fine, rig.weights, coarse.vertices, parts=parts)
        if coarse_weights is None
        else sp.csr_array(coarse_weights)
    )
    if cw.shape != (coarse.n_vertices, rig.n_joints):
        raise GeometryError("coarse weights do not match the coarse mesh and the rig")
    return cw


def _dual_binding(
    fine: TriMesh,
    coarse: TriMesh,
    base: FloatArray,
    dmap: DisplacementMap | None,
    parts: tuple[IntArray, IntArray],
) -> tuple[DisplacementMap, FloatArray]:
    """The displacement map (given, or bound to the smoothed rest coarse mesh ``base``) and
    the rest coarse shape it is bound to."""
    if dmap is None:
        dm = displacement_bind(fine.vertices, base, coarse.faces, fine_parts=parts[0],
                               coarse_parts=parts[1])
        return dm, base
    if dmap.n_fine != fine.n_vertices or dmap.n_coarse != coarse.n_vertices:
        raise GeometryError("the displacement map belongs to other meshes: bind again")
    return dmap, coarse.vertices


def _dual_radius(
    rig: Rig,
    s: DeformSettings,
    coarse: TriMesh,
    base: FloatArray,
    cw: sp.csr_array,
    taubin: TaubinData,
    region: FloatArray | None,
) -> RadiusConstraint:
    """The coarse mesh's radius constraint, at the smoothed rest shape's radii."""
    strength = s.keep_radius * (RADIUS_WITH_VOLUME if s.keep_volume > 0 else 1.0)
    radius = radius_precompute(base, cw, rig, strength=strength)
    # The coarse mesh is skinned unsmoothed but its radii are kept at the smoothed
    # rest shape's: the difference is skinned radius that no pose took.
    pos = rig.positions
    d0, _ = segment_distance(coarse.vertices[radius.vertices], pos[radius.bone_a],
                             pos[radius.bone_b])
    radius = dataclasses.replace(radius, skin_offset=d0 - radius.radius)
    if region is not None:
        radius = restrict_radius(radius, taubin.active)
    return radius


def _correction_rows(
    fine: TriMesh, coarse: TriMesh, base: FloatArray, blend: sp.csr_array
) -> tuple[tuple[tuple[int, int, sp.csr_array], ...], FloatArray, FloatArray,
           tuple[IntArray, IntArray, FloatArray]]:
    """``rebuild="correction"``: the interpolation in float32 blocks of fine rows, the rest
    smoothing offsets, the fine rest positions as float32 coordinate rows and the whole
    interpolation's CSR arrays."""
    # float32 at the fine level: half the memory traffic of the per-frame product and
    # arithmetic; the result is added to the float64 rest positions as a displacement
    # that is exactly zero at rest, so the rest pose still round-trips exactly.
    full = _float32_csr(blend, FINE_DTYPE)
    interp = tuple(
        (a, min(a + FINE_BLOCK, fine.n_vertices), sp.csr_array(full[a:a + FINE_BLOCK]))
        for a in range(0, fine.n_vertices, FINE_BLOCK)
    )
    rest_delta = base - coarse.vertices
    fine_rows = np.ascontiguousarray(fine.vertices.T, dtype=FINE_DTYPE)
    csr = (full.indptr, full.indices, full.data)
    for a in (rest_delta, fine_rows, *csr):
        a.flags.writeable = False
    return interp, rest_delta, fine_rows, csr


def _build_dual_resolution(
    fine: TriMesh,
    rig: Rig,
    s: DeformSettings,
    coarse: TriMesh | None,
    dmap: DisplacementMap | None,
    coarse_weights: sp.csr_array | None,
    region: FloatArray | None,
    references: Sequence[ReferenceConstraint],
    factory: SkinFactory,
    progress: ProgressFn | None,
) -> _Built:
    """``DUAL_RESOLUTION``: the coarse mesh skinned and smoothed, the fine mesh bound to it
    (Chen et al. 2009, section IV-D), with the coarse radius, volume and reference curves."""
    if coarse is None:
        raise GeometryError("dual-resolution deformation needs a coarse mesh: simplify first")
    # Parts: a character modelled in pieces binds piece to piece (see matched_parts).
    parts = matched_parts(fine.vertices, fine.faces, coarse.vertices, coarse.faces)
    cw = _dual_coarse_weights(fine, rig, coarse, coarse_weights, parts)
    coarse_region = None
    if region is not None:
        _, near = cKDTree(fine.vertices).query(coarse.vertices)
        coarse_region = _region(region, fine)[near]  # type: ignore[index]
    taubin = taubin_precompute(coarse.faces, coarse.n_vertices, weights=coarse_region)
    if progress is not None:
        progress(0.3, "binding the fine mesh to the coarse mesh")
    base = taubin_solve(taubin, coarse.vertices, iterations=s.iterations, lam=s.lam, mu=s.mu)
    dm, bound_to = _dual_binding(fine, coarse, base, dmap, parts)
    blend = interpolation_matrix(dm)
    if coarse_weights is None and s.rebuild == "correction" and s.skinning == "dqs":
        # The fine skin is the coarse weights interpolated: fitted through that
        # interpolation they follow the fine weights more closely than the weights
        # transferred at the coarse vertices (see the module notes; with LBS the fit
        # measured no better, 29.5 % against 29.4 %), then averaged over the coarse mesh
        # so that the interpolation bends no fine detail (smooth_weights).
        cw = smooth_weights(coarse.faces, fit_coarse_weights(blend, rig.weights, cw))
    skin_coarse = factory(coarse.vertices, cw, s.skinning)
    radius = _dual_radius(rig, s, coarse, base, cw, taubin, region) if s.keep_radius > 0 else None
    refs = tuple(reference_precompute(coarse.vertices, coarse.faces, rig, c)
                 for c in references)
    volume = None
    if s.keep_volume > 0:
        volume = volume_precompute(base, coarse.faces, cw, rig, strength=s.keep_volume,
                                   region=coarse_region)
    fine_region = None
    if region is not None:
        fine_region = np.clip(_region(region, fine), 0.0, 1.0)  # type: ignore[arg-type]
    interp = rest_delta = fine_rows = csr = None
    if s.rebuild == "correction":
        # The binding only supplies interpolation weights here; the frames the normals
        # turn from are those of the smoothed rest coarse mesh, as the solve smooths.
        bound_to = base
        interp, rest_delta, fine_rows, csr = _correction_rows(fine, coarse, base, blend)
    return _Built(bound_to, taubin, skin_coarse, cw, dm, radius, refs, fine_region, interp,
                  rest_delta, fine_rows, volume, csr)


def _carried_normals(
    built: _Built, s: DeformSettings, rest_normals: FloatArray
) -> tuple[CarriedNormals | None, FloatArray | None]:
    """``carried_normals`` with a displacement map: the rest normals carried by the coarse
    surface, and with ``rebuild="correction"`` as float32 coordinate rows."""
    if built.dmap is None or not s.carried_normals:
        return None, None
    carried = carried_normals_precompute(built.dmap, rest_normals, built.bound_to)
    normal_rows = None
    if built.interp is not None:
        normal_rows = np.ascontiguousarray(carried.rest_normals.T, dtype=FINE_DTYPE)
        normal_rows.flags.writeable = False
    return carried, normal_rows


def deform_solve(
    data: DeformData, pose: Pose | FloatArray, *, with_normals: bool = True,
    reference: bool = False,
) -> DeformResult:
    """One frame of the pipeline.

    Parameters
    ----------
    data : DeformData
    pose : Pose or (J, 4, 4) float64
        A pose, or the skinning matrices ``M_j D_j^-1`` directly.
    with_normals : bool
        Compute the fine normals (False leaves zeros, e.g. for metrics).
    reference : bool
        Make the fine normals, the Taubin steps and the dual-resolution fine level with the
        numpy forms instead of the compiled kernels (:mod:`geometry.kernels`): the
        cross-check of the tests and the benchmarks' baseline.

    Returns
    -------
    DeformResult

    References
    ----------
    Chen, Wu, Lin, Su (2009), sections IV, IV-B, IV-D.
    """
    mats = skinning_matrices(data.rig, pose) if isinstance(pose, Pose) else np.asarray(pose)
    s = data.settings
    coarse_v = None
    if s.method in (Method.LBS, Method.DQS):
        fine_v = np.asarray(data.skin_fine(mats))
    elif s.method == Method.TAUBIN_FULL:
        assert data.taubin is not None
        fine_v = taubin_solve(data.taubin, data.skin_fine(mats), iterations=s.iterations,
                              lam=s.lam, mu=s.mu, reference=reference)
        if data.radius is not None:
            fine_v = radius_apply(data.radius, fine_v, mats, data.rig)
        for ref in data.references:
            fine_v = reference_solve(ref, fine_v, mats, data.rig)
    elif data.interp is not None:
        return _correction_solve(data, mats, with_normals=with_normals, reference=reference)
    else:
        assert data.dmap is not None
        _, coarse_v = _smoothed_coarse(data, mats, reference=reference)
        coarse_n = data.dmap.normals(coarse_v)
        fine_v = displacement_rebuild(data.dmap, coarse_v, coarse_normals=coarse_n)
        if data.fine_region is not None:
            lbs = np.asarray(data.skin_fine(mats))
            fine_v = lbs + data.fine_region[:, None] * (fine_v - lbs)
        if with_normals and data.carried is not None:
            fine_n = carried_normals(data.carried, coarse_v, coarse_n)
            return DeformResult(fine_v, fine_n, coarse_v)
    if with_normals:
        normals = (data.fine_normals.reference if reference else data.fine_normals)(fine_v)
    else:
        normals = np.zeros_like(fine_v)
    return DeformResult(fine_v, normals, coarse_v)


def _smoothed_coarse(
    data: DeformData, mats: FloatArray, skinned: FloatArray | None = None, *,
    reference: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """Skinned and smoothed (radius, reference curves held) coarse vertices, both ``(nc, 3)``."""
    assert data.taubin is not None and data.skin_coarse is not None
    s = data.settings
    if skinned is None:
        skinned = np.asarray(data.skin_coarse(mats))
    smooth = taubin_solve(data.taubin, skinned, iterations=s.iterations, lam=s.lam, mu=s.mu,
                          reference=reference)
    if data.radius is not None:
        # Dual quaternions keep a joint's volume, so what radius their skin still lacks is
        # mostly the bone segment not being the axis it turned about; linear blending
        # collapses joints, and that loss is the artifact the constraint is there to undo.
        # The smoothing's loss is measured against the same rest bone segment, so it is given
        # back in part too (SMOOTH_RADIUS_SHARE); a linear blend's collapse is given back whole.
        dqs = s.skinning == "dqs"
        smooth = radius_apply(data.radius, smooth, mats, data.rig, skinned=skinned,
                              skin_share=SKIN_RADIUS_SHARE if dqs else 1.0,
                              smooth_share=SMOOTH_RADIUS_SHARE if dqs else 1.0)
    # The volume is held before the reference curves, which set a silhouette on purpose.
    if data.volume is not None:
        smooth = volume_apply(data.volume, smooth, mats)
    for ref in data.references:
        smooth = reference_solve(ref, smooth, mats, data.rig)
    return skinned, smooth


def _float32_csr(m: sp.csr_array, dtype: type = np.float32) -> sp.csr_array:
    """``m`` with float32 values and int32 indices (less memory traffic per product)."""
    m = sp.csr_array(m)
    return sp.csr_array(
        (m.data.astype(dtype), m.indices.astype(np.int32), m.indptr.astype(np.int32)),
        shape=m.shape,
    )


def _correction_solve(
    data: DeformData, mats: FloatArray, *, with_normals: bool, reference: bool = False
) -> DeformResult:
    """``DUAL_RESOLUTION`` with ``rebuild="correction"`` (see the module notes)."""
    assert data.interp is not None and data.rest_delta is not None
    assert data.fine_rows is not None and data.coarse_weights is not None
    assert data.dmap is not None
    cw = data.coarse_weights
    n_j = mats.shape[0]
    assert data.coarse is not None
    cv = data.coarse.vertices
    # The coarse mesh's skin, as per-vertex blends that the fine level interpolates too.
    dqs = data.settings.skinning == "dqs"
    if dqs:
        skin = cw @ hierarchy_signed_dual_quaternions(mats, data.rig.parents)
        unit = skin / np.sqrt(np.einsum("ij,ij->i", skin[:, :4], skin[:, :4]))[:, None]
        skinned = apply_dual_quaternions(unit.T, cv.T)
        lin = quaternion_matrices(skin[:, :4])
    else:
        skin = cw @ np.ascontiguousarray(mats[:, :3, :]).reshape(n_j, 12)
        m34 = skin.reshape(-1, 3, 4)
        skinned = np.einsum("kab,kb->ka", m34[:, :, :3], cv) + m34[:, :, 3]
        lin = m34[:, :, :3].reshape(-1, 9)
    skinned, smooth = _smoothed_coarse(data, mats, skinned, reference=reference)
    # The rest pose's smoothing offset, turned by each coarse vertex's blended skinning
    # matrix: what the filter takes from the unposed shape (detail, not artifact) is given
    # back, so only what the pose changed stays smoothed and the rest pose is exact.
    rd = data.rest_delta
    turned = np.empty_like(rd)
    turned[:, 0] = lin[:, 0] * rd[:, 0] + lin[:, 1] * rd[:, 1] + lin[:, 2] * rd[:, 2]
    turned[:, 1] = lin[:, 3] * rd[:, 0] + lin[:, 4] * rd[:, 1] + lin[:, 5] * rd[:, 2]
    turned[:, 2] = lin[:, 6] * rd[:, 0] + lin[:, 7] * rd[:, 1] + lin[:, 8] * rd[:, 2]
    delta = smooth - skinned - turned
    # The fine skin is the coarse mesh's skin interpolated: its weights are the coarse weights
    # blended by the interpolation, and a blend is linear in the weights, so the per-joint
    # blend is made once per coarse vertex and carried to the fine vertices by the same
    # product as the correction and the normal frames.
    k = 3 + skin.shape[1]
    cols = [delta, skin]
    carried = with_normals and data.carried is not None and data.normal_rows is not None
    if carried:
        assert data.carried is not None
        cols.append(carried_rotations(data.carried, smooth, data.dmap.normals(smooth)))
    coarse_fields = np.hstack(cols).astype(data.interp[0][2].dtype)
    n = data.fine.n_vertices
    fine_v = np.empty((n, 3))
    fine_n = np.empty((n, 3)) if carried else None
    if data.interp_csr is not None and not reference and kernels.ready():
        # One compiled pass: each fine vertex's row of the product, its skin and its normal.
        kernels.fine_level_kernel(data.interp_csr, coarse_fields, data.fine_rows,
                                  data.fine.vertices, data.normal_rows, dqs, k, fine_v, fine_n)
    else:
        # Block by block, so that the product's rows, their transpose and the arithmetic stay
        # in the cache (whole-mesh temporaries of 110k vertices do not: half the time went to
        # memory).
        for a, b, block in data.interp:
            fine_block(coarse_fields, block, data.fine_rows[:, a:b], data.fine.vertices[a:b],
                        None if fine_n is None else data.normal_rows[:, a:b],  # type: ignore[index]
                        dqs, k, fine_v[a:b], None if fine_n is None else fine_n[a:b])
    if data.fine_region is not None:
        lbs = np.asarray(data.skin_fine(mats))
        fine_v = lbs + data.fine_region[:, None] * (fine_v - lbs)
    if fine_n is None:
        normals = data.fine_normals.reference if reference else data.fine_normals
        fine_n = normals(fine_v) if with_normals else np.zeros_like(fine_v)
    return DeformResult(fine_v, fine_n, skinned + delta)
