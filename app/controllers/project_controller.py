"""Project files, autosave and recovery, and motion interchange in the main window.

:class:`ProjectController` adds to the *File* menu:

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
- *Export glTF…*, *Export BVH…* of the keys sampled at every frame; *Import BVH Motion…* (joint
  mapping dialog, retargeting, keys on the timeline) and *Import glTF Animation…* — each import
  one undo step.
- *Render Animation…* (PNG frames) and *Render Video…*: a dialog
  (:class:`widgets.render_dialog.RenderDialog`) chooses the output, the camera, the image size
  and whether the viewport's overlays are drawn; without them the frames come from the off-screen
  set-up of ``dualpose render`` (:mod:`app.offscreen`), so they equal the command line's.
"""

from __future__ import annotations

import logging
import os
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtCore import QEvent, QObject, QStandardPaths, Qt, QTimer, Signal
from PySide6.QtGui import (
    QAction,
    QCloseEvent,
    QDragEnterEvent,
    QDropEvent,
    QGuiApplication,
    QKeySequence,
)
from PySide6.QtWidgets import (
    QCheckBox,
    QFileDialog,
    QInputDialog,
    QMenu,
    QMessageBox,
)

from app import settings as st
from app.commands.key_commands import ReplaceKeysCommand
from app.document import project_io
from app.document.document import KeyPose
from app.media import VIDEO_FORMATS, FrameSink, is_video, open_sink
from app.offscreen import FrameRenderer, document_camera
from geometry.animation import Clip, keys_to_clip
from geometry.deform import Method, deform_solve
from geometry.errors import DualPoseError, GeometryError
from geometry.io.bvh import BvhMotion, read_bvh, write_bvh
from geometry.io.gltf_export import export_gltf
from geometry.io.gltf_skin import read_gltf_animations, read_gltf_rig
from geometry.retarget import auto_correspondence, prepare_retarget, retarget_keys
from geometry.types import FloatArray
from widgets.mapping_dialog import MappingDialog
from widgets.progress_dialog import ProgressDialog
from widgets.render_dialog import RenderDialog

if TYPE_CHECKING:
    from app.main_window import MainWindow

logger = logging.getLogger(__name__)

#: autosave interval while there are unsaved changes
AUTOSAVE_MS = 3 * 60 * 1000
PROJECT_FILTER = f"DualPose projects (*{project_io.SUFFIX});;All files (*)"
GLTF_FILTER = "glTF binary (*.glb);;glTF (*.gltf)"
BVH_FILTER = "BVH motion (*.bvh);;All files (*)"
RIGGED_FILTER = "Rigged glTF (*.glb *.gltf);;All files (*)"
VIDEO_FILTER = "Videos (" + " ".join(f"*{x}" for x in VIDEO_FORMATS) + ")"
#: imported motion is dense: straight in-betweens follow it (slow-in/out would stutter)
IMPORTED_EASING = "LINEAR"


def writable_dir(folder: str | Path | None) -> bool:
    """Whether ``folder`` is an existing folder the user may create files in."""
    return bool(folder) and Path(folder).is_dir() and os.access(folder, os.W_OK | os.X_OK)


def sample_indices(clip: Clip, *, step: int, timeline_fps: float) -> list[int]:
    """Motion samples one key every ``step`` timeline frames apart, the last sample included."""
    per_frame = clip.fps / float(timeline_fps)
    n_frames = int(np.floor(clip.duration * timeline_fps + 1e-9))
    at = np.arange(0, n_frames + 1, max(1, int(step)), dtype=np.float64) * per_frame
    idx = np.minimum(np.round(at).astype(np.int64), clip.n_frames - 1)
    return sorted({*idx.tolist(), clip.n_frames - 1})


class RenderJob(QObject):
    """Render frames ``start..end`` into a sink, one frame per event-loop turn.

    ``draw(frame)`` makes the picture of one frame: the off-screen renderer
    (:class:`app.offscreen.FrameRenderer`) of a clean render, or the viewport moved to the frame
    and captured.  Both belong to the GUI thread, so the frames are drawn there, each from a
    zero-delay timer: the window stays responsive and the progress dialog's Cancel stops after
    the current frame.  ``cleanup`` runs once at the end, then the current frame is put back.

    Signals
    -------
    finished(int)
        The number of frames written (fewer when cancelled or failed).
    """

    finished = Signal(int)

    def __init__(self, window: MainWindow, sink: FrameSink, start: int, end: int,
                 draw: Callable[[int], np.ndarray],
                 cleanup: Callable[[], None] | None = None) -> None:
        super().__init__(window)
        self.window = window
        self.sink = sink
        self.draw = draw
        self.cleanup = cleanup
        self.frames = list(range(start, end + 1))
        self.written: list[Path] = []
        self.n_done = 0
        self.error: str | None = None
        self.done = False
        self.cancelled = False
        self._back_to = window.document.state.timeline.current
        self.dialog = ProgressDialog("Render Animation", len(self.frames), window)
        self.dialog.setLabelText(f"Rendering {len(self.frames)} frames…")
        self.dialog.canceled.connect(self.cancel)
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(0)
        self._timer.timeout.connect(self._step)

    def start(self) -> None:
        self._timer.start()

    def cancel(self) -> None:
        self.cancelled = True

    def _step(self) -> None:
        i = self.n_done
        if self.cancelled or i >= len(self.frames):
            self._finish()
            return
        frame = self.frames[i]
        try:
            self.sink.write(frame, self.draw(frame))
        except DualPoseError as exc:
            self.error = str(exc)
            self._finish()
            return
        self.n_done += 1
        self.dialog.setValue(self.n_done)
        self.dialog.setLabelText(f"Frame {frame} ({self.n_done} of {len(self.frames)})")
        self._timer.start()

    def _finish(self) -> None:
        self.done = True
        if self.error is None and not self.cancelled:
            try:
                self.written = self.sink.close()
            except DualPoseError as exc:
                self.error = str(exc)
        if self.error is not None or self.cancelled:
            # A cancelled video is not written at all (the old file stays); PNG frames
            # already written stay, each a whole file.
            self.sink.abort()
            self.written = list(getattr(self.sink, "written", []))
        self.dialog.canceled.disconnect(self.cancel)  # closing the dialog emits canceled
        self.dialog.close()
        self.dialog.deleteLater()
        if self.cleanup is not None:
            self.cleanup()
        self.window.animation_controller.go_to(self._back_to)
        self.finished.emit(self.n_done)


class ProjectController(QObject):
    """File > project, autosave/recovery, glTF/BVH import and export.  One per main window."""

    def __init__(self, window: MainWindow) -> None:
        super().__init__(window)
        self.window = window
        self.document = window.document
        self.undo_stack = window.undo_stack
        self.path: Path | None = None
        self.prompt_box: QMessageBox | None = None
        self.recovery_box: QMessageBox | None = None
        self.mapping_dialog: MappingDialog | None = None
        self.render_job: RenderJob | None = None
        self.render_dialog_box: RenderDialog | None = None
        self.gltf_notice_box: QMessageBox | None = None
        self._quitting = False
        self._wrote_recovery = False
        self._autosaved_index: int | None = None
        self._make_actions()
        self._make_menu()
        # File > Quit asks before closing (a close from code does not: see eventFilter)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # PySide6 warns when not connected
            try:
                window.act_quit.triggered.disconnect(window.close)
            except (RuntimeError, TypeError):
                logger.warning("File > Quit is not connected to close(); it will not ask first")
        window.act_quit.triggered.connect(self.quit)
        window.installEventFilter(self)
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start()
        # a mesh opened over a project is an untitled scene (app/commands/open_mesh.py)
        window.mesh_controller.swap_project = self.swap_path
        self.document.rig_changed.connect(self._update_actions)
        self.document.keys_changed.connect(self._update_actions)
        self._update_actions()
        try:
            if project_io.find_recovery() is not None:
                QTimer.singleShot(0, self.offer_recovery)
        except DualPoseError as exc:  # damaged: set aside, told once
            message = str(exc)
            QTimer.singleShot(0, lambda: self._error("Cannot restore the unsaved work", message))

    # -- construction ----------------------------------------------------------------------------
    def _action(self, text: str, slot, shortcut: str | None = None, tip: str = "") -> QAction:
        act = QAction(text, self.window)
        act.triggered.connect(lambda _checked=False: slot())
        if shortcut:
            act.setShortcut(QKeySequence(shortcut))
            self.window.addAction(act)
        act.setToolTip(tip or text)
        act.setStatusTip(tip or text)
        return act

    def _make_actions(self) -> None:
        a = self._action
        self.act_open = a("Open &Project…", self.open_dialog, "Ctrl+Shift+O",
                          "Open a .dualpose project")
        self.act_save = a("&Save Project", self.save, "Ctrl+S", "Save the project (.dualpose)")
        self.act_save_as = a("Save Project &As…", self.save_as, "Ctrl+Shift+S")
        self.act_export_gltf = a("&Export glTF…", self.export_gltf_dialog, "Ctrl+E",
                                 "The skinned character and its animation as glTF 2.0 (LBS "
                                 "skinning only: the smoothing needs Corrective Shapes)")
        self.act_export_corrected = a(
            "Export glTF with &Corrective Shapes…", self.export_corrected_dialog, "Ctrl+Shift+E",
            "glTF whose key-poses show the Deformation dock's smoothed result exactly in any "
            "engine: a morph target per key, switched on by the animation")
        self.act_export_bvh = a("Export &BVH…", self.export_bvh_dialog, None,
                                "The skeleton's animation as BVH motion")
        self.act_import_bvh = a("Import BVH &Motion…", self.import_bvh_dialog, None,
                                "Retarget a BVH motion onto the rig; its frames become keys")
        self.act_import_gltf = a("Import glTF A&nimation…", self.import_gltf_dialog, None,
                                 "The animation clips of a rigged glTF (retargeted when its "
                                 "skeleton is another)")
        self.act_render = a("&Render Animation…", self.render_dialog, "Ctrl+F12",
                            "Every frame of the range as a PNG (camera, size, overlays: in the "
                            "dialog)")
        self.act_render_video = a("Render &Video…", self.render_video_dialog, "Ctrl+Shift+F12",
                                  "The frame range as a video file (MP4, WebM, MKV, MOV) at "
                                  "the timeline's frame rate (camera, size, overlays: in the "
                                  "dialog)")

    def _make_menu(self) -> None:
        menus = self.window.menuBar().actions()
        m_file: QMenu = next((m.menu() for m in menus if m.text() == "&File"), menus[0].menu())
        before = self.window.act_quit
        # Quit is preceded by a separator; put ours before that separator
        acts = m_file.actions()
        i = acts.index(before)
        anchor = acts[i - 1] if i > 0 and acts[i - 1].isSeparator() else before
        m_file.insertAction(acts[1] if len(acts) > 1 else anchor, self.act_open)
        for act in (self.act_save, self.act_save_as):
            m_file.insertAction(anchor, act)
        m_file.insertSeparator(anchor)
        for act in (self.act_import_bvh, self.act_import_gltf):
            m_file.insertAction(anchor, act)
        m_file.insertSeparator(anchor)
        for act in (self.act_export_gltf, self.act_export_corrected, self.act_export_bvh,
                    self.act_render, self.act_render_video):
            m_file.insertAction(anchor, act)
        m_file.insertSeparator(anchor)
        m_file.setToolTipsVisible(True)
        self.file_menu = m_file

    def _update_actions(self) -> None:
        rig = self.document.state.rig
        self.act_import_bvh.setEnabled(rig is not None)
        self.act_import_gltf.setEnabled(rig is not None)
        self.act_export_gltf.setEnabled(rig is not None and self.document.state.mesh is not None)
        self.act_export_corrected.setEnabled(rig is not None and bool(self.document.state.keys))
        self.act_export_bvh.setEnabled(rig is not None)
        self.act_render.setEnabled(self.document.state.mesh is not None)
        self.act_render_video.setEnabled(self.document.state.mesh is not None)

    def status(self, message: str, ms: int = 5000) -> None:
        self.window.statusBar().showMessage(message, ms)

    def _error(self, title: str, message: str) -> None:
        self.window.show_error(title, message)

    def _start_dir(self) -> str:
        """Where open-type dialogs start: the project's folder, else the last one opened from."""
        if self.path is not None:
            return str(self.path.parent)
        return str(self.window.settings.value(st.KEY_LAST_DIR) or Path.home())

    def save_dir(self) -> Path:
        """Where save-type dialogs start: the last folder saved or exported to, else the user's
        documents folder, else home — the first of them the user can write.  (The folder meshes
        are opened from is not a candidate: it is often a read-only data set.)"""
        docs = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.DocumentsLocation)
        for folder in (self.window.settings.value(st.KEY_LAST_SAVE_DIR), docs, Path.home()):
            if writable_dir(folder):
                return Path(folder)
        return Path.home()

    def _remember_save_dir(self, written: str | Path) -> None:
        self.window.settings.setValue(st.KEY_LAST_SAVE_DIR, str(Path(written).resolve().parent))
        self.window.settings.sync()

    # -- project files ---------------------------------------------------------------------------
    @property
    def modified(self) -> bool:
        return not self.undo_stack.isClean()

    def _set_path(self, path: Path | None) -> None:
        self.path = path
        self.window._update_title()

    def swap_path(self, path: Path | None) -> Path | None:
        """Make ``path`` the project's file and give back the one before (opening a mesh, and
        its undo, replace it: :class:`app.commands.open_mesh.OpenMeshCommand`)."""
        before = self.path
        self._set_path(path)
        return before

    def _stem(self) -> str:
        """The name save dialogs propose: the project's, else the opened mesh's."""
        if self.path is not None:
            return self.path.stem
        source = self.document.state.source_path
        return source.stem if source is not None else "character"

    def _remember(self, path: Path) -> None:
        # projects go into Open Recent beside meshes (the shell's open_file routes them here)
        st.add_recent_file(self.window.settings, path)
        self.window.settings.setValue(st.KEY_LAST_DIR, str(path.resolve().parent))
        self.window.rebuild_recent_menu()

    def save(self) -> bool:
        """Save to the project's file (asks for one the first time); False if not saved."""
        if self.path is None:
            return self.save_as()
        return self.save_to(self.path)

    def save_as(self, path: str | Path | None = None) -> bool:
        if path is None:
            # a titled project proposes its own file, where it can be written
            start = str(self.path) if self.path is not None and writable_dir(
                self.path.parent) else str(self.save_dir() / f"{self._stem()}{project_io.SUFFIX}")
            path, _ = QFileDialog.getSaveFileName(self.window, "Save project", start,
                                                  PROJECT_FILTER)
            if not path:
                return False
        return self.save_to(Path(path))

    def _store_view(self) -> None:
        # the camera is saved with the project; keeping it in the document is navigation, not an
        # edit (no undo step, the saved state stays clean)
        cam = self.window.viewport.camera_state()
        view = (cam.position, cam.focal_point, cam.view_up)
        if self.window.viewport.mesh_data is not None and view != self.document.state.view:
            self.document.apply(view=view)

    def _restore_view(self) -> None:
        view = self.document.state.view
        if view is None or self.window.viewport.mesh_data is None:
            return
        cam = self.window.viewport.camera_state()
        self.window.viewport.set_camera_state(replace(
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
        self._remember_save_dir(written)
        self._drop_recovery()
        self.status(f"Saved {written.name}")
        return True

    def open_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Open project", self._start_dir(),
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
        self.window.timeline_dock.timeline.set_playing(False)
        self.undo_stack.clear()  # the old edits belong to the old document
        self.window.animation_controller.adopt_frame(state.timeline.current)
        self.document.restore(state)

    def maybe_save(self, doing: str = "closing") -> bool:
        """Ask Save / Discard / Cancel when there is unsaved work; False means do not go on."""
        if not self.modified:
            return True
        name = self.path.name if self.path is not None else "The scene"
        box = QMessageBox(QMessageBox.Icon.Warning, "Unsaved changes",
                          f"{name} has unsaved changes. Save them before {doing}?",
                          QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard
                          | QMessageBox.StandardButton.Cancel, self.window)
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
            self.window.close()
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
        if obj is self.window and event.type() in (QEvent.Type.DragEnter, QEvent.Type.Drop):
            assert isinstance(event, QDragEnterEvent | QDropEvent)
            path = self._dropped_project(event)
            if path is None:
                return False  # meshes: the shell's own drop handling
            event.acceptProposedAction()
            if event.type() == QEvent.Type.Drop:
                QTimer.singleShot(0, lambda: self.open_project(path))  # not inside the drop
            return True
        if obj is self.window and event.type() == QEvent.Type.Close:
            assert isinstance(event, QCloseEvent)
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
                          self.window)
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

    # -- export ----------------------------------------------------------------------------------
    def animation_clip(self) -> Clip | None:
        """The keys sampled at every frame of the range (None without keys)."""
        s = self.document.state
        if not s.keys or s.rig is None:
            return None
        t = s.timeline
        return keys_to_clip([f for f, _ in s.keys], [k.pose for _, k in s.keys],
                            [k.easing for _, k in s.keys], start=t.start, end=t.end, fps=t.fps,
                            name="DualPose", joint_names=s.rig.names)

    def _save_name(self, title: str, suffix: str, filt: str) -> str:
        start = self.save_dir() / f"{self._stem()}{suffix}"
        path, _ = QFileDialog.getSaveFileName(self.window, title, str(start), filt)
        return path

    def export_gltf_dialog(self) -> None:
        """File > Export glTF: first, when the Deformation dock smooths the skin, a note that a
        plain glTF holds LBS skinning only (:meth:`plain_gltf_notice`)."""
        if self.plain_gltf_notice() is None:
            self._export_plain_gltf()

    def _export_plain_gltf(self) -> None:
        path = self._save_name("Export glTF", ".glb", GLTF_FILTER)
        if path:
            self.export_gltf(path)

    def plain_gltf_notice(self) -> QMessageBox | None:
        """When the chosen method is not plain LBS (and the user did not turn the note off):
        a window-modal note that the plain glTF leaves the smoothing out, with *Export Plain
        glTF*, *Export with Corrective Shapes…* and Cancel.  None when there is nothing to say."""
        method = self.document.state.smoothing.method
        settings = self.window.settings
        if method is Method.LBS or str(settings.value(st.KEY_PLAIN_GLTF_NO_ASK, "false")) == "true":
            return None
        name = method.replace("_", " ").lower().replace("dqs", "DQS")
        box = QMessageBox(
            QMessageBox.Icon.Information, "Export glTF",
            f"A plain glTF carries linear blend skinning only: the Deformation dock's {name} "
            "smoothing is not in it, so Blender, a game engine or a web viewer shows the LBS "
            "skin.\n\nFile > Export glTF with Corrective Shapes… keeps the smoothed result at "
            "every key-pose (a morph target per key).",
            QMessageBox.StandardButton.Cancel, self.window)
        plain = box.addButton("Export Plain glTF", QMessageBox.ButtonRole.AcceptRole)
        corrective = box.addButton("Export with Corrective Shapes…",
                                   QMessageBox.ButtonRole.ActionRole)
        corrective.setEnabled(self.act_export_corrected.isEnabled())
        box.setDefaultButton(plain)
        no_ask = QCheckBox("Don't ask again")
        box.setCheckBox(no_ask)
        box.setWindowModality(Qt.WindowModality.WindowModal)
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)

        def answered() -> None:
            self.gltf_notice_box = None
            clicked = box.clickedButton()
            if (clicked is plain or clicked is corrective) and no_ask.isChecked():
                settings.setValue(st.KEY_PLAIN_GLTF_NO_ASK, "true")
            if clicked is plain:
                self._export_plain_gltf()
            elif clicked is corrective:
                self.export_corrected_dialog()

        box.finished.connect(answered)
        self.gltf_notice_box = box
        box.open()
        return box

    def export_gltf(self, path: str | Path, *, corrective: bool = False) -> bool:
        """Write the character and its animation; with ``corrective``, a morph target per
        key-pose in the timeline's range carries the chosen smoothing's exact result."""
        s = self.document.state
        title = "Cannot export glTF"
        if s.mesh is None or s.rig is None:
            self._error(title, "there is no rigged character: open a mesh and "
                        "bind its skin first (Rig menu)")
            return False
        clip = self.animation_clip()
        morphs: list[tuple[int, FloatArray]] = []
        if corrective:
            dc = self.window.deform_controller
            if s.smoothing.method is Method.LBS:
                self._error(title, "corrective shapes hold a smoothed result: choose a "
                            "smoothing method in the Deformation dock first")
                return False
            if clip is None:
                self._error(title, "corrective shapes are made at key-poses: key a pose "
                            "first (I)")
                return False
            if not dc.ready or dc.prepared is None:
                self._error(title, "the deformation is still being prepared: export again "
                            "when the Deformation dock says it is ready")
                return False
            t = s.timeline
            frames = [f for f in s.key_frames() if t.start <= f <= t.end]
            for f in frames:
                i = f - t.start
                morphs.append((i, deform_solve(dc.prepared.data, clip.pose(i),
                                               with_normals=False).vertices))
        QGuiApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            out = export_gltf(path, s.mesh, s.rig, [] if clip is None else [clip],
                              morph_frames=morphs)
        except DualPoseError as exc:
            self._error(title, str(exc))
            return False
        finally:
            QGuiApplication.restoreOverrideCursor()
        self._remember_save_dir(out)
        extra = "" if clip is None else f" ({clip.n_frames} frames"
        if clip is not None:
            extra += f", {len(morphs)} corrective shapes)" if corrective else ")"
        self.status(f"Exported {out.name}{extra}")
        return True

    def export_corrected_dialog(self) -> None:
        path = self._save_name("Export glTF with corrective shapes", ".glb", GLTF_FILTER)
        if path:
            self.export_gltf(path, corrective=True)

    def export_bvh_dialog(self) -> None:
        path = self._save_name("Export BVH", ".bvh", BVH_FILTER)
        if path:
            self.export_bvh(path)

    def export_bvh(self, path: str | Path) -> bool:
        s = self.document.state
        clip = self.animation_clip()
        if s.rig is None or clip is None:
            self._error("Cannot export BVH", "there are no key-poses: key a pose first (I)")
            return False
        try:
            write_bvh(path, s.rig, clip)
        except DualPoseError as exc:
            self._error("Cannot export BVH", str(exc))
            return False
        self._remember_save_dir(path)
        self.status(f"Exported {Path(path).name} ({clip.n_frames} frames)")
        return True

    def render_dialog(self) -> RenderDialog:
        """File > Render Animation: the render dialog for a folder of PNG frames."""
        return self.open_render_dialog(video=False)

    def render_video_dialog(self) -> RenderDialog:
        """File > Render Video: the render dialog for one video file."""
        return self.open_render_dialog(video=True)

    def open_render_dialog(self, *, video: bool) -> RenderDialog:
        """The render's choices (non-blocking); *Render* starts :meth:`render_animation`."""
        if self.render_dialog_box is not None:
            self.render_dialog_box.done(0)
        stem = self._stem()
        folder = self.save_dir()
        cam = self.window.viewport.camera_state()
        t = self.document.state.timeline
        dialog = RenderDialog(
            video=video, output=folder / (f"{stem}.mp4" if video else f"{stem}_frames"),
            view_size=(cam.width, cam.height), start=t.start, end=t.end,
            video_filter=VIDEO_FILTER, parent=self.window)
        dialog.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)

        def accepted() -> None:
            o = dialog.options()
            output = o.output
            if video and not is_video(output):
                output = output.with_suffix(".mp4")
            self.render_animation(output, start=o.start, end=o.end, size=o.size,
                                  framed=o.framed, overlays=o.overlays)

        dialog.accepted.connect(accepted)
        dialog.finished.connect(self._forget_render_dialog)
        self.render_dialog_box = dialog
        dialog.open()
        return dialog

    def _forget_render_dialog(self) -> None:
        self.render_dialog_box = None

    def render_animation(self, output: str | Path, *, start: int | None = None,
                         end: int | None = None, size: tuple[int, int] | None = None,
                         framed: bool = False, overlays: bool = False) -> RenderJob | None:
        """Render the frame range into a folder of PNGs or, for a name with a video suffix, a
        video at the timeline's rate (in steps, with Cancel); a missing folder is created.

        ``size`` ``(w, h)`` defaults to the viewport's; ``framed`` frames the whole character
        instead of the current view.  Without ``overlays`` the frames are a clean render
        through the off-screen set-up of ``dualpose render`` (:mod:`app.offscreen`), the same
        pictures as the command line's; with them, the viewport itself at that size, helpers
        included.  Either way every frame is the fine mesh's deformation.
        """
        if self.render_job is not None and not self.render_job.done:
            self.status("Still rendering…")
            return None
        s = self.document.state
        t = s.timeline
        output = Path(output)
        first, last = t.start if start is None else start, t.end if end is None else end
        vp = self.window.viewport
        cam = vp.camera_state()
        size = (cam.width, cam.height) if size is None else (int(size[0]), int(size[1]))
        try:
            if s.mesh is None:
                raise GeometryError("there is no mesh: open one first")
            prepared = self.window.deform_controller.render_pipeline()
            if is_video(output):
                try:
                    output.parent.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise GeometryError(f"cannot create the folder {output.parent}: "
                                        f"{exc.strerror or exc}") from None
            sink = open_sink(output, fps=t.fps, digits=max(4, len(str(last))))
        except DualPoseError as exc:
            self._error("Cannot render", str(exc))
            return None
        self._remember_save_dir(output if is_video(output) else output / "frame")
        self.window.timeline_dock.timeline.set_playing(False)
        if overlays:
            draw, cleanup = self._viewport_frames(size, framed)
        else:
            camera = (document_camera(s, size, framed=True) if framed
                      else replace(cam, width=size[0], height=size[1]))
            renderer = FrameRenderer(s, camera, prepared=prepared)
            draw, cleanup = renderer.image, renderer.close
        job = RenderJob(self.window, sink, first, last, draw, cleanup)

        def done(n: int) -> None:
            if job.error is not None:
                self._error("Cannot render", job.error)
            elif job.cancelled:
                kept = ("nothing was written" if is_video(output)
                        else f"{len(job.written)} frames are in {output}")
                self.status(f"Render cancelled after {n} frames; {kept}", 8000)
            elif is_video(output):
                self.status(f"Rendered {n} frames into {output.name} at {t.fps:g} fps", 8000)
            else:
                self.status(f"Render wrote {n} frames into {output}", 8000)

        job.finished.connect(done)
        self.render_job = job
        job.start()
        return job

    def _viewport_frames(self, size: tuple[int, int], framed: bool,
                         ) -> tuple[Callable[[int], np.ndarray], Callable[[], None]]:
        """Frames of the viewport itself (overlays included) at ``size``, the fine mesh held."""
        vp, dc = self.window.viewport, self.window.deform_controller
        before = vp.camera_state()
        if framed:
            vp.set_camera_state(document_camera(self.document.state, size, framed=True))
        dc.hold_fine(True)

        def draw(frame: int) -> np.ndarray:
            self.window.animation_controller.go_to(frame)
            return vp.screenshot(size, strokes=True)

        def cleanup() -> None:
            dc.hold_fine(False)
            if framed:
                vp.set_camera_state(before)

        return draw, cleanup

    # -- import ----------------------------------------------------------------------------------
    def import_bvh_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Import BVH motion", self._start_dir(),
                                              BVH_FILTER)
        if path:
            self.import_bvh(path)

    def import_bvh(self, path: str | Path) -> MappingDialog | None:
        """Read a BVH, propose a joint mapping and open the mapping dialog (non-blocking).

        Accepting the dialog retargets the motion and replaces the keys (one undo step).
        """
        rig = self.document.state.rig
        if rig is None:
            self._error("Cannot import BVH", "there is no rig to move: bind the skin or import "
                        "a rigged glTF first (Rig menu)")
            return None
        try:
            motion = read_bvh(path)
        except DualPoseError as exc:
            self._error("Cannot import BVH", str(exc))
            return None
        return self._retarget_dialog(motion, Path(path).name, "Cannot import BVH")

    def _retarget_dialog(self, motion: BvhMotion, name: str, title: str) -> MappingDialog | None:
        """Propose a joint mapping of ``motion`` onto the rig in the (non-blocking) dialog."""
        rig = self.document.state.rig
        assert rig is not None
        try:
            mapping = auto_correspondence(motion.rig, rig, source_end_sites=motion.end_sites,
                                          target_orientation=self.document.state.orientation)
        except DualPoseError as exc:
            self._error(title, str(exc))
            return None
        dialog = MappingDialog(rig.names, motion.rig.names, mapping,
                               motion_frames=motion.clip.n_frames, motion_fps=motion.clip.fps,
                               parent=self.window)
        dialog.start_spin.setValue(self.document.state.timeline.start)
        dialog.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        dialog.accepted.connect(lambda: self.finish_bvh_import(motion, dialog, name, title=title))
        dialog.finished.connect(self._forget_mapping_dialog)
        self.mapping_dialog = dialog
        dialog.open()
        return dialog

    def _forget_mapping_dialog(self) -> None:
        self.mapping_dialog = None

    def finish_bvh_import(self, motion: BvhMotion, dialog: MappingDialog, name: str, *,
                          title: str = "Cannot import BVH") -> bool:
        s = self.document.state
        if s.rig is None:
            return False
        fps = s.timeline.fps
        try:
            rt = prepare_retarget(motion.rig, s.rig, dialog.mapping(),
                                  source_end_sites=motion.end_sites, mode=dialog.mode,
                                  target_orientation=s.orientation)
            idx = sample_indices(motion.clip, step=dialog.step, timeline_fps=fps)
            keys = retarget_keys(rt, motion.clip, idx, timeline_fps=fps, start=dialog.start,
                                 anchor=dialog.anchored)
        except DualPoseError as exc:
            self._error(title, str(exc))
            return False
        self.retargeter = rt
        self.undo_stack.push(ReplaceKeysCommand(
            self.document, tuple((f, KeyPose(p, IMPORTED_EASING)) for f, p in keys),
            f"Import motion {name}"))
        self.status(f"Imported {name}: {len(keys)} keys, frames {keys[0][0]}–{keys[-1][0]}")
        return True

    def import_gltf_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Import glTF animation",
                                              self._start_dir(), RIGGED_FILTER)
        if path:
            self.import_gltf_animation(path)

    def import_gltf_animation(self, path: str | Path, *, clip_index: int | None = None,
                              step: int = 1) -> bool:
        """Keys from an animation of a rigged glTF.

        When the file's skeleton has the rig's joints (by name) its clip becomes keys directly;
        otherwise the clip is retargeted onto the rig through the joint-mapping dialog, as a
        BVH motion is (:mod:`geometry.retarget`), and True means the dialog is open.
        """
        s = self.document.state
        title = "Cannot import the animation"
        if s.rig is None:
            self._error(title, "there is no rig: import the rigged glTF "
                        "first (Rig > Import Rigged glTF…)")
            return False
        try:
            _, own = read_gltf_rig(path)
            same = all(n in own.names for n in s.rig.names)
            clips = read_gltf_animations(path, s.rig if same else own,
                                         fps=s.timeline.fps if same else None)
        except DualPoseError as exc:
            self._error(title, str(exc))
            return False
        if not clips:
            self._error(title, f"{Path(path).name} has no animations")
            return False
        if clip_index is None:
            clip_index = 0
            if len(clips) > 1:
                names = [f"{c.name} ({c.duration:.2f} s)" for c in clips]
                item, ok = QInputDialog.getItem(self.window, "Import glTF animation",
                                                "Animation:", names, 0, False)
                if not ok:
                    return False
                clip_index = names.index(item)
        if not same:
            clip = clips[clip_index]
            motion = BvhMotion(own, clip, np.full((own.n_joints, 3), np.nan), ())
            return self._retarget_dialog(motion, f"{clip.name} ({Path(path).name})",
                                         title) is not None
        clip = clips[clip_index]
        start = s.timeline.start
        fps = s.timeline.fps
        idx = sample_indices(clip, step=step, timeline_fps=fps)
        keys: dict[int, KeyPose] = {}
        for i in idx:
            f = start + round((clip.times[i] - clip.times[0]) * fps)
            keys.setdefault(int(f), KeyPose(clip.pose(i), IMPORTED_EASING))
        self.undo_stack.push(ReplaceKeysCommand(self.document, tuple(sorted(keys.items())),
                                                f"Import animation {clip.name}"))
        self.status(f"Imported {clip.name}: {len(keys)} keys")
        return True
