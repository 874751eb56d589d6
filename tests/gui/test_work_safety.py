"""Nothing is lost when opening and saving: a newly opened mesh is an untitled scene (Ctrl+S asks
for a name instead of overwriting the previous project), opening over unsaved work asks first,
opening is not a modification, and save dialogs start in a folder the user can write.

The file dialogs and prompts are Qt's own widgets, answered with real key and mouse events while
their local event loop runs (see :func:`_answer`)."""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from PySide6.QtCore import QSettings, Qt, QTimer
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication, QFileDialog, QLineEdit, QMessageBox, QWidget

from app import settings as st
from app.commands.rig_commands import BindSkinCommand
from app.commands.timeline import SetTimelineCommand
from app.settings import KEY_PLAIN_GLTF_NO_ASK
from geometry.io.rignet import read_rignet
from tests.gui.harness import activate, prepared
from tests.gui.test_main_window import _drop

Ctrl = Qt.KeyboardModifier.ControlModifier
Shift = Qt.KeyboardModifier.ShiftModifier
SB = QMessageBox.StandardButton


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _type_file_name(name: str | None) -> Callable[[QWidget], tuple[Path, str]]:
    """Answer a file dialog: type ``name`` (None: press Escape); gives its folder and name."""

    def act(dialog: QWidget) -> tuple[Path, str]:
        assert isinstance(dialog, QFileDialog)
        edit = dialog.findChild(QLineEdit, "fileNameEdit")
        seen = (Path(dialog.directory().absolutePath()), edit.text())
        if name is None:
            QTest.keyClick(edit, Qt.Key.Key_Escape)
        else:
            QTest.keyClick(edit, Qt.Key.Key_A, Ctrl)
            QTest.keyClicks(edit, name)
            _press_return(dialog, edit)
        return seen

    return act


def _press_return(dialog: QFileDialog, edit: QLineEdit) -> None:
    # the name completer's popup may be up (it fills in as the folder is read): Return would
    # pick a completion, so the popup is closed first, and Return pressed again until accepted
    popup = edit.completer().popup() if edit.completer() is not None else None
    if popup is not None and popup.isVisible():
        popup.hide()
    QTest.keyClick(edit, Qt.Key.Key_Return)
    if dialog.isVisible():
        QTimer.singleShot(100, lambda: dialog.isVisible() and _press_return(dialog, edit))


def _click(button: QMessageBox.StandardButton) -> Callable[[QWidget], str]:
    """Answer the unsaved-work prompt by clicking ``button``; gives its text."""

    def act(box: QWidget) -> str:
        assert isinstance(box, QMessageBox)
        QTest.mouseClick(box.button(button), Qt.MouseButton.LeftButton)
        return box.text()

    return act


#: the steps of this test's answerers (emptied at its end, so none answers the next test's)
_PENDING: list[list] = []


@pytest.fixture(autouse=True)
def _stop_answering() -> Iterator[None]:
    yield
    for todo in _PENDING:
        todo.clear()
    _PENDING.clear()


def _answer(*steps: tuple[type, Callable[[QWidget], object]]) -> list[object]:
    """Answer the modal dialogs that will come up, in order: each step waits for a visible
    modal dialog of its type and acts on it.  Returns the log the answers fill in."""
    log: list[object] = []
    todo = list(steps)
    _PENDING.append(todo)
    deadline = time.monotonic() + 20.0
    done: list[QWidget] = []  # held, so that a new dialog never shares an answered one's id
    seen: dict[int, float] = {}

    def poll() -> None:
        if not todo or time.monotonic() > deadline:
            return
        kind, act = todo[0]
        dlg = QApplication.activeModalWidget()
        if isinstance(dlg, kind) and dlg.isVisible() and not any(dlg is d for d in done):
            # answered once it has settled (a file dialog fills its name field as it shows)
            # and active (without a window manager, asked for)
            waited = time.monotonic() - seen.setdefault(id(dlg), time.monotonic())
            active = QApplication.activeWindow() is dlg
            if waited > 0.15 and not active:
                dlg.windowHandle().requestActivate()
            if waited > 0.15 and (active or waited > 1.5):
                done.append(dlg)
                seen.clear()
                todo.pop(0)
                log.append(act(dlg))
        QTimer.singleShot(20, poll)

    QTimer.singleShot(20, poll)
    return log


def _saved_project(w, qtbot, path: Path) -> str:
    """Save the window's scene as ``path`` and give the file's sha256."""
    assert w.project_controller.save_as(path)
    assert w.project_controller.path == path and not w.isWindowModified()
    return _sha256(path)


def _shown_title(w) -> str:
    """The title as the window system shows it (``[*]`` replaced by ``*`` or nothing)."""
    return w.windowHandle().title()


def _shortcut(qtbot, w, key: Qt.Key, modifiers: Qt.KeyboardModifier) -> None:
    """Press a window shortcut (the window is activated first: a dialog closed before leaves no
    window active without a window manager, and shortcuts fire only in the active window)."""
    activate(qtbot, w)
    qtbot.keyClick(w, key, modifiers)


def _ctrl_o(w, qtbot, path: Path, *more: tuple[type, Callable]) -> list[object]:
    """File > Open by its shortcut, the dialog answered with ``path``, then ``more`` dialogs."""
    log = _answer((QFileDialog, _type_file_name(str(path))), *more)
    _shortcut(qtbot, w, Qt.Key.Key_O, Ctrl)
    return log


@pytest.fixture
def spot(shared_data: Path) -> Path:
    return shared_data / "meshes" / "spot.obj"


# -- 1. a newly opened mesh is an untitled scene ----------------------------------------------


def test_ctrl_s_after_opening_a_mesh_asks_for_a_name_and_keeps_the_old_project(
        window, qtbot, tmp_path, spot) -> None:
    old = tmp_path / "demo_project.dualpose"
    digest = _saved_project(window, qtbot, old)
    assert _shown_title(window).startswith("demo_project.dualpose")
    with qtbot.waitSignal(window.file_opened, timeout=20000):
        log = _ctrl_o(window, qtbot, spot)
    assert len(log) == 1
    pc = window.project_controller
    assert pc.path is None
    assert _shown_title(window).startswith("spot.obj") and "dualpose" not in _shown_title(window)
    # Ctrl+S asks for a name (Escape: not saved) and proposes the mesh's stem
    asked = _answer((QFileDialog, _type_file_name(None)))
    _shortcut(qtbot, window, Qt.Key.Key_S, Ctrl)
    assert len(asked) == 1 and asked[0][1] == "spot.dualpose"
    assert _sha256(old) == digest
    # a name given: the new project is written there, the old file still holds the old scene
    asked = _answer((QFileDialog, _type_file_name(str(tmp_path / "cow"))))
    _shortcut(qtbot, window, Qt.Key.Key_S, Ctrl)
    assert len(asked) == 1 and pc.path == tmp_path / "cow.dualpose"
    assert (tmp_path / "cow.dualpose").is_file() and _sha256(old) == digest
    assert _shown_title(window).startswith("cow.dualpose")


def test_undo_of_an_open_gives_back_the_project_path_and_redo_takes_it_again(
        window, qtbot, tmp_path, spot) -> None:
    old = tmp_path / "before.dualpose"
    _saved_project(window, qtbot, old)
    pc = window.project_controller
    assert window.open_file(spot) and pc.path is None
    _shortcut(qtbot, window, Qt.Key.Key_Z, Ctrl)
    assert window.document.state.source_path.name != "spot.obj"
    assert pc.path == old and _shown_title(window).startswith("before.dualpose")
    _shortcut(qtbot, window, Qt.Key.Key_Z, Ctrl | Shift)
    assert window.document.state.source_path.name == "spot.obj"
    assert pc.path is None and _shown_title(window).startswith("spot.obj")


@pytest.mark.parametrize("how", ["drop", "recent", "start"])
def test_drop_recent_and_start_file_open_an_untitled_scene(
        window, qtbot, tmp_path, spot, how: str) -> None:
    old = tmp_path / "first.dualpose"
    digest = _saved_project(window, qtbot, old)
    st.add_recent_file(window.settings, spot)
    window.rebuild_recent_menu()
    with qtbot.waitSignal(window.file_opened, timeout=20000):
        if how == "drop":
            assert _drop(window.viewport.strokes, spot) == (True, True)
        elif how == "recent":
            [act] = [a for a in window.recent_menu.actions() if a.data() == str(spot.resolve())]
            act.trigger()
        else:  # how app/gui.py opens the file given on the command line
            assert window.open_file(spot, background=True)
    assert window.project_controller.path is None
    assert _shown_title(window).startswith("spot.obj")
    asked = _answer((QFileDialog, _type_file_name(None)))
    _shortcut(qtbot, window, Qt.Key.Key_S, Ctrl)
    assert len(asked) == 1 and asked[0][1] == "spot.dualpose" and _sha256(old) == digest


def test_quit_prompt_and_export_dialog_name_the_new_mesh(trex, qtbot, tmp_path,
                                                         shared_data) -> None:
    w = trex
    _saved_project(w, qtbot, tmp_path / "dino.dualpose")
    fox = shared_data / "meshes" / "m2m_fox.obj"
    assert w.open_file(fox)
    # rig the new mesh (as Rig > Bind Skin would) so that the exports are enabled
    rig = read_rignet(shared_data / "rigs" / "m2m_fox_rig.txt",
                      n_vertices=w.document.state.mesh.n_vertices)
    w.undo_stack.push(BindSkinCommand(w.document, rig))
    prepared(qtbot, w)
    # the binding shows the dual resolution, whose note that a plain glTF is LBS's is turned off
    assert w.interchange_controller.plain_gltf_notice() is not None
    w.interchange_controller.gltf_notice_box.done(0)
    w.settings.setValue(KEY_PLAIN_GLTF_NO_ASK, "true")
    asked = _answer((QFileDialog, _type_file_name(None)))
    _shortcut(qtbot, w, Qt.Key.Key_E, Ctrl)  # File > Export glTF
    assert len(asked) == 1 and asked[0][1] == "m2m_fox.glb"
    log = _answer((QMessageBox, _click(SB.Cancel)))
    w.act_quit.trigger()
    assert len(log) == 1 and "dino" not in log[0] and w.isVisible()


# -- 2. opening over unsaved work asks first --------------------------------------------------


def _modify(w) -> None:
    w.undo_stack.push(SetTimelineCommand(w.document, end=80))
    assert w.isWindowModified()


def test_open_over_unsaved_work_cancel_keeps_everything(window, qtbot, spot) -> None:
    _modify(window)
    before, count = window.document.state, window.undo_stack.count()
    opened: list[str] = []
    window.file_opened.connect(opened.append)
    log = _ctrl_o(window, qtbot, spot, (QMessageBox, _click(SB.Cancel)))
    qtbot.wait(300)
    assert len(log) == 2 and "unsaved changes" in log[1]
    assert window.document.state is before and window.undo_stack.count() == count
    assert not opened and window.isWindowModified()


def test_drop_over_unsaved_work_asks_and_cancel_keeps_it(window, qtbot, spot) -> None:
    _modify(window)
    before = window.document.state
    log = _answer((QMessageBox, _click(SB.Cancel)))
    assert _drop(window.viewport.strokes, spot) == (True, True)
    qtbot.waitUntil(lambda: len(log) == 1, timeout=5000)
    qtbot.wait(300)
    assert window.document.state is before and window.isWindowModified()


def test_open_over_unsaved_work_discard_opens_and_undo_brings_the_work_back(
        window, qtbot, spot) -> None:
    _modify(window)
    before = window.document.state
    with qtbot.waitSignal(window.file_opened, timeout=20000):
        log = _ctrl_o(window, qtbot, spot, (QMessageBox, _click(SB.Discard)))
    assert len(log) == 2 and window.document.state.source_path.name == "spot.obj"
    assert not window.isWindowModified()
    window.act_undo.trigger()  # Undo Open stays: the discarded work comes back, unsaved
    assert window.document.state is before and window.isWindowModified()


def test_open_over_unsaved_work_save_saves_first_and_a_cancelled_save_stops(
        window, qtbot, tmp_path, spot) -> None:
    _modify(window)
    before = window.document.state
    # Save, then Escape in the save dialog: nothing saved, nothing opened
    log = _ctrl_o(window, qtbot, spot, (QMessageBox, _click(SB.Save)),
                  (QFileDialog, _type_file_name(None)))
    qtbot.wait(300)
    assert len(log) == 3 and window.document.state is before and window.isWindowModified()
    # Save with a name: the work is written, then the mesh opens
    target = tmp_path / "work"
    with qtbot.waitSignal(window.file_opened, timeout=20000):
        log = _ctrl_o(window, qtbot, spot, (QMessageBox, _click(SB.Save)),
                      (QFileDialog, _type_file_name(str(target))))
    assert len(log) == 3
    from app.document import project_io

    assert project_io.load_project(target.with_suffix(".dualpose")).timeline.end == 80
    assert window.document.state.source_path.name == "spot.obj"
    assert window.project_controller.path is None and not window.isWindowModified()


# -- 3. opening is not a modification --------------------------------------------------------


def test_a_window_started_on_the_demo_is_clean(make_window, qtbot, tmp_path) -> None:
    import resources
    from app.document import project_io

    w = make_window()
    with qtbot.waitSignal(w.file_opened, timeout=20000):  # as app/gui.py starts the window
        assert w.open_file(resources.demo_character_path(), background=True)
    assert not w.isWindowModified() and "*" not in _shown_title(w)
    # opening a project over it does not ask
    project_io.save_project(tmp_path / "p.dualpose", w.document.state)
    assert w.project_controller.open_project(tmp_path / "p.dualpose")
    assert w.project_controller.prompt_box is None and not w.isWindowModified()
    # opening a mesh is clean too; undoing the open is a modification
    assert w.open_file(resources.demo_character_path())
    assert not w.isWindowModified() and "*" not in _shown_title(w)
    w.act_undo.trigger()
    assert w.isWindowModified() and "*" in _shown_title(w)
    w.act_redo.trigger()
    assert not w.isWindowModified()
    # File > Quit on the freshly opened scene closes without a prompt
    log = _answer((QMessageBox, _click(SB.Cancel)))
    w.act_quit.trigger()
    qtbot.wait(100)
    assert not log and not w.isVisible()


@pytest.mark.shared_data
def test_opening_a_rigged_gltf_is_clean(make_window, qtbot, shared_data) -> None:
    """The glTF's own rig comes with the file: adopting it is part of the open, not an edit."""
    w = make_window()
    with qtbot.waitSignal(w.file_opened, timeout=30000):
        assert w.open_file(shared_data / "gltf" / "m2m_fox.glb", background=True)
    qtbot.waitUntil(lambda: w.document.state.rig is not None, timeout=30000)
    qtbot.wait(200)
    assert w.document.state.rig.weights is not None
    assert not w.isWindowModified() and "*" not in _shown_title(w)
    assert w.undo_stack.count() == 1  # the open, which undo takes back whole
    w.act_undo.trigger()
    assert w.document.state.rig is None and w.isWindowModified()


# -- 4. save dialogs start where the user can write -------------------------------------------


@pytest.fixture
def home(tmp_path, monkeypatch) -> Path:
    """A home folder with Documents (QStandardPaths.DocumentsLocation follows $HOME)."""
    h = tmp_path / "home"
    (h / "Documents").mkdir(parents=True)
    monkeypatch.setenv("HOME", str(h))
    return h


def _read_only(folder: Path, monkeypatch) -> Path:
    """A data folder the user cannot write (root may write anywhere: os.access says so)."""
    folder.chmod(0o555)
    real = os.access

    def access(path, mode, **kw) -> bool:
        if mode & os.W_OK and Path(path).resolve() == folder.resolve():
            return False
        return real(path, mode, **kw)

    monkeypatch.setattr(os, "access", access)
    return folder


def test_save_as_starts_in_documents_not_in_the_read_only_folder_a_mesh_came_from(
        window, qtbot, tmp_path, home, monkeypatch) -> None:
    data = tmp_path / "dataset"
    data.mkdir()
    mesh = data / "tetra.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    _read_only(data, monkeypatch)
    try:
        assert window.open_file(mesh)
        assert Path(window.settings.value(st.KEY_LAST_DIR)) == data
        asked = _answer((QFileDialog, _type_file_name(None)))
        _shortcut(qtbot, window, Qt.Key.Key_S, Ctrl | Shift)  # Save Project As
        assert len(asked) == 1
        assert asked[0] == (home / "Documents", "tetra.dualpose")
        assert window.project_controller.save_dir() == home / "Documents"
        # without a Documents folder: home
        (home / "Documents").rmdir()
        assert window.project_controller.save_dir() == home
    finally:
        data.chmod(0o755)


def test_save_dialogs_start_in_the_last_folder_saved_to_across_sessions(
        trex, make_window, qtbot, tmp_path, home, monkeypatch, shared_data) -> None:
    w = trex
    out = tmp_path / "renders"
    out.mkdir()
    # the mesh came from the shared data set: not where saving goes
    asked = _answer((QFileDialog, _type_file_name(str(out / "dino"))))
    _shortcut(qtbot, w, Qt.Key.Key_S, Ctrl | Shift)
    assert asked[0][0] == home / "Documents" and (out / "dino.dualpose").is_file()
    assert Path(w.settings.value(st.KEY_LAST_SAVE_DIR)) == out
    # the exports start there too, and remember where they wrote
    exports = tmp_path / "exports"
    exports.mkdir()
    asked = _answer((QFileDialog, _type_file_name(str(exports / "dino.glb"))))
    _shortcut(qtbot, w, Qt.Key.Key_E, Ctrl)
    assert asked[0] == (out, "dino.glb") and (exports / "dino.glb").is_file()
    w.animation_controller.insert_key()  # corrective shapes are made at keys
    asked = _answer((QFileDialog, _type_file_name(None)))
    # (its Ctrl+Shift+E is also Rig > Extract Skeleton's, so Qt runs neither: the menu item)
    w.interchange_controller.act_export_corrected.trigger()
    assert asked[0] == (exports, "dino.glb")
    asked = _answer((QFileDialog, _type_file_name(None)))
    w.interchange_controller.act_export_bvh.trigger()
    assert asked[0] == (exports, "dino.bvh")
    # opening a mesh elsewhere does not move it; the next session starts there too
    discard = _answer((QMessageBox, _click(SB.Discard)))
    assert w.open_file(shared_data / "meshes" / "spot.obj") and len(discard) == 1
    assert w.project_controller.save_dir() == exports
    w2 = make_window(settings=QSettings(w.settings.fileName(), QSettings.Format.IniFormat))
    assert w2.project_controller.save_dir() == exports
    # a remembered folder the user can no longer write is passed over
    _read_only(exports, monkeypatch)
    try:
        assert w2.project_controller.save_dir() == home / "Documents"
    finally:
        exports.chmod(0o755)
