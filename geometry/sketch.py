"""Stroke processing and limb fitting for sketch-based key-pose editing.

The user draws a limb's new curve on the plane through its start point parallel to the view
plane, then (optionally) its shadow on the ground plane.  This module works on the strokes once
they are 3D polylines (unprojection is :mod:`geometry.camera`'s job): it checks them, resamples and
smooths them, fits the limb's joint chain to them with the bone lengths preserved, predicts the
final curve from a partial stroke, rebuilds depth from the shadow, and gives the rotation of each
bone as the change of its direction.

References
----------
Chen, Wu, Lin, Su (2009), section III-B and Fig. 2: view-plane stroke, ground-plane shadow,
rotation at each point from the change of tangent direction.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.picking import segment_distances
from geometry.polyline import (
    cumulative_length,
    points_at,
    polyline_length,
    resample_polyline,
    segment_lengths,
)
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)


def smooth_polyline(points: FloatArray, *, iterations: int = 3, weight: float = 0.5) -> FloatArray:
    """Laplacian smoothing of a polyline's interior points (ends fixed): removes hand jitter."""
    out = np.array(points, dtype=np.float64)
    for _ in range(iterations):
        if out.shape[0] < 3:
            break
        mid = 0.5 * (out[:-2] + out[2:])
        out[1:-1] += weight * (mid - out[1:-1])
    return out


@dataclass(frozen=True)
class StrokeCheck:
    """Whether a 2D stroke can pose a limb, and if not, a sentence saying why."""

    ok: bool
    reason: str = ""


def check_stroke(
    pixels: FloatArray, *, min_length: float = 12.0, max_turn_degrees: float = 150.0
) -> StrokeCheck:
    """Reject strokes that cannot be meant as a limb curve.

    Parameters
    ----------
    pixels : (k, 2) float64
        The stroke in screen pixels.
    min_length : float
        Shorter strokes count as a click.
    max_turn_degrees : float
        A turn sharper than this between stretches of the stroke means it doubles back.
    """
    pts = np.asarray(pixels, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] < 2 or polyline_length(pts) < min_length:
        return StrokeCheck(False, "That was a click, not a stroke: drag along the new limb curve.")
    # Compare directions over stretches of ~8% of the stroke, so pixel jitter is no reversal.
    n = 25
    sampled = resample_polyline(pts, n)
    d = np.diff(sampled, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    gap = 2
    cosines = np.einsum("ij,ij->i", d[:-gap], d[gap:])
    if cosines.size and cosines.min() < np.cos(np.radians(max_turn_degrees)):
        return StrokeCheck(
            False, "The stroke doubles back on itself: draw the limb in one direction."
        )
    return StrokeCheck(True)


def _advance_on_polyline(
    curve: FloatArray, seg_start: int, s_start: float, center: FloatArray, radius: float
) -> tuple[int, float, FloatArray] | None:
    """First point of ``curve`` after (seg_start, s_start) at distance ``radius`` from center."""
    for i in range(seg_start, curve.shape[0] - 1):
        a, b = curve[i], curve[i + 1]
        ab = b - a
        ac = a - center
        qa = float(ab @ ab)
        if qa <= 0.0:
            continue
        qb = 2.0 * float(ab @ ac)
        qc = float(ac @ ac) - radius * radius
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:
            continue
        root = np.sqrt(disc)
        lo = s_start if i == seg_start else 0.0
        for s in sorted(((-qb - root) / (2 * qa), (-qb + root) / (2 * qa))):
            if lo - 1e-12 <= s <= 1.0:
                return i, float(s), a + s * ab
    return None


def fit_chain_to_curve(
    chain: FloatArray, curve: FloatArray, *, stretch: bool = False
) -> FloatArray:
    """Lay a joint chain along a curve.

    Parameters
    ----------
    chain : (k, 3) float64
        Current joint positions of the limb, from its start to its tip.
    curve : (p, 3) float64
        The new limb curve, starting at (or near) ``chain[0]``.
    stretch : bool
        ``False`` (default): bone lengths are preserved — each joint goes to the first point of
        the curve at its bone's length from the previous joint; the first joint the curve cannot
        reach points at the curve's end, and the chain continues straight from there (along
        the curve's last direction when its end is too close to give one).  ``True``: the joints are
        spread along the curve at the same arc-length fractions as before, so the limb takes the
        curve's length.

    Returns
    -------
    (k, 3) float64
        New joint positions; ``[0]`` stays at ``chain[0]``.
    """
    chain, curve, lengths = chain_and_curve(chain, curve)
    if stretch:
        frac = cumulative_length(chain) / max(lengths.sum(), 1e-12)
        s = cumulative_length(curve)
        return points_at(curve, s, frac * s[-1])
    placed, _, _ = lay_on_curve(curve, chain[0], lengths)
    return continue_straight(placed, curve, lengths)


def chain_and_curve(
    chain: FloatArray, curve: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A fit's inputs checked: the ``(k, 3)`` chain, the curve moved to start at its start, and
    its ``(k - 1,)`` bone lengths.

    The stroke starts where the user pressed, which is on the limb: it is moved to the chain's
    start joint.
    """
    chain = np.asarray(chain, dtype=np.float64)
    curve = np.asarray(curve, dtype=np.float64)
    if chain.shape[0] < 2 or curve.shape[0] < 2:
        raise GeometryError("fitting a limb needs a chain and a curve of at least two points")
    return chain, curve - curve[0] + chain[0], segment_lengths(chain)


def lay_on_curve(
    curve: FloatArray, first: FloatArray, lengths: FloatArray
) -> tuple[FloatArray, int, float]:
    """Joints on a curve, each the first point at its bone's length from the one before.

    Parameters
    ----------
    curve : (p, 3) float64
    first : (3,) float64
        The first joint.
    lengths : (b,) float64
        Bone lengths.

    Returns
    -------
    placed : (j + 1, 3) float64
        ``first`` and the ``j <= b`` joints the curve reaches.
    j : int
        How many bones lie on the curve.
    arc : float
        Arc length along the curve of the last placed joint.
    """
    out = [np.asarray(first, dtype=np.float64)]
    seg, s_on = 0, 0.0
    for length in lengths:
        hit = _advance_on_polyline(curve, seg, s_on, out[-1], float(length))
        if hit is None:
            break
        seg, s_on, point = hit
        out.append(point)
    arc = 0.0
    if len(out) > 1:
        arc = float(cumulative_length(curve)[seg]
                    + s_on * np.linalg.norm(curve[seg + 1] - curve[seg]))
    return np.array(out), len(out) - 1, arc


def continue_straight(placed: FloatArray, curve: FloatArray, lengths: FloatArray) -> FloatArray:
    """The joints past a curve's reach after :func:`lay_on_curve`'s ``placed`` ones.

    The first joint the curve cannot reach points at the curve's end (a pixel stroke's last
    segment is too short to give a direction, its end is not), and the chain continues straight
    from there (along the curve's last direction when its end is too close to give one).

    Returns
    -------
    (b + 1, 3) float64
        The whole chain.
    """
    out = [np.asarray(p, dtype=np.float64) for p in placed]
    tail = curve[-1] - curve[-2]
    tail_dir = tail / max(np.linalg.norm(tail), 1e-12)
    if len(out) <= len(lengths):
        to_end = curve[-1] - out[-1]
        reach = float(np.linalg.norm(to_end))
        if reach > 0.25 * float(lengths[len(out) - 1]):
            tail_dir = to_end / reach
    for length in lengths[len(out) - 1:]:
        out.append(out[-1] + tail_dir * float(length))
    return np.array(out)


def bone_rotations(old_chain: FloatArray, new_chain: FloatArray) -> Rotation:
    """World rotations taking each bone's old direction to its new one (shortest arc).

    Parameters
    ----------
    old_chain, new_chain : (k, 3) float64

    Returns
    -------
    scipy.spatial.transform.Rotation of length ``k - 1``
        The paper's "rotation at each point from the change of tangent direction": no twist
        about the bone is added, so the roll stays stable.
    """
    a = np.diff(np.asarray(old_chain, dtype=np.float64), axis=0)
    b = np.diff(np.asarray(new_chain, dtype=np.float64), axis=0)
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    b /= np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    return shortest_arc(a, b)


def shortest_arc(a: FloatArray, b: FloatArray) -> Rotation:
    """Rotations taking unit vectors ``a[i]`` to ``b[i]`` about ``a x b``, each ``(m, 3)``."""
    cross = np.cross(a, b)
    dot = np.einsum("ij,ij->i", a, b)
    q = np.concatenate([cross, (1.0 + dot)[:, None]], axis=1)
    # Opposite vectors: any axis perpendicular to a.
    opposite = q[:, 3] < 1e-9
    if np.any(opposite):
        ax = np.cross(a[opposite], np.eye(3)[np.argmin(np.abs(a[opposite]), axis=1)])
        ax /= np.linalg.norm(ax, axis=1, keepdims=True)
        q[opposite] = np.concatenate([ax, np.zeros((ax.shape[0], 1))], axis=1)
    return Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True))


def predict_chain(chain: FloatArray, partial_curve: FloatArray) -> FloatArray:
    """Predicted final limb while a stroke is still being drawn.

    Joints the partial stroke already reaches are fitted to it; the rest of the limb keeps its
    shape and is turned by the rotation that takes its first remaining bone to the stroke's
    current end direction.
    """
    chain = np.asarray(chain, dtype=np.float64)
    curve = np.asarray(partial_curve, dtype=np.float64)
    if curve.shape[0] < 2 or polyline_length(curve) <= 0.0:
        return chain.copy()
    curve = curve - curve[0] + chain[0]
    lengths = segment_lengths(chain)
    out = chain.copy()
    seg, s_on = 0, 0.0
    reached = 0
    for j, length in enumerate(lengths, start=1):
        hit = _advance_on_polyline(curve, seg, s_on, out[j - 1], float(length))
        if hit is None:
            break
        seg, s_on, out[j] = hit
        reached = j
    if reached < chain.shape[0] - 1:
        tail = curve[-1] - out[reached]
        if np.linalg.norm(tail) < 1e-12:
            tail = curve[-1] - curve[-2]
        tail /= max(np.linalg.norm(tail), 1e-12)
        rest = chain[reached:] - chain[reached]
        first = rest[1] / max(np.linalg.norm(rest[1]), 1e-12)
        turn = shortest_arc(first[None], tail[None])[0]
        out[reached:] = out[reached] + turn.apply(rest)
    return out


def project_to_ground(points: FloatArray, *, up: FloatArray, height: float) -> FloatArray:
    """Shadow of points on the ground plane ``up . x = height`` (orthographic, along ``up``)."""
    pts = np.asarray(points, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    return pts - np.outer(pts @ u - height, u)


def reconstruct_from_shadow(
    view_curve: FloatArray, eye: FloatArray, shadow: FloatArray, *, up: FloatArray,
    parallel_direction: FloatArray | None = None,
    along_rays: bool = False,
) -> FloatArray:
    """Rebuild a 3D curve from its view-plane image and a ground-plane shadow stroke.

    Each view-curve point keeps its place on the screen, so it slides along its viewing ray;
    its depth is the one whose shadow (projection along ``up``) is nearest the shadow stroke's
    point at the same arc-length fraction.

    Parameters
    ----------
    view_curve : (p, 3) float64
        The limb curve drawn on the view plane (already in 3D).
    eye : (3,) float64
        Camera position (perspective); ignored when ``parallel_direction`` is given.
    shadow : (q, 3) float64
        The stroke drawn on the ground plane, in 3D.
    up : (3,) float64
        The ground plane's normal.
    parallel_direction : (3,) float64, optional
        View direction of a parallel-projection camera.
    along_rays : bool
        Refine each depth to where the shadow of the point's viewing ray crosses the shadow
        stroke (the crossing nearest the arc-fraction estimate).  The view curve and its shadow
        are foreshortened differently, so equal arc fractions are only a first guess; the
        crossing is exact for a shadow drawn right.

    Returns
    -------
    (p, 3) float64
    """
    curve = np.asarray(view_curve, dtype=np.float64)
    sh = resample_polyline(np.asarray(shadow, dtype=np.float64), curve.shape[0])
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    if parallel_direction is not None:
        dirs = np.tile(np.asarray(parallel_direction, dtype=np.float64), (curve.shape[0], 1))
    else:
        dirs = curve - np.asarray(eye, dtype=np.float64)
    dirs /= np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-12)
    # Horizontal parts: x_h(t) = (c + t d)_h; minimize |x_h(t) - s_h|^2 in t.
    ch = curve - np.outer(curve @ u, u)
    dh = dirs - np.outer(dirs @ u, u)
    shh = sh - np.outer(sh @ u, u)
    denom = np.einsum("ij,ij->i", dh, dh)
    t = np.where(denom > 1e-12, np.einsum("ij,ij->i", shh - ch, dh) / np.maximum(denom, 1e-12), 0)
    if along_rays:
        t = _ray_shadow_crossings(ch, dh, np.asarray(shadow, dtype=np.float64), u, t)
    return curve + dirs * t[:, None]


def _ray_shadow_crossings(
    ch: FloatArray, dh: FloatArray, shadow: FloatArray, u: FloatArray, guess: FloatArray
) -> FloatArray:
    """Ray parameters where the rays' ground lines ``ch + t dh`` cross the shadow polyline."""
    e1 = np.cross(u, np.eye(3)[int(np.argmin(np.abs(u)))])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    basis = np.stack([e1, e2], axis=1)  # (3, 2)
    o, d = ch @ basis, dh @ basis  # (p, 2)
    sh = shadow @ basis
    a, b = sh[:-1], sh[1:]  # (q, 2)
    ab = b - a
    # o + t d = a + s ab  ->  solve 2x2 per (point, segment) by Cramer's rule
    det = d[:, None, 0] * (-ab[None, :, 1]) - d[:, None, 1] * (-ab[None, :, 0])
    rhs = a[None] - o[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rhs[..., 0] * (-ab[None, :, 1]) - rhs[..., 1] * (-ab[None, :, 0])) / det
        s = (d[:, None, 0] * rhs[..., 1] - d[:, None, 1] * rhs[..., 0]) / det
    ok = (np.abs(det) > 1e-12) & (s >= -1e-9) & (s <= 1 + 1e-9) & np.isfinite(t)
    gap = np.where(ok, np.abs(t - guess[:, None]), np.inf)
    j = np.argmin(gap, axis=1)
    rows = np.arange(len(o))
    has = np.isfinite(gap[rows, j])
    return np.where(has, t[rows, j], guess)


# -- limbs of a rig, picking on screen, whole-chain strokes ------------------------------------


def limb_chains(parents: IntArray) -> tuple[np.ndarray, ...]:
    """The limbs of a joint hierarchy: maximal runs of joints with one child each.

    A limb starts at a root or at a child of a branching joint and follows single children down
    to a joint with no child or several (a hand, a chest).  The bone into a limb's first joint
    belongs to its parent, so posing a limb never moves its siblings.  Runs of a single joint
    are no limbs (nothing to draw along).

    Parameters
    ----------
    parents : (J,) int
        Parent of each joint, ``-1`` for a root; parents come before their children.

    Returns
    -------
    tuple of (k,) int64 arrays, k >= 2
        Joint indices of each limb, from its start to its tip, each the parent of the next.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B: the user picks a limb (a skeleton linkage).
    """
    par = np.asarray(parents, dtype=np.int64)
    n = par.shape[0]
    counts = np.bincount(par[par >= 0], minlength=n)
    children: list[list[int]] = [[] for _ in range(n)]
    for j in range(n):
        if par[j] >= 0:
            children[int(par[j])].append(j)
    starts = [j for j in range(n) if par[j] < 0 or counts[par[j]] >= 2]
    limbs: list[np.ndarray] = []
    for s in starts:
        chain = [s]
        while counts[chain[-1]] == 1:
            chain.append(children[chain[-1]][0])
        if len(chain) >= 2:
            limbs.append(np.asarray(chain, dtype=np.int64))
    return tuple(limbs)


@dataclass(frozen=True)
class ScreenPick:
    """The polyline nearest a pixel and the snapped point on it.

    Attributes
    ----------
    index : int
        Which polyline.
    segment : int
        Its segment holding the snapped point (from point ``segment`` to ``segment + 1``).
    t : float
        Position of the snapped point on that segment, in [0, 1].
    point : (2,) float64
        The snapped point, in pixels.
    distance : float
        Pixels from the query to the snapped point.
    """

    index: int
    segment: int
    t: float
    point: FloatArray
    distance: float

    @property
    def nearest_vertex(self) -> int:
        """The polyline point nearest the snapped point (along the segment)."""
        return self.segment + int(self.t > 0.5)


def pick_on_screen(
    polylines: list[FloatArray] | tuple[FloatArray, ...],
    pixel: FloatArray,
    *,
    radius: float = 12.0,
) -> ScreenPick | None:
    """Snap a pixel to the nearest of several screen polylines.

    Parameters
    ----------
    polylines : sequence of (k, 2) float64
        Projected limbs (NaN points, behind the eye, are skipped).
    pixel : (2,) float64
    radius : float
        Farther than this (pixels) from every polyline: no pick.

    Returns
    -------
    ScreenPick or None

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B: the cursor snaps to the limb under it.
    """
    p = np.asarray(pixel, dtype=np.float64).reshape(2)
    best: ScreenPick | None = None
    for k, line in enumerate(polylines):
        pts = np.asarray(line, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] < 2:
            continue
        a, b = pts[:-1], pts[1:]
        d, t = segment_distances(p, a, b)
        i = int(np.argmin(d))
        if d[i] <= radius and (best is None or d[i] < best.distance):
            q = a[i] + t[i] * (b[i] - a[i])
            best = ScreenPick(k, i, float(t[i]), q, float(d[i]))
    return best


def stroke_pivot(
    line: FloatArray,
    pick: ScreenPick,
    pivots: np.ndarray,
    *,
    snap: float = 7.0,
) -> int:
    """The joint of a picked limb that a stroke pressed at ``pick`` turns the limb about.

    The stroke pivots at the last joint allowed to be a pivot at or before the press along the
    limb on screen, so that a press on a bone never bends the limb at a joint below it, and a
    press among joints that may not pivot (the automatic sub-joints of a bone, see
    :func:`geometry.bones.build_bones`) turns the whole run from the joint above them.

    Parameters
    ----------
    line : (k, 2) float64
        The limb's joints on screen, from its start to its tip (NaN points count as zero length).
    pick : ScreenPick
        The press snapped onto ``line``.
    pivots : (k,) bool
        Joints a stroke may pivot at; the limb's start always may, its tip never does.
    snap : float
        A press this many pixels before a pivot joint pivots there (a press on the joint).

    Returns
    -------
    int
        Index into the limb, in ``[0, k - 2]``.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B: the stroke is the limb's new curve from its start
    joint.
    """
    pts = np.asarray(line, dtype=np.float64).reshape(-1, 2)
    seg = segment_lengths(pts)
    seg[~np.isfinite(seg)] = 0.0
    at_joint = np.concatenate([[0.0], np.cumsum(seg)])
    at_press = at_joint[pick.segment] + pick.t * seg[pick.segment]
    ok = np.asarray(pivots, dtype=bool).copy()
    ok[0], ok[-1] = True, False
    return int(np.flatnonzero(ok & (at_joint <= at_press + snap))[-1])


def _signed_angle(a: FloatArray, b: FloatArray, normal: FloatArray) -> float:
    """Angle from ``a`` to ``b`` about ``normal`` (radians, in (-pi, pi])."""
    return float(np.arctan2(np.cross(a, b) @ normal, a @ b))


def _point_at_arc(curve: FloatArray, s: float) -> FloatArray:
    arc = cumulative_length(curve)
    return points_at(curve, arc, np.array([np.clip(s, 0.0, arc[-1])]))[0]


def _fitted_arc_end(curve: FloatArray, point: FloatArray) -> float:
    """Arc length along ``curve`` of its point nearest ``point``."""
    d, t = segment_distances(point, curve[:-1], curve[1:])
    i = int(np.argmin(d))
    return float(cumulative_length(curve)[i] + t[i] * segment_lengths(curve)[i])


def extend_chain(
    chain: IntArray,
    positions: FloatArray,
    parents: IntArray,
    limbs: tuple[np.ndarray, ...] | list[np.ndarray],
    curve: FloatArray,
    *,
    normal: FloatArray,
    margin: float = 0.3,
    stretch: bool = False,
    fit: Callable[[FloatArray, FloatArray], FloatArray] = fit_chain_to_curve,
) -> np.ndarray:
    """Grow a chain into child limbs while a stroke runs on past its end (whole-chain strokes).

    The chain is fitted to the curve; when more than ``margin`` of a child limb's length of
    curve is left beyond the fitted tip, the child limb that best matches the rest of the
    curve is appended — its turn from the chain's last bone closest to the curve's turn there
    (both measured about ``normal``, the view direction) and its length closest to the curve
    left — and so on (spine, then arm, then hand...).

    Parameters
    ----------
    chain : (k,) int
        Joints of the picked limb from the start joint to its tip.
    positions : (J, 3) float64
        Current world positions of all joints.
    parents : (J,) int
        Parent of each joint.
    limbs : sequence of (m,) int
        :func:`limb_chains` of the rig.
    curve : (p, 3) float64
        The stroke on the view plane, starting at (or near) ``positions[chain[0]]``.
    normal : (3,) float64
        View direction (the normal of the drawing plane).
    margin : float
        Fraction of a child limb's length the stroke must run past the tip to take it.
    stretch : bool
        Never grows a stretched chain (the stroke's length is then the limb's).
    fit : callable
        Lays the chain's ``(k, 3)`` joints along the curve (default
        :func:`fit_chain_to_curve`; the release passes the corner-keeping
        :func:`geometry.stroke_fit.fit_chain_to_stroke`, so that a stroke folded by its
        depth is not mistaken for one running past the tip).

    Returns
    -------
    (k',) int64, k' >= k
        The chain, possibly continued through child limbs.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    out = np.asarray(chain, dtype=np.int64)
    pos = np.asarray(positions, dtype=np.float64)
    crv = np.asarray(curve, dtype=np.float64)
    if stretch or crv.shape[0] < 2 or out.size < 2:
        return out
    crv = crv - crv[0] + pos[out[0]]
    nrm = np.asarray(normal, dtype=np.float64)
    nrm = nrm / np.linalg.norm(nrm)
    total = polyline_length(crv)
    par = np.asarray(parents, dtype=np.int64)
    while True:
        kids = [lb for lb in limbs if par[lb[0]] == out[-1]]
        if not kids:
            return out
        fitted = fit(pos[out], crv)
        s_tip = _fitted_arc_end(crv, fitted[-1])
        # a stroke no longer than the chain does not run past its tip, however the fit
        # ended (a limb turned towards the viewer folds its stroke back)
        left = min(total - s_tip, total - polyline_length(pos[out]))
        last_old = pos[out[-1]] - pos[out[-2]]
        last_new = fitted[-1] - fitted[-2]
        best, best_err = None, np.inf
        for kid in kids:
            path = np.concatenate([pos[out[-1:]], pos[kid]])
            chord = path[-1] - path[0]
            length = polyline_length(path)
            if length <= 0 or left < margin * length:
                continue
            ahead = _point_at_arc(crv, s_tip + min(left, length)) - fitted[-1]
            want = _signed_angle(last_new, ahead, nrm)
            have = _signed_angle(last_old, chord, nrm)
            # The child meant is the one turning off the chain as the stroke does, and as long
            # as the rest of the stroke: a raised arm turns less than the rest pose's, so the
            # length keeps a spine-to-hand stroke off the neck.
            turn_err = abs(float(np.angle(np.exp(1j * (want - have))))) / (np.pi / 2)
            err = turn_err + min(abs(left - length) / length, 2.0)
            if err < best_err:
                best, best_err = kid, err
        if best is None:
            return out
        out = np.concatenate([out, best])

