"""Smoothing regions: vertices picked on the screen (lasso, brush) and around the rig's joints.

The Taubin filter can be restricted to a region with a smooth fall-off
(:func:`geometry.smoothing.region_falloff`).  The region comes from one of two places:

- :func:`screen_select`: the vertices whose projections fall inside a lasso (or under a brush
  stroke) drawn on the view, front-facing ones only, combined with a previous selection
  (replace, add, remove);
- :func:`around_joints`: automatically, the vertices near the rig's inner joints, where linear
  blend skinning collapses and creases the skin.

:func:`region_weights` turns a region mode and its settings into the per-vertex strength the
deformation pipeline takes.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (smoothing restricted to a region).
"""

from __future__ import annotations

import itertools
import logging

import numpy as np
from scipy.spatial import cKDTree

from geometry.camera import CameraState
from geometry.errors import GeometryError
from geometry.rig import Rig
from geometry.smoothing import NO_VERTEX, region_falloff
from geometry.types import BoolArray, FloatArray, IntArray

logger = logging.getLogger(__name__)

#: region modes of the document (``SmoothingSettings.region``)
REGION_MODES: tuple[str, ...] = ("EVERYWHERE", "JOINTS", "SELECTION")
#: how a new screen selection combines with the previous one
SELECTION_OPS: tuple[str, ...] = ("replace", "add", "remove")


def points_in_polygon(points: FloatArray, polygon: FloatArray) -> BoolArray:
    """Even-odd test of 2D points against a closed polygon.

    Parameters
    ----------
    points : (n, 2) float64
        NaN points are outside.
    polygon : (k, 2) float64, k >= 3
        Vertices in order; the last connects back to the first.

    Returns
    -------
    (n,) bool
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    inside = np.zeros(p.shape[0], dtype=bool)
    if poly.shape[0] < 3:
        return inside
    x, y = p[:, 0], p[:, 1]
    a = poly
    b = np.roll(poly, -1, axis=0)
    # One pass per polygon edge (a lasso has hundreds), vectorized over the points.
    for (xa, ya), (xb, yb) in zip(a, b):
        if ya == yb:
            continue  # a horizontal edge never crosses the horizontal ray
        crosses = (ya > y) != (yb > y)
        with np.errstate(invalid="ignore"):
            xc = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (x < xc)
    return inside


def points_near_polyline(points: FloatArray, polyline: FloatArray, radius: float) -> BoolArray:
    """2D points within ``radius`` of a polyline (a brush stroke).

    Parameters
    ----------
    points : (n, 2) float64
    polyline : (k, 2) float64
    radius : float
        Brush radius, same units as the points.

    Returns
    -------
    (n,) bool
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    line = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    near = np.zeros(p.shape[0], dtype=bool)
    if line.shape[0] == 1:
        line = np.vstack([line, line])
    for a, b in itertools.pairwise(line):
        ab = b - a
        den = float(ab @ ab)
        t = np.zeros(p.shape[0]) if den == 0 else np.clip((p - a) @ ab / den, 0.0, 1.0)
        d = p - (a + t[:, None] * ab)
        with np.errstate(invalid="ignore"):
            near |= np.einsum("ij,ij->i", d, d) <= radius * radius
    return near


def front_facing(vertices: FloatArray, normals: FloatArray, camera: CameraState) -> BoolArray:
    """Vertices whose normal faces the camera.

    Parameters
    ----------
    vertices, normals : (n, 3) float64
    camera : CameraState

    Returns
    -------
    (n,) bool
    """
    v = np.asarray(vertices, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    if camera.parallel_projection:
        _, _, forward = camera.frame()
        to_eye = np.broadcast_to(-forward, v.shape)
    else:
        to_eye = np.asarray(camera.position, dtype=np.float64) - v
    return np.einsum("ij,ij->i", n, to_eye) > 0


def screen_select(
    vertices: FloatArray,
    normals: FloatArray,
    camera: CameraState,
    stroke: FloatArray,
    *,
    shape: str = "lasso",
    brush_radius: float = 12.0,
    previous: IntArray | None = None,
    op: str = "replace",
) -> IntArray:
    """The vertices a lasso or brush stroke on the screen selects.

    Parameters
    ----------
    vertices, normals : (n, 3) float64
        The mesh as displayed (posed), with its unit vertex normals.
    camera : CameraState
        The camera the stroke was drawn with.
    stroke : (k, 2) float64
        Widget pixels of the stroke.
    shape : {"lasso", "brush"}
        Lasso: inside the closed stroke; brush: within ``brush_radius`` pixels of it.
    brush_radius : float
    previous : (p,) int64, optional
        The selection before this stroke.
    op : {"replace", "add", "remove"}
        How the stroke's vertices combine with ``previous``.

    Returns
    -------
    (s,) int64
        Sorted unique vertex indices (possibly empty).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B (a user-selected smoothing region).
    """
    if shape not in ("lasso", "brush"):
        raise GeometryError(f"unknown selection shape {shape!r}: lasso or brush")
    if op not in SELECTION_OPS:
        raise GeometryError(f"unknown selection operation {op!r}: one of {SELECTION_OPS}")
    v = np.asarray(vertices, dtype=np.float64)
    px = camera.project(v)
    if shape == "lasso":
        hit = points_in_polygon(px, stroke)
    else:
        hit = points_near_polyline(px, stroke, brush_radius)
    hit &= front_facing(v, normals, camera)
    picked = np.flatnonzero(hit).astype(np.int64)
    old = np.zeros(0, dtype=np.int64) if previous is None else np.asarray(previous, np.int64)
    if op == "replace":
        return picked
    if op == "add":
        return np.union1d(old, picked).astype(np.int64)
    return np.setdiff1d(old, picked).astype(np.int64)


def around_joints(vertices: FloatArray, rig: Rig, *, scale: float = 1.2) -> BoolArray:
    """The vertices around the rig's inner joints (where skinning artifacts appear).

    A joint counts when it has a parent and a child and moves some skin; its region is a ball
    of ``scale`` times the local thickness (the distance from the joint to the nearest
    vertex), so a thin finger gets a small ball and a hip a large one.

    Parameters
    ----------
    vertices : (n, 3) float64
        Rest positions.
    rig : Rig
    scale : float

    Returns
    -------
    (n,) bool

    Raises
    ------
    GeometryError
        If the rig has no inner joint.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B (smoothing at the joints).
    """
    v = np.asarray(vertices, dtype=np.float64)
    pos = rig.positions
    has_child = np.zeros(rig.n_joints, dtype=bool)
    has_child[rig.parents[rig.parents >= 0]] = True
    inner = has_child & (rig.parents >= 0)
    if rig.weights is not None:
        inner &= np.asarray(rig.weights.sum(axis=0)).ravel() > 0
    joints = np.flatnonzero(inner)
    if joints.size == 0:
        raise GeometryError("the rig has no inner joint to smooth around: choose Everywhere")
    tree = cKDTree(v)
    thick, _ = tree.query(pos[joints])
    thick = np.maximum(np.asarray(thick), 1e-9)
    mask = np.zeros(v.shape[0], dtype=bool)
    for j, t in zip(joints, thick):
        mask[tree.query_ball_point(pos[j], scale * t)] = True
    return mask


def region_weights(
    mode: str,
    faces: IntArray,
    vertices: FloatArray,
    *,
    rig: Rig | None = None,
    selection: IntArray | None = None,
    falloff: int = 3,
) -> FloatArray | None:
    """Per-vertex smoothing strength of a region mode, with a smooth fall-off.

    Parameters
    ----------
    mode : {"EVERYWHERE", "JOINTS", "SELECTION"}
    faces : (m, 3) int64
    vertices : (n, 3) float64
        Rest positions.
    rig : Rig, optional
        Needed for ``JOINTS``.
    selection : (s,) int64, optional
        Needed for ``SELECTION``.
    falloff : int
        Width of the fall-off in edge rings.

    Returns
    -------
    (n,) float64 or None
        None for ``EVERYWHERE`` (smooth everything).

    Raises
    ------
    GeometryError
        For an empty region, an unknown mode or a negative fall-off.
    """
    if mode not in REGION_MODES:
        raise GeometryError(f"unknown smoothing region {mode!r}: one of {', '.join(REGION_MODES)}")
    if falloff < 0:
        raise GeometryError(f"the fall-off must be >= 0 edge rings, got {falloff}")
    n = np.asarray(vertices).shape[0]
    if mode == "EVERYWHERE":
        return None
    if mode == "JOINTS":
        if rig is None:
            raise GeometryError("smoothing at the joints needs a rig: bind the skin first")
        region: BoolArray | IntArray = around_joints(vertices, rig)
    else:
        sel = np.zeros(0, dtype=np.int64) if selection is None else np.asarray(selection)
        if sel.size == 0:
            raise GeometryError(NO_VERTEX)
        region = sel.astype(np.int64)
    return region_falloff(faces, n, region, rings=int(falloff))
