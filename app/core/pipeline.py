"""The deformation pipeline of a document, without Qt: settings, coarse size, precompute.

The window's Deformation dock (:mod:`app.controllers.deform_controller`, in a worker thread) and
the command line (``dualpose render``, ``dualpose export --corrective``) build the same pipeline
from a document's :class:`app.document.document.SmoothingSettings`: the method and Taubin
steps, the skeleton-constrained coarse mesh for the dual-resolution method, the smoothing region
and the reference curves.  Here is the one place that turns those settings into
:func:`geometry.deform.deform_precompute` calls.

References
----------
Chen, Wu, Lin, Su (2009), sections IV-B (smoothing, reference curves) and IV-D (dual resolution).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from app.document.document import DocumentState, ReferenceCurve, SmoothingSettings
from geometry import simplify
from geometry.deform import REBUILDS, DeformData, DeformSettings, Method, deform_precompute
from geometry.errors import DualPoseError, GeometryError
from geometry.mesh import TriMesh
from geometry.reference import ReferenceConstraint
from geometry.region import REGION_MODES, region_weights
from geometry.rig import Rig
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from geometry.smoothing import NO_VERTEX, check_parameters

#: small meshes keep at least this many coarse faces (every limb must survive the simplification)
MIN_COARSE_FACES = simplify.MIN_COARSE_FACES

#: the document's method names and the geometry's
METHODS: dict[str, Method] = {
    "LBS": Method.LBS,
    "DQS": Method.DQS,
    "TAUBIN_FULL": Method.TAUBIN_FULL,
    "DUAL_RESOLUTION": Method.DUAL_RESOLUTION,
}
#: largest coarse size, as a fraction of the fine faces (simplification needs a smaller mesh)
MAX_COARSE_FRACTION = 0.5
#: widest fall-off of a smoothing region, in edge rings
MAX_FALLOFF = 20


def validate_smoothing(settings: SmoothingSettings) -> None:
    """Raise :class:`DualPoseError` with a user-facing message unless ``settings`` is usable."""
    if settings.method not in METHODS.values():
        raise GeometryError(
            f"unknown deformation method {settings.method!r}: choose one of {', '.join(METHODS)}"
        )
    try:
        check_parameters(float(settings.lam), float(settings.mu), int(settings.iterations))
    except DualPoseError as exc:
        raise GeometryError(
            f"{exc}. The Taubin filter needs λ in (0, 1), μ < -λ and a positive pass band "
            f"1/λ + 1/μ (the paper: λ = 0.5, μ = -0.526); nothing was changed"
        ) from None
    if not 0.0 < settings.coarse_fraction <= MAX_COARSE_FRACTION:
        raise GeometryError(
            f"the coarse size must lie in (0, {100 * MAX_COARSE_FRACTION:g}] % of the faces, got "
            f"{100 * settings.coarse_fraction:g} %; nothing was changed"
        )
    if settings.rebuild not in REBUILDS:
        raise GeometryError(
            f"unknown fine-mesh rebuild {settings.rebuild!r}: choose one of {', '.join(REBUILDS)}"
        )
    if settings.region not in REGION_MODES:
        raise GeometryError(
            f"unknown smoothing region {settings.region!r}: choose one of {', '.join(REGION_MODES)}"
        )
    if not 0 <= int(settings.falloff) <= MAX_FALLOFF:
        raise GeometryError(
            f"the fall-off must lie between 0 and {MAX_FALLOFF} edge rings, got "
            f"{settings.falloff}; nothing was changed"
        )
    if settings.region == "SELECTION" and not settings.selection:
        raise GeometryError(f"{NO_VERTEX} (Select Region: drag a lasso over the mesh); nothing "
                            "was changed")


def deform_settings(settings: SmoothingSettings) -> DeformSettings:
    """The geometry pipeline's options for the document's settings (validated first)."""
    validate_smoothing(settings)
    return DeformSettings(
        method=settings.method,
        iterations=int(settings.iterations),
        lam=float(settings.lam),
        mu=float(settings.mu),
        rebuild=settings.rebuild,
        keep_volume=1.0 if settings.keep_volume else 0.0,
    )


def coarse_target(n_faces: int, fraction: float) -> int:
    """Coarse face count for a fraction of ``n_faces``: at least :data:`MIN_COARSE_FACES`,
    at most half the faces."""
    return simplify.default_target(n_faces, fraction=fraction, floor=MIN_COARSE_FACES)


@dataclasses.dataclass(frozen=True)
class Prepared:
    """A finished precompute: the pipeline and the coarse mesh it used (or None)."""

    data: DeformData
    coarse: TriMesh | None
    seconds: float


def pipeline_key(mesh: TriMesh | None, rig: Rig | None,
                 sm: SmoothingSettings) -> tuple[Any, ...] | None:
    """What the pipeline of these settings depends on; None for LBS (or nothing to deform)."""
    if sm.method is Method.LBS or mesh is None or rig is None or rig.weights is None:
        return None
    if rig.weights.shape[0] != mesh.n_vertices:
        return None
    coarse = sm.coarse_fraction if sm.method is Method.DUAL_RESOLUTION else None
    region: tuple[Any, ...] = (sm.region,)
    if sm.region != "EVERYWHERE":
        region += (sm.falloff, sm.selection if sm.region == "SELECTION" else None)
    dual = sm.method is Method.DUAL_RESOLUTION
    rebuild = (sm.rebuild, sm.keep_volume) if dual else None
    return (mesh, rig, sm.method, sm.iterations, sm.lam, sm.mu, coarse, region, sm.references,
            rebuild)


def reference_constraints(curves: tuple[ReferenceCurve, ...]) -> list[ReferenceConstraint]:
    """The geometry's constraints of the document's reference curves."""
    return [ReferenceConstraint(np.asarray(c.limb, dtype=np.int64), np.asarray(c.params),
                                np.asarray(c.radii)) for c in curves]


def prepare(
    mesh: TriMesh,
    rig: Rig,
    settings: DeformSettings,
    *,
    target_faces: int,
    coarse: TriMesh | None = None,
    smoothing: SmoothingSettings | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> Prepared:
    """Simplify (dual-resolution, unless ``coarse`` is given) and precompute the pipeline.

    ``smoothing`` brings the region and the reference curves.  Runs in a worker thread
    (pymeshlab through :class:`app.controllers.worker.Worker`).
    """
    sm = smoothing or SmoothingSettings()
    region = region_weights(sm.region, mesh.faces, mesh.vertices, rig=rig,
                            selection=np.asarray(sm.selection, dtype=np.int64),
                            falloff=int(sm.falloff))
    t = time.perf_counter()
    report = progress or (lambda _f, _m="": None)
    if settings.method == Method.DUAL_RESOLUTION and coarse is None:
        report(0.0, f"simplifying to {target_faces:,} faces")
        pts, ends = rig_skeleton_points(rig)
        coarse = simplify_with_skeleton(
            mesh, pts, ends, target_faces=target_faces,
            progress=lambda f, m="": report(0.7 * f, m),
        ).coarse
    if settings.method != Method.DUAL_RESOLUTION:
        coarse = None
    data = deform_precompute(
        mesh, rig, settings=settings, coarse=coarse, region=region,
        references=reference_constraints(sm.references),
        progress=lambda f, m="": report(0.7 + 0.3 * f, m),
    )
    return Prepared(data, coarse, time.perf_counter() - t)


def prepare_state(
    state: DocumentState,
    *,
    progress: Callable[[float, str], None] | None = None,
) -> Prepared | None:
    """The pipeline of a document's mesh, rig and smoothing settings (None for plain LBS).

    Raises
    ------
    DualPoseError
        When the settings are unusable or the rig has no weights for the mesh.
    """
    sm = state.smoothing
    mesh, rig = state.mesh, state.rig
    if sm.method is Method.LBS or mesh is None or rig is None:
        return None
    if rig.weights is None or rig.weights.shape[0] != mesh.n_vertices:
        raise GeometryError("the rig has no skin weights for this mesh: bind the skin first")
    return prepare(mesh, rig, deform_settings(sm),
                   target_faces=coarse_target(mesh.n_faces, sm.coarse_fraction),
                   smoothing=sm, progress=progress)


def with_method(state: DocumentState, method: str | None) -> DocumentState:
    """The document deformed by ``method`` instead of its own (None: as it is)."""
    if method is None:
        return state
    return dataclasses.replace(state, smoothing=dataclasses.replace(state.smoothing,
                                                                    method=method))
