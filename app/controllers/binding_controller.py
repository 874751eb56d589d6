"""Skin binding: bones from the skeleton and weights for them, or a rigged glTF's own rig.

:class:`BindingController` turns *Bind Skin* (the Rig dock's options: method, bones per limb,
influences) and *Import Rigged glTF* into the undo commands of :mod:`app.commands.rig_commands`.
Binding runs in a :class:`app.controllers.worker.Worker` behind a progress dialog with Cancel;
only its success pushes a command, so a failed or cancelled run leaves the document as it was.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from PySide6.QtCore import QEvent, QObject, Qt
from PySide6.QtWidgets import QApplication, QFileDialog

from app.commands.rig_commands import BindSkinCommand, ImportRigCommand
from app.controllers.context import Controller, ControllerContext, view_action
from app.controllers.worker import Worker, run_with_progress
from geometry.binding import bind_skin_result
from geometry.bones import rig_from_skeleton
from geometry.errors import DualPoseError
from geometry.io.gltf_skin import read_gltf_rig
from geometry.rig import Rig
from widgets.rig_panel import RigPanel, skeleton_summary

logger = logging.getLogger(__name__)

GLTF_FILTER = "Rigged glTF (*.glb *.gltf);;All files (*)"


class BindingController(Controller):
    """Bind Skin and Import Rigged glTF.  One per main window.

    Parameters
    ----------
    ctx : ControllerContext
    panel : RigPanel
        The Rig dock: its binding options and *Bind Skin* button.
    """

    def __init__(self, ctx: ControllerContext, panel: RigPanel) -> None:
        super().__init__(ctx)
        self.panel = panel
        self.worker: Worker | None = None
        self.act_bind = view_action(ctx, "&Bind Skin", self.bind_skin, "Ctrl+Shift+B",
                                    view_shortcut=False)
        self.act_import = view_action(ctx, "&Import Rigged glTF…", self.import_dialog)
        panel.bind_requested.connect(self.bind_skin)
        ctx.host.installEventFilter(self)

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is self.ctx.host and event.type() == QEvent.Type.Close and \
                self.worker is not None and self.worker.running:
            self.worker.cancel()
            self.worker.wait(30.0)
        return False

    def _failed(self, title: str, message: str) -> None:
        self.ctx.status(f"{title}: {message}", 10000)
        self.ctx.show_error(title, message)

    # -- binding ---------------------------------------------------------------------------------
    def bind_skin(self) -> Worker | None:
        """Rig > Bind Skin: bones from the skeleton (or the loaded rig's joints), then weights."""
        s = self.document.state
        if s.mesh is None:
            self.ctx.show_error("Cannot bind the skin", "Open a mesh first (File > Open).")
            return None
        if s.skeleton is None and s.rig is None:
            self._failed(
                "Cannot bind the skin",
                "There is no skeleton to bind to: run Rig > Extract Skeleton first "
                "(or import a rigged glTF).",
            )
            return None
        if self.worker is not None and self.worker.running:
            self.ctx.status("Still binding the skin…")
            return None
        mesh, skeleton, old_rig, orientation = s.mesh, s.skeleton, s.rig, s.orientation
        method = self.panel.method()
        bones = self.panel.bones_per_limb()
        k = self.panel.max_influences()

        def job(progress: Callable[[float, str], None]) -> tuple[Rig, tuple[str, ...]]:
            if skeleton is not None:
                # named by the document's orientation now; later corrections keep the names
                rig = rig_from_skeleton(skeleton, bones_per_linkage=bones,
                                        orientation=orientation)
            else:
                assert old_rig is not None
                rig = old_rig.with_weights(None)
            result = bind_skin_result(mesh, rig, method=method, max_influences=k,
                                      progress=progress)
            return rig.with_weights(result.weights), result.notes

        def done(out: tuple[Rig, tuple[str, ...]]) -> None:
            rig, notes = out
            now = self.document.state
            if now.mesh is not mesh or now.skeleton is not skeleton:
                self.ctx.status("The mesh or skeleton changed during binding; the result was "
                                "dropped")
                return
            self.undo_stack.push(BindSkinCommand(self.document, rig, f"Bind skin ({method})"))
            self.panel.show()
            msg = f"Bound {mesh.n_vertices:,} vertices to {rig.n_joints} joints ({method})"
            if notes:
                msg += " — " + "; ".join(notes)
            self.panel.set_skeleton_text(skeleton_summary(skeleton) + "\n" + msg)
            self.ctx.status(msg, 10000)

        self.ctx.status(f"Binding the skin ({method})…", 0)
        self.worker = run_with_progress(
            self.ctx.parent, "Binding skin", job, on_success=done,
            on_error=lambda msg: self._failed("Cannot bind the skin", msg),
        )
        self.worker.cancelled.connect(
            lambda: self.ctx.status("Skin binding cancelled; nothing was changed")
        )
        return self.worker

    # -- rigged glTF -----------------------------------------------------------------------------
    def import_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.ctx.parent, "Import rigged glTF", "",
                                              GLTF_FILTER)
        if path:
            self.import_rigged(path)

    def import_rigged(self, path: str | Path) -> bool:
        """Load a rigged glTF with its own skeleton and weights (one undo step)."""
        path = Path(path)
        QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            mesh, rig = read_gltf_rig(path)
        except DualPoseError as exc:
            self._failed("Cannot import the rig", str(exc))
            return False
        finally:
            QApplication.restoreOverrideCursor()
        self.undo_stack.push(ImportRigCommand(self.document, path.resolve(), mesh, rig))
        self.panel.show()
        self.ctx.status(f"Loaded {path.name} with its own rig: {rig.n_joints} joints, "
                    f"{mesh.n_vertices:,} weighted vertices", 10000)
        return True

    def on_file_opened(self, path: str) -> None:
        """After File > Open of a skinned glTF, which brings its own rig: show the Rig dock."""
        s = self.document.state
        if s.rig is None or s.skeleton is not None or s.mesh is None:
            return
        self.panel.show()
        self.ctx.status(f"Loaded {Path(path).name} with its own rig: {s.rig.n_joints} joints, "
                        f"{s.mesh.n_vertices:,} weighted vertices", 10000)
