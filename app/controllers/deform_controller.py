"""The deformation stage in the window: method, Taubin settings, coarse mesh, refit.

:class:`DeformController` installs the Deformation dock (:class:`widgets.deform_panel.DeformPanel`)
and routes the skin through the chosen method.  For a method other than LBS the pipeline of
:mod:`geometry.deform` is precomputed once per (mesh, rig, settings) in a background
:class:`app.controllers.worker.Worker` (the dual-resolution method first simplifies the mesh with
:func:`geometry.simplify.simplify_with_skeleton`; the coarse mesh is kept while only the Taubin
settings change) and handed to the window's :class:`app.skin_model.SkinModel`, which poses the
mesh with it.  Until it is ready, or when it failed or was cancelled, the skin model's LBS shows
the pose; the document never changes because of a precompute.

The pipeline takes the smoothing region (Everywhere, around the joints, or the user's selection,
with a smooth fall-off; :mod:`geometry.region`) and the reference curves
(:mod:`geometry.reference`); the Select Region and Reference Curve tools
(:mod:`app.controllers.region_controller`, :mod:`app.controllers.reference_controller`) edit them.
A new coarse size is tried in the worker before it is applied: when the simplification loses a
limb, a message says so and the settings and the coarse mesh stay as they were.

Each pose then costs one :func:`geometry.deform.deform_solve` and an in-place point update.  While
the pose changes quickly (playback, a slider drag) and the fine mesh takes longer to draw than
a frame allows, the coarse mesh is drawn instead and the fine one when the motion stops; a
render holds the fine mesh (:meth:`DeformController.hold_fine`) for all its frames.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from PySide6.QtCore import QEvent, QObject, QSignalBlocker, Qt, QTimer
from PySide6.QtGui import QAction
from PySide6.QtWidgets import QDockWidget

from app.commands.deform_commands import (
    ClearReferenceCurvesCommand,
    RefitWeightsCommand,
    SetSmoothingCommand,
)
from app.controllers.context import Controller, ControllerContext
from app.controllers.worker import Worker, run_with_progress
from app.core.pipeline import Prepared, coarse_target, deform_settings, pipeline_key, prepare
from app.document.document import SmoothingSettings
from geometry.deform import Method, deform_solve
from geometry.errors import DualPoseError, GeometryError
from geometry.mesh import TriMesh
from geometry.refit import RefitResult, refit_weights
from geometry.region import region_weights
from geometry.rig import skinning_matrices
from widgets.deform_panel import CoarseWireframe, DeformPanel
from widgets.region_select import RegionColors

logger = logging.getLogger(__name__)

#: the fine mesh is shown again this long after the last quick pose change
STILL_MS = 250
#: pose changes closer than this count as motion (playback, drags)
MOTION_GAP_S = 0.2
#: the fine mesh's draw time is measured again after this long (the window may have grown)
REMEASURE_S = 5.0


class DeformController(Controller):
    """Deformation dock, deformation pipeline, coarse wireframe, skin refit.

    Parameters
    ----------
    ctx : ControllerContext
    rig_dock : QDockWidget
        The Rig dock: this one comes as a tab behind it once the skin is bound.

    The Select Region and Reference Curve tools are controllers of their own; the window
    connects the dock's tool buttons (``panel.region_tool_toggled``, ...) to them and puts
    :attr:`tool_actions` in its Mode menu.
    """

    def __init__(self, ctx: ControllerContext, rig_dock: QDockWidget) -> None:
        super().__init__(ctx)
        self.rig_dock = rig_dock
        self.panel = DeformPanel(ctx.parent)
        ctx.host.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.panel)
        self.panel.hide()
        self.wireframe = CoarseWireframe(self.viewport)
        self.worker: Worker | None = None
        self.refit_worker: Worker | None = None
        self._closed = False  # the window closed: no new job
        self._job_key: tuple[Any, ...] | None = None
        self._given_up_key: tuple[Any, ...] | None = None  # failed or cancelled: LBS until changed
        self._coarse_cache: tuple[tuple[Any, ...], TriMesh] | None = None
        self.last_refit: RefitResult | None = None
        self.fine_draw_ms: float = 0.0
        self.showing_coarse = False
        self._hold_fine = False
        self._offered = False
        self._orbiting = False
        self._measured_at = -1e9
        self._last_pose_time = 0.0
        self._still = QTimer(self)
        self._still.setSingleShot(True)
        self._still.setInterval(STILL_MS)
        self._still.timeout.connect(self._on_still)
        self.skin.skin_changed.connect(self._on_skin_changed)
        self._connect()
        self._show_settings()

    def _connect(self) -> None:
        d = self.document
        d.mesh_changed.connect(self._refresh)
        d.rig_changed.connect(self._refresh)
        d.smoothing_changed.connect(self._on_smoothing_changed)
        d.view_options_changed.connect(self._on_view_options_changed)
        p = self.panel
        p.setting_edited.connect(self.edit_setting)
        p.show_coarse_toggled.connect(
            lambda on: self.document.set_view_options(show_coarse=bool(on)))
        p.refit_requested.connect(self.refit_skin)
        p.clear_references_requested.connect(self.clear_references)
        self._make_tool_actions()
        self.ctx.host.installEventFilter(self)
        # a camera drag is motion too: the coarse mesh stands in while the fine one is too slow
        iren = self.viewport.plotter.iren.interactor
        iren.AddObserver("StartInteractionEvent", self._on_orbit_start)
        iren.AddObserver("EndInteractionEvent", self._on_orbit_end)

    def _make_tool_actions(self) -> None:
        """Select Region, Reference Curve and Clear Reference Curves in the Mode menu (the
        dock's buttons do the same)."""
        p = self.panel
        self.act_select_region = QAction("Select &Region", self, checkable=True)
        self.act_select_region.setToolTip(p.select_tool.toolTip())
        self.act_select_region.toggled.connect(p.select_tool.setChecked)
        p.select_tool.toggled.connect(self.act_select_region.setChecked)
        self.act_reference = QAction("Reference &Curve", self, checkable=True)
        self.act_reference.setToolTip(p.reference_tool.toolTip())
        self.act_reference.toggled.connect(p.reference_tool.setChecked)
        p.reference_tool.toggled.connect(self.act_reference.setChecked)
        self.act_clear_references = QAction("C&lear Reference Curves", self)
        self.act_clear_references.triggered.connect(self.clear_references)
        #: for the window's Mode menu
        self.tool_actions = (self.act_select_region, self.act_reference,
                             self.act_clear_references)

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is self.ctx.host and event.type() == QEvent.Type.Close:
            # a closing window leaves no job behind (their results would land on a dead view),
            # and starts none: a cancelled job's finish would start the next key's
            self._closed = True
            for worker in (self.worker, self.refit_worker):
                if worker is not None and worker.running:
                    worker.cancel()
                    worker.wait(30.0)
        return False

    # -- helpers ---------------------------------------------------------------------------------
    def status(self, message: str, ms: int = 8000) -> None:
        self.ctx.status(message, ms)

    def _key(self) -> tuple[Any, ...] | None:
        """What the pipeline depends on; None when LBS (or nothing to deform)."""
        return self.skin.key()

    @property
    def prepared(self) -> Prepared | None:
        """The last pipeline made (the skin model holds it)."""
        return self.skin.prepared

    @property
    def _prepared_key(self) -> tuple[Any, ...] | None:
        return self.skin.prepared_key

    @property
    def ready(self) -> bool:
        """The chosen method's pipeline is ready (always True for LBS)."""
        return self.skin.ready

    @property
    def solve_ms(self) -> float:
        """Milliseconds of the last deform_solve (for the status line and benchmarks)."""
        return self.skin.solve_ms

    @property
    def busy(self) -> bool:
        return self.worker is not None and self.worker.running

    # -- settings --------------------------------------------------------------------------------
    def edit_setting(self, name: str, value: object, gesture: int = 0) -> bool:
        """One panel edit as an undo command; a bad value shows a message and changes nothing.

        A new coarse size of the running dual-resolution method is tried in the worker first
        (:meth:`try_coarse_size`): it applies only if the simplification keeps every limb.
        """
        if getattr(self.document.state.smoothing, name) == value:
            return False
        try:
            cmd = SetSmoothingCommand(self.document, gesture=gesture, **{name: value})
            self._check_region(cmd.settings)
        except DualPoseError as exc:
            self.reject(str(exc))
            return False
        if name == "coarse_fraction" and self._key() is not None and \
                cmd.settings.method is Method.DUAL_RESOLUTION:
            return self.try_coarse_size(cmd)
        self.panel.set_message("")
        self.undo_stack.push(cmd)
        return True

    def reject(self, message: str) -> None:
        """A refused edit: the message in the dock and the status bar, the dock shows the
        document again."""
        self.panel.set_message(f"Not applied: {message}", error=True)
        self.status(f"Deformation settings not applied: {message}", 10000)
        self._show_settings()

    def _check_region(self, sm: SmoothingSettings) -> None:
        """Raise when the region holds no vertex (checked before anything changes)."""
        s = self.document.state
        if sm.region == "JOINTS" and s.mesh is not None and s.rig is not None and (
                sm.region != s.smoothing.region):
            region_weights("JOINTS", s.mesh.faces, s.mesh.vertices, rig=s.rig,
                           falloff=sm.falloff)

    def clear_references(self) -> None:
        """Clear Reference Curves: one undo step; nothing to clear says so."""
        try:
            cmd = ClearReferenceCurvesCommand(self.document)
        except DualPoseError as exc:
            self.status(f"{exc}.", 6000)
            return
        self.undo_stack.push(cmd)
        self.status("Reference curves cleared", 4000)

    def _show_settings(self) -> None:
        sm = self.document.state.smoothing
        self.panel.set_settings(sm.method, sm.iterations, sm.lam, sm.mu, sm.coarse_fraction,
                                region=sm.region, falloff=sm.falloff,
                                selected=len(sm.selection), references=len(sm.references),
                                rebuild=sm.rebuild, keep_volume=sm.keep_volume)

    # -- coarse size, tried before it is applied ------------------------------------------------
    def try_coarse_size(self, cmd: SetSmoothingCommand) -> bool:
        """Simplify to the new coarse size in the worker; push ``cmd`` when every limb survived,
        else say why and keep the settings and the coarse mesh."""
        s = self.document.state
        mesh, rig, before = s.mesh, s.rig, s.smoothing
        assert mesh is not None and rig is not None
        if self.busy:
            self.reject("the deformation is still being prepared: change the coarse size when "
                        "it is ready")
            return False
        new = cmd.settings
        key = pipeline_key(mesh, rig, new)
        settings = deform_settings(new)
        target = coarse_target(mesh.n_faces, new.coarse_fraction)

        def job(progress: Callable[[float, str], None]) -> Prepared:
            return prepare(mesh, rig, settings, target_faces=target, smoothing=new,
                           progress=progress)

        def done(prepared: Prepared) -> None:
            if self.document.state.smoothing is not before or self.document.state.rig is not rig:
                self.status("The settings changed while the coarse mesh was made; dropped")
                return
            self._coarse_cache = ((mesh, rig, new.coarse_fraction), prepared.coarse)
            self.skin.set_prepared(key, prepared)  # used once the settings below are pushed
            self._measured_at = -1e9
            assert prepared.coarse is not None
            self.wireframe.set_mesh(prepared.coarse.vertices, prepared.coarse.faces)
            self.wireframe.set_visible(self.document.view_options.show_coarse)
            self.panel.set_message("")
            self.undo_stack.push(cmd)  # the key is ready: no second precompute
            self.status(self.panel.state_label.text())

        def failed(message: str) -> None:
            self._show_settings()
            self.panel.set_message(f"Coarse size not applied: {message}. The previous coarse "
                                   "mesh is kept.", error=True)
            self.ctx.show_error(
                "Coarse size not applied",
                f"{message}.\n\nThe coarse size stays at {100 * before.coarse_fraction:g} % and "
                "the previous coarse mesh is kept.")
            self._update_state_text()

        def cancelled() -> None:
            self._show_settings()
            self.status("Coarse size change cancelled; the settings are unchanged")

        self._job_key = key
        self.panel.set_state(f"Trying a coarse mesh of {target:,} faces…")
        self.worker = run_with_progress(
            self.ctx.parent, "Simplifying to the new coarse size", job,
            on_success=done, on_error=failed,
        )
        self.worker.cancelled.connect(cancelled)
        self.worker.finished.connect(self._after_job)
        return True

    def _on_smoothing_changed(self) -> None:
        self._show_settings()
        self._given_up_key = None
        self._refresh()

    # -- the pipeline ----------------------------------------------------------------------------
    def _refresh(self) -> None:
        """Start (or schedule) the precompute the current state needs; show what is ready."""
        rig = self.document.state.rig
        if rig is not None and rig.weights is not None and not self._offered:
            QTimer.singleShot(0, self._offer_panel)  # after the rig controller shows its dock
        key = self._key()
        if key is None or key == self._prepared_key:
            self._update_state_text()
            self._update_wireframe()
            return
        self.wireframe.set_mesh(None, None)  # the old coarse mesh; LBS shows the skin meanwhile
        self._set_coarse_only(False)
        if self.busy:
            if self._job_key != key and self.worker is not None:
                self.worker.cancel()  # its finish starts the job for the new key
            return
        if key == self._given_up_key:
            self._update_state_text()
            return
        self._start(key)

    def _offer_panel(self) -> None:
        """Once, when the Rig dock shows a bound rig: the Deformation dock as a tab behind it
        (the 3D view keeps its size; the user may close the dock for good)."""
        rig_panel = self.rig_dock
        if self._offered or not rig_panel.isVisible() or self.panel.isVisible():
            return
        self._offered = True
        self.ctx.host.tabifyDockWidget(rig_panel, self.panel)
        self.panel.show()
        rig_panel.raise_()

    def _start(self, key: tuple[Any, ...]) -> None:
        if self._closed:
            return
        s = self.document.state
        mesh, rig, sm = s.mesh, s.rig, s.smoothing
        assert mesh is not None and rig is not None
        try:
            settings = deform_settings(sm)
        except DualPoseError as exc:  # e.g. a project file with settings the filter rejects
            self._failed(key, str(exc))
            return
        ckey = (mesh, rig, sm.coarse_fraction)
        cache = self._coarse_cache
        cached = cache[1] if cache is not None and cache[0] == ckey else None
        target = coarse_target(mesh.n_faces, sm.coarse_fraction)

        def job(progress: Callable[[float, str], None]) -> Prepared:
            return prepare(mesh, rig, settings, target_faces=target, coarse=cached,
                           smoothing=sm, progress=progress)

        self._job_key = key
        self.panel.set_state(f"Preparing {sm.method.value.replace('_', ' ')}… (LBS meanwhile)")
        self.worker = run_with_progress(
            self.ctx.parent, "Preparing the deformation", job,
            on_success=lambda p: self._done(key, ckey, p),
            on_error=lambda msg: self._failed(key, msg),
        )
        self.worker.cancelled.connect(lambda: self._cancelled(key))
        self.worker.finished.connect(self._after_job)

    def _done(self, key: tuple[Any, ...], ckey: tuple[Any, ...], prepared: Prepared) -> None:
        if prepared.coarse is not None:
            self._coarse_cache = (ckey, prepared.coarse)
        self._measured_at = -1e9  # a new mesh or method: time its frame at the next still
        if self._key() == key:  # else the document moved on; _after_job starts the next one
            self.wireframe.set_mesh(
                None if prepared.coarse is None else prepared.coarse.vertices,
                None if prepared.coarse is None else prepared.coarse.faces,
            )
            self.wireframe.set_visible(self.document.view_options.show_coarse)
        self.skin.set_prepared(key, prepared)  # poses the skin with it when the key holds
        if self._key() != key:
            return
        self._update_state_text()
        self.status(self.panel.state_label.text())

    def _failed(self, key: tuple[Any, ...], message: str) -> None:
        self._given_up_key = key
        self.panel.set_message(f"{message}. Showing LBS instead.", error=True)
        self.ctx.show_error("Cannot prepare the deformation",
                               f"{message}.\n\nThe skin is shown with plain LBS meanwhile.")
        self._update_state_text()

    def _cancelled(self, key: tuple[Any, ...]) -> None:
        if self._key() == key:  # cancelled by the user, not replaced by a newer job
            self._given_up_key = key
            self.status("Deformation preparation cancelled: showing LBS; change a setting to retry")
            self._update_state_text()

    def _after_job(self) -> None:
        key = self._key()
        if key is not None and key != self._prepared_key and key != self._given_up_key:
            QTimer.singleShot(0, self._refresh)

    def _update_state_text(self) -> None:
        key = self._key()
        sm = self.document.state.smoothing
        if key is None:
            self.panel.set_state("Showing: linear blend skinning")
        elif self.ready and self.prepared is not None:
            c = self.prepared.coarse
            extra = f", coarse mesh {c.n_faces:,} faces" if c is not None else ""
            self.panel.set_state(
                f"Showing: {sm.method.value.replace('_', ' ')}{extra} "
                f"(prepared in {self.prepared.seconds:.2f} s, {self.solve_ms:.1f} ms a pose)"
            )
        elif key == self._given_up_key:
            self.panel.set_state("Showing: LBS (the chosen method could not be prepared)")
        else:
            self.panel.set_state("Preparing… (LBS meanwhile)")

    def _on_skin_changed(self) -> None:
        """The coarse wireframe follows the skin; a pose of the pipeline counts as motion."""
        if self.skin.coarse_points is not None:
            self.wireframe.update_points(self.skin.coarse_points)
        if self.skin.deformed:
            self._track_motion()

    # -- coarse while moving ---------------------------------------------------------------------
    def _track_motion(self) -> None:
        """Quick successive poses with a slow fine mesh: draw the coarse mesh until still."""
        now = time.perf_counter()
        moving = now - self._last_pose_time < MOTION_GAP_S
        self._last_pose_time = now
        if moving and self._fine_too_slow():
            self._set_coarse_only(True)
        self._still.start()

    def _fine_too_slow(self) -> bool:
        """The fine mesh takes longer to draw than a frame at the timeline's rate, and a
        ready coarse mesh can stand in."""
        fps = float(self.document.state.timeline.fps) or 24.0
        return (self.fine_draw_ms > 1e3 / fps and self.wireframe.mesh_data is not None
                and self.ready and self._key() is not None and not self._hold_fine)

    def hold_fine(self, on: bool) -> None:
        """While on, the fine mesh is drawn however quickly the poses come (a render's frames
        follow each other faster than a user's drags, and each must be the fine result)."""
        self._hold_fine = bool(on)
        if on:
            self._set_coarse_only(False)

    def render_pipeline(self) -> Prepared | None:
        """The pipeline a render deforms with: the ready one of the chosen method, or None
        for LBS (also when the method could not be prepared: the view shows LBS then).

        Raises
        ------
        DualPoseError
            While the chosen method is still being prepared.
        """
        key = self._key()
        if key is None or key == self._given_up_key:
            return None
        if not self.ready or self.prepared is None:
            raise GeometryError("the deformation is still being prepared: render again when the "
                                "Deformation dock says it is ready")
        return self.prepared

    def _on_orbit_start(self, *_args: object) -> None:
        self._orbiting = True
        self._still.stop()
        if self._fine_too_slow():
            self._set_coarse_only(True)

    def _on_orbit_end(self, *_args: object) -> None:
        self._orbiting = False
        self._still.start()

    def _set_coarse_only(self, on: bool) -> None:
        if on == self.showing_coarse:
            return
        self.showing_coarse = on
        actor = self.viewport.plotter.actors.get("mesh")
        if actor is not None:
            actor.SetVisibility(not on)
        # the region's tint lies on the fine mesh
        tint = self.viewport.plotter.actors.get(RegionColors.NAME)
        if tint is not None:
            tint.SetVisibility(not on)
        self.wireframe.set_surface(on)
        self.wireframe.set_visible(on or self.document.view_options.show_coarse)
        logger.debug("drawing the %s mesh", "coarse" if on else "fine")

    def end_motion(self) -> None:
        """A drag of the pose ended: the fine mesh now, without waiting for the pause that
        ends other motion (a slider, playback)."""
        self._still.stop()
        self._on_still()

    def _on_still(self) -> None:
        if self._orbiting:
            return  # the end of the camera drag restarts the timer
        if self.showing_coarse:
            self._set_coarse_only(False)
            self.viewport.render()
        elif time.perf_counter() - self._measured_at > REMEASURE_S:
            self._measure_fine_draw()

    def _measure_fine_draw(self) -> None:
        """Time one fast frame of the fine mesh (an extra render: so not after every pose)."""
        t = time.perf_counter()
        self.viewport.render()
        self._measured_at = time.perf_counter()
        self.fine_draw_ms = 1e3 * (self._measured_at - t)

    def _update_wireframe(self) -> None:
        p = self.prepared
        if p is None or self._prepared_key != self._key() or p.coarse is None:
            self.wireframe.set_mesh(None, None)
            self._set_coarse_only(False)  # nothing to stand in for the fine mesh
            return
        if self.wireframe.mesh_data is None:
            self.wireframe.set_mesh(p.coarse.vertices, p.coarse.faces)
        self.wireframe.set_visible(self.document.view_options.show_coarse)

    def _on_view_options_changed(self) -> None:
        on = self.document.view_options.show_coarse
        with QSignalBlocker(self.panel.show_coarse):
            self.panel.show_coarse.setChecked(on)
        if self.wireframe.visible != on:
            if on and (self.prepared is None or self.prepared.coarse is None or not self.ready):
                self.status("The coarse mesh exists for the dual-resolution method once it is "
                            "ready")
            self.wireframe.set_visible(on)
            self.viewport.render()

    def set_show_coarse(self, on: bool) -> None:
        """Show the coarse mesh as a wireframe over the fine one (dual-resolution only)."""
        self.document.set_view_options(show_coarse=bool(on))

    # -- refit -----------------------------------------------------------------------------------
    def refit_skin(self) -> Worker | None:
        """Refit the skin weights so that plain LBS reproduces the key-poses as the chosen
        method deforms them (paper IV-C); one undo step when it succeeds."""
        s = self.document.state
        title = "Cannot refit the skin"
        if s.mesh is None or s.rig is None or s.rig.weights is None:
            self.ctx.show_error(title, "Bind the skin first (Rig > Bind Skin).")
            return None
        if not s.keys:
            self.ctx.show_error(title, "There are no key-poses: set keys on the timeline first.")
            return None
        if self._key() is None or not self.ready or self.prepared is None:
            self.ctx.show_error(
                title, "Choose a smoothing method (full-resolution Taubin or dual-resolution) and "
                "wait until it is ready: the key-poses as it deforms them are the targets.")
            return None
        if self.refit_worker is not None and self.refit_worker.running:
            self.status("Still refitting…")
            return None
        mesh, rig, data = s.mesh, s.rig, self.prepared.data
        poses = [kp.pose for _, kp in s.keys]

        def job(progress: Callable[[float, str], None]) -> RefitResult:
            if any(p.rotations.shape[0] != rig.n_joints for p in poses):
                raise GeometryError("a key-pose belongs to another rig; bind or key again")
            mats = np.stack([skinning_matrices(rig, p) for p in poses])
            progress(0.05, "deforming the key-poses")
            targets = np.stack([deform_solve(data, m, with_normals=False).vertices for m in mats])
            return refit_weights(mesh.vertices, rig.weights, mats, targets, rig=rig,
                                 progress=lambda f, m="": progress(0.1 + 0.9 * f, m))

        def done(result: RefitResult) -> None:
            now = self.document.state
            if now.rig is not rig or now.mesh is not mesh:
                self.status("The rig changed during the refit; the result was dropped")
                return
            self.last_refit = result
            diag = mesh.bbox_diagonal
            self.undo_stack.push(RefitWeightsCommand(self.document, result.weights,
                                                     f"Refit skin to {len(poses)} key-poses"))
            self.status(
                f"Refitted {result.refitted:,} vertices to {len(poses)} key-poses: residual rms "
                f"{result.rms_before / diag:.2e} → {result.rms_after / diag:.2e}, max "
                f"{result.max_before / diag:.2e} → {result.max_after / diag:.2e} of the bbox "
                "diagonal. Choose LBS to see the baked skin.", 20000)

        self.refit_worker = run_with_progress(
            self.ctx.parent, "Refitting the skin", job, on_success=done,
            on_error=lambda msg: self.ctx.show_error(title, msg),
        )
        self.refit_worker.cancelled.connect(
            lambda: self.status("Skin refit cancelled; nothing was changed")
        )
        return self.refit_worker
