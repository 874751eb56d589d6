"""Screen picking of points, polylines and vertices through a camera (geometry/picking.py)."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.camera import CameraState
from geometry.picking import (
    nearest_within,
    pick_point,
    pick_polyline,
    pick_vertex,
    segment_distances,
)

# Looking down -z from z = 10 at the origin: x right, y up, 400 x 400 pixels, 90° field of view,
# so the plane z = 0 spans x, y in [-10, 10] and one world unit there is 20 pixels.
CAMERA = CameraState((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 90.0, 400, 400)


def test_segment_distances_and_parameters() -> None:
    a = np.array([[0.0, 0.0], [0.0, 0.0], [5.0, 5.0], [np.nan, 0.0]])
    b = np.array([[10.0, 0.0], [0.0, 0.0], [5.0, 5.0], [1.0, 0.0]])
    d, t = segment_distances(np.array([[4.0, 3.0]]), a, b)
    np.testing.assert_allclose(d[:3], [3.0, 5.0, np.hypot(1.0, 2.0)])
    np.testing.assert_allclose(t[:3], [0.4, 0.0, 0.0])
    assert d[3] == np.inf


def test_nearest_within_skips_points_behind_the_eye() -> None:
    px = np.array([[np.nan, np.nan], [12.0, 10.0], [10.0, 15.0]])
    assert nearest_within(px, (10.0, 10.0), radius=3.0) == 1
    assert nearest_within(px, (10.0, 10.0), radius=1.0) is None
    assert nearest_within(np.zeros((0, 2)), (10.0, 10.0), radius=5.0) is None


def test_pick_point_takes_the_nearest_projection_within_the_radius() -> None:
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 20.0]])  # last: behind
    assert pick_point(points, CAMERA, (221.0, 200.0)) == 1  # x = 1 projects to pixel 220
    assert pick_point(points, CAMERA, (205.0, 200.0)) == 0
    assert pick_point(points, CAMERA, (210.0, 230.0)) is None
    assert pick_point(np.zeros((0, 3)), CAMERA, (200.0, 200.0)) is None


def test_pick_polyline_gives_the_fraction_along_the_3d_length() -> None:
    lines = [
        np.array([[-5.0, 5.0, 0.0], [5.0, 5.0, 0.0]]),  # pixels y = 100, x 100 .. 300
        np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, -4.0, 0.0]]),  # length 6
        np.array([[9.0, 9.0, 0.0]]),  # one point: skipped
    ]
    index, frac = pick_polyline(lines, CAMERA, (241.0, 260.0))  # (2, -3) on the second line
    assert index == 1
    assert frac == pytest.approx(5.0 / 6.0)
    index, frac = pick_polyline(lines, CAMERA, (150.0, 103.0))
    assert index == 0 and frac == pytest.approx(0.25)
    assert pick_polyline(lines, CAMERA, (380.0, 380.0)) is None


def test_pick_vertex_prefers_the_front_layer() -> None:
    # Two vertices on one ray: the back one a little nearer the cursor on screen.
    vertices = np.array([[0.0, 0.0, 2.0], [0.05, 0.0, -5.0], [3.0, 3.0, 0.0]])
    assert pick_vertex(vertices, CAMERA, (201.0, 200.0)) == 0
    assert pick_vertex(vertices, CAMERA, (290.0, 290.0)) is None
    assert pick_vertex(np.zeros((0, 3)), CAMERA, (200.0, 200.0)) is None
