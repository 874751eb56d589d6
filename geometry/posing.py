"""Sketch posing's steps from a pixel stroke to a pose: curve, predicted limb, release pose.

The sketch controller (:mod:`app.controllers.sketch_controller`) captures the strokes and keeps
the state between them; these functions do the arithmetic on arrays.  A view-plane stroke
becomes a smooth 3D curve on the plane through the limb's start joint parallel to the view
(:func:`stroke_curve`); while it is drawn the predicted limb follows it (:func:`predict_limb`);
on release the limb, grown into child limbs when the stroke runs on past its tip, is laid along
the curve (:func:`release_pose`, :func:`chain_pose`).  A stroke on the ground along the limb's
shadow then gives its depth (:func:`shadow_depth_curve`).

References
----------
Chen, Wu, Lin, Su (2009), section III-B and Fig. 2: the stroke curve on the view plane, the
shadow on the ground plane, the limb's rotations from the change of its tangent direction.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from geometry.bones import pose_from_chain_positions
from geometry.camera import CameraState
from geometry.polyline import (
    cumulative_length,
    points_at,
    polyline_length,
    resample_polyline,
    segment_lengths,
)
from geometry.rig import Pose, Rig, forward_kinematics
from geometry.skeleton import fit_limb_curve
from geometry.sketch import (
    extend_chain,
    fit_chain_to_curve,
    predict_chain,
    project_to_ground,
    reconstruct_from_shadow,
    smooth_polyline,
)
from geometry.stroke_fit import (
    PlaneProjection,
    fit_chain_to_stroke,
    fit_chain_to_strokes,
    joints_from_lengths,
    view_projection,
)
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: a stroke is resampled to about this many pixels per point before smoothing
STROKE_SPACING_PX = 2.0
#: never more points than this in a stroke curve (keeps a move under a millisecond)
MAX_CURVE_POINTS = 400
#: pixels of stroke per NURBS control point: a hand-drawn elbow keeps its bend
NURBS_SPACING_PX = 10.0


def stroke_curve(
    pixels: FloatArray,
    camera: CameraState,
    *,
    point: FloatArray,
    normal: FloatArray,
    nurbs: bool = False,
) -> FloatArray:
    """A pixel stroke as a smooth 3D polyline on the plane through ``point`` normal to ``normal``.

    Parameters
    ----------
    pixels : (k, 2) float64
    camera : CameraState
    point, normal : (3,) float64
        The drawing plane.
    nurbs : bool
        Also fit the stroke with a least-squares NURBS curve (a control point every
        :data:`NURBS_SPACING_PX` pixels, :func:`geometry.skeleton.fit_limb_curve`) and sample
        it: the paper's stroke curve, used for the final pose; the live preview skips it.

    Returns
    -------
    (p, 3) float64
        Resampled about every :data:`STROKE_SPACING_PX` pixels and lightly smoothed (hand
        jitter); points whose ray misses the plane are dropped.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    length_px = polyline_length(px)
    n = int(np.clip(length_px / STROKE_SPACING_PX, 2, MAX_CURVE_POINTS))
    if px.shape[0] >= 2:
        px = smooth_polyline(resample_polyline(px, n), iterations=2)
    pts = camera.unproject_to_plane(px, point=point, normal=normal)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if nurbs and len(pts) >= 4 and length_px > 2 * NURBS_SPACING_PX:
        spacing = polyline_length(pts) * NURBS_SPACING_PX / length_px
        pts = fit_limb_curve(pts, ctrl_spacing=spacing).sample(len(pts))
    return pts


def stroke_polyline(
    pixels: FloatArray, camera: CameraState, *, point: FloatArray, normal: FloatArray
) -> FloatArray:
    """A pixel stroke's own points on the plane through ``point`` normal to ``normal``.

    What the release fits the limb to (:func:`chain_pose`): neither resampled nor smoothed, so
    its corners stay sharp; the fit averages the hand's jitter out along each bone.

    Parameters
    ----------
    pixels : (k, 2) float64
    camera : CameraState
    point, normal : (3,) float64

    Returns
    -------
    (p, 3) float64, p <= k
        Repeated pixels and points whose ray misses the plane are dropped.
    """
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if len(px) > 1:
        px = px[np.concatenate([[True], np.any(np.diff(px, axis=0) != 0, axis=1)])]
    pts = camera.unproject_to_plane(px, point=point, normal=normal)
    return pts[np.all(np.isfinite(pts), axis=1)]


def joint_positions(rig: Rig, pose: Pose) -> FloatArray:
    """World positions of the joints in a pose.

    Parameters
    ----------
    rig : Rig
        ``J`` joints.
    pose : Pose

    Returns
    -------
    (J, 3) float64
        The translations of :func:`geometry.rig.forward_kinematics`.
    """
    return forward_kinematics(rig, pose)[:, :3, 3]


def chain_pose(
    rig: Rig,
    pose: Pose,
    chain: IntArray,
    curve: FloatArray,
    *,
    stretch: bool = False,
) -> tuple[Pose, FloatArray]:
    """The pose that lays ``chain`` along ``curve`` (and the chain's fitted joint positions).

    Parameters
    ----------
    rig : Rig
    pose : Pose
        The pose before the stroke; joints off the chain keep their rotations.
    chain : (k,) int
        Joints of the limb from its start joint to its tip, each the parent of the next.
    curve : (p, 3) float64
        The limb's new curve, starting at (or near) the chain's start joint: the stroke's own
        points (:func:`stroke_polyline`) or any polyline.
    stretch : bool
        ``False``: bone lengths are kept and the bones are fitted to the curve's points, its
        corners kept (:func:`geometry.stroke_fit.fit_chain_to_stroke`).  ``True``: the joints
        are spread along the whole (lightly smoothed) curve and the bones take the length
        factors that put every joint there, so the limb's length becomes the curve's.

    Returns
    -------
    pose : Pose
        The new pose (:func:`geometry.bones.pose_from_chain_positions`).
    fitted : (k, 3) float64
        The chain's fitted joint positions.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    pos = joint_positions(rig, pose)
    if stretch:
        fitted = fit_chain_to_curve(pos[chain], smooth_polyline(curve, iterations=2),
                                    stretch=True)
    else:
        fitted = fit_chain_to_stroke(pos[chain], curve)
    new = pose_from_chain_positions(rig, chain, fitted, base_pose=pose, stretch=stretch)
    return new, fitted


def chain_length(rig: Rig, pose: Pose, chain: IntArray) -> float:
    """Length of a joint chain (the sum of its bones, ``chain`` a ``(k,)`` int run) in a pose."""
    return polyline_length(joint_positions(rig, pose)[chain])


def predict_limb(
    rig: Rig,
    positions: FloatArray,
    limbs: tuple[np.ndarray, ...],
    chain: IntArray,
    curve: FloatArray,
    *,
    normal: FloatArray,
    stretch: bool = False,
) -> FloatArray:
    """The predicted limb for a partial view-plane stroke (world positions of its joints).

    The chain grows into child limbs when the stroke runs past its tip
    (:func:`geometry.sketch.extend_chain`); joints the stroke reaches are fitted to it, the rest
    turn rigidly towards its end (:func:`geometry.sketch.predict_chain`).

    Parameters
    ----------
    rig : Rig
    positions : (J, 3) float64
        Joint positions of the current pose (:func:`joint_positions`).
    limbs : tuple of (m,) int64
        The rig's limbs (:func:`geometry.sketch.limb_chains`).
    chain : (k,) int
        The picked limb from the stroke's start joint to its tip.
    curve : (p, 3) float64
        The stroke so far on the view plane (:func:`stroke_curve`).
    normal : (3,) float64
        The view direction (the drawing plane's normal).
    stretch : bool
        Spread the chain over the whole stroke (it is then never grown).

    Returns
    -------
    (k', 3) float64, k' >= k
        Predicted positions of the (possibly grown) chain's joints.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    full = extend_chain(chain, positions, rig.parents, limbs, curve, normal=normal,
                        stretch=stretch)
    if stretch:
        return fit_chain_to_curve(positions[full], curve, stretch=True)
    return predict_chain(positions[full], curve)


def release_pose(
    rig: Rig,
    pose: Pose,
    positions: FloatArray,
    limbs: tuple[np.ndarray, ...],
    chain: IntArray,
    curve: FloatArray,
    *,
    normal: FloatArray,
    stretch: bool = False,
) -> tuple[Pose, np.ndarray]:
    """The pose a finished view-plane stroke makes, and the (possibly grown) chain it posed.

    Parameters
    ----------
    rig : Rig
    pose : Pose
        The pose before the stroke.
    positions : (J, 3) float64
        Joint positions of ``pose`` (:func:`joint_positions`).
    limbs : tuple of (m,) int64
        The rig's limbs (:func:`geometry.sketch.limb_chains`).
    chain : (k,) int
        The picked limb from the stroke's start joint to its tip.
    curve : (p, 3) float64
        The finished stroke on the view plane (:func:`stroke_polyline`).
    normal : (3,) float64
        The view direction (the drawing plane's normal).
    stretch : bool
        As in :func:`chain_pose`; a stretched chain is never grown.

    Returns
    -------
    pose : Pose
    chain : (k',) int64, k' >= k
        The chain posed: ``chain`` continued through the child limbs the stroke ran into.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    if stretch:
        full = extend_chain(chain, positions, rig.parents, limbs, curve, normal=normal,
                            stretch=True)
        return chain_pose(rig, pose, full, curve, stretch=True)[0], full
    fits: dict[int, FloatArray] = {}  # the last growth step's fit is the pose's: fit it once

    def fit(joints: FloatArray, stroke: FloatArray) -> FloatArray:
        if len(joints) not in fits:
            fits[len(joints)] = fit_chain_to_stroke(joints, stroke)
        return fits[len(joints)]

    full = extend_chain(chain, positions, rig.parents, limbs, curve, normal=normal, fit=fit)
    fitted = fit(np.asarray(positions)[full], curve)
    new_pose = pose_from_chain_positions(rig, full, fitted, base_pose=pose)
    return new_pose, full


def shadow_depth_curve(
    view_curve: FloatArray,
    view_camera: CameraState,
    ground_curve: FloatArray,
    start: FloatArray,
    *,
    up: FloatArray,
    height: float,
) -> FloatArray:
    """The limb's 3D curve from its view-plane curve and a stroke along its shadow.

    The ground stroke is moved to start at the shadow of the limb's start joint, then every
    point of the view curve slides along its viewing ray (of the camera the view stroke was
    drawn with) to where its shadow meets the ground stroke
    (:func:`geometry.sketch.reconstruct_from_shadow` with ``along_rays``).

    Parameters
    ----------
    view_curve : (p, 3) float64
        The view stroke's curve, starting at the limb's start joint.
    view_camera : CameraState
        The camera the view stroke was drawn with.
    ground_curve : (q, 3) float64
        The shadow stroke on the ground plane (:func:`stroke_curve` on that plane).
    start : (3,) float64
        The limb's start joint in the current pose.
    up : (3,) float64
        The ground plane's normal.
    height : float
        The ground plane is ``up . x = height``.

    Returns
    -------
    (p, 3) float64

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B and Fig. 2: depth from the shadow on the ground.
    """
    anchor = project_to_ground(np.asarray(start, dtype=np.float64)[None], up=up, height=height)
    ground = ground_curve - ground_curve[0] + anchor[0]
    _, _, forward = view_camera.frame()
    return reconstruct_from_shadow(
        view_curve, np.asarray(view_camera.position), ground, up=up, along_rays=True,
        parallel_direction=forward if view_camera.parallel_projection else None,
    )


#: a view this close to straight down (or up), sin of its angle to the vertical, sees no depth
#: in a shadow: every point's viewing ray falls on its own shadow
DEGENERATE_SHADOW_SIN = np.sin(np.radians(20.0))


@dataclass(frozen=True)
class ShadowDepth:
    """A limb's joints in space from its view stroke and its shadow stroke.

    Attributes
    ----------
    positions : (k, 3) float64
        The chain's joints, its bones at their lengths.
    from_lengths : bool
        The shadow could not give the depth (the view looks straight down at it), so the depth
        along each bone comes from its length and its length on screen alone, the bone pointing
        away from the view.
    message : str
        A sentence for the status bar when ``from_lengths``, else empty.
    """

    positions: FloatArray
    from_lengths: bool = False
    message: str = ""


def _depth_from_lengths(
    view: PlaneProjection, view_curve: FloatArray, lengths: FloatArray, root: FloatArray
) -> FloatArray:
    """Joints along the view stroke's rays, each at its bone's length from the one before.

    The joints' images are put on the view curve at their arc-length fractions of the chain;
    each joint then slides along its viewing ray to the bone's length from the joint before
    (the depth change along a bone is known from its length and its image up to a sign), on
    the side away from the eye.
    """
    arc = cumulative_length(view_curve)
    at = np.concatenate([[0.0], np.cumsum(lengths)]) / max(lengths.sum(), 1e-12) * arc[-1]
    images = points_at(view_curve, arc, at)
    origins, dirs = view.rays(images)
    out = [np.asarray(root, dtype=np.float64)]
    for j, length in enumerate(lengths, start=1):
        rel = origins[j] - out[-1]
        half = float(dirs[j] @ rel)
        disc = half * half - float(rel @ rel) + float(length) ** 2
        out.append(origins[j] + (-half + np.sqrt(max(disc, 0.0))) * dirs[j])
    return np.array(out)


def shadow_depth(
    view_curve: FloatArray,
    view_camera: CameraState,
    ground_curve: FloatArray,
    chain: FloatArray,
    *,
    up: FloatArray,
    height: float,
    quick: bool = False,
) -> ShadowDepth:
    """The limb in space from its view stroke and its shadow, its bones kept to their lengths.

    A bone's image on the view plane and its length give its change of depth up to a sign; the
    shadow stroke picks the signs and the fit refines: the chain's bones are turned so that its
    image through the view camera lies along the view stroke and its shadow along the ground
    stroke (:func:`geometry.stroke_fit.fit_chain_to_strokes`, started from the joints the bone
    lengths and the shadow give, :func:`geometry.stroke_fit.joints_from_lengths`, and from the
    ray/shadow crossings of :func:`shadow_depth_curve`; the better fit is kept).  Where the
    shadow says nothing of depth (the view stroke was drawn looking straight down) the depths
    come from the bone lengths alone and the result says so.

    Parameters
    ----------
    view_curve : (p, 3) float64
        The view stroke on the view plane through the chain's start (:func:`stroke_polyline`),
        starting at the chain's start joint.
    view_camera : CameraState
        The camera the view stroke was drawn with.
    ground_curve : (q, 3) float64
        The shadow stroke on the ground plane; it is moved to start at the start joint's shadow.
    chain : (k, 3) float64
        The chain's joints now (after the view stroke): its start and its bone lengths.
    up : (3,) float64
        The ground plane's normal.
    height : float
        The ground plane is ``up . x = height``.
    quick : bool
        Only the chain laid along the ray/shadow crossings (the live preview while the shadow
        stroke is drawn: a few milliseconds).

    Returns
    -------
    ShadowDepth

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B and Fig. 2: depth from the shadow on the ground.
    """
    chain = np.asarray(chain, dtype=np.float64)
    root = chain[0]
    view_curve = np.asarray(view_curve, dtype=np.float64)
    view_curve = view_curve - view_curve[0] + root
    lengths = segment_lengths(chain)
    u = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    anchor = project_to_ground(root[None], up=u, height=height)[0]
    ground = np.asarray(ground_curve, dtype=np.float64)
    ground = ground - ground[0] + anchor
    _, _, forward = view_camera.frame()
    view = view_projection(view_camera, root)
    flat = bool(np.linalg.norm(forward - (forward @ u) * u) < DEGENERATE_SHADOW_SIN)
    if flat or len(view_curve) < 2 or len(ground) < 2:
        start = _depth_from_lengths(view, view_curve, lengths, root)
        positions = fit_chain_to_strokes(start, [(view, view_curve)]).positions
        return ShadowDepth(positions, True, (
            "The view looks straight down on the shadow, which then gives no depth: each "
            "bone's depth comes from its length, pointing away from the view; draw the limb "
            "from the side and then its shadow to set it."))
    shade = PlaneProjection(anchor, u, direction=u)
    crossing = shadow_depth_curve(view_curve, view_camera, ground_curve, root, up=u,
                                  height=height)
    if quick:
        return ShadowDepth(fit_chain_to_curve(chain, crossing))
    starts = [joints_from_lengths(view, view_curve, shade, ground, lengths),
              fit_chain_to_curve(chain, crossing)]
    strokes = [(view, view_curve), (shade, ground)]
    best = min((fit_chain_to_strokes(s, strokes, shift=True) for s in starts),
               key=lambda f: f.cost)
    return ShadowDepth(best.positions)
