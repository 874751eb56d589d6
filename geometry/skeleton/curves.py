"""NURBS limb curves: least-squares fit of a linkage, evaluation, tangents, arc length, frames.

Each skeleton linkage is represented by a clamped rational B-spline (NURBS) curve on the
parameter domain ``[0, 1]``: fit to the linkage's point chain by least squares with chord-length
parameters and knots placed by the averaging rule, the number of control points set by the
linkage's length.  Uniform weights are what the fit produces; the type keeps them so a later
edit (e.g. refitting to a stroke) can use rational weights.

References
----------
Chen, Wu, Lin, Su (2009), section III-B (limb curves fit by NURBS, chord-length knots, least
squares, control points from limb length); Piegl & Tiller, *The NURBS Book*, 9.4.1 (knots);
Wang, Jüttler, Zheng, Liu (2008), rotation-minimizing frames by double reflection.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline

from geometry.errors import GeometryError
from geometry.polyline import cumulative_length, polyline_length, segment_lengths
from geometry.skeleton.graph import Skeleton
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

_TABLE_PER_SPAN = 64


@dataclass(frozen=True, eq=False)
class LimbCurve:
    """A NURBS curve ``C(u), u in [0, 1]``.

    Parameters
    ----------
    knots : (c + degree + 1,) float64
        Clamped, non-decreasing knot vector from 0 to 1.
    control_points : (c, 3) float64
    weights : (c,) float64
        Positive rational weights (all ones for a plain B-spline).
    degree : int
    """

    knots: FloatArray
    control_points: FloatArray
    weights: FloatArray
    degree: int = 3
    _num: BSpline = field(init=False, repr=False)
    _den: BSpline = field(init=False, repr=False)
    _s_table: FloatArray = field(init=False, repr=False)
    _u_table: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.knots, dtype=np.float64).copy()
        c = np.asarray(self.control_points, dtype=np.float64).reshape(-1, 3).copy()
        w = np.asarray(self.weights, dtype=np.float64).reshape(-1).copy()
        k = int(self.degree)
        if w.shape[0] != c.shape[0]:
            raise GeometryError("a NURBS curve needs one weight per control point")
        if np.any(w <= 0) or not np.all(np.isfinite(w)):
            raise GeometryError("NURBS weights must be positive")
        if t.shape[0] != c.shape[0] + k + 1 or np.any(np.diff(t) < 0):
            raise GeometryError(
                f"knot vector of length {t.shape[0]} does not fit {c.shape[0]} control points "
                f"of degree {k}"
            )
        for a in (t, c, w):
            a.flags.writeable = False
        object.__setattr__(self, "knots", t)
        object.__setattr__(self, "control_points", c)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "degree", k)
        object.__setattr__(self, "_num", BSpline(t, c * w[:, None], k, extrapolate=False))
        object.__setattr__(self, "_den", BSpline(t, w, k, extrapolate=False))
        # Arc-length table: dense samples of |C'| integrated by the trapezoid rule; the
        # parameter <-> length maps interpolate it (monotone, so both directions are exact
        # at the table nodes and accurate to ~1e-6 relative between them).
        m = max(2, _TABLE_PER_SPAN * (c.shape[0] - k)) + 1
        u = np.linspace(0.0, 1.0, m)
        speed = np.linalg.norm(self._derivs(u, 1)[1], axis=1)
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
        object.__setattr__(self, "_u_table", u)
        object.__setattr__(self, "_s_table", s)

    # -- evaluation -----------------------------------------------------------------------

    def _derivs(self, u: FloatArray, order: int) -> list[FloatArray]:
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        a = [self._num(u, nu=i) for i in range(order + 1)]
        w = [self._den(u, nu=i) for i in range(order + 1)]
        out: list[FloatArray] = []
        # Quotient rule for rational curves (The NURBS Book eq. 4.8).
        for kk in range(order + 1):
            v = a[kk].copy()
            for i in range(1, kk + 1):
                v -= _binom(kk, i) * w[i][..., None] * out[kk - i]
            out.append(v / w[0][..., None])
        return out

    def __call__(self, u: FloatArray | float) -> FloatArray:
        """Points ``C(u)``: ``(..., 3)`` for ``u`` of shape ``(...)``."""
        return self._derivs(u, 0)[0]

    def evaluate(self, u: FloatArray | float) -> FloatArray:
        """Same as calling the curve."""
        return self(u)

    def derivative(self, u: FloatArray | float, order: int = 1) -> FloatArray:
        """``d^order C / du^order`` at ``u``, ``(..., 3)``."""
        return self._derivs(u, order)[order]

    def tangent(self, u: FloatArray | float) -> FloatArray:
        """Unit tangents ``(..., 3)``."""
        d = self.derivative(u, 1)
        return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)

    # -- arc length ---------------------------------------------------------------------

    @property
    def length(self) -> float:
        return float(self._s_table[-1])

    def arc_length(self, u: FloatArray | float) -> FloatArray:
        """Arc length from ``C(0)`` to ``C(u)``."""
        return np.interp(np.clip(u, 0.0, 1.0), self._u_table, self._s_table)

    def param_at_length(self, s: FloatArray | float) -> FloatArray:
        """Parameter ``u`` at arc length ``s`` from the start (clipped to the curve)."""
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        u = np.interp(s, self._s_table, self._u_table)
        # One Newton step on s(u) - s = 0 sharpens the table's linear interpolation.
        speed = np.linalg.norm(self.derivative(u, 1), axis=-1)
        u = u - (self.arc_length(u) - s) / np.maximum(speed, 1e-300)
        return np.clip(u, 0.0, 1.0)

    def sample(self, n: int) -> FloatArray:
        """``(n, 3)`` points equally spaced in arc length, ends included."""
        return self(self.param_at_length(np.linspace(0.0, self.length, max(int(n), 2))))

    # -- frames -------------------------------------------------------------------------

    def frames(self, u: FloatArray, *, normal0: FloatArray | None = None) -> FloatArray:
        """Rotation-minimizing frames along the curve (double reflection).

        Parameters
        ----------
        u : (m,) float64
            Increasing parameters; the frame is propagated from ``u[0]`` through them, so
            pass a dense enough sequence (a few per control point) for a stable roll.
        normal0 : (3,) float64, optional
            Normal at ``u[0]`` (projected perpendicular to the tangent).  Default: the world
            axis least aligned with the tangent, made perpendicular.

        Returns
        -------
        (m, 3, 3) float64
            Columns ``(tangent, normal, binormal)``, right-handed and orthonormal.
        """
        u = np.asarray(u, dtype=np.float64).reshape(-1)
        x = self(u)
        t = self.tangent(u)
        m = u.shape[0]
        r = np.empty((m, 3))
        t0 = t[0]
        if normal0 is None:
            normal0 = np.eye(3)[int(np.argmin(np.abs(t0)))]
        n0 = np.asarray(normal0, dtype=np.float64) - (np.asarray(normal0) @ t0) * t0
        if np.linalg.norm(n0) < 1e-12:
            n0 = np.eye(3)[int(np.argmin(np.abs(t0)))] - t0[int(np.argmin(np.abs(t0)))] * t0
        r[0] = n0 / np.linalg.norm(n0)
        for i in range(m - 1):
            v1 = x[i + 1] - x[i]
            c1 = v1 @ v1
            if c1 < 1e-30:
                r[i + 1] = r[i]
                continue
            rl = r[i] - (2.0 / c1) * (v1 @ r[i]) * v1
            tl = t[i] - (2.0 / c1) * (v1 @ t[i]) * v1
            v2 = t[i + 1] - tl
            c2 = v2 @ v2
            ri = rl - (2.0 / c2) * (v2 @ rl) * v2 if c2 > 1e-30 else rl
            ri -= (ri @ t[i + 1]) * t[i + 1]
            r[i + 1] = ri / np.linalg.norm(ri)
        b = np.cross(t, r)
        return np.stack([t, r, b], axis=2)


def _binom(n: int, k: int) -> float:
    from math import comb

    return float(comb(n, k))


def chord_length_params(points: FloatArray) -> FloatArray:
    """``(p,)`` chord-length parameters in ``[0, 1]`` of a polyline."""
    s = cumulative_length(points)
    if s[-1] <= 0:
        raise GeometryError("cannot fit a curve to points that all coincide")
    return s / s[-1]


def fit_limb_curve(
    points: FloatArray,
    *,
    n_ctrl: int | None = None,
    degree: int = 3,
    ctrl_spacing: float | None = None,
    params: FloatArray | None = None,
) -> LimbCurve:
    """Least-squares NURBS fit of a polyline, with its end points kept.

    Parameters
    ----------
    points : (p, 3) float64
        Ordered points, ``p >= 2``.
    n_ctrl : int, optional
        Number of control points.  Default: from the polyline's length, one per
        ``ctrl_spacing`` plus ``degree + 1`` (one span for a limb shorter than the spacing),
        at most ``p``.
    degree : int
        Degree (3 = cubic); lowered when there are too few points.
    ctrl_spacing : float, optional
        Arc length per control point for the default count; default: a sixth of the length.
    params : (p,) float64, optional
        Parameters of the points in ``[0, 1]``; default chord length.

    Returns
    -------
    LimbCurve
        Unit weights; ``C(0)`` and ``C(1)`` equal the first and last point (to ~1e-9).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B; Piegl & Tiller 9.4.1.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
        raise GeometryError(f"a limb curve needs at least two finite 3D points, got {pts.shape}")
    keep = np.ones(pts.shape[0], dtype=bool)
    keep[1:] = segment_lengths(pts) > 0
    if params is None:
        pts = pts[keep]
        u = chord_length_params(pts)
    else:
        u = np.asarray(params, dtype=np.float64).reshape(-1)
        if u.shape[0] != pts.shape[0] or np.any(np.diff(u) <= 0):
            raise GeometryError("curve parameters must increase strictly, one per point")
        u = (u - u[0]) / (u[-1] - u[0])
    p = pts.shape[0]
    k = int(min(degree, p - 1))
    auto = n_ctrl is None
    if n_ctrl is None:
        length = polyline_length(pts)
        spacing = ctrl_spacing if ctrl_spacing and ctrl_spacing > 0 else length / 6.0
        n_ctrl = k + 1 + int(length // spacing) - 1 if length > spacing else k + 1
        # a least-squares fit, not an interpolation: at most one control point per two data
        # points, so jitter in the chain is smoothed rather than followed
        n_ctrl = min(n_ctrl, max(k + 1, (p + 1) // 2))
    c = int(np.clip(n_ctrl, k + 1, p))
    curve = _fit(pts, u, c, k)
    if auto:
        # Guard: a fit longer than the polyline (or leaving its bounding box) overshoots;
        # fewer control points give a stiffer curve.
        poly_len = polyline_length(pts)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        slack = 0.05 * float(np.linalg.norm(hi - lo))
        while c > k + 1:
            q = curve(np.linspace(0.0, 1.0, 8 * c))
            inside = np.all(q >= lo - slack) and np.all(q <= hi + slack)
            if curve.length <= 1.1 * poly_len and inside:
                break
            c -= 1
            curve = _fit(pts, u, c, k)
    return curve


def _fit(pts: FloatArray, u: FloatArray, c: int, k: int) -> LimbCurve:
    p = pts.shape[0]
    # Averaging knot placement (NURBS Book eq. 9.69): every span holds data points, which is
    # the Schoenberg-Whitney condition make_lsq_spline needs.
    n_int = c - k - 1
    if n_int > 0:
        d = p / (c - k)
        j = np.arange(1, n_int + 1)
        i = np.floor(j * d).astype(int)
        alpha = j * d - i
        interior = (1 - alpha) * u[i - 1] + alpha * u[i]
    else:
        interior = np.zeros(0)
    knots = np.concatenate([np.zeros(k + 1), interior, np.ones(k + 1)])
    w = np.ones(p)
    w[[0, -1]] = 1e4  # pin the ends to the nodes
    try:
        spl = make_lsq_spline(u, pts, knots, k=k, w=w)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise GeometryError(f"the limb curve fit failed ({exc})") from None
    ctrl = np.asarray(spl.c, dtype=np.float64)
    ctrl[0], ctrl[-1] = pts[0], pts[-1]  # clamped: the end control points are the ends
    return LimbCurve(knots, ctrl, np.ones(c), k)


def limb_curves(skeleton: Skeleton, *, ctrl_spacing: float | None = None) -> tuple[LimbCurve, ...]:
    """One NURBS curve per linkage of a skeleton, in linkage order.

    Parameters
    ----------
    skeleton : Skeleton
    ctrl_spacing : float, optional
        Arc length per control point; default 4% of the skeleton's bounding-box diagonal, so
        a limb's control-point count grows with its length (as the paper asks).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    if ctrl_spacing is None:
        pts = np.concatenate([skeleton.nodes, *[lk.points for lk in skeleton.linkages]])
        ctrl_spacing = 0.04 * float(np.linalg.norm(pts.max(0) - pts.min(0)))
    return tuple(fit_limb_curve(lk.points, ctrl_spacing=ctrl_spacing) for lk in skeleton.linkages)
