"""Arc length along polylines, and points taken at arc-length parameters.

A polyline is a ``(p, d)`` array of points (``d`` = 2 for screen strokes, 3 for skeleton
linkages, limb chains and curves).  Every length is the sum of the straight segments between
consecutive points; every parameter is an arc length or a fraction of the whole length.
"""

from __future__ import annotations

import numpy as np

from geometry.types import FloatArray


def segment_lengths(points: FloatArray) -> FloatArray:
    """``(p - 1,)`` length of each segment of a ``(p, d)`` polyline.

    >>> segment_lengths(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])).tolist()
    [5.0, 1.0]
    """
    pts = np.asarray(points, dtype=np.float64)
    return np.linalg.norm(np.diff(pts, axis=0), axis=1)


def polyline_length(points: FloatArray) -> float:
    """Total length of a ``(p, d)`` polyline (0 for fewer than two points)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.shape[0] < 2:
        return 0.0
    return float(segment_lengths(pts).sum())


def cumulative_length(points: FloatArray) -> FloatArray:
    """``(p,)`` arc length from the first point of a ``(p, d)`` polyline to each of its points.

    >>> cumulative_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])).tolist()
    [0.0, 5.0, 6.0]
    """
    return np.concatenate([[0.0], np.cumsum(segment_lengths(points))])


def arc_fractions(points: FloatArray) -> FloatArray:
    """``(p,)`` fraction of the whole length at each point, from 0 to 1 (all 0 when the polyline
    has no length).

    >>> arc_fractions(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])).round(4).tolist()
    [0.0, 0.8333, 1.0]
    """
    s = cumulative_length(points)
    return s / s[-1] if s[-1] > 0 else s


def points_at(points: FloatArray, params: FloatArray, at: FloatArray) -> FloatArray:
    """``(k, d)`` points of a polyline at parameters ``at``, linear between its points.

    Parameters
    ----------
    points : (p, d) float64
    params : (p,) float64
        Increasing parameter of each point (an arc length or an arc fraction).
    at : (k,) float64
        Where to take the points; outside ``params`` the end points hold.

    Returns
    -------
    (k, d) float64
    """
    pts = np.asarray(points, dtype=np.float64)
    return np.stack([np.interp(at, params, pts[:, c]) for c in range(pts.shape[1])], axis=1)


def resample_polyline(points: FloatArray, n: int) -> FloatArray:
    """``n`` points evenly spaced by arc length along a ``(p, d)`` polyline (ends kept).

    Repeated points are skipped; a polyline without length gives ``n`` copies of its first
    point.

    >>> resample_polyline(np.array([[0.0, 0.0], [2.0, 0.0]]), 3)[:, 0].tolist()
    [0.0, 1.0, 2.0]
    """
    pts = np.asarray(points, dtype=np.float64)
    if n < 2:
        raise ValueError("resampling needs at least two points")
    s = cumulative_length(pts)
    if s[-1] <= 0.0:
        return np.repeat(pts[:1], n, axis=0)
    keep = np.concatenate([[True], np.diff(s) > 0])
    return points_at(pts[keep], s[keep], np.linspace(0.0, s[-1], n))
