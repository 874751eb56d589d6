"""Viewport: camera state agrees with VTK, in-place point updates reach the screen, grid, modes."""

from __future__ import annotations

import numpy as np
from vtkmodules.vtkInteractionStyle import vtkInteractorStyleUser

from geometry.normals import vertex_normals
from tests.gui.harness import VIEWPORT_SIZE, settle


def _vtk_display(vp, world: np.ndarray) -> np.ndarray:
    """VTK's own projection of world points, converted to widget pixels (y down)."""
    ren = vp.plotter.renderer
    h = vp.plotter.render_window.GetSize()[1]
    out = []
    for p in world:
        ren.SetWorldPoint(*p, 1.0)
        ren.WorldToDisplay()
        x, y, _ = ren.GetDisplayPoint()
        out.append((x, h - y))
    return np.array(out)


def test_camera_state_projects_like_vtk(viewport, qtbot) -> None:
    cam = viewport.camera_state()
    assert (cam.width, cam.height) == VIEWPORT_SIZE
    v = np.asarray(viewport.mesh_data.points, dtype=np.float64)
    pts = v[:: max(1, len(v) // 40)]
    np.testing.assert_allclose(cam.project(pts), _vtk_display(viewport, pts), atol=0.5)
    # and after the user orbits (camera moved programmatically as an orbit would)
    viewport.plotter.camera.azimuth = 70.0
    viewport.plotter.camera.elevation = -20.0
    viewport.render()
    cam2 = viewport.camera_state()
    assert cam2 != cam
    np.testing.assert_allclose(cam2.project(pts), _vtk_display(viewport, pts), atol=0.5)


def test_set_camera_state_round_trips(viewport) -> None:
    cam = viewport.camera_state()
    viewport.plotter.camera.azimuth = 45.0
    assert viewport.camera_state() != cam
    viewport.set_camera_state(cam)
    np.testing.assert_allclose(viewport.camera_state().position, cam.position, atol=1e-9)


def test_update_points_changes_arrays_in_place_and_the_image(viewport, qtbot) -> None:
    poly = viewport.mesh_data
    assert poly.points.dtype == np.float32
    vtk_points = poly.GetPoints().GetData()
    before_img = viewport.screenshot()
    v = np.asarray(poly.points, dtype=np.float64)
    moved = v.copy()
    moved[:, 0] += 0.25  # shift sideways by a quarter of the body's height
    faces = np.asarray(poly.regular_faces)
    viewport.update_points(moved)
    settle(qtbot)
    assert viewport.mesh_data is poly
    assert poly.GetPoints().GetData() is vtk_points  # same VTK array: nothing re-allocated
    np.testing.assert_allclose(poly.points, moved, atol=1e-6)
    np.testing.assert_allclose(
        poly.point_data["Normals"], vertex_normals(moved, faces), atol=1e-5
    )
    after_img = viewport.screenshot()
    changed = np.any(before_img != after_img, axis=2).mean()
    assert changed > 0.02, f"only {changed:.4f} of the pixels changed"


def test_update_points_checks_its_input(viewport) -> None:
    import pytest

    with pytest.raises(ValueError, match="shape"):
        viewport.update_points(np.zeros((3, 3)))


def test_ground_grid_lies_at_the_lowest_point(viewport, demo_loaded) -> None:
    grid = viewport._grid_actor.mapper.dataset
    low = demo_loaded.mesh.vertices[:, 1].min()
    np.testing.assert_allclose(np.asarray(grid.points)[:, 1], low, atol=1e-6)
    assert viewport.orientation.up == "+y"
    lo, hi = demo_loaded.mesh.bounds
    gl, gh = np.asarray(grid.bounds).reshape(3, 2).T
    assert gl[0] < lo[0] and gh[0] > hi[0] and gl[2] < lo[2] and gh[2] > hi[2]


def test_z_up_mesh_gets_a_z_grid_and_a_z_up_camera(viewport, demo_loaded) -> None:
    from geometry.orientation import Orientation

    v = demo_loaded.mesh.vertices[:, [0, 2, 1]] * [1.0, -1.0, 1.0]  # Y-up -> Z-up
    viewport.set_mesh(v, demo_loaded.mesh.faces, Orientation("+z", "-y"))
    grid = viewport._grid_actor.mapper.dataset
    np.testing.assert_allclose(np.asarray(grid.points)[:, 2], v[:, 2].min(), atol=1e-6)
    cam = viewport.camera_state()
    _, up, _ = cam.frame()
    assert up[2] > 0.9
    # standing on its head along -Z: the grid goes to the top of the box, the camera turns
    viewport.set_orientation(Orientation("-z", "+y"))
    grid = viewport._grid_actor.mapper.dataset
    np.testing.assert_allclose(np.asarray(grid.points)[:, 2], v[:, 2].max(), atol=1e-6)
    assert viewport.camera_state().frame()[1][2] < -0.9


def test_grid_and_axes_toggle(viewport, qtbot) -> None:
    with_grid = viewport.screenshot()
    viewport.set_grid_visible(False)
    settle(qtbot)
    assert not viewport._grid_actor.GetVisibility()
    without = viewport.screenshot()
    assert np.any(with_grid != without, axis=2).mean() > 0.01
    viewport.set_grid_visible(True)
    viewport.set_axes_visible(False)
    assert not viewport.axes_visible


def test_sketch_mode_locks_the_camera_style(viewport) -> None:
    iren = viewport.plotter.iren.interactor
    navigate = iren.GetInteractorStyle()
    viewport.set_sketch_mode(True)
    assert isinstance(iren.GetInteractorStyle(), vtkInteractorStyleUser)
    assert viewport.strokes.active
    viewport.set_sketch_mode(False)
    assert iren.GetInteractorStyle() is navigate
    assert not viewport.strokes.active


def test_reset_view_frames_the_whole_character(viewport) -> None:
    viewport.plotter.camera.zoom(3.0)
    viewport.reset_view()
    cam = viewport.camera_state()
    lo, hi = viewport.mesh_data.bounds[::2], viewport.mesh_data.bounds[1::2]
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    px = cam.project(corners)
    # the bounding box is in view and fills a good part of it
    assert np.all(px[:, 0] > -0.1 * cam.width) and np.all(px[:, 0] < 1.1 * cam.width)
    assert np.all(px[:, 1] > -0.1 * cam.height) and np.all(px[:, 1] < 1.1 * cam.height)
    assert np.ptp(px[:, 1]) > 0.6 * cam.height


def test_screenshot_at_another_size_with_the_stroke_painted_in(viewport, qtbot) -> None:
    from PySide6.QtCore import QPoint, Qt

    own = viewport.screenshot()
    assert own.shape == (VIEWPORT_SIZE[1], VIEWPORT_SIZE[0], 3)
    big = viewport.screenshot((2 * VIEWPORT_SIZE[0], 2 * VIEWPORT_SIZE[1]))
    assert big.shape == (2 * VIEWPORT_SIZE[1], 2 * VIEWPORT_SIZE[0], 3)
    # the same picture at twice the size (up to the anti-aliasing of the edges)
    assert np.abs(big[::2, ::2].astype(np.int64) - own).mean() < 3.0
    assert viewport.screenshot().shape == own.shape  # the view keeps its own size
    # a stroke drawn in sketch mode is in the picture only when asked, where it was drawn
    viewport.set_sketch_mode(True)
    overlay = viewport.strokes
    qtbot.mousePress(overlay, Qt.MouseButton.LeftButton, pos=QPoint(40, 60))
    for x in range(40, 200, 10):
        qtbot.mouseMove(overlay, QPoint(x, 60))
    qtbot.mouseRelease(overlay, Qt.MouseButton.LeftButton, pos=QPoint(200, 60))
    settle(qtbot)
    orange = np.array([255, 136, 0])

    def stroke_pixels(img: np.ndarray) -> np.ndarray:
        return np.argwhere(np.abs(img.astype(np.int64) - orange).max(axis=2) < 40)

    assert len(stroke_pixels(viewport.screenshot())) == 0
    doubled = stroke_pixels(viewport.screenshot((2 * VIEWPORT_SIZE[0], 2 * VIEWPORT_SIZE[1]),
                                                strokes=True))
    assert len(doubled) > 100
    rows, cols = doubled[:, 0], doubled[:, 1]
    assert abs(np.median(rows) - 120) <= 4 and 80 - 4 <= cols.min() and cols.max() <= 400 + 4
