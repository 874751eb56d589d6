"""Reference curves: a curve drawn beside a limb sets the limb's radius, held in every frame.

The user draws a curve beside a limb on the view plane.  :func:`reference_from_curve` finds the
limb (:func:`geometry.smoothing.pick_limb`) and the radius profile the curve's distance to the
limb's skeleton curve sets (:func:`geometry.smoothing.radius_profile`); the result, a
:class:`ReferenceConstraint`, is plain numbers (joint indices, arc-length fractions, radii) that
a document can store.  :func:`reference_precompute` picks the limb's vertices of a mesh (the
coarse mesh of the dual structure, or the fine mesh) and factorizes the constrained smoothing
system once; :func:`reference_solve` applies it to a posed mesh, with the limb's skeleton curve
in that pose, so the posed limb keeps the silhouette of the drawn curve.

A limb is a chain of the rig's joints (:func:`geometry.sketch.limb_chains`); its skeleton curve
is the polyline through the chain's joints, whose arc-length fractions a rigid pose keeps.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (constrained smoothing with a reference curve:
E = Σ_R L(v) + w_c |d(v, p(v)) - r_p(v)|).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from geometry.camera import CameraState
from geometry.errors import GeometryError
from geometry.rig import Rig
from geometry.sketch import limb_chains
from geometry.smoothing import (
    ConstrainedData,
    RadiusProfile,
    constrained_precompute,
    constrained_solve,
    pick_limb,
    project_to_polyline,
    radius_profile,
)
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: a reference curve farther from its limb than this many times the limb's thickness is no
#: reference of that limb
FAR_FACTOR = 3.0
#: constrained vertices lie within this many times the limb's thickness of its skeleton curve
#: (keeps stray parts, e.g. teeth next to a jaw, out of the limb's region)
REGION_FACTOR = 3.0
#: vertices sampled to measure the limbs' thickness when a curve is drawn
THICKNESS_SAMPLES = 20000


@dataclass(frozen=True, eq=False)
class ReferenceConstraint:
    """The radius profile a reference curve sets along one limb.

    Parameters
    ----------
    limb : (k,) int64
        Joint indices of the limb, from its start to its tip (each the parent of the next).
    params : (m,) float64
        Increasing arc-length fractions along the limb's skeleton curve.
    radii : (m,) float64
        Radius at each fraction (world units).
    weight : float
        ``w_c``, the pull towards the radius against the smoothness term.
    """

    limb: IntArray
    params: FloatArray
    radii: FloatArray
    weight: float = 1.0

    def __post_init__(self) -> None:
        limb = np.asarray(self.limb, dtype=np.int64).reshape(-1)
        params = np.asarray(self.params, dtype=np.float64).reshape(-1)
        radii = np.asarray(self.radii, dtype=np.float64).reshape(-1)
        if limb.size < 2:
            raise GeometryError("a reference curve's limb needs at least two joints")
        if params.size < 2 or params.shape != radii.shape:
            raise GeometryError("a reference curve's profile needs two or more (param, radius)")
        if np.any(np.diff(params) <= 0) or params[0] < 0 or params[-1] > 1:
            raise GeometryError("a reference curve's params must increase within [0, 1]")
        if not np.all(np.isfinite(radii)) or np.any(radii < 0):
            raise GeometryError("a reference curve's radii must be finite and >= 0")
        if not self.weight > 0:
            raise GeometryError(f"the constraint weight must be positive, got {self.weight}")
        for a in (limb, params, radii):
            a.flags.writeable = False
        object.__setattr__(self, "limb", limb)
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "radii", radii)

    @property
    def profile(self) -> RadiusProfile:
        return RadiusProfile(self.params, self.radii)


def rig_limbs(rig: Rig) -> tuple[IntArray, ...]:
    """The rig's limbs that move skin (a chain of helper joints with no weight is none).

    Returns
    -------
    tuple of (k,) int64
        As :func:`geometry.sketch.limb_chains`.
    """
    limbs = limb_chains(rig.parents)
    if rig.weights is None:
        return limbs
    used = np.asarray(rig.weights.sum(axis=0)).ravel() > 0
    return tuple(c for c in limbs if used[c[1:]].any())


def limb_assignment(
    vertices: FloatArray, polylines: list[FloatArray]
) -> tuple[IntArray, FloatArray, FloatArray]:
    """The nearest limb of each vertex, the distance to it and the arc-length fraction there.

    Parameters
    ----------
    vertices : (n, 3) float64
    polylines : list of (k, 3) float64
        Skeleton curves of the limbs.

    Returns
    -------
    limb : (n,) int64
    distance : (n,) float64
    param : (n,) float64
    """
    v = np.asarray(vertices, dtype=np.float64)
    best = np.full(v.shape[0], np.inf)
    limb = np.zeros(v.shape[0], dtype=np.int64)
    param = np.zeros(v.shape[0])
    for k, line in enumerate(polylines):
        foot, t = project_to_polyline(v, line)
        d = np.linalg.norm(v - foot, axis=1)
        better = d < best
        best[better] = d[better]
        limb[better] = k
        param[better] = t[better]
    return limb, best, param


def limb_thickness(vertices: FloatArray, polylines: list[FloatArray]) -> FloatArray:
    """Median distance of each limb's vertices to its skeleton curve (``inf`` with none).

    Parameters
    ----------
    vertices : (n, 3) float64
    polylines : list of (k, 3) float64

    Returns
    -------
    (L,) float64
    """
    limb, dist, _ = limb_assignment(vertices, polylines)
    out = np.full(len(polylines), np.inf)
    for k in range(len(polylines)):
        d = dist[limb == k]
        if d.size:
            out[k] = float(np.median(d))
    return out


def reference_from_curve(
    curve: FloatArray,
    rig: Rig,
    joint_positions: FloatArray,
    vertices: FloatArray,
    *,
    weight: float = 1.0,
    far_factor: float = FAR_FACTOR,
) -> ReferenceConstraint:
    """The constraint a reference curve drawn beside a limb (in the current pose) sets.

    Parameters
    ----------
    curve : (q, 3) float64
        The drawn curve lifted to 3D (on the view plane at the limb's depth).
    rig : Rig
    joint_positions : (J, 3) float64
        The joints in the pose the curve was drawn in.
    vertices : (n, 3) float64
        The mesh in that pose (sets each limb's thickness).
    weight : float
        ``w_c``.
    far_factor : float
        A curve farther from every limb than this many times its thickness is rejected.

    Returns
    -------
    ReferenceConstraint

    Raises
    ------
    GeometryError
        When the curve lies far from every limb, covers no length of its limb, or the rig has
        no limb.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B.
    """
    limbs = rig_limbs(rig)
    if not limbs:
        raise GeometryError("the rig has no limb to draw a reference curve beside")
    pos = np.asarray(joint_positions, dtype=np.float64)
    lines = [pos[c] for c in limbs]
    v = np.asarray(vertices, dtype=np.float64)
    # A median thickness needs no 100k vertices: a spread-out sample of ~20k keeps the release
    # of the stroke quick on a big mesh.
    thick = limb_thickness(v[:: max(1, v.shape[0] // THICKNESS_SAMPLES)], lines)
    finite = thick[np.isfinite(thick)]
    if finite.size == 0:
        raise GeometryError("no limb of the rig holds mesh vertices: bind the skin first")
    k = pick_limb(curve, lines, max_distance=far_factor * float(finite.max()))
    if not np.isfinite(thick[k]):
        raise GeometryError(
            "the reference curve is nearest a limb without skin: draw it beside a limb of the "
            "character"
        )
    prof = radius_profile(curve, lines[k], max_distance=far_factor * float(thick[k]))
    logger.info("reference curve on limb %d: radius %.3g-%.3g (thickness %.3g)", k,
                prof.radii.min(), prof.radii.max(), thick[k])
    return ReferenceConstraint(limbs[k], prof.params, prof.radii, float(weight))


@dataclass(frozen=True, eq=False)
class ReferenceData:
    """A reference constraint prepared for one mesh: the limb's region, factorized.

    Parameters
    ----------
    constraint : ReferenceConstraint
    region : (r,) int64
        The constrained vertices.
    system : ConstrainedData
    """

    constraint: ReferenceConstraint
    region: IntArray
    system: ConstrainedData


def reference_precompute(
    vertices: FloatArray,
    faces: IntArray,
    rig: Rig,
    constraint: ReferenceConstraint,
) -> ReferenceData:
    """Pick the limb's vertices the profile covers and factorize their smoothing system.

    Parameters
    ----------
    vertices : (n, 3) float64
        The rest mesh (coarse or fine) in the rig's rest pose.
    faces : (m, 3) int64
    rig : Rig
    constraint : ReferenceConstraint

    Returns
    -------
    ReferenceData

    Raises
    ------
    GeometryError
        When the limb's joints are not in the rig, or no vertex of this mesh lies along the
        span the curve covers.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B.
    """
    limb = constraint.limb
    if limb.max() >= rig.n_joints or np.any(rig.parents[limb[1:]] != limb[:-1]):
        raise GeometryError("a reference curve belongs to another rig: clear it and draw again")
    limbs = rig_limbs(rig)
    pos = rig.positions
    lines = [pos[c] for c in limbs]
    matches = [i for i, c in enumerate(limbs) if np.array_equal(c, limb)]
    if matches:
        k = matches[0]
    else:  # a chain of helper joints: still a limb of its own
        lines.append(pos[limb])
        k = len(lines) - 1
    v = np.asarray(vertices, dtype=np.float64)
    which, dist, t = limb_assignment(v, lines)
    mine = which == k
    if not mine.any():
        raise GeometryError("no vertex lies along the reference curve's limb: draw it again")
    thick = float(np.median(dist[mine]))
    lo, hi = constraint.profile.span
    region = mine & (t >= lo) & (t <= hi) & (dist <= REGION_FACTOR * thick)
    if not region.any():
        raise GeometryError(
            "no vertex lies along the part of the limb the reference curve covers: draw it "
            "along more of the limb"
        )
    system = constrained_precompute(v, faces, region, weight=constraint.weight)
    return ReferenceData(constraint, system.region, system)


def reference_solve(data: ReferenceData, vertices: FloatArray, matrices: FloatArray,
                    rig: Rig) -> FloatArray:
    """Hold the limb's region at the reference radius around its posed skeleton curve.

    Parameters
    ----------
    data : ReferenceData
    vertices : (n, 3) float64
        Posed (skinned, smoothed) positions of the mesh :func:`reference_precompute` saw; not
        modified.
    matrices : (J, 4, 4) float64
        Skinning matrices ``M_j D_j^-1`` of the pose.
    rig : Rig

    Returns
    -------
    (n, 3) float64

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B.
    """
    limb = data.constraint.limb
    rest = rig.positions[limb]
    m = np.asarray(matrices, dtype=np.float64)[limb]
    posed = np.einsum("jab,jb->ja", m[:, :3, :3], rest) + m[:, :3, 3]
    return constrained_solve(data.system, vertices, posed, data.constraint.profile)


def lift_to_limbs(
    pixels: FloatArray, camera: CameraState, polylines: list[FloatArray]
) -> FloatArray:
    """A curve drawn on the screen, lifted to 3D at the depth of the limb nearest each point.

    The curve is drawn on the view plane beside a limb; each of its pixels is put on the plane
    parallel to the view plane through the point of the limbs' skeleton curves nearest it on
    the screen, so that its 3D distance to the limb is its distance on the view plane.

    Parameters
    ----------
    pixels : (q, 2) float64
        Widget pixels of the drawn curve.
    camera : CameraState
    polylines : list of (k, 3) float64
        The limbs' skeleton curves in the displayed pose.

    Returns
    -------
    (q, 3) float64
        NaN rows where no limb is in front of the camera.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B (a reference curve drawn beside the limb).
    """
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    _, _, forward = camera.frame()
    eye = np.asarray(camera.position, dtype=np.float64)
    best = np.full(px.shape[0], np.inf)
    depth = np.full(px.shape[0], np.nan)
    for line in polylines:
        pts = np.asarray(line, dtype=np.float64).reshape(-1, 3)
        scr = camera.project(pts)
        dep = (pts - eye) @ forward
        for s in range(pts.shape[0] - 1):
            a, b = scr[s], scr[s + 1]
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
                continue
            ab = b - a
            den = float(ab @ ab)
            t = np.zeros(px.shape[0]) if den == 0 else np.clip((px - a) @ ab / den, 0.0, 1.0)
            d = np.linalg.norm(px - (a + t[:, None] * ab), axis=1)
            better = d < best
            best[better] = d[better]
            depth[better] = dep[s] + t[better] * (dep[s + 1] - dep[s])
    origins, dirs = camera.rays(px)
    along = (origins - eye) @ forward
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (depth - along) / (dirs @ forward)
    return origins + dirs * t[:, None]
