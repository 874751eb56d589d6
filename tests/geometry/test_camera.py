"""CameraState: projection and its inverse ray, checked against hand-computed cameras."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.camera import CameraState


def _front_camera(**kw: object) -> CameraState:
    base = dict(
        position=(0.0, 0.0, 10.0),
        focal_point=(0.0, 0.0, 0.0),
        view_up=(0.0, 1.0, 0.0),
        view_angle=90.0,
        width=200,
        height=100,
    )
    base.update(kw)
    return CameraState(**base)  # type: ignore[arg-type]


def test_focal_point_projects_to_viewport_centre() -> None:
    cam = _front_camera()
    np.testing.assert_allclose(cam.project(np.array([[0.0, 0.0, 0.0]])), [[100.0, 50.0]])


def test_perspective_projection_matches_the_view_angle() -> None:
    # 90 degrees vertical: at depth 10 the top edge of the viewport is 10 units above the axis.
    cam = _front_camera()
    px = cam.project(np.array([[0.0, 10.0, 0.0], [20.0, 0.0, 0.0], [-5.0, -5.0, 0.0]]))
    np.testing.assert_allclose(px, [[100.0, 0.0], [200.0, 50.0], [75.0, 75.0]], atol=1e-9)


def test_points_behind_the_eye_are_nan() -> None:
    cam = _front_camera()
    px = cam.project(np.array([[0.0, 0.0, 20.0]]))
    assert np.isnan(px).all()


def test_parallel_projection_ignores_depth() -> None:
    cam = _front_camera(parallel_projection=True, parallel_scale=4.0)
    px = cam.project(np.array([[2.0, 2.0, 0.0], [2.0, 2.0, -50.0]]))
    np.testing.assert_allclose(px, [[125.0, 25.0], [125.0, 25.0]])


@pytest.mark.parametrize("parallel", [False, True])
def test_rays_invert_project(parallel: bool) -> None:
    rng = np.random.default_rng(7)
    cam = CameraState(
        position=(3.0, 4.0, 12.0),
        focal_point=(0.5, 1.0, -0.3),
        view_up=(0.1, 1.0, 0.2),  # not orthogonal to the view direction, as VTK allows
        view_angle=30.0,
        width=640,
        height=480,
        parallel_projection=parallel,
        parallel_scale=3.0,
    )
    pts = rng.uniform(-2.0, 2.0, size=(50, 3))
    px = cam.project(pts)
    origins, dirs = cam.rays(px)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    # each point lies on its pixel's ray
    rel = pts - origins
    along = np.einsum("ij,ij->i", rel, dirs)
    assert (along > 0).all()
    np.testing.assert_allclose(rel - along[:, None] * dirs, 0.0, atol=1e-9)


def test_unproject_to_ground_plane() -> None:
    cam = CameraState((0.0, 1.0, 10.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0, 300, 200)
    ground = np.array([[1.0, 0.0, 2.0], [-2.0, 0.0, -1.0]])
    hit = cam.unproject_to_plane(cam.project(ground), point=np.zeros(3), normal=np.array([0, 1, 0]))
    np.testing.assert_allclose(hit, ground, atol=1e-9)
    # a pixel at the top of the image looks above the horizon: no hit
    sky = cam.unproject_to_plane(
        np.array([[150.0, 0.0]]), point=np.zeros(3), normal=np.array([0, 1, 0])
    )
    assert np.isnan(sky).all()


def test_frame_is_orthonormal_and_right_handed() -> None:
    cam = CameraState((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 30.0, 10, 10)
    r, u, f = cam.frame()
    m = np.stack([r, u, f])
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.cross(r, u), -f, atol=1e-12)  # screen x, y and the eye axis


def test_invalid_cameras_are_rejected() -> None:
    with pytest.raises(ValueError, match="coincide"):
        CameraState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 30.0, 10, 10)
    with pytest.raises(ValueError, match="parallel"):
        CameraState((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 30.0, 10, 10)
    with pytest.raises(ValueError, match="positive"):
        CameraState((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 30.0, 0, 10)
