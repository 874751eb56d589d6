"""Project files, autosave and recovery.

:class:`ProjectController` offers the window's *File* menu (the window composes it):

- *Open Project…* (Ctrl+Shift+O; ``.dualpose`` files given to the shell's File > Open come here
  too), *Save Project* (Ctrl+S), *Save Project As…* (Ctrl+Shift+S).  The title shows the project's
  name and ``*`` while the undo stack is not at its saved state.  Saving is atomic
  (:func:`app.document.project_io.save_project`); a failed save or load shows a dialog and keeps
  the document as it was.
- A Save / Discard / Cancel prompt before opening a project (or, through the shell's
  ``open_file``, a mesh) over unsaved work and before the window is closed by the user
  (title-bar button, File > Quit).  Closing from code (tests, ``--screenshot``) does not ask.
- A mesh opened over a project makes an untitled scene (the project's file goes with the undo
  step: :class:`app.commands.open_mesh.OpenMeshCommand`), so Save asks for a name.
- Save-type dialogs start in :meth:`ProjectController.save_dir`: the last folder saved to, else
  the documents folder, else home, whichever the user can write first.
- Autosave every :data:`AUTOSAVE_MS` to the recovery file while there are unsaved changes; at the
  next start the recovery file is offered (Restore / Discard).

Import, export and render are :mod:`app.controllers.interchange_controller`'s; their dialogs
start in :meth:`ProjectController.save_dir` too.
"""

from __future__ import annotations

import logging
import os
from dataclasses import replace
from functools import partial
from pathlib import Path

from PySide6.QtCore import QEvent, QObject, QStandardPaths, Qt, QTimer, Signal
from PySide6.QtGui import QCloseEvent, QDragEnterEvent, QDropEvent, QGuiApplication
from PySide6.QtWidgets import QFileDialog, QMessageBox

from app import settings as st
from app.controllers.context import Controller, ControllerContext, window_action
from app.document import project_io
from geometry.errors import DualPoseError

logger = logging.getLogger(__name__)

#: autosave interval while there are unsaved changes
AUTOSAVE_MS = 3 * 60 * 1000
PROJECT_FILTER = f"DualPose projects (*{project_io.SUFFIX});;All files (*)"


def writable_dir(folder: str | Path | None) -> bool:
    """Whether ``folder`` is an existing folder the user may create files in."""
    return bool(folder) and Path(folder).is_dir() and os.access(folder, os.W_OK | os.X_OK)


class ProjectController(Controller):
    """File > project, autosave and recovery.  One per main window.

    The window puts :attr:`act_open` and :attr:`save_actions` into its File menu, connects
    File > Quit to :meth:`quit` and gives :meth:`swap_path` to the mesh controller.

    Signals
    -------
    path_changed()
        The project's file changed (the window's title shows it).
    recent_changed()
        A project went into the recent files (the window's Open Recent shows them).
    stop_playback_requested()
        A document is about to replace the current one: playback stops first.
    adopt_frame_requested(int)
        The replacing document's current frame is shown as it is (not posed from the keys).
    """

    path_changed = Signal()
    recent_changed = Signal()
    stop_playback_requested = Signal()
    adopt_frame_requested = Signal(int)

    def __init__(self, ctx: ControllerContext) -> None:
        super().__init__(ctx)
        self.path: Path | None = None
        self.prompt_box: QMessageBox | None = None
        self.recovery_box: QMessageBox | None = None
        self._quitting = False
        self._wrote_recovery = False
        self._autosaved_index: int | None = None
        self._make_actions()
        # the window's close asks first (a close from code does not: see eventFilter)
        ctx.host.installEventFilter(self)
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start()
        try:
            if project_io.find_recovery() is not None:
                QTimer.singleShot(0, self.offer_recovery)
        except DualPoseError as exc:  # damaged: set aside, told once
            message = str(exc)
            QTimer.singleShot(0, lambda: self._error("Cannot restore the unsaved work", message))

    # -- construction ----------------------------------------------------------------------------
    def _make_actions(self) -> None:
        a = partial(window_action, self.ctx)
        self.act_open = a("Open &Project…", self.open_dialog, "Ctrl+Shift+O",
                          "Open a .dualpose project")
        self.act_save = a("&Save Project", self.save, "Ctrl+S", "Save the project (.dualpose)")
        self.act_save_as = a("Save Project &As…", self.save_as, "Ctrl+Shift+S")
        #: the File menu's save group
        self.save_actions = (self.act_save, self.act_save_as)

    def status(self, message: str, ms: int = 5000) -> None:
        self.ctx.status(message, ms)

    def _error(self, title: str, message: str) -> None:
        self.ctx.show_error(title, message)

    def start_dir(self) -> str:
        """Where open-type dialogs start: the project's folder, else the last one opened from."""
        if self.path is not None:
            return str(self.path.parent)
        return str(self.ctx.settings.value(st.KEY_LAST_DIR) or Path.home())

    def save_dir(self) -> Path:
        """Where save-type dialogs start: the last folder saved or exported to, else the user's
        documents folder, else home — the first of them the user can write.  (The folder meshes
        are opened from is not a candidate: it is often a read-only data set.)"""
        docs = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.DocumentsLocation)
        for folder in (self.ctx.settings.value(st.KEY_LAST_SAVE_DIR), docs, Path.home()):
            if writable_dir(folder):
                return Path(folder)
        return Path.home()

    def remember_save_dir(self, written: str | Path) -> None:
        """The folder of ``written`` is where the next save-type dialog starts."""
        self.ctx.settings.setValue(st.KEY_LAST_SAVE_DIR, str(Path(written).resolve().parent))
        self.ctx.settings.sync()

    # -- project files ---------------------------------------------------------------------------
    @property
    def modified(self) -> bool:
        return not self.undo_stack.isClean()

    def _set_path(self, path: Path | None) -> None:
        self.path = path
        self.path_changed.emit()

    def swap_path(self, path: Path | None) -> Path | None:
        """Make ``path`` the project's file and give back the one before (opening a mesh, and
        its undo, replace it: :class:`app.commands.open_mesh.OpenMeshCommand`)."""
        before = self.path
        self._set_path(path)
        return before

    def stem(self) -> str:
        """The name save dialogs propose: the project's, else the opened mesh's."""
        if self.path is not None:
            return self.path.stem
        source = self.document.state.source_path
        return source.stem if source is not None else "character"

    def _remember(self, path: Path) -> None:
        # projects go into Open Recent beside meshes (the shell's open_file routes them here)
        st.add_recent_file(self.ctx.settings, path)
        self.ctx.settings.setValue(st.KEY_LAST_DIR, str(path.resolve().parent))
        self.recent_changed.emit()

    def save(self) -> bool:
        """Save to the project's file (asks for one the first time); False if not saved."""
        if self.path is None:
            return self.save_as()
        return self.save_to(self.path)

    def save_as(self, path: str | Path | None = None) -> bool:
        if path is None:
            # a titled project proposes its own file, where it can be written
            start = str(self.path) if self.path is not None and writable_dir(
                self.path.parent) else str(self.save_dir() / f"{self.stem()}{project_io.SUFFIX}")
            path, _ = QFileDialog.getSaveFileName(self.ctx.parent, "Save project", start,
                                                  PROJECT_FILTER)
            if not path:
                return False
        return self.save_to(Path(path))

    def _store_view(self) -> None:
        # the camera is saved with the project; keeping it in the document is navigation, not an
        # edit (no undo step, the saved state stays clean)
        cam = self.ctx.viewport.camera_state()
        view = (cam.position, cam.focal_point, cam.view_up)
        if self.ctx.viewport.mesh_data is not None and view != self.document.state.view:
            self.document.apply(view=view)

    def _restore_view(self) -> None:
        view = self.document.state.view
        if view is None or self.ctx.viewport.mesh_data is None:
            return
        cam = self.ctx.viewport.camera_state()
        self.ctx.viewport.set_camera_state(replace(
            cam, position=tuple(view[0]), focal_point=tuple(view[1]), view_up=tuple(view[2])))

    def save_to(self, path: Path) -> bool:
        self._store_view()
        QGuiApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            written = project_io.save_project(path, self.document.state)
        except DualPoseError as exc:
            self._error("Cannot save the project", str(exc))
            return False
        finally:
            QGuiApplication.restoreOverrideCursor()
        self.undo_stack.setClean()
        self._set_path(written)
        self._remember(written)
        self.remember_save_dir(written)
        self._drop_recovery()
        self.status(f"Saved {written.name}")
        return True

    def open_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.ctx.parent, "Open project", self.start_dir(),
                                              PROJECT_FILTER)
        if path:
            self.open_project(path)

    def open_project(self, path: str | Path, *, ask: bool = True) -> bool:
        """Make the project at ``path`` the document (after the unsaved-work prompt).

        A file that cannot be read shows a dialog and leaves the document as it was.
        """
        if ask and not self.maybe_save("opening another project"):
            return False
        path = Path(path)
        QGuiApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            state = project_io.load_project(path)
        except DualPoseError as exc:
            self._error("Cannot open the project", str(exc))
            return False
        finally:
            QGuiApplication.restoreOverrideCursor()
        self._replace_document(state)
        self._restore_view()
        self.undo_stack.setClean()
        self._set_path(path)
        self._remember(path)
        self.status(f"Opened {path.name}")
        return True

    def _replace_document(self, state: project_io.DocumentState) -> None:
        self.stop_playback_requested.emit()
        self.undo_stack.clear()  # the old edits belong to the old document
        self.adopt_frame_requested.emit(state.timeline.current)
        self.document.restore(state)

    def maybe_save(self, doing: str = "closing") -> bool:
        """Ask Save / Discard / Cancel when there is unsaved work; False means do not go on."""
        if not self.modified:
            return True
        name = self.path.name if self.path is not None else "The scene"
        box = QMessageBox(QMessageBox.Icon.Warning, "Unsaved changes",
                          f"{name} has unsaved changes. Save them before {doing}?",
                          QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard
                          | QMessageBox.StandardButton.Cancel, self.ctx.parent)
        box.setDefaultButton(QMessageBox.StandardButton.Save)
        self.prompt_box = box
        try:
            answer = box.exec()
        finally:
            self.prompt_box = None
            box.deleteLater()
        if answer == QMessageBox.StandardButton.Save:
            return self.save()
        return answer == QMessageBox.StandardButton.Discard

    def quit(self) -> None:
        """File > Quit: close the window, asking about unsaved work first."""
        self._quitting = True
        try:
            self.ctx.parent.close()
        finally:
            self._quitting = False

    @staticmethod
    def _dropped_project(event: QDropEvent | QDragEnterEvent) -> Path | None:
        mime = event.mimeData()
        if not mime.hasUrls():
            return None
        for url in mime.urls():
            p = Path(url.toLocalFile()) if url.isLocalFile() else None
            if p is not None and p.suffix.lower() == project_io.SUFFIX and p.is_file():
                return p
        return None

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is not self.ctx.host:
            return False
        if event.type() in (QEvent.Type.DragEnter, QEvent.Type.Drop):
            assert isinstance(event, QDragEnterEvent | QDropEvent)
            return self._project_drop(event)
        if event.type() == QEvent.Type.Close:
            assert isinstance(event, QCloseEvent)
            return self._closing(event)
        return False

    def _project_drop(self, event: QDragEnterEvent | QDropEvent) -> bool:
        """Take a dragged ``.dualpose`` file (opened once dropped); True when it is one."""
        path = self._dropped_project(event)
        if path is None:
            return False  # meshes: the shell's own drop handling
        event.acceptProposedAction()
        if event.type() == QEvent.Type.Drop:
            QTimer.singleShot(0, lambda: self.open_project(path))  # not inside the drop
        return True

    def _closing(self, event: QCloseEvent) -> bool:
        """The window closes: ask about unsaved work first (True: the close is refused)."""
        # only a close the user asked for prompts: code closing windows (tests, screenshots)
        # must not block on a dialog
        if (event.spontaneous() or self._quitting) and not self.maybe_save("closing"):
            event.ignore()
            return True
        self.autosave_timer.stop()
        self._drop_recovery()
        return False

    # -- autosave and recovery -------------------------------------------------------------------
    def autosave(self) -> Path | None:
        """Write the recovery file when there is unsaved work not yet autosaved."""
        if not self.modified:
            return None
        if (self._wrote_recovery and self._autosaved_index == self.undo_stack.index()
                and project_io.recovery_path().is_file()):
            return None
        self._store_view()
        try:
            out = project_io.save_recovery(self.document.state, original=self.path)
        except DualPoseError as exc:
            self.status(f"Autosave failed: {exc}", 10000)
            return None
        self._wrote_recovery = True
        self._autosaved_index = self.undo_stack.index()
        self.status(f"Autosaved to {out}", 3000)
        return out

    def _drop_recovery(self) -> None:
        if self._wrote_recovery:
            project_io.discard_recovery()
            self._wrote_recovery = False

    def offer_recovery(self) -> QMessageBox | None:
        """Offer the recovery file of a session that did not end cleanly (non-blocking)."""
        try:
            found = project_io.find_recovery()
        except DualPoseError as exc:  # damaged: set aside, told once
            self._error("Cannot restore the unsaved work", str(exc))
            return None
        if found is None or self.recovery_box is not None:
            return None
        rec, original = found
        of = f" of {original.name}" if original is not None else ""
        box = QMessageBox(QMessageBox.Icon.Question, "Recover unsaved work",
                          f"DualPose found unsaved work{of} from a session that did not end "
                          "cleanly. Restore it?", QMessageBox.StandardButton.NoButton,
                          self.ctx.parent)
        self.restore_button = box.addButton("Restore", QMessageBox.ButtonRole.AcceptRole)
        self.discard_button = box.addButton("Discard", QMessageBox.ButtonRole.DestructiveRole)
        box.setWindowModality(Qt.WindowModality.WindowModal)
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)

        def answered() -> None:
            self.recovery_box = None
            if box.clickedButton() is self.restore_button:
                self.restore_recovery(rec, original)
            else:
                project_io.discard_recovery()

        box.finished.connect(answered)
        self.recovery_box = box
        box.open()
        return box

    def restore_recovery(self, rec: Path, original: Path | None) -> bool:
        try:
            state = project_io.restore_recovery_state(rec)
        except DualPoseError as exc:
            self._error("Cannot restore the unsaved work", str(exc))
            return False
        self._replace_document(state)
        self._restore_view()
        # unsaved until the user saves: an empty macro makes the stack differ from its clean state
        self.undo_stack.setClean()
        self.undo_stack.beginMacro("Restore unsaved work")
        self.undo_stack.endMacro()
        self._set_path(original)
        project_io.discard_recovery()
        self.status("Restored the unsaved work; save it to keep it")
        return True
