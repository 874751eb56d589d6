"""Main window: menus and shortcuts, opening files (dialog-free paths), errors, drag-and-drop,
undo/redo, recent files and persisted layout."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtCore import QMimeData, QPointF, QSettings, Qt, QUrl
from PySide6.QtGui import QDragEnterEvent, QDropEvent, QKeySequence
from PySide6.QtWidgets import QApplication

from app import settings as st
from tests.gui.harness import activate, settle

TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def _obj(path: Path, text: str = TETRA) -> Path:
    path.write_text(text)
    return path


def _two_parts(path: Path) -> Path:
    far = "".join(f"v {x + 5} {y} {z}\n" for x, y, z in
                  [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)])
    faces = "f 5 7 6\nf 5 6 8\nf 5 8 7\nf 6 7 8\n"
    return _obj(path, TETRA.replace("f 1", "f 1", 1) + far + faces)


def _menu(window, title: str):
    for a in window.menuBar().actions():
        if a.text().replace("&", "") == title:
            return a.menu()
    raise AssertionError(f"no menu {title}")


def test_menus_and_shortcuts(window) -> None:
    titles = [a.text().replace("&", "") for a in window.menuBar().actions()]
    assert titles[:4] == ["File", "Edit", "View", "Mode"]
    file_items = [a.text().replace("&", "") for a in _menu(window, "File").actions()]
    assert "Open…" in file_items and "Quit" in file_items and "Open Recent" in file_items
    assert window.act_open.shortcut() == QKeySequence("Ctrl+O")
    assert window.act_undo.shortcut() == QKeySequence("Ctrl+Z")
    assert QKeySequence("Ctrl+Shift+Z") in window.act_redo.shortcuts()
    view_items = [a.text().replace("&", "") for a in _menu(window, "View").actions()]
    assert {"Reset View", "Show Grid", "Show Axes", "Timeline"} <= set(view_items)
    assert window.act_navigate.isChecked() and not window.act_sketch.isChecked()
    assert window.timeline_dock.isVisible()


def test_open_updates_view_status_title_and_recent(make_window, qtbot, tmp_path) -> None:
    w = make_window()
    path = _obj(tmp_path / "tetra.obj")
    assert w.open_file(path)
    assert w.document.state.mesh.n_faces == 4
    assert w.viewport.mesh_data.n_points == 4
    assert "4 vertices" in w.counts_label.text() and "4 faces" in w.counts_label.text()
    assert w.windowTitle().startswith("tetra.obj")
    w.rebuild_recent_menu()
    recent = [a.data() for a in w.recent_menu.actions() if a.data()]
    assert recent == [str(path.resolve())]
    assert w.undo_stack.count() == 1 and w.act_undo.isEnabled()


def test_problems_of_the_mesh_are_shown(make_window, tmp_path) -> None:
    w = make_window()
    assert w.open_file(_two_parts(tmp_path / "two.obj"))
    assert "problem" in w.problems_label.text()
    assert "2 separate parts" in w.problems_label.toolTip()


def test_broken_file_shows_an_error_and_keeps_the_document(window, qtbot, tmp_path) -> None:
    before = window.document.state
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")  # index out of range
    with qtbot.waitSignal(window.error_shown) as sig:
        assert not window.open_file(bad)
    assert "broken.obj" in sig.args[0]
    box = window.error_box
    assert box is not None and box.isVisible() and "broken.obj" in box.text()
    assert window.document.state is before
    assert window.undo_stack.count() == 0
    assert window.viewport.mesh_data.n_points == before.mesh.n_vertices
    box.accept()
    qtbot.waitUntil(lambda: window.error_box is None)


def _drop(target, path: Path) -> tuple[bool, bool]:
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(path))])
    pos = QPointF(target.width() / 2, target.height() / 2)
    enter = QDragEnterEvent(pos, Qt.DropAction.CopyAction, mime,
                            Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(target, enter)
    drop = QDropEvent(pos, Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                      Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(target, drop)
    return enter.isAccepted(), drop.isAccepted()


def test_dropping_a_mesh_file_opens_it(window, qtbot, tmp_path) -> None:
    path = _obj(tmp_path / "dropped.obj")
    # dropped on the 3D view, handled by the window (pyvistaqt would add the file as an actor)
    with qtbot.waitSignal(window.file_opened, timeout=10000):
        accepted = _drop(window.viewport.strokes, path)
    assert accepted == (True, True)
    assert window.document.state.source_path == path.resolve()
    assert window.viewport.mesh_data.n_points == 4
    actors = window.viewport.plotter.renderer.actors
    assert {n for n, a in actors.items() if not a.IsA("vtkActor2D")} == {"mesh", "ground_grid"}


def test_dropping_a_broken_file_shows_the_error(window, qtbot, tmp_path) -> None:
    bad = tmp_path / "garbage.ply"
    bad.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n" + bytes(40))
    before = window.document.state
    with qtbot.waitSignal(window.error_shown, timeout=10000) as sig:
        _drop(window, bad)
    assert "garbage.ply" in sig.args[0]
    assert window.document.state is before and window.undo_stack.count() == 0
    window.error_box.accept()


def test_dropping_something_else_is_refused(window, tmp_path) -> None:
    txt = tmp_path / "notes.txt"
    txt.write_text("hello")
    before = window.document.state
    assert _drop(window, txt) == (False, False)
    assert window.document.state is before


def test_undo_redo_through_the_edit_actions(window, qtbot, tmp_path) -> None:
    demo_state = window.document.state
    window.open_file(_obj(tmp_path / "t.obj"))
    assert window.viewport.mesh_data.n_points == 4
    activate(qtbot, window)
    qtbot.keyClick(window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert window.document.state is demo_state
    assert window.viewport.mesh_data.n_points == demo_state.mesh.n_vertices
    qtbot.keyClick(
        window, Qt.Key.Key_Z,
        Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier,
    )
    assert window.document.state.mesh.n_vertices == 4
    assert window.isWindowModified() is False  # the opened file, as it was read
    window.act_undo.trigger()
    assert window.document.state is demo_state
    assert window.isWindowModified() is True  # undoing the open is a change


def test_timeline_dock_drives_the_document(window, qtbot) -> None:
    tl = window.timeline_dock.timeline
    tl.slider.setValue(33)
    assert window.document.state.timeline.current == 33
    assert window.undo_stack.count() == 0  # scrubbing is not an edit
    tl.end_spin.setValue(80)
    assert window.document.state.timeline.end == 80
    window.undo_stack.undo()
    assert window.document.state.timeline.end == 120 and tl.end_spin.value() == 120


def test_view_actions(window, qtbot) -> None:
    window.act_grid.trigger()
    assert not window.viewport.grid_visible
    window.viewport.plotter.camera.azimuth = 90.0
    moved = window.viewport.camera_state()
    window.act_reset_view.trigger()
    assert window.viewport.camera_state().position != moved.position
    window.act_axes.trigger()
    assert not window.viewport.axes_visible


def test_layout_and_recent_files_persist(make_window, qtbot, tmp_path) -> None:
    ini = tmp_path / "persist.ini"
    s1 = QSettings(str(ini), QSettings.Format.IniFormat)
    w1 = make_window(settings=s1, restore_layout=True)
    w1.resize(900, 640)
    w1.timeline_dock.hide()
    w1.act_grid.setChecked(False)
    w1.open_file(_obj(tmp_path / "r.obj"))
    settle(qtbot)
    w1.close()
    s2 = QSettings(str(ini), QSettings.Format.IniFormat)
    assert s2.contains(st.KEY_GEOMETRY) and s2.contains(st.KEY_STATE)
    w2 = make_window(settings=s2, restore_layout=True)
    settle(qtbot)
    assert (w2.width(), w2.height()) == (900, 640)
    assert not w2.timeline_dock.isVisible()
    assert not w2.act_grid.isChecked()
    w2.rebuild_recent_menu()
    opened = [a for a in w2.recent_menu.actions() if a.data()]
    assert [a.data() for a in opened] == [str((tmp_path / "r.obj").resolve())]
    with qtbot.waitSignal(w2.file_opened, timeout=10000):
        opened[0].trigger()
    assert w2.document.state.source_path == (tmp_path / "r.obj").resolve()


@pytest.mark.parametrize("shortcut", ["Ctrl+2", "Ctrl+1"])
def test_mode_shortcuts(window, qtbot, shortcut: str) -> None:
    activate(qtbot, window)
    key = Qt.Key.Key_2 if shortcut.endswith("2") else Qt.Key.Key_1
    if key == Qt.Key.Key_1:
        window.act_sketch.trigger()
    qtbot.keyClick(window, key, Qt.KeyboardModifier.ControlModifier)
    assert window.mode.value == ("sketch" if key == Qt.Key.Key_2 else "navigate")
    assert window.viewport.sketch_mode is (key == Qt.Key.Key_2)


def test_window_pixels_show_the_character(window) -> None:
    from tests.gui.harness import grab

    img = grab(window.viewport)
    h, w = img.shape[:2]
    centre = img[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3]
    # the clay-coloured body fills part of the centre; the background is a blue-grey gradient
    clay = (centre[..., 0].astype(int) - centre[..., 2].astype(int) > 12) & (centre[..., 0] > 120)
    assert clay.mean() > 0.05


def test_repairs_made_on_loading_are_reported(make_window, tmp_path) -> None:
    w = make_window()
    # the tetrahedron with one face listed twice: repair drops the duplicate
    path = _obj(tmp_path / "dup.obj", TETRA + "f 2 3 4\n")
    assert w.open_file(path)
    assert w.document.state.mesh.n_faces == 4
    assert w.document.state.repairs
    assert "Repairs made (on loading" in w.counts_label.toolTip()
    assert "duplicate" in w.counts_label.toolTip().lower()
