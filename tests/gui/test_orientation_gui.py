"""The document's orientation in the window: Home frames a Z-up figure whole and from the front,
View > Up Axis corrects it (one undo step) and a project keeps the correction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt

from tests.gui.harness import activate, settle

#: The SMPL man (stored Y-up, facing +Z) turned to Z-up facing -Y: (x, y, z) -> (x, -z, y).
Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
#: ... and then a quarter turn about Z, to face +X.
FACE_X = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def z_up_man(shared_data, tmp_path) -> Path:
    from geometry.io.meshio import load_mesh

    mesh = load_mesh(shared_data / "meshes" / "human_man_smpl.obj")
    return _write_obj(tmp_path / "man_z_up.obj", mesh.vertices @ Z_UP.T, mesh.faces)


def _corners_px(window) -> tuple[np.ndarray, object]:
    cam = window.viewport.camera_state()
    v = window.document.state.mesh.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    return cam.project(corners), cam


def _assert_whole_in_view(window) -> None:
    px, cam = _corners_px(window)
    assert np.all(np.isfinite(px))
    assert np.all(px[:, 0] >= 0) and np.all(px[:, 0] <= cam.width), px[:, 0]
    assert np.all(px[:, 1] >= 0) and np.all(px[:, 1] <= cam.height), px[:, 1]
    # framed, not lost in the distance: the figure spans most of one image side
    assert max(np.ptp(px[:, 0]) / cam.width, np.ptp(px[:, 1]) / cam.height) > 0.7


@pytest.mark.parametrize(("figure", "facing", "size"), [
    ("man", "-y", (800, 600)), ("man", "-y", (1000, 360)), ("man", "-y", (420, 760)),
    ("man", "+x", (800, 600)), ("lucy", "-y", (800, 600)), ("lucy", "-y", (1000, 360))])
def test_home_shows_a_tall_z_up_figure_whole_and_from_the_front(
        make_window, shared_data, tmp_path, qtbot, figure, facing, size) -> None:
    from geometry.io.meshio import load_mesh

    if figure == "man":  # the SMPL man turned Z-up, facing -Y or +X
        mesh = load_mesh(shared_data / "meshes" / "human_man_smpl.obj")
        turn = Z_UP if facing == "-y" else FACE_X @ Z_UP
        path = _write_obj(tmp_path / "man.obj", mesh.vertices @ turn.T, mesh.faces)
    else:  # Lucy is stored Z-up and twice as tall as wide; her facing is the convention's
        path = shared_data / "meshes" / "lucy_100k.obj"
    window = make_window(size=size)
    assert window.open_file(path)
    settle(qtbot)
    assert window.document.state.orientation.up == "+z"
    assert window.document.state.orientation.forward == facing
    window.viewport.plotter.camera.azimuth = 160.0  # look at the back, then come Home
    window.viewport.plotter.camera.zoom(2.5)
    activate(qtbot, window)
    qtbot.keyClick(window.viewport, Qt.Key.Key_Home)
    settle(qtbot)
    _assert_whole_in_view(window)
    cam = window.viewport.camera_state()
    # the camera stands on the side the figure faces, Z up on screen
    lo, hi = window.document.state.mesh.bounds
    to_camera = np.subtract(cam.position, (lo + hi) / 2)
    front = window.document.state.orientation.forward_vector
    assert to_camera @ front > 0.8 * np.linalg.norm(to_camera)
    _right, up, _forward = cam.frame()
    assert up[2] > 0.95


def test_correcting_the_up_axis_reframes_and_is_undoable(make_window, z_up_man, qtbot) -> None:
    from geometry.orientation import Orientation

    window = make_window()
    assert window.open_file(z_up_man)
    window.undo_stack.clear()
    settle(qtbot)
    assert window.document.state.orientation == Orientation("+z", "-y")
    before = window.viewport.camera_state()
    window.orientation_controller.up_actions["+y"].trigger()  # View > Up Axis > +Y
    settle(qtbot)
    state = window.document.state
    assert state.orientation.up == "+y"
    assert window.undo_stack.count() == 1
    cam = window.viewport.camera_state()
    assert cam.frame()[1][1] > 0.95  # the camera now stands along +Y
    grid = np.asarray(window.viewport._grid_actor.mapper.dataset.points)
    np.testing.assert_allclose(grid[:, 1], state.mesh.vertices[:, 1].min(), atol=1e-5)
    assert "+Y" in window.orientation_controller.label.text()
    _assert_whole_in_view(window)
    # Facing offers the four directions perpendicular to +Y
    facings = window.orientation_controller.facing_actions
    assert set(facings) == {"+x", "-x", "+z", "-z"}
    facings["-x"].trigger()
    assert window.document.state.orientation == Orientation("+y", "-x")
    assert window.undo_stack.count() == 2
    activate(qtbot, window)
    qtbot.keyClick(window.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    qtbot.keyClick(window.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    settle(qtbot)
    assert window.document.state.orientation == Orientation("+z", "-y")
    assert window.orientation_controller.up_actions["+z"].isChecked()
    assert "+Z" in window.orientation_controller.label.text()
    np.testing.assert_allclose(window.viewport.camera_state().position, before.position,
                               atol=1e-6)


def test_a_saved_project_keeps_a_corrected_orientation(make_window, z_up_man, qtbot,
                                                       tmp_path) -> None:
    from geometry.orientation import Orientation

    window = make_window()
    assert window.open_file(z_up_man)
    window.orientation_controller.up_actions["-x"].trigger()
    window.orientation_controller.facing_actions["+y"].trigger()
    corrected = Orientation("-x", "+y")
    assert window.document.state.orientation == corrected
    path = tmp_path / "man.dualpose"
    assert window.project_controller.save_to(path)
    again = make_window()
    assert again.project_controller.open_project(path)
    settle(qtbot)
    assert again.document.state.orientation == corrected
    assert again.orientation_controller.up_actions["-x"].isChecked()
    assert again.orientation_controller.facing_actions["+y"].isChecked()
    assert again.viewport.camera_state().frame()[1][0] < -0.95  # -X up on screen
