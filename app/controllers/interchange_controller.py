"""Motion interchange and renders: glTF and BVH in and out, frames and videos.

:class:`InterchangeController` offers the window's *File* menu (the window composes it):

- *Import BVH Motion…* (joint mapping dialog, retargeting, keys on the timeline) and *Import
  glTF Animation…* — each import one undo step.
- *Export glTF…* (Ctrl+E), *Export glTF with Corrective Shapes…* (Ctrl+Shift+E) and *Export
  BVH…* of the keys sampled at every frame.  The glTF is written by
  :func:`app.core.export.export_document`, as ``dualpose export`` writes it, with the
  Deformation dock's ready pipeline for the corrective shapes.
- *Render Animation…* (PNG frames) and *Render Video…*: a dialog
  (:class:`widgets.render_dialog.RenderDialog`) chooses the output, the camera, the image size
  and whether the viewport's overlays are drawn; without them the frames come from the off-screen
  set-up of ``dualpose render`` (:mod:`app.core.render`), so they equal the command line's.

Save-type dialogs start where the project files do
(:meth:`app.controllers.project_controller.ProjectController.save_dir`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Protocol

import numpy as np
from PySide6.QtCore import QObject, Qt, QTimer, Signal
from PySide6.QtGui import QGuiApplication
from PySide6.QtWidgets import QCheckBox, QFileDialog, QInputDialog, QMessageBox, QWidget

from app import settings as st
from app.commands.action_commands import ImportActionsCommand
from app.controllers.context import Controller, ControllerContext, window_action
from app.core.export import CannotBake, check_bakeable, document_clip, export_document
from app.core.pipeline import Prepared
from app.core.render import FrameRenderer, document_camera
from app.document.document import Action, KeyPose
from app.media import VIDEO_FORMATS, FrameSink, is_video, open_sink
from geometry.animation import Clip
from geometry.deform import Method
from geometry.errors import DualPoseError, GeometryError
from geometry.io.bvh import BvhMotion, read_bvh, write_bvh
from geometry.io.gltf_skin import read_gltf_animations, read_gltf_rig
from geometry.retarget import auto_correspondence, in_place_keys, prepare_retarget, retarget_keys
from geometry.rig import Pose
from widgets.mapping_dialog import MappingDialog
from widgets.progress_dialog import ProgressDialog
from widgets.render_dialog import RenderDialog

logger = logging.getLogger(__name__)

GLTF_FILTER = "glTF binary (*.glb);;glTF (*.gltf)"
BVH_FILTER = "BVH motion (*.bvh);;All files (*)"
RIGGED_FILTER = "Rigged glTF (*.glb *.gltf);;All files (*)"
VIDEO_FILTER = "Videos (" + " ".join(f"*{x}" for x in VIDEO_FORMATS) + ")"
#: imported motion is dense: straight in-betweens follow it (slow-in/out would stutter)
IMPORTED_EASING = "LINEAR"
#: how to fix what :class:`app.core.export.CannotBake` names, in the window
REMEDY = {"smoothing": "choose a smoothing method in the Deformation dock first",
          "keys": "key a pose first (I)"}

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
    (:class:`app.core.render.FrameRenderer`) of a clean render, or the viewport moved to the frame
    and captured.  Both belong to the GUI thread, so the frames are drawn there, each from a
    zero-delay timer: the window stays responsive and the progress dialog's Cancel stops after
    the current frame.  ``cleanup`` runs once at the end (it puts the current frame back).

    Signals
    -------
    finished(int)
        The number of frames written (fewer when cancelled or failed).
    """

    finished = Signal(int)

    def __init__(self, parent: QWidget, sink: FrameSink, start: int, end: int,
                 draw: Callable[[int], np.ndarray],
                 cleanup: Callable[[], None] | None = None) -> None:
        super().__init__(parent)
        self.sink = sink
        self.draw = draw
        self.cleanup = cleanup
        self.frames = list(range(start, end + 1))
        self.written: list[Path] = []
        self.n_done = 0
        self.error: str | None = None
        self.done = False
        self.cancelled = False
        self.dialog = ProgressDialog("Render Animation", len(self.frames), parent)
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
        self.finished.emit(self.n_done)


class ProjectFiles(Protocol):
    """Where the dialogs start and the name they propose: the project's files
    (:class:`app.controllers.project_controller.ProjectController`)."""

    def start_dir(self) -> str: ...

    def save_dir(self) -> Path: ...

    def remember_save_dir(self, written: str | Path) -> None: ...

    def stem(self) -> str: ...


class InterchangeController(Controller):
    """File > import, export and render.  One per main window.

    The window puts :attr:`import_actions` and :attr:`export_actions` into its File menu.
    ``files`` says where the dialogs start; ``render_pipeline()`` is the pipeline a render
    deforms with (:meth:`app.controllers.deform_controller.DeformController.render_pipeline`).

    Signals
    -------
    go_to_requested(int)
        Show this frame (a viewport render steps through the frames, then goes back).
    stop_playback_requested()
        A render starts: playback stops.
    hold_fine_requested(bool)
        While on, the viewport draws the fine mesh however quickly the frames come.
    """

    go_to_requested = Signal(int)
    stop_playback_requested = Signal()
    hold_fine_requested = Signal(bool)

    def __init__(self, ctx: ControllerContext, files: ProjectFiles,
                 render_pipeline: Callable[[], Prepared | None]) -> None:
        super().__init__(ctx)
        self.files = files
        self.render_pipeline = render_pipeline
        self.mapping_dialog: MappingDialog | None = None
        self.render_job: RenderJob | None = None
        self.render_dialog_box: RenderDialog | None = None
        self.gltf_notice_box: QMessageBox | None = None
        self._make_actions()
        # what is enabled depends on the mesh (render, export), the rig and the keys
        for changed in (self.document.mesh_changed, self.document.rig_changed,
                        self.document.keys_changed):
            changed.connect(self._update_actions)
        self._update_actions()

    # -- construction ----------------------------------------------------------------------------
    def _make_actions(self) -> None:
        a = partial(window_action, self.ctx)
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
        self.act_in_place = a("Import Motion In &Place", lambda: None, None,
                              "Imported motion walks on the spot: the root's travel along the "
                              "ground is removed (its height and facing are kept)")
        self.act_in_place.setCheckable(True)
        self.act_render = a("&Render Animation…", self.render_dialog, "Ctrl+F12",
                            "Every frame of the range as a PNG (camera, size, overlays: in the "
                            "dialog)")
        self.act_render_video = a("Render &Video…", self.render_video_dialog, "Ctrl+Shift+F12",
                                  "The frame range as a video file (MP4, WebM, MKV, MOV) at "
                                  "the timeline's frame rate (camera, size, overlays: in the "
                                  "dialog)")
        #: the File menu's import group and its export and render group
        self.import_actions = (self.act_import_bvh, self.act_import_gltf, self.act_in_place)
        self.export_actions = (self.act_export_gltf, self.act_export_corrected,
                               self.act_export_bvh, self.act_render, self.act_render_video)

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
        self.ctx.status(message, ms)

    def _error(self, title: str, message: str) -> None:
        self.ctx.show_error(title, message)

    # -- export ----------------------------------------------------------------------------------
    def animation_clip(self) -> Clip | None:
        """The keys sampled at every frame of the range (None without keys): the clip of
        :func:`app.core.export.document_clip`, as the exported files hold it."""
        return document_clip(self.document.state)

    def _save_name(self, title: str, suffix: str, filt: str) -> str:
        start = self.files.save_dir() / f"{self.files.stem()}{suffix}"
        path, _ = QFileDialog.getSaveFileName(self.ctx.parent, title, str(start), filt)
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
        settings = self.ctx.settings
        if method is Method.LBS or str(settings.value(st.KEY_PLAIN_GLTF_NO_ASK, "false")) == "true":
            return None
        name = method.name.replace("_", " ").lower().replace("dqs", "DQS")
        box = QMessageBox(
            QMessageBox.Icon.Information, "Export glTF",
            f"A plain glTF carries linear blend skinning only: the Deformation dock's {name} "
            "smoothing is not in it, so Blender, a game engine or a web viewer shows the LBS "
            "skin.\n\nFile > Export glTF with Corrective Shapes… keeps the smoothed result at "
            "every key-pose (a morph target per key).",
            QMessageBox.StandardButton.Cancel, self.ctx.parent)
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
        """Write the character and its animation (:func:`app.core.export.export_document`);
        with ``corrective``, a morph target per key-pose in the timeline's range carries the
        exact result of the Deformation dock's ready pipeline."""
        s = self.document.state
        title = "Cannot export glTF"
        if s.mesh is None or s.rig is None:
            self._error(title, "there is no rigged character: open a mesh and "
                        "bind its skin first (Rig menu)")
            return False
        prepared = None
        if corrective:
            skin = self.ctx.skin
            try:
                check_bakeable(s, self.animation_clip())
            except CannotBake as exc:
                self._error(title, f"{exc}: {REMEDY[exc.missing]}")
                return False
            if not skin.ready or skin.prepared is None:
                self._error(title, "the deformation is still being prepared: export again "
                            "when the Deformation dock says it is ready")
                return False
            prepared = skin.prepared
        QGuiApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            done = export_document(path, s, corrective=corrective, prepared=prepared)
        except DualPoseError as exc:
            self._error(title, str(exc))
            return False
        finally:
            QGuiApplication.restoreOverrideCursor()
        self.files.remember_save_dir(done.path)
        extra = ""
        if done.clips:
            extra = f" ({done.clips[0].n_frames} frames"
            extra += f", {done.n_shapes} corrective shapes)" if corrective else ")"
        self.status(f"Exported {done.path.name}{extra}")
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
        self.files.remember_save_dir(path)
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
        stem = self.files.stem()
        folder = self.files.save_dir()
        cam = self.ctx.viewport.camera_state()
        t = self.document.state.timeline
        dialog = RenderDialog(
            video=video, output=folder / (f"{stem}.mp4" if video else f"{stem}_frames"),
            view_size=(cam.width, cam.height), start=t.start, end=t.end,
            video_filter=VIDEO_FILTER, parent=self.ctx.parent)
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
        through the off-screen set-up of ``dualpose render`` (:mod:`app.core.render`), the same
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
        cam = self.ctx.viewport.camera_state()
        size = (cam.width, cam.height) if size is None else (int(size[0]), int(size[1]))
        try:
            if s.mesh is None:
                raise GeometryError("there is no mesh: open one first")
            prepared = self.render_pipeline()
            sink = self._open_sink(output, fps=t.fps, last=last)
        except DualPoseError as exc:
            self._error("Cannot render", str(exc))
            return None
        self.files.remember_save_dir(output if is_video(output) else output / "frame")
        self.stop_playback_requested.emit()
        draw, cleanup = (self._viewport_frames(size, framed) if overlays
                         else self._clean_frames(size, framed, prepared))
        back_to = self.document.state.timeline.current

        def finish() -> None:
            cleanup()
            self.go_to_requested.emit(back_to)

        job = RenderJob(self.ctx.parent, sink, first, last, draw, finish)
        job.finished.connect(lambda n: self._render_done(job, output, n))
        self.render_job = job
        job.start()
        return job

    @staticmethod
    def _open_sink(output: Path, *, fps: float, last: int) -> FrameSink:
        """The PNG folder or the video of a render (a video's missing folder is made)."""
        if is_video(output):
            try:
                output.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise GeometryError(f"cannot create the folder {output.parent}: "
                                    f"{exc.strerror or exc}") from None
        return open_sink(output, fps=fps, digits=max(4, len(str(last))))

    def _render_done(self, job: RenderJob, output: Path, n: int) -> None:
        """What became of a render: a dialog for an error, else a note in the status bar."""
        if job.error is not None:
            self._error("Cannot render", job.error)
        elif job.cancelled:
            kept = ("nothing was written" if is_video(output)
                    else f"{len(job.written)} frames are in {output}")
            self.status(f"Render cancelled after {n} frames; {kept}", 8000)
        elif is_video(output):
            fps = self.document.state.timeline.fps
            self.status(f"Rendered {n} frames into {output.name} at {fps:g} fps", 8000)
        else:
            self.status(f"Render wrote {n} frames into {output}", 8000)

    def _clean_frames(self, size: tuple[int, int], framed: bool, prepared: Prepared | None,
                      ) -> tuple[Callable[[int], np.ndarray], Callable[[], None]]:
        """Frames of the off-screen set-up of ``dualpose render`` (:mod:`app.core.render`) at
        ``size``, from the current view or the framed character."""
        s = self.document.state
        cam = self.ctx.viewport.camera_state()
        camera = (document_camera(s, size, framed=True) if framed
                  else replace(cam, width=size[0], height=size[1]))
        renderer = FrameRenderer(s, camera, prepared=prepared)
        return renderer.image, renderer.close

    def _viewport_frames(self, size: tuple[int, int], framed: bool,
                         ) -> tuple[Callable[[int], np.ndarray], Callable[[], None]]:
        """Frames of the viewport itself (overlays included) at ``size``, the fine mesh held."""
        vp = self.ctx.viewport
        before = vp.camera_state()
        if framed:
            vp.set_camera_state(document_camera(self.document.state, size, framed=True))
        self.hold_fine_requested.emit(True)

        def draw(frame: int) -> np.ndarray:
            self.go_to_requested.emit(frame)
            return vp.screenshot(size, strokes=True)

        def cleanup() -> None:
            self.hold_fine_requested.emit(False)
            if framed:
                vp.set_camera_state(before)

        return draw, cleanup

    # -- import ----------------------------------------------------------------------------------
    def import_bvh_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.ctx.parent, "Import BVH motion",
                                              self.files.start_dir(), BVH_FILTER)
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
                               parent=self.ctx.parent)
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
        keys = self._placed(keys)
        self.undo_stack.push(ImportActionsCommand(
            self.document, [Action(motion.clip.name, tuple((f, KeyPose(p, IMPORTED_EASING))
                                                           for f, p in keys))],
            f"Import motion {name}"))
        self.status(f"Imported {name}: {len(keys)} keys, frames {keys[0][0]}–{keys[-1][0]}")
        return True

    def import_gltf_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.ctx.parent, "Import glTF animation",
                                              self.files.start_dir(), RIGGED_FILTER)
        if path:
            self.import_gltf_animation(path)

    def import_gltf_animation(self, path: str | Path, *, clip_index: int | None = None,
                              step: int = 1) -> bool:
        """Actions from the animations of a rigged glTF.

        When the file's skeleton has the rig's joints (by name) each animation (or the one
        ``clip_index`` names) becomes an action directly, the first one active; otherwise the
        chosen clip is retargeted onto the rig through the joint-mapping dialog, as a BVH
        motion is (:mod:`geometry.retarget`), and True means the dialog is open.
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
        if same:
            chosen = clips if clip_index is None else [clips[clip_index]]
            acts = [Action(c.name, tuple(sorted(self._clip_keys(c, step).items())))
                    for c in chosen]
            text = (f"Import animation {chosen[0].name}" if len(chosen) == 1
                    else f"Import {len(chosen)} animations from {Path(path).name}")
            self.undo_stack.push(ImportActionsCommand(self.document, acts, text))
            self.status(f"Imported {', '.join(a.name for a in acts)}: "
                        f"{sum(len(a.keys) for a in acts)} keys")
            return True
        if clip_index is None:
            clip_index = self._choose_clip(clips)
            if clip_index is None:
                return False
        clip = clips[clip_index]
        motion = BvhMotion(own, clip, np.full((own.n_joints, 3), np.nan), ())
        return self._retarget_dialog(motion, f"{clip.name} ({Path(path).name})",
                                     title) is not None

    def _choose_clip(self, clips: list[Clip]) -> int | None:
        """The clip to import: the only one, else the one the user picks (None: cancelled)."""
        if len(clips) == 1:
            return 0
        names = [f"{c.name} ({c.duration:.2f} s)" for c in clips]
        item, ok = QInputDialog.getItem(self.ctx.parent, "Import glTF animation", "Animation:",
                                        names, 0, False)
        return names.index(item) if ok else None

    def _clip_keys(self, clip: Clip, step: int) -> dict[int, KeyPose]:
        """Keys every ``step`` timeline frames of a clip on the rig, from the timeline's start."""
        t = self.document.state.timeline
        keys: dict[int, Pose] = {}
        for i in sample_indices(clip, step=step, timeline_fps=t.fps):
            f = t.start + round((clip.times[i] - clip.times[0]) * t.fps)
            keys.setdefault(int(f), clip.pose(i))
        return {f: KeyPose(p, IMPORTED_EASING) for f, p in self._placed(tuple(keys.items()))}

    def _placed(self, keys: tuple[tuple[int, Pose], ...]) -> tuple[tuple[int, Pose], ...]:
        """The imported keys, in place when File > Import Motion In Place is on."""
        if not self.act_in_place.isChecked():
            return keys
        return in_place_keys(keys, up=self.document.state.orientation.up_vector)
