"""Screen picking: the point, polyline or vertex under the cursor, in widget pixels.

World points go to pixels through :meth:`geometry.camera.CameraState.project` (the camera's
view and projection, top-left origin, y down; points behind a perspective eye give NaN, which
no pick ever takes).  The rest is distances on the screen: from the cursor to projected points
(:func:`nearest_within`) and to projected segments (:func:`segment_distances`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from geometry.camera import CameraState
from geometry.polyline import cumulative_length, segment_lengths
from geometry.types import FloatArray


def pixel_distances(pixels: FloatArray, pixel: Sequence[float]) -> FloatArray:
    """``(k,)`` screen distance from each of ``pixels`` ``(k, 2)`` to ``pixel``; ``inf`` where a
    pixel is not finite (a point behind the eye)."""
    d = np.linalg.norm(np.asarray(pixels, dtype=np.float64) - np.asarray(pixel, dtype=np.float64),
                       axis=1)
    d[~np.isfinite(d)] = np.inf
    return d


def nearest_within(pixels: FloatArray, pixel: Sequence[float], radius: float) -> int | None:
    """Index of the pixel of ``pixels`` ``(k, 2)`` nearest ``pixel``, or None when none lies
    within ``radius`` (or there are none)."""
    if len(pixels) == 0:
        return None
    d = pixel_distances(pixels, pixel)
    i = int(np.argmin(d))
    return i if d[i] <= radius else None


def segment_distances(
    point: FloatArray, a: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Distances from a point to segments ``a -> b`` and the parameter of each closest point.

    Parameters
    ----------
    point : (d,) or (1, d) float64
    a, b : (s, d) float64
        Segment ends (screen pixels for picking, but any dimension works).

    Returns
    -------
    distance : (s,) float64
        ``inf`` for a segment with a non-finite end.
    t : (s,) float64
        In ``[0, 1]``: the closest point is ``a + t (b - a)`` (0 for a segment of no length).
    """
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.where(ll > 0, np.einsum("ij,ij->i", point - a, ab) / np.where(ll > 0, ll, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - point, axis=1)
    d[~np.isfinite(d)] = np.inf
    return d, t


def pick_point(
    points: FloatArray, camera: CameraState, pixel: Sequence[float], *, radius: float = 10.0
) -> int | None:
    """Index of the point whose projection is nearest ``pixel`` (within ``radius`` px), or None.

    Parameters
    ----------
    points : (k, 3) float64
        World positions.
    camera : CameraState
    pixel : (2,) float
        Widget pixel ``(x, y)``.
    radius : float
        Pixels.

    Returns
    -------
    int or None
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return None
    return nearest_within(camera.project(pts), pixel, radius)


def pick_polyline(
    polylines: Sequence[FloatArray],
    camera: CameraState,
    pixel: Sequence[float],
    *,
    radius: float = 8.0,
) -> tuple[int, float] | None:
    """The polyline nearest ``pixel`` on screen and the arc fraction of the picked spot.

    Parameters
    ----------
    polylines : sequence of (p, 3) float64
        World polylines (those with fewer than two points are skipped).
    camera : CameraState
    pixel : (2,) float
    radius : float
        Pixels.

    Returns
    -------
    (index, fraction) or None
        ``fraction`` in [0, 1] along the 3D polyline's length (by its projected segment), None when
        no polyline passes within ``radius`` pixels.
    """
    best: tuple[float, int, float] | None = None
    p = np.asarray(pixel, dtype=np.float64)[None]
    for k, line in enumerate(polylines):
        pts = np.asarray(line, dtype=np.float64).reshape(-1, 3)
        if len(pts) < 2:
            continue
        px = camera.project(pts)
        d, t = segment_distances(p, px[:-1], px[1:])
        j = int(np.argmin(d))
        if d[j] <= radius and (best is None or d[j] < best[0]):
            seg, s = segment_lengths(pts), cumulative_length(pts)
            frac = (s[j] + t[j] * seg[j]) / s[-1] if s[-1] > 0 else 0.5
            best = (float(d[j]), k, float(frac))
    return None if best is None else (best[1], best[2])


def pick_vertex(
    vertices: FloatArray, camera: CameraState, pixel: Sequence[float], *, radius: float = 6.0
) -> int | None:
    """The front-most vertex projecting within ``radius`` px of ``pixel`` (None if none does).

    Among the candidates the one nearest the eye wins, so a click lands on the visible surface,
    not on the vertex of the back side that happens to project closest.

    Parameters
    ----------
    vertices : (n, 3) float64
    camera : CameraState
    pixel : (2,) float
    radius : float
        Pixels.

    Returns
    -------
    int or None
    """
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) == 0:
        return None
    d = pixel_distances(camera.project(v), pixel)
    cand = np.flatnonzero(d <= radius)
    if cand.size == 0:
        return None
    _, _, forward = camera.frame()
    depth = (v[cand] - np.asarray(camera.position)) @ forward
    near = depth.min()
    # a few percent of depth tolerance: the nearest-to-cursor among the front layer
    front = cand[depth <= near + 0.02 * max(abs(near), 1e-9)]
    return int(front[np.argmin(d[front])])
