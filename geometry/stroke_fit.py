"""A limb's joint chain fitted to strokes at the resolution of its bones.

A stroke is drawn with the limb's corners where its joints bend; smoothing it (or fitting a
NURBS curve with a control point every few pixels) rounds those corners, and a chain laid along
the rounded curve puts its first joints on the wrong side of a sharp bend.  Here the chain
itself is the model: its bones keep their lengths, their directions are the unknowns, and they
are fitted by least squares to the stroke's own points (:func:`fit_chain_to_strokes`), so hand
jitter averages out over each bone while a bone of a few dozen pixels can still turn 120 degrees
at its joint.  A stroke may be seen through a projection onto a plane
(:class:`PlaneProjection`): the view stroke through the camera onto the view plane, the shadow
stroke straight down onto the ground, which together give the limb's depth.

References
----------
Chen, Wu, Lin, Su (2009), section III-B and Fig. 2: the limb laid along the view-plane stroke,
its depth from the shadow on the ground plane.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from geometry.camera import CameraState
from geometry.errors import GeometryError
from geometry.polyline import cumulative_length, points_at
from geometry.sketch import chain_and_curve, continue_straight
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

#: at most this many points of a stroke enter the fit (a mouse gives one every pixel or two)
MAX_FIT_POINTS = 64
#: weight of a joint's distance to the stroke against the stroke's distance to the chain
JOINT_WEIGHT = 1.0
#: pull of every bone towards its starting direction, for the directions a stroke leaves free
RIDGE = 1e-3
#: the fit stops when a step changes the directions (radians) or the cost by less than this
XTOL = 1e-6
#: and after this many evaluations (each a Jacobian's worth of them)
MAX_NFEV = 40


@dataclass(frozen=True)
class PlaneProjection:
    """Points moved onto a plane along a direction (parallel) or from an eye (central).

    Attributes
    ----------
    point, normal : (3,) float64
        The plane.
    eye : (3,) float64 or None
        Centre of a central projection (a perspective camera's eye).
    direction : (3,) float64 or None
        Direction of a parallel projection (used when ``eye`` is None).
    """

    point: FloatArray
    normal: FloatArray
    eye: FloatArray | None = None
    direction: FloatArray | None = None

    def apply(self, points: FloatArray) -> FloatArray:
        """``(m, 3)`` points projected onto the plane."""
        pts = np.asarray(points, dtype=np.float64)
        n = np.asarray(self.normal, dtype=np.float64)
        p0 = np.asarray(self.point, dtype=np.float64)
        if self.eye is None:
            d = np.asarray(self.direction if self.direction is not None else n, dtype=np.float64)
            t = ((p0 - pts) @ n) / (d @ n)
            return pts + t[:, None] * d
        eye = np.asarray(self.eye, dtype=np.float64)
        v = pts - eye
        t = ((p0 - eye) @ n) / np.where(np.abs(v @ n) > 1e-12, v @ n, 1e-12)
        return eye + t[:, None] * v

    def rays(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Origins and unit directions of the projection's lines through ``(m, 3)`` points."""
        pts = np.asarray(points, dtype=np.float64)
        if self.eye is None:
            d = np.asarray(self.direction if self.direction is not None else self.normal,
                           dtype=np.float64)
            return pts, np.tile(d / np.linalg.norm(d), (len(pts), 1))
        v = pts - np.asarray(self.eye, dtype=np.float64)
        return np.tile(np.asarray(self.eye, dtype=np.float64), (len(pts), 1)), v / np.maximum(
            np.linalg.norm(v, axis=1, keepdims=True), 1e-300)


def view_projection(camera: CameraState, point: FloatArray) -> PlaneProjection:
    """The camera's projection onto the view plane through ``point`` (the drawing plane)."""
    _, _, forward = camera.frame()
    if camera.parallel_projection:
        return PlaneProjection(np.asarray(point, dtype=np.float64), forward, direction=forward)
    return PlaneProjection(np.asarray(point, dtype=np.float64), forward,
                           eye=np.asarray(camera.position, dtype=np.float64))


def distances_to_polyline(points: FloatArray, line: FloatArray) -> FloatArray:
    """``(m,)`` distance of each of ``(m, d)`` points to a ``(n, d)`` polyline (``n >= 1``)."""
    p = np.asarray(points, dtype=np.float64)
    ln = np.asarray(line, dtype=np.float64)
    if ln.shape[0] == 1:
        return np.linalg.norm(p - ln[0], axis=1)
    a, ab = ln[:-1], np.diff(ln, axis=0)
    den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    rel = p[:, None, :] - a[None]
    t = np.clip(np.einsum("mnd,nd->mn", rel, ab) / den, 0.0, 1.0)
    gap = rel - t[..., None] * ab[None]
    return np.sqrt(np.einsum("mnd,mnd->mn", gap, gap).min(axis=1))


def _fit_points(stroke: FloatArray) -> FloatArray:
    """The stroke's points that enter the fit: all of them, or every n-th of a long stroke."""
    pts = np.asarray(stroke, dtype=np.float64)
    if len(pts) <= MAX_FIT_POINTS:
        return pts
    return pts[np.linspace(0, len(pts) - 1, MAX_FIT_POINTS).round().astype(np.int64)]


def _slide_basis(
    proj: PlaneProjection | None, stroke: FloatArray, plane: FloatArray | None
) -> FloatArray:
    """``(2, 3)`` directions a stroke may slide in: its plane's, or its two main directions."""
    if proj is not None or plane is not None:
        n = np.asarray(proj.normal if proj is not None else plane, dtype=np.float64)
        e1, e2 = _tangent_frames((n / np.linalg.norm(n))[None])
        return np.vstack([e1, e2])
    centred = stroke - stroke.mean(axis=0)
    return np.linalg.svd(centred, full_matrices=False)[2][:2]


def _plane_normal(points: FloatArray) -> FloatArray | None:
    """The normal of the plane holding ``(p, 3)`` points, or None (a line, or not flat)."""
    sv, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[1:]
    if len(sv) < 3 or sv[1] <= 1e-9 * sv[0] or sv[2] > 1e-9 * sv[0]:
        return None
    return vt[2]


def _tangent_frames(directions: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors orthogonal to each of ``(b, 3)`` unit directions (and to each other)."""
    pick = np.eye(3)[np.argmin(np.abs(directions), axis=1)]
    e1 = np.cross(directions, pick)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(directions, e1)


@dataclass(frozen=True)
class ChainFit:
    """A fitted chain and how far its projections are from the strokes.

    Attributes
    ----------
    positions : (k, 3) float64
        The joints; ``[0]`` is the chain's start, the bones keep their lengths.
    cost : float
        Root mean square of the fit's residuals over the chain's length (0: the chain's images
        lie on the strokes).
    """

    positions: FloatArray
    cost: float


def fit_chain_to_strokes(
    chain: FloatArray,
    strokes: list[tuple[PlaneProjection | None, FloatArray]],
    *,
    shift: bool = False,
    plane: FloatArray | None = None,
) -> ChainFit:
    """Turn a chain's bones (lengths kept) so that its images lie along the strokes.

    Each bone's direction is the unknown; the residuals are, for every stroke, the distance of
    each of its points to the chain's image (the chain projected onto the stroke's plane, or the
    chain itself for a stroke given in space) and of each joint's image to the stroke.  So a
    joint goes to the stroke's corner however sharp it is, and jitter averages out along each
    bone.  ``chain`` is the starting guess: the result is the nearest fit, not a global search.

    Parameters
    ----------
    chain : (k, 3) float64
        Starting joint positions; ``[0]`` stays put and the bone lengths are kept.
    strokes : list of (PlaneProjection or None, (m, 3) float64)
        Each stroke with the projection it is seen through (None: the stroke is in space).
    shift : bool
        Each stroke was moved to start at the chain's start (its image), which its first point
        gives only to within the hand's jitter: let it also slide (in its plane, or in the
        plane of its two main directions for a stroke in space), its start counting as one
        more point of the chain's start.
    plane : (3,) float64, optional
        Normal of a plane holding the chain and the strokes: the bones turn in it only (and
        the strokes slide in it).

    Returns
    -------
    ChainFit

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    init = np.asarray(chain, dtype=np.float64)
    if init.shape[0] < 2 or any(len(s) < 2 for _, s in strokes):
        raise GeometryError("fitting a limb needs a chain and strokes of at least two points")
    bones = np.diff(init, axis=0)
    lengths = np.linalg.norm(bones, axis=1)
    total = max(float(lengths.sum()), 1e-12)
    nb = len(lengths)
    d0 = bones / np.maximum(lengths, 1e-300)[:, None]
    if plane is None:
        e1, e2 = _tangent_frames(d0)
        frames = np.stack([e1, e2], axis=1)  # (b, 2, 3)
    else:
        n = np.asarray(plane, dtype=np.float64) / np.linalg.norm(plane)
        e1 = np.cross(n, d0)
        frames = (e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300))[:, None]
    per = frames.shape[1]
    samples = [(proj, _fit_points(s)) for proj, s in strokes]
    slides = [_slide_basis(proj, pts, plane) if shift else np.zeros((0, 3))
              for proj, pts in samples]
    n_slide = sum(len(b) for b in slides)
    root = init[0]

    def positions(x: FloatArray) -> FloatArray:
        d = d0 + (x[:per * nb].reshape(nb, per, 1) * frames).sum(axis=1)
        d /= np.sqrt((d * d).sum(axis=1))[:, None]
        out = np.empty_like(init)
        out[0] = root
        np.cumsum(lengths[:, None] * d, axis=0, out=out[1:])
        out[1:] += root
        return out

    def residuals(x: FloatArray) -> FloatArray:
        pos = positions(x)
        out = [RIDGE * x[:per * nb]]
        at = per * nb
        for (proj, pts), basis in zip(samples, slides, strict=True):
            move = x[at:at + len(basis)] @ basis
            at += len(basis)
            image = pos if proj is None else proj.apply(pos)
            scale = total * np.sqrt(len(pts))
            out.append(distances_to_polyline(pts + move, image) / scale)
            out.append(np.linalg.norm(move, keepdims=True) / scale)
            out.append(JOINT_WEIGHT * distances_to_polyline(image[1:], pts + move)
                       / (total * np.sqrt(len(image) - 1)))
        return np.concatenate(out)

    fit = least_squares(residuals, np.zeros(per * nb + n_slide), method="trf", xtol=XTOL,
                        ftol=XTOL, gtol=XTOL, max_nfev=MAX_NFEV)
    logger.debug("chain fit: %d bones, %d evaluations, %s", nb, fit.nfev, fit.message)
    x = fit.x
    r = residuals(x)[per * nb:]
    return ChainFit(positions(x), float(np.sqrt(r @ r / max(len(samples), 1))))


def truncate_polyline(points: FloatArray, arc: float) -> FloatArray:
    """The first ``arc`` of a ``(p, d)`` polyline's length (its points before, and the cut)."""
    pts = np.asarray(points, dtype=np.float64)
    s = cumulative_length(pts)
    keep = int(np.searchsorted(s, arc, side="right"))
    if keep >= len(pts):
        return pts
    cut = points_at(pts, s, np.array([arc]))[0]
    return np.vstack([pts[:keep], cut[None]])


#: a stroke is resampled this many times finer than the chain's shortest bone for the search
SEARCH_PER_BONE = 4
#: never more stroke points than this in the search
MAX_SEARCH_POINTS = 400
#: a stroke this much shorter than a run of bones still reaches to its end
REACH_SLACK = 1.05


def _line_deviations(points: FloatArray, width: int) -> FloatArray:
    """``dev[w, i]``: sum of squared distances of points ``i+1 .. i+w-1`` to the line through
    points ``i`` and ``i+w`` (``inf`` past the end), for ``w`` in ``1..width``; by prefix sums."""
    m, dim = points.shape
    s1 = np.vstack([np.zeros(dim), np.cumsum(points, axis=0)])
    s2 = np.concatenate([[0.0], np.cumsum(np.einsum("ij,ij->i", points, points))])
    m2 = np.concatenate([np.zeros((1, dim, dim)),
                         np.cumsum(points[:, :, None] * points[:, None, :], axis=0)])
    dev = np.full((width + 1, m), np.inf)
    for w in range(1, width + 1):
        i = np.arange(m - w)
        if i.size == 0:
            break
        a, b = points[i], points[i + w]
        u = b - a
        u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
        n = w - 1
        t1 = s1[i + w] - s1[i + 1]  # sum of the points between
        t2 = s2[i + w] - s2[i + 1]
        tm = m2[i + w] - m2[i + 1]
        sq = t2 - 2 * np.einsum("ij,ij->i", a, t1) + n * np.einsum("ij,ij->i", a, a)
        ua = np.einsum("ij,ij->i", u, a)
        along = (np.einsum("ij,ijk,ik->i", u, tm, u) - 2 * ua * np.einsum("ij,ij->i", u, t1)
                 + n * ua * ua)
        dev[w, i] = np.maximum(sq - along, 0.0)
    return dev


def _joints_on_stroke(curve: FloatArray, lengths: FloatArray) -> tuple[FloatArray, float]:
    """The chain's joints on a stroke's points, placed by dynamic programming.

    Each bone spans a run of the stroke's points: its cost is their squared distances to the
    bone's line plus its length's mismatch, and the cheapest run of bones from the stroke's
    start is kept.  Unlike joints placed one after the other, a joint the stroke bends at is
    put where the bend is however the joints before it were placed.

    Returns
    -------
    joints : (b + 1, 3) float64
        Points of the stroke (resampled), the first its start.
    arc : float
        Arc length along the stroke of the last one.
    """
    s = cumulative_length(curve)
    total = s[-1]
    h = max(float(lengths.min()) / SEARCH_PER_BONE, total / MAX_SEARCH_POINTS, 1e-12)
    m = int(np.clip(np.ceil(total / h), 2, MAX_SEARCH_POINTS)) + 1
    arc = np.linspace(0.0, total, m)
    pts = points_at(curve, s, arc)
    step = total / (m - 1)
    width = int(min(np.ceil(1.6 * float(lengths.max()) / step) + 1, m - 1))
    dev = _line_deviations(pts, width)
    best = np.full(m, np.inf)
    best[0] = 0.0
    back = np.zeros((len(lengths), m), dtype=np.int64)
    for j, length in enumerate(lengths):
        weight = SEARCH_PER_BONE * float(length) / step  # a bone's worth of points, four times
        nxt = np.full(m, np.inf)
        for w in range(1, width + 1):
            i = np.arange(m - w)
            chord = np.linalg.norm(pts[i + w] - pts[i], axis=1)
            cost = best[i] + dev[w, i] + weight * (chord - length) ** 2
            better = cost < nxt[i + w]
            nxt[(i + w)[better]] = cost[better]
            back[j, (i + w)[better]] = i[better]
        best = nxt
    end = int(np.argmin(best))
    idx = [end]
    for j in range(len(lengths) - 1, -1, -1):
        idx.append(int(back[j, idx[-1]]))
    return pts[idx[::-1]], float(arc[end])


def fit_chain_to_stroke(chain: FloatArray, stroke: FloatArray) -> FloatArray:
    """Lay a joint chain along a stroke in space, keeping the stroke's corners and bone lengths.

    The stroke (moved to start at ``chain[0]``) is taken as drawn, jitter and all.  The bones it
    is long enough for are put on runs of its points by dynamic programming (each bone a
    straight run of about its length), then fitted to the points
    (:func:`fit_chain_to_strokes`), so a sharp corner of the stroke becomes a joint's bend
    instead of a rounded arc.  Joints past the stroke's end continue straight as in
    :func:`geometry.sketch.fit_chain_to_curve`.

    Parameters
    ----------
    chain : (k, 3) float64
        Current joint positions of the limb, from its start to its tip.
    stroke : (p, 3) float64
        The stroke's points (e.g. :func:`geometry.posing.stroke_polyline`).

    Returns
    -------
    (k, 3) float64
        New joint positions; ``[0]`` stays at ``chain[0]``.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    chain, curve, lengths = chain_and_curve(chain, stroke)
    total = cumulative_length(curve)[-1]
    # the bones the stroke is long enough for (a corner cut by the mouse shortens it a little)
    reached = int(np.searchsorted(np.cumsum(lengths), total * REACH_SLACK, side="right"))
    placed = chain[:1]
    if reached > 0:
        joints, arc = _joints_on_stroke(curve, lengths[:reached])
        bones = np.diff(joints, axis=0)
        bones *= (lengths[:reached] / np.maximum(np.linalg.norm(bones, axis=1), 1e-300))[:, None]
        start = np.vstack([chain[:1], chain[0] + np.cumsum(bones, axis=0)])
        if reached < len(lengths) or total - arc > 0.5 * lengths[reached - 1]:
            curve_part = truncate_polyline(curve, arc)
        else:
            curve_part = curve  # the stroke ends at the chain's tip
        placed = fit_chain_to_strokes(start, [(None, curve_part)], shift=False,
                                      plane=_plane_normal(curve)).positions
    return continue_straight(placed, curve, lengths)


#: at most this many points of the view stroke in the search for the joints in space
MAX_SPACE_POINTS = 150


def joints_from_lengths(
    view: PlaneProjection,
    view_curve: FloatArray,
    shade: PlaneProjection,
    ground: FloatArray,
    lengths: FloatArray,
) -> FloatArray:
    """A chain's joints in space from its view stroke, its bone lengths and its shadow.

    A bone whose image runs between two points of the view stroke has its far joint on the
    viewing ray through the second point at the bone's length from the first joint: one of two
    depths (its change of depth is known up to a sign).  Dynamic programming over where each
    joint's image is on the view stroke and which of the two depths it takes keeps the chain
    whose images run straight along the stroke, whose bones' images are no longer than the
    bones, and whose joints' shadows lie on the shadow stroke (the tip's at its end).

    Parameters
    ----------
    view : PlaneProjection
        The view camera's projection onto the view plane through the chain's start.
    view_curve : (p, 3) float64
        The view stroke on that plane, starting at the chain's start.
    shade : PlaneProjection
        The projection onto the ground.
    ground : (q, 3) float64
        The shadow stroke, starting under the chain's start.
    lengths : (b,) float64
        Bone lengths.

    Returns
    -------
    (b + 1, 3) float64
        The joints, ``[0]`` the view curve's start.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B and Fig. 2: depth from the shadow on the ground.
    """
    curve = np.asarray(view_curve, dtype=np.float64)
    s = cumulative_length(curve)
    total = float(s[-1])
    h = max(float(lengths.min()) / SEARCH_PER_BONE, total / MAX_SPACE_POINTS, 1e-12)
    m = int(np.clip(np.ceil(total / h), 2, MAX_SPACE_POINTS)) + 1
    arc = np.linspace(0.0, total, m)
    pts = points_at(curve, s, arc)
    step = max(total / (m - 1), 1e-12)
    width = int(min(np.ceil(1.2 * float(lengths.max()) / step) + 1, m - 1))
    dev = _line_deviations(pts, width)
    origins, dirs = view.rays(pts)
    shadow = _fit_points(np.asarray(ground, dtype=np.float64))
    cost = np.full((2, m), np.inf)
    cost[:, 0] = 0.0
    pos = np.repeat(pts[None, :1], 2, axis=0).repeat(m, axis=1)
    history = []
    for length in lengths:
        weight = SEARCH_PER_BONE * float(length) / step
        new_cost = np.full((2, m), np.inf)
        new_pos = np.zeros((2, m, 3))
        back = np.zeros((2, m, 2), dtype=np.int64)
        for w in range(1, width + 1):
            i = np.arange(m - w)
            to = i + w
            for bp in (0, 1):
                prev = pos[bp, i]
                rel = origins[to] - prev
                half = np.einsum("ij,ij->i", dirs[to], rel)
                off = np.sqrt(np.maximum(np.einsum("ij,ij->i", rel, rel) - half * half, 0.0))
                root = np.sqrt(np.maximum(length * length - off * off, 0.0))
                over = np.maximum(off - length, 0.0)  # the image is longer than the bone
                base = cost[bp, i] + dev[w, i] + weight * over * over
                for b, sign in ((0, -1.0), (1, 1.0)):
                    x = origins[to] + (-half + sign * root)[:, None] * dirs[to]
                    gap = distances_to_polyline(shade.apply(x), shadow)
                    c = base + w * gap * gap
                    better = c < new_cost[b, to]
                    new_cost[b, to[better]] = c[better]
                    new_pos[b, to[better]] = x[better]
                    back[b, to[better]] = np.stack([np.full(better.sum(), bp), i[better]], 1)
        cost, pos = new_cost, new_pos
        history.append((pos, back))
    end_gap = np.linalg.norm(shade.apply(pos[:, -1]) - shadow[-1], axis=1)
    final = cost[:, -1] + width * end_gap ** 2
    if not np.any(np.isfinite(final)):
        final = cost.min(axis=1)
        b, i = int(np.argmin(final)), int(np.argmin(cost[int(np.argmin(final))]))
    else:
        b, i = int(np.argmin(final)), m - 1
    out = []
    for pos_j, back_j in reversed(history):
        out.append(pos_j[b, i])
        b, i = (int(v) for v in back_j[b, i])
    return np.vstack([pts[:1], out[::-1]])
